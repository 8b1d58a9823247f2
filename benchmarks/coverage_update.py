"""One coverage update for 64 envs x 4 agents on the Gateway, every face still unseen.

Each camera sits 3-5 m from the nearest surface and is aimed at it (the worst case: a fresh
episode, every candidate ray cast). Prints the time of the culling and of the rays, then
one JSON object.

    python benchmarks/coverage_update.py [--envs 64] [--agents 4] [--repeat 20] [--heatmap FILE.png]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import igl
import numpy as np
import trimesh

from avist_ma.assets.targets import lunar_gateway
from avist_ma.coverage.tracker import CoverageConfig, CoverageTracker


def look_at_quaternions(position: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Quaternions (w, x, y, z) whose body +x points from ``position`` to ``target`` [M, 3]."""
    fwd = target - position
    fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
    up = np.where(np.abs(fwd[:, 2:3]) < 0.95, [[0.0, 0.0, 1.0]], [[0.0, 1.0, 0.0]])
    left = np.cross(up, fwd)
    left /= np.linalg.norm(left, axis=1, keepdims=True)
    up = np.cross(fwd, left)
    rot = np.stack([fwd, left, up], axis=-1)  # columns: body axes in the world
    return np.array(
        [
            trimesh.transformations.quaternion_from_matrix(np.pad(r, ((0, 1), (0, 1))) + np.diag([0, 0, 0, 1]))
            for r in rot
        ]
    )


def cameras_near_surface(target, count: int, rng: np.random.Generator, lo: float = 3.0, hi: float = 5.0):
    """Positions 3-5 m from the nearest surface and quaternions aiming body +x at it."""
    v = np.ascontiguousarray(target.mesh.vertices, dtype=np.float64)
    f = np.ascontiguousarray(target.mesh.faces, dtype=np.int64)
    found_p, found_c = [], []
    while sum(len(p) for p in found_p) < count:
        base, faces = trimesh.sample.sample_surface(target.mesh, 4 * count, seed=int(rng.integers(1 << 31)))
        p = base + target.mesh.face_normals[faces] * rng.uniform(lo, hi, (len(base), 1))
        sq, _, closest = igl.point_mesh_squared_distance(p, v, f)
        outside = igl.fast_winding_number(v, f, p) < 0.5
        keep = outside & (np.sqrt(sq) >= lo) & (np.sqrt(sq) <= hi)
        found_p.append(p[keep])
        found_c.append(closest[keep])
    p, c = np.vstack(found_p)[:count], np.vstack(found_c)[:count]
    return p, look_at_quaternions(p, c)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", type=int, default=64)
    parser.add_argument("--agents", type=int, default=4)
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--heatmap", help="also write a PNG heatmap of env 0's views after the update")
    args = parser.parse_args()
    n, k = args.envs, args.agents
    gateway = lunar_gateway()
    with tempfile.TemporaryDirectory() as cache:
        tracker = CoverageTracker(n, k, gateway, CoverageConfig(), cache_dir=cache)
    rng = np.random.default_rng(0)
    pos, quat = cameras_near_surface(gateway, n * k, rng)
    pos, quat = pos.reshape(n, k, 3), quat.reshape(n, k, 4)
    t = np.zeros(n)
    vis = tracker.visibility
    cam_pos, cam_rot = tracker.config.camera.world_pose(pos, quat)
    cam_pos, cam_rot = cam_pos.reshape(-1, 3), cam_rot.reshape(-1, 3, 3)

    cull, total = [], []
    for _ in range(args.repeat):
        tracker.reset(np.arange(n))
        t0 = time.perf_counter()
        tracker.update(pos, quat, t)
        total.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        cam_idx, _, _, _ = vis.candidates(cam_pos, cam_rot)
        cull.append(time.perf_counter() - t0)
    rays = len(cam_idx)
    ms, ms_cull = 1e3 * float(np.median(total)), 1e3 * float(np.median(cull))
    print(
        f"{n * k} cameras, {len(tracker.mesh.faces)} faces in {len(vis.patch_faces)} patches: update {ms:.2f} ms "
        f"(culling {ms_cull:.2f} ms, {rays} rays); coverage after one update {tracker.coverage().mean():.3f} "
        f"of the area, {tracker.coverage_reachable().mean():.3f} of the reachable area"
    )
    if args.heatmap:
        from avist_ma.coverage.export import heatmap_png

        heatmap_png(tracker.mesh, tracker.view_count.sum(axis=0), args.heatmap)
        print(f"heatmap of all {n} envs' views (seen counts summed over envs): {args.heatmap}")
    print(
        json.dumps(
            {
                "cameras": n * k,
                "faces": len(tracker.mesh.faces),
                "ms_per_update": round(ms, 2),
                "rays_per_update": rays,
                "rays_per_s": round(rays / (ms * 1e-3)),
            }
        )
    )


if __name__ == "__main__":
    main()
