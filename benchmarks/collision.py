"""Distance field against exact fcl: speed, accuracy, build time and memory.

For 256 agents (mixed 1U/3U/6U/12U boxes, random attitudes, 0.3-5 m off the Gateway's
surface): distance queries per second of the field (one batched call for all agents) and
of fcl (box vs the target's BVH, one call per agent), and the full ``CollisionChecker``
pass. Accuracy: the field's worst error on points 0-1 m outside the surface, sampled from
faces, vertices (corners and rims) and edges, against exact point-mesh distances (points
that land inside the solid are reported on their own line). Build
time from an empty cache and memory for the Gateway and the ISS.

    python benchmarks/collision.py [--points 100000] [--skip-iss]

The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import igl
import numpy as np
import trimesh

from avist_ma.assets.spacecraft import MORPHOLOGIES
from avist_ma.assets.targets import iss, lunar_gateway
from avist_ma.safety.collision import CollisionChecker
from avist_ma.safety.sdf import SDFConfig, SignedDistanceField
from avist_ma.sim.rotations import quat_to_matrix


def _near_surface_points(target, n: int, rng: np.random.Generator) -> np.ndarray:
    """Points 0-1 m off the surface: a third from faces, a third from vertices, a third along edges."""
    mesh = target.mesh
    on_faces, _ = trimesh.sample.sample_surface(mesh, n // 3, seed=int(rng.integers(1 << 31)))
    vertices = mesh.vertices[rng.integers(0, len(mesh.vertices), n // 3)]
    edges = mesh.edges_unique[rng.integers(0, len(mesh.edges_unique), n - 2 * (n // 3))]
    t = rng.uniform(size=(len(edges), 1))
    on_edges = mesh.vertices[edges[:, 0]] * (1 - t) + mesh.vertices[edges[:, 1]] * t
    base = np.vstack([on_faces, vertices, on_edges])
    direction = rng.normal(size=base.shape)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return base + direction * rng.uniform(0.0, 1.0, (len(base), 1))


def _exact(target, points: np.ndarray) -> np.ndarray:
    v = np.ascontiguousarray(target.mesh.vertices, dtype=np.float64)
    f = np.ascontiguousarray(target.mesh.faces, dtype=np.int64)
    unsigned = np.sqrt(igl.point_mesh_squared_distance(points, v, f)[0])
    return np.where(igl.winding_number(v, f, points) > 0.5, -unsigned, unsigned)


def _timed(fn, repeat: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - t0) / repeat


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--points", type=int, default=100_000, help="accuracy sample size")
    parser.add_argument("--agents", type=int, default=256)
    parser.add_argument("--skip-iss", action="store_true")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    result: dict = {"agents": args.agents}

    gateway = lunar_gateway()
    with tempfile.TemporaryDirectory() as cache:
        field = SignedDistanceField.for_target(gateway, SDFConfig(), cache_dir=cache)
        t0 = time.perf_counter()
        SignedDistanceField.for_target(gateway, SDFConfig(), cache_dir=cache)
        load_s = time.perf_counter() - t0
    print(
        f"gateway field: cell {field.config.cell:.3f} m, {len(field.tiles)} fine tiles, built in "
        f"{field.build_seconds:.1f} s, {field.nbytes / 1e6:.1f} MB, loads from cache in {load_s * 1e3:.0f} ms"
    )

    # agents 0.3-5 m off the surface
    base, _ = trimesh.sample.sample_surface(gateway.mesh, args.agents, seed=1)
    direction = rng.normal(size=base.shape)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    position = base + direction * rng.uniform(0.3, 5.0, (args.agents, 1))
    quat = rng.normal(size=(args.agents, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    morphs = [list(MORPHOLOGIES.values())[i % 4] for i in range(args.agents)]
    checker = CollisionChecker(gateway, field, margin=1.0)
    rotation = quat_to_matrix(quat)
    objects = [checker._box_object(m, p, r) for m, p, r in zip(morphs, position, rotation)]

    t_sdf = _timed(lambda: field.query(position), 200)
    t_fcl = _timed(lambda: [checker.exact_distance(o, checker._target_object) for o in objects], 3)
    t_check = _timed(lambda: checker.check(position[:, None], quat[:, None], [[m] for m in morphs]), 20)
    status = checker.check(position[:, None], quat[:, None], [[m] for m in morphs])
    result["sdf_queries_per_s"] = round(args.agents / t_sdf)
    result["fcl_queries_per_s"] = round(args.agents / t_fcl)
    result["speedup"] = round(t_fcl / t_sdf, 1)
    print(
        f"{args.agents} agents: field {result['sdf_queries_per_s']:,} queries/s, fcl {result['fcl_queries_per_s']:,} "
        f"queries/s ({result['speedup']}x); CollisionChecker.check {t_check * 1e3:.2f} ms per batch "
        f"({status.target_exact.sum()} of {args.agents} within the 1 m margin went to fcl)"
    )

    points = _near_surface_points(gateway, args.points, rng)
    exact = _exact(gateway, points)
    d, _, bound = field.query(points)
    err = np.abs(d - exact)
    outside = exact >= 0.0  # where agents fly; points inside the solid are reported apart
    result["max_abs_error_m"] = round(float(err[outside].max()), 4)
    print(
        f"error on {outside.sum():,} points 0-1 m outside the surface (from faces, vertices, edges): max "
        f"{err[outside].max():.4f} m, p99 {np.quantile(err[outside], 0.99):.4f} m, mean {err[outside].mean():.4f} m; "
        f"guaranteed bound {field.fine_error_bound:.4f} m"
    )
    print(
        f"  and on {(~outside).sum():,} points 0-1 m inside: max {err[~outside].max():.4f} m (the fine band reaches "
        f"{field.config.band_in} m inside; deeper points read the coarse grid); per-point bound held everywhere: "
        f"{bool(np.all(err <= bound))}"
    )
    result["build_s"] = round(field.build_seconds, 1)
    result["sdf_mb"] = round(field.nbytes / 1e6, 1)

    if not args.skip_iss:
        station = iss()
        with tempfile.TemporaryDirectory() as cache:
            iss_field = SignedDistanceField.for_target(station, SDFConfig(), cache_dir=cache)
        result["iss_build_s"] = round(iss_field.build_seconds, 1)
        result["iss_sdf_mb"] = round(iss_field.nbytes / 1e6, 1)
        iss_points = _near_surface_points(station, 20_000, rng)
        iss_exact = _exact(station, iss_points)
        iss_err = np.abs(iss_field.distance(iss_points) - iss_exact)[iss_exact >= 0]
        print(
            f"iss field: cell {iss_field.config.cell:.3f} m, {len(iss_field.tiles)} fine tiles, built in "
            f"{iss_field.build_seconds:.1f} s, {iss_field.nbytes / 1e6:.1f} MB; max error 0-1 m outside "
            f"{iss_err.max():.4f} m (bound {iss_field.fine_error_bound:.4f} m)"
        )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
