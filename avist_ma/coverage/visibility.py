"""Which coverage-mesh faces each camera sees: vectorized culling, then one batch of embree rays.

A face is seen by a camera when its centroid lies in the field of view and the range band,
the view ray meets its normal within the incidence limit (so back faces never count), it is
lit (only with a sun), and a ray from the camera reaches the centroid before anything else.

Culling runs in two stages over all cameras of all envs at once: faces are grouped into
patches (spatially sorted, one dominant normal direction each) with a bounding sphere and
a normal cone, and a (camera, patch) pair is dropped when no face of the patch can pass;
the faces of the surviving patches are then tested exactly. Occlusion rays go to the
original target mesh (same surface, far fewer triangles than the coverage mesh).
"""

from __future__ import annotations

import hashlib
import json
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict
from pathlib import Path

import igl
import numpy as np
import trimesh
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh

from avist_ma.assets.targets import CoverageMesh, Target
from avist_ma.cache import atomic_write, default_cache_dir
from avist_ma.coverage.camera import CameraConfig

PATCH_FACES = 32
"""Most faces per culling patch."""
PATCH_SIZE = 2.0
"""Edge of the voxels that group faces into patches, m."""


def _morton(points: np.ndarray, bits: int = 10) -> np.ndarray:
    lo, hi = points.min(axis=0), points.max(axis=0)
    q = ((points - lo) / np.maximum(hi - lo, 1e-12) * ((1 << bits) - 1)).astype(np.uint64)
    code = np.zeros(len(points), dtype=np.uint64)
    for b in range(bits):
        for axis in range(3):
            code |= ((q[:, axis] >> np.uint64(b)) & np.uint64(1)) << np.uint64(3 * b + axis)
    return code


RAYS_PER_THREAD = 32768
"""The fewest rays a thread of :class:`RayCaster` takes."""


class RayCaster:
    """First-hit distances against a triangle mesh (embree), a large batch split over threads.

    embreex holds the GIL for part of each call, so a split pays only for batches of at least
    :data:`RAYS_PER_THREAD` rays a thread (on 2 cores: 8k rays take 3x longer split, 64k rays 0.75x)."""

    def __init__(self, mesh: trimesh.Trimesh, n_threads: int = 1) -> None:
        self._scene = rtcore_scene.EmbreeScene()
        TriangleMesh(self._scene, np.ascontiguousarray(mesh.vertices[mesh.faces], dtype=np.float32))
        self.n_threads = n_threads or os.cpu_count() or 1
        self._pool = ThreadPoolExecutor(self.n_threads) if self.n_threads > 1 else None

    def first_hit(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Distance along each unit ray to the first triangle, inf where none, [R] float32."""
        o = np.ascontiguousarray(origins, dtype=np.float32)
        d = np.ascontiguousarray(directions, dtype=np.float32)
        if len(o) == 0:
            return np.zeros(0)
        parts = min(self.n_threads, len(o) // RAYS_PER_THREAD)
        if self._pool is None or parts < 2:
            return self._run(o, d)
        chunks = np.array_split(np.arange(len(o)), parts)
        parts = self._pool.map(lambda idx: self._run(o[idx[0] : idx[-1] + 1], d[idx[0] : idx[-1] + 1]), chunks)
        return np.concatenate(list(parts))

    def clear(self, origins: np.ndarray, directions: np.ndarray, distance: np.ndarray) -> np.ndarray:
        """Whether each unit ray meets no triangle before ``distance``, [R] bool. An occlusion
        query: embree stops at the first triangle found in range, about 40% cheaper here
        than the first hit."""
        o = np.ascontiguousarray(origins, dtype=np.float32)
        d = np.ascontiguousarray(directions, dtype=np.float32)
        if len(o) == 0:
            return np.zeros(0, dtype=bool)
        limit = np.ascontiguousarray(distance, dtype=np.float32)
        return self._scene.run(o, d, query="OCCLUDED", dists=limit) < 0

    def _run(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        res = self._scene.run(o, d, output=1)
        tfar = res["tfar"]
        tfar[res["primID"] < 0] = np.inf
        return tfar


def lit_faces(mesh: CoverageMesh, camera: CameraConfig, rays: RayCaster) -> np.ndarray:
    """Faces the sun lights, [F] bool (all True without a sun): facing it within the sun
    incidence limit and, with shadows on, with a clear ray from the centroid toward it."""
    if camera.sun_direction is None:
        return np.ones(len(mesh.faces), dtype=bool)
    sun = np.asarray(camera.sun_direction)
    lit = mesh.normals @ sun >= max(np.cos(np.deg2rad(camera.max_sun_incidence_deg)), 1e-9)
    if camera.sun_shadows and lit.any():
        idx = np.flatnonzero(lit)
        start = mesh.centroids[idx] + mesh.normals[idx] * 1e-3
        lit[idx] = np.isinf(rays.first_hit(start, np.broadcast_to(sun, start.shape)))
    return lit


class Visibility:
    """Seen faces of a coverage mesh for batches of cameras."""

    def __init__(
        self, mesh: CoverageMesh, occluder: trimesh.Trimesh, camera: CameraConfig = CameraConfig(), threads: int = 1
    ) -> None:
        self.mesh = mesh
        self.camera = camera
        self.rays = RayCaster(occluder, n_threads=threads)
        self._tan_h = np.float32(np.tan(np.deg2rad(camera.hfov_deg) / 2))
        self._tan_v = np.float32(np.tan(np.deg2rad(camera.vfov_deg) / 2))
        self.lit = lit_faces(mesh, camera, self.rays)
        """Faces the sun lights (all True without a sun), [F]."""
        self._build_patches()

    # ------------------------------------------------------------------ setup
    def _build_patches(self, size: float = PATCH_SIZE) -> None:
        """Group faces by (voxel of ``size`` m, dominant normal direction), at most PATCH_FACES each."""
        m = self.mesh
        axis = np.argmax(np.abs(m.normals), axis=1)
        bucket = axis * 2 + (m.normals[np.arange(len(axis)), axis] < 0)
        voxel = np.floor((m.centroids - m.centroids.min(axis=0)) / size).astype(np.int64)
        key = np.c_[voxel, bucket]
        order = np.lexsort((_morton(m.centroids), *key.T[::-1]))
        key = key[order]
        starts = np.flatnonzero(np.r_[True, np.any(key[1:] != key[:-1], axis=1)])
        groups = []
        for lo, hi in zip(starts, np.r_[starts[1:], len(order)]):
            groups += [order[i : min(i + PATCH_FACES, hi)] for i in range(lo, hi, PATCH_FACES)]
        n = len(groups)
        self.patch_faces = np.full((n, PATCH_FACES), -1, dtype=np.int64)
        self.patch_center = np.zeros((n, 3))
        self.patch_radius = np.zeros(n)
        self.patch_axis = np.zeros((n, 3))
        self.patch_cone = np.zeros(n)
        for i, faces in enumerate(groups):
            self.patch_faces[i, : len(faces)] = faces
            corners = m.vertices[m.faces[faces]].reshape(-1, 3)
            centre = 0.5 * (corners.min(axis=0) + corners.max(axis=0))
            self.patch_center[i] = centre
            self.patch_radius[i] = np.linalg.norm(corners - centre, axis=1).max()
            normal = m.normals[faces].sum(axis=0)
            normal /= np.linalg.norm(normal)
            self.patch_axis[i] = normal
            self.patch_cone[i] = np.arccos(np.clip(m.normals[faces] @ normal, -1.0, 1.0)).max()
        self._patch_center32 = self.patch_center.astype(np.float32)
        self._patch_axis32 = self.patch_axis.astype(np.float32)
        self._patch_center_sq = (self.patch_center**2).sum(1).astype(np.float32)
        self._patch_axis_dot = (self.patch_center * self.patch_axis).sum(1).astype(np.float32)
        padded = np.where(self.patch_faces >= 0, self.patch_faces, 0)
        # [3, P, G]: one contiguous [P, G] block per vector component
        self._patch_centroids = np.ascontiguousarray(m.centroids[padded].transpose(2, 0, 1), dtype=np.float32)
        self._patch_normals = np.ascontiguousarray(m.normals[padded].transpose(2, 0, 1), dtype=np.float32)
        self._patch_ok = self.patch_faces >= 0  # real faces (not padding) that are lit
        self._patch_ok[self._patch_ok] &= self.lit[self.patch_faces[self._patch_ok]]

    # ------------------------------------------------------------------ queries
    def candidates(self, cam_pos: np.ndarray, cam_rot: np.ndarray):
        """(camera index, face index, distance, unit direction camera->face) of every pair that
        passes the FOV, range, incidence and lighting tests, before occlusion."""
        cam = self.camera
        cam_pos = np.asarray(cam_pos, dtype=np.float64).reshape(-1, 3)
        cam_rot = np.asarray(cam_rot, dtype=np.float64).reshape(-1, 3, 3)
        n_cam = len(cam_pos)
        a, b = np.deg2rad(cam.hfov_deg) / 2, np.deg2rad(cam.vfov_deg) / 2
        # inward normals of the four side planes of the view frustum, camera frame
        planes = np.array(
            [
                [np.sin(a), -np.cos(a), 0],
                [np.sin(a), np.cos(a), 0],
                [np.sin(b), 0, -np.cos(b)],
                [np.sin(b), 0, np.cos(b)],
            ]
        )
        planes_world = (cam_rot @ planes.T).transpose(0, 2, 1).reshape(-1, 3)  # [M * 4, 3]

        # stage 1: cameras x patches, conservative sphere and normal-cone bounds. Range and
        # frustum tests on the full grid are matrix products (no [M, P, 3] temporaries); the
        # costlier normal-cone test runs on their survivors only.
        r = self.patch_radius + 1e-3  # slack covers float32 rounding
        p32 = cam_pos.astype(np.float32)
        dist2 = (p32 * p32).sum(1)[:, None] + self._patch_center_sq[None] - 2.0 * (p32 @ self._patch_center32.T)
        keep = dist2 <= (cam.range_max + r) ** 2
        keep &= dist2 >= np.maximum(cam.range_min - r, 0.0) ** 2
        pw = planes_world.astype(np.float32)  # [M * 4, 3]
        offset = (pw.reshape(n_cam, 4, 3) * p32[:, None]).sum(2)  # [M, 4]
        side = (pw @ self._patch_center32.T).reshape(n_cam, 4, -1)  # signed distances to the 4 side planes
        for k in range(4):  # a sphere wholly outside one side plane is culled
            keep &= side[:, k] >= offset[:, k, None] - r
        cam_idx, patch_idx = np.nonzero(keep)
        dist = np.sqrt(np.maximum(dist2[cam_idx, patch_idx], 1e-12))
        rp = r[patch_idx]
        # angle between the view ray (patch -> camera) and the patch axis, less the sphere's spread and the normal cone
        cos_facing = ((p32 @ self._patch_axis32.T)[cam_idx, patch_idx] - self._patch_axis_dot[patch_idx]) / dist
        spread = np.where(dist > rp, np.arcsin(np.clip(rp / dist, 0.0, 1.0)), np.pi)
        facing = np.arccos(np.clip(cos_facing, -1.0, 1.0)) - spread - self.patch_cone[patch_idx] <= np.deg2rad(
            cam.max_incidence_deg
        )
        cam_idx, patch_idx = cam_idx[facing], patch_idx[facing]

        # stage 2: the faces of the surviving patches, tested exactly (one thread: the arrays
        # are memory-bound, two are no faster)
        return self._faces_seen(cam_pos.astype(np.float32), cam_rot.astype(np.float32), cam_idx, patch_idx)

    def _faces_seen(self, pos32, rot32, cam_idx, patch_idx):
        """Stage 2 on (camera, patch) pairs [S]: the exact per-face tests on [S, G] float32
        arrays, one contiguous array per vector component (much faster than [S, G, 3])."""
        cam = self.camera
        g = self.patch_faces.shape[1]
        v = np.take(self._patch_centroids, patch_idx, axis=1)  # [3, S, G]
        v -= pos32.T[:, cam_idx, None]  # camera -> face centroid
        vx, vy, vz = v
        r32 = rot32[cam_idx].transpose(1, 2, 0)[..., None]  # [3, 3, S, 1]: columns forward, left, up
        fwd, left, up = (r32[0, k] * vx + r32[1, k] * vy + r32[2, k] * vz for k in range(3))
        d = np.sqrt(vx * vx + vy * vy + vz * vz)
        ok = self._patch_ok[patch_idx] & (fwd > 0)
        ok &= np.abs(left) <= fwd * self._tan_h
        ok &= np.abs(up) <= fwd * self._tan_v
        ok &= (d >= cam.range_min) & (d <= cam.range_max)
        nrm = np.take(self._patch_normals, patch_idx, axis=1)
        ok &= -(nrm[0] * vx + nrm[1] * vy + nrm[2] * vz) >= np.float32(cam.cos_max_incidence) * d
        flat = np.flatnonzero(ok)
        s_idx, g_idx = flat // g, flat % g
        d = d.reshape(-1)[flat]
        direction = v.reshape(3, -1)[:, flat].T / d[:, None]
        return cam_idx[s_idx], self.patch_faces.reshape(-1)[patch_idx[s_idx] * g + g_idx], d, direction

    def visible(self, cam_pos: np.ndarray, cam_rot: np.ndarray, keep=None) -> tuple[np.ndarray, np.ndarray]:
        """(camera index, face index) of every face each camera sees, cameras flattened [M].

        ``keep(cam_idx, face_idx) -> bool mask`` may drop candidates before any ray is cast.
        """
        cam_idx, face_idx, dist, direction = self.candidates(cam_pos, cam_rot)
        if keep is not None:
            mask = keep(cam_idx, face_idx)
            cam_idx, face_idx, dist, direction = cam_idx[mask], face_idx[mask], dist[mask], direction[mask]
        origins = np.take(np.asarray(cam_pos, dtype=np.float32).reshape(-1, 3), cam_idx, axis=0)
        # the ray reaches the centroid before anything else (float32 rays: a relative tolerance)
        clear = self.rays.clear(origins, direction, dist * (1.0 - 1e-5) - 1e-4)
        return cam_idx[clear], face_idx[clear]


def reachable_faces(
    target: Target,
    mesh: CoverageMesh,
    camera: CameraConfig = CameraConfig(),
    cache_dir: str | Path | None = None,
    directions_per_face: int = 13,
) -> np.ndarray:
    """Faces some admissible viewpoint sees, [F] bool; computed once and cached on disk.

    Per face, viewpoints sit at two distances in [max(standoff, range_min), range_max]
    along the normal and along directions tilted from it up to 90% of the incidence limit;
    a viewpoint is admissible when it lies outside the target and at least ``standoff``
    from it. The face is reachable when an admissible viewpoint's ray to its centroid is
    clear (such a camera, aimed at the face, has it at the centre of its view).
    """
    key_src = json.dumps(
        [1, target.content_hash, mesh.max_edge, len(mesh.faces), asdict(camera), target.standoff, directions_per_face]
    )
    key = hashlib.sha256(key_src.encode()).hexdigest()[:32]
    path = Path(cache_dir if cache_dir is not None else default_cache_dir()) / "reachable" / f"{target.name}-{key}.npy"
    if path.is_file():
        try:
            mask = np.load(path)
            if mask.shape == (len(mesh.faces),):
                return mask
        except (OSError, ValueError):
            pass

    near = max(target.standoff, camera.range_min)
    far = camera.range_max
    if near > far:
        raise ValueError(
            f"standoff {target.standoff} m lies beyond the camera's range_max {far} m: nothing is reachable"
        )
    distances = np.array([near, 0.5 * (near + far)]) if far > near else np.array([near])
    tilt = 0.9 * np.deg2rad(camera.max_incidence_deg)
    n = mesh.normals
    helper = np.where(np.abs(n[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    e1 = np.cross(n, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(n, e1)
    dirs = [n]
    for k in range(directions_per_face - 1):
        phi = 2 * np.pi * k / (directions_per_face - 1)
        dirs.append(np.cos(tilt) * n + np.sin(tilt) * (np.cos(phi) * e1 + np.sin(phi) * e2))
    dirs = np.stack(dirs, axis=1)  # [F, D, 3]
    view_dirs = np.repeat(dirs, len(distances), axis=1)
    view_dist = np.tile(distances, dirs.shape[1])
    points = mesh.centroids[:, None] + view_dirs * view_dist[None, :, None]  # [F, V, 3]
    flat = points.reshape(-1, 3)
    v = np.ascontiguousarray(target.mesh.vertices, dtype=np.float64)
    f = np.ascontiguousarray(target.mesh.faces, dtype=np.int64)
    clearance = np.sqrt(igl.point_mesh_squared_distance(flat, v, f)[0])
    outside = igl.fast_winding_number(v, f, flat) < 0.5
    admissible = outside & (clearance >= target.standoff * (1 - 1e-9))
    rays = RayCaster(target.mesh)
    hit = np.full(len(flat), -np.inf)
    idx = np.flatnonzero(admissible)
    back = -view_dirs.reshape(-1, 3)[idx]
    hit[idx] = rays.first_hit(flat[idx], back)
    clear = hit >= np.broadcast_to(view_dist, points.shape[:2]).reshape(-1) * (1.0 - 1e-5) - 1e-4
    mask = clear.reshape(points.shape[:2]).any(axis=1) & lit_faces(mesh, camera, rays)
    atomic_write(path, lambda fh: np.save(fh, mask))
    return mask
