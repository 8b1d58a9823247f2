"""Camera images: what each craft's inspection camera sees, batched over envs and agents.

The ray channels (one embree ray a pixel, from the coverage camera's exact pose, field of view and roll):

- ``depth``: float32 metres along the boresight (z-depth, as a depth camera gives it), ``range_max`` where the
  ray meets nothing within the camera's range;
- ``seen``: uint8, 1 where the pixel shows a coverage face the team has seen (the tracker's state), else 0;
- ``segmentation``: uint8, 0 background, 1 a teammate, 2 + p the target's part p (``CoverageMesh.part_names``).

Rays meet the coverage mesh (the target, face for face as the tracker scores it) and every other craft's box
(exact ray-box slabs). Anything past ``range_max`` is background, as it is to the coverage model. ``rgb`` is
MuJoCo's offscreen render of the same camera (:class:`avist_ma.sim.render.CameraBatchRenderer`). Pixel (row r,
column c) looks along ``x + u tan(hfov / 2) (-y) + v tan(vfov / 2) (-z)`` of the camera frame (x boresight, y
left, z up), u and v the pixel centre in [-1, 1] from the left and the top: row 0 is the top of the image.

With ``field="sphere"`` the ray channels are a panorama about the camera instead (equirectangular, every direction
around it): pixel (r, c) looks along :func:`sphere_direction` of its centre (u, v), azimuth ``u`` x 180 deg to the
right of the boresight and elevation ``v`` x 90 deg below it, the convention of ``env.inspector.look_field=sphere``'s
actions, so a pixel and the action pointing at it share their coordinates. Its depth is the range along the ray (a
z-depth is negative behind the camera).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numba
import numpy as np

from avist_ma.assets.targets import CoverageMesh
from avist_ma.coverage.camera import CameraConfig

CHANNELS = ("depth", "seen", "segmentation", "rgb")
RAY_CHANNELS = CHANNELS[:3]
FIELDS = ("view", "sphere")
BACKGROUND, TEAMMATE, TARGET_PART_0 = 0, 1, 2


@dataclass(frozen=True)
class ImagesConfig:
    """Camera images as observations (off: no channel). The decision level takes one set a decision; the thrust
    level one every ``every`` control steps (held between)."""

    channels: tuple[str, ...] = ()
    """Any of ``depth``, ``seen``, ``segmentation``, ``rgb``."""
    size: int = 32
    """Height and width of the ray channels, pixels."""
    rgb_size: int = 64
    """Height and width of ``rgb``, pixels."""
    every: int = 1
    """Thrust level: control steps between images."""
    field: str = "view"
    """What the ray channels cover: ``view`` (the camera's field of view) or ``sphere`` (a panorama of every
    direction about the camera, as a ring of cameras or one slewed all round would see; no ``rgb``)."""
    sight: float | None = None
    """How far the ray channels see, m (depth clipped there): None, the camera's ``range_max`` (what counts as
    inspected). Longer, the images show surface too far to inspect yet, as a real camera sees a station from
    afar at too coarse a resolution to count; ``action=look`` then points as far."""

    def __post_init__(self) -> None:
        unknown = [c for c in self.channels if c not in CHANNELS]
        if unknown or len(set(self.channels)) != len(self.channels):
            raise ValueError(f"images.channels={list(self.channels)!r} is invalid; allowed: each of {list(CHANNELS)}")
        if self.field not in FIELDS:
            raise ValueError(f"images.field={self.field!r} is invalid; allowed: one of {list(FIELDS)}")
        if self.field == "sphere" and "rgb" in self.channels:
            raise ValueError(
                "images.field=sphere is a panorama of the ray channels; rgb is the camera's own view: "
                "allowed with sphere: depth, seen, segmentation"
            )
        if self.sight is not None and (isinstance(self.sight, bool) or not np.isfinite(self.sight) or self.sight <= 0):
            raise ValueError(f"images.sight={self.sight!r} is invalid; allowed: null or a finite distance > 0 m")
        for key in ("size", "rgb_size", "every"):
            value = getattr(self, key)
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ValueError(f"images.{key}={value!r} is invalid; allowed: an integer >= 1")

    @property
    def enabled(self) -> bool:
        return bool(self.channels)

    def seeing(self, camera: CameraConfig) -> CameraConfig:
        """The coverage ``camera`` as the images see through it: its ``range_max`` at :attr:`sight`."""
        if self.sight is None:
            return camera
        if self.sight <= camera.range_min:
            raise ValueError(
                f"images.sight={self.sight!r} is invalid; allowed: beyond the camera's range_min ({camera.range_min} m)"
            )
        return replace(camera, range_max=float(self.sight))

    @property
    def ray_channels(self) -> tuple[str, ...]:
        return tuple(c for c in self.channels if c in RAY_CHANNELS)


def pixel_directions(camera: CameraConfig, size: int) -> np.ndarray:
    """Unit view directions of a ``size`` x ``size`` image in the camera frame, [size * size, 3], row-major."""
    centre = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    v, u = np.meshgrid(centre, centre, indexing="ij")
    th, tv = np.tan(np.deg2rad(camera.hfov_deg) / 2), np.tan(np.deg2rad(camera.vfov_deg) / 2)
    d = np.stack([np.ones_like(u), -u * th, -v * tv], axis=-1).reshape(-1, 3)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def sphere_direction(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unit directions [..., 3] in the camera frame (x boresight, y left, z up) at azimuth ``u`` x 180 deg to the
    right and elevation ``v`` x 90 deg below the boresight (u, v in [-1, 1]; u = +-1 is straight behind)."""
    azimuth, elevation = np.asarray(u) * np.pi, np.asarray(v) * (np.pi / 2)
    return np.stack([np.cos(elevation) * np.cos(azimuth), -np.cos(elevation) * np.sin(azimuth), -np.sin(elevation)], -1)


def sphere_coordinates(direction: np.ndarray) -> np.ndarray:
    """The (u, v) [..., 2] of camera-frame directions [..., 3] (any length): :func:`sphere_direction`'s inverse."""
    x, y, z = np.moveaxis(np.asarray(direction), -1, 0)
    return np.stack([np.arctan2(-y, x) / np.pi, np.arctan2(-z, np.hypot(x, y)) / (np.pi / 2)], axis=-1)


def sphere_pixel_directions(size: int) -> np.ndarray:
    """Unit view directions of a ``size`` x ``size`` panorama in the camera frame, [size * size, 3], row-major."""
    centre = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    v, u = np.meshgrid(centre, centre, indexing="ij")
    return sphere_direction(u, v).reshape(-1, 3)


class RayImager:
    """The ray channels for N envs x K cameras: one embree query of every pixel, then the teammates' boxes."""

    def __init__(self, mesh: CoverageMesh, camera: CameraConfig, size: int, field: str = "view") -> None:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self.mesh, self.camera, self.size = mesh, camera, int(size)
        self._scene = rtcore_scene.EmbreeScene()
        TriangleMesh(self._scene, np.ascontiguousarray(mesh.vertices[mesh.faces], dtype=np.float32))
        panorama = field == "sphere"
        self.directions = sphere_pixel_directions(self.size) if panorama else pixel_directions(camera, self.size)
        """[P, 3] camera frame."""
        self._along = np.ones(len(self.directions)) if panorama else self.directions[:, 0]
        """Depth per metre of range: the ray's cosine to the boresight (z-depth), or 1 (range) in a panorama."""
        self._half_diagonal = float(np.arccos(self.directions[:, 0].min()))  # the widest pixel ray off the boresight
        self.part_label = (TARGET_PART_0 + np.asarray(mesh.part_of_face)).astype(np.uint8)
        if self.part_label.max(initial=0) > 255:
            raise ValueError(f"segmentation holds at most {256 - TARGET_PART_0} target parts as uint8")

    def render(
        self,
        cam_pos: np.ndarray,
        cam_rot: np.ndarray,
        box_pos: np.ndarray,
        box_rot: np.ndarray,
        box_half: np.ndarray,
        seen: np.ndarray | None,
    ) -> dict[str, np.ndarray]:
        """Images of cameras at ``cam_pos`` [N, K, 3] with camera-to-world ``cam_rot`` [N, K, 3, 3], among the
        crafts' boxes (centres ``box_pos`` [N, K, 3], box-to-world ``box_rot`` [N, K, 3, 3], half extents
        ``box_half`` [N, K, 3]; a camera never sees its own box), ``seen`` [N, F] the team's seen faces (None:
        no ``seen`` channel). Returns depth [N, K, H, W] float32, seen and segmentation [N, K, H, W] uint8."""
        n, k = cam_pos.shape[:2]
        p = len(self.directions)
        d = np.empty((n, k, p, 3), dtype=np.float32)
        _world_directions(np.asarray(cam_rot, dtype=np.float32), self.directions.astype(np.float32), d)
        o = np.ascontiguousarray(np.broadcast_to(cam_pos[:, :, None, :], d.shape), dtype=np.float32)
        res = self._scene.run(o.reshape(-1, 3), d.reshape(-1, 3), output=1)
        mate = np.full((n, k, p), np.inf, dtype=np.float32)
        if k > 1:
            boresight = np.ascontiguousarray(cam_rot[..., :, 0])
            _boxes_first_hit(cam_pos, boresight, self._half_diagonal, d, box_pos, box_rot, box_half, mate)
        shape = (n, k, self.size, self.size)
        depth, segmentation, mask = np.empty(shape, np.float32), np.empty(shape, np.uint8), np.empty(shape, np.uint8)
        _compose(
            res["primID"].reshape(n, k, p),
            res["tfar"].reshape(n, k, p),
            mate,
            self._along.astype(np.float32),
            np.float32(self.camera.range_max),
            self.part_label,
            seen if seen is not None else np.zeros((n, 0), dtype=bool),
            depth.reshape(n, k, p),
            segmentation.reshape(n, k, p),
            mask.reshape(n, k, p),
        )
        out = {"depth": depth, "segmentation": segmentation}
        if seen is not None:
            out["seen"] = mask
        return out


@numba.njit(cache=True)
def _world_directions(cam_rot, directions, out):
    """``out[i, j, q] = cam_rot[i, j] @ directions[q]``, float32."""
    n, k, p = out.shape[:3]
    for i in range(n):
        for j in range(k):
            r = cam_rot[i, j]
            for q in range(p):
                d = directions[q]
                for a in range(3):
                    out[i, j, q, a] = r[a, 0] * d[0] + r[a, 1] * d[1] + r[a, 2] * d[2]


@numba.njit(cache=True)
def _compose(face, tfar, mate, along, range_max, part_label, seen, depth, segmentation, mask):
    """Per pixel: the nearer of the target's hit and a teammate's, within range, as depth, label and seen."""
    n, k, p = face.shape
    has_seen = seen.shape[1] > 0
    for i in range(n):
        for j in range(k):
            for q in range(p):
                f = face[i, j, q]
                target = tfar[i, j, q] if f >= 0 else np.inf
                m = mate[i, j, q]
                depth[i, j, q], segmentation[i, j, q], mask[i, j, q] = range_max, BACKGROUND, 0
                if target <= m and target <= range_max:
                    depth[i, j, q] = target * along[q]
                    segmentation[i, j, q] = part_label[f]
                    if has_seen and seen[i, f]:
                        mask[i, j, q] = 1
                elif m < target and m <= range_max:
                    depth[i, j, q] = m * along[q]
                    segmentation[i, j, q] = TEAMMATE


@numba.njit(cache=True)
def _boxes_first_hit(cam_pos, boresight, half_diagonal, directions, box_pos, box_rot, box_half, out):
    """Distance along each ray (``directions`` [N, K, P, 3] from ``cam_pos`` [N, K, 3]) to the nearest box of
    another craft of its env (slab test in the box frame); ``out`` [N, K, P] keeps inf where none is hit. A box
    whose bounding sphere lies outside the cone of every ray (``half_diagonal`` rad about ``boresight``) is
    skipped."""
    n, k, p = out.shape
    for i in range(n):
        for j in range(k):
            for m in range(k):
                if m == j:
                    continue
                rel = cam_pos[i, j] - box_pos[i, m]
                r = box_rot[i, m]
                h = box_half[i, m]
                gap = np.sqrt(rel[0] ** 2 + rel[1] ** 2 + rel[2] ** 2)
                radius = np.sqrt(h[0] ** 2 + h[1] ** 2 + h[2] ** 2)
                if gap > radius:
                    b = boresight[i, j]
                    off = np.arccos(min(1.0, max(-1.0, -(b[0] * rel[0] + b[1] * rel[1] + b[2] * rel[2]) / gap)))
                    if off - np.arcsin(radius / gap) > half_diagonal:
                        continue
                o0 = r[0, 0] * rel[0] + r[1, 0] * rel[1] + r[2, 0] * rel[2]
                o1 = r[0, 1] * rel[0] + r[1, 1] * rel[1] + r[2, 1] * rel[2]
                o2 = r[0, 2] * rel[0] + r[1, 2] * rel[1] + r[2, 2] * rel[2]
                for q in range(p):
                    dw = directions[i, j, q]
                    near, far = -np.inf, np.inf
                    for axis in range(3):
                        o = (o0, o1, o2)[axis]
                        dd = r[0, axis] * dw[0] + r[1, axis] * dw[1] + r[2, axis] * dw[2]
                        if abs(dd) < 1e-12:
                            if abs(o) > h[axis]:
                                near, far = np.inf, -np.inf
                            continue
                        t1, t2 = (-h[axis] - o) / dd, (h[axis] - o) / dd
                        if t1 > t2:
                            t1, t2 = t2, t1
                        near, far = max(near, t1), min(far, t2)
                    if near <= far and far > 0.0:
                        t = max(near, 0.0)
                        if t < out[i, j, q]:
                            out[i, j, q] = t
