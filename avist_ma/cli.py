"""The ``avist-ma`` command.

    avist-ma rollout [--envs 4] [--seconds 60] [--seed 0] [--team 1U 3U 6U 12U]
    avist-ma render --target gateway|iss|venus_express|MESH_FILE --out FILE.png

``rollout`` flies a seeded batch of CubeSat teams under random thrust with pushes and
thruster faults on, then prints what happened to each agent and a hash of the final state
(the same seed prints the same hash).
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time

import numpy as np

from avist_ma.assets.spacecraft import MORPHOLOGIES
from avist_ma.sim.disturbances import FaultConfig, PushConfig
from avist_ma.sim.world import World, WorldConfig


def _random_unit_quaternions(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def run_rollout(n_envs: int, team: list[str], seconds: float, seed: int, threads: int) -> str:
    """Fly the batch and return the printed summary."""
    cfg = WorldConfig(
        n_threads=threads,
        pushes=PushConfig(enabled=True),
        faults=FaultConfig(probability=0.1, onset=(0.0, seconds)),
    )
    world = World(n_envs, team, cfg, seed=seed)
    rng = np.random.default_rng(seed)
    k = len(team)
    # Spawn as the reference task resets: random attitude, +-0.2 m/s, +-10 deg/s; agents 2 m apart.
    start = np.stack([np.array([2.0 * j, 0.0, 0.0]) for j in range(k)])[None] + rng.uniform(-0.2, 0.2, (n_envs, k, 3))
    world.reset(
        np.arange(n_envs),
        position=start,
        quaternion=_random_unit_quaternions(rng, (n_envs, k)),
        linear_velocity=rng.uniform(-0.2, 0.2, (n_envs, k, 3)),
        angular_velocity=np.deg2rad(rng.uniform(-10.0, 10.0, (n_envs, k, 3))),
    )
    steps = int(round(seconds / world.control_dt))
    commands = rng.uniform(-1.0, 1.0, size=(steps, n_envs, k, 8))
    t0 = time.perf_counter()
    for c in commands:
        world.step(c)
    wall = time.perf_counter() - t0

    lines = [
        f"avist-ma rollout: {n_envs} envs x {k} agents, {steps} control steps of {world.control_dt:.3f} s "
        f"({world.config.decimation} physics substeps each, {world.config.integrator}), seed {seed}",
        f"{'env':>3} {'agent':>5} {'morph':>5} {'moved m':>8} {'speed m/s':>9} {'spin deg/s':>10} "
        f"{'fuel dv':>8} {'net dv':>7} {'pushes':>6} {'faulty':>6}",
    ]
    moved = np.linalg.norm(world.position - start, axis=-1)
    speed = np.linalg.norm(world.linear_velocity, axis=-1)
    spin = np.rad2deg(np.linalg.norm(world.angular_velocity, axis=-1))
    faulty = (world.fault_efficiency < 1.0).sum(-1)
    for i in range(n_envs):
        for j in range(k):
            lines.append(
                f"{i:>3} {j:>5} {world.morphologies[i][j].name:>5} {moved[i, j]:>8.2f} {speed[i, j]:>9.3f} "
                f"{spin[i, j]:>10.1f} {world.fuel_delta_v[i, j]:>8.3f} {world.net_delta_v[i, j]:>7.3f} "
                f"{world.push_count[i, j]:>6d} {faulty[i, j]:>6d}"
            )
    digest = hashlib.sha256(world.get_state().tobytes()).hexdigest()[:16]
    lines.append(
        f"simulated {steps * world.control_dt:.1f} s in {wall:.2f} s wall "
        f"({steps * n_envs * k / wall:,.0f} agent-steps/s); final state sha256 {digest}"
    )
    world.close()
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="avist-ma", description="avist_ma: multi-agent CubeSat inspection environments.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("rollout", help="fly a seeded batch of CubeSat teams under random thrust and print a summary")
    p.add_argument("--envs", type=int, default=4, help="envs in the batch (default 4)")
    p.add_argument("--team", nargs="+", default=["1U", "3U", "6U", "12U"], choices=sorted(MORPHOLOGIES),
                   help="morphology of each agent (default: 1U 3U 6U 12U)")
    p.add_argument("--seconds", type=float, default=60.0, help="simulated time (default 60 s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=0, help="physics threads (0 = all cores)")
    r = sub.add_parser("render", help="write an offscreen MuJoCo render of a target to a PNG file (MUJOCO_GL=egl)")
    r.add_argument("--target", required=True, help="built-in target name or a mesh file (OBJ, STL, PLY, GLB)")
    r.add_argument("--out", required=True, help="PNG file to write")
    r.add_argument("--width", type=int, default=960)
    r.add_argument("--height", type=int, default=720)
    args = parser.parse_args(argv)
    if args.command == "render":
        from avist_ma.assets.targets import get_target
        from avist_ma.sim.render import render_target_png

        try:
            target = get_target(args.target)
        except ValueError as exc:
            parser.error(str(exc))
        path = render_target_png(target, args.out, width=args.width, height=args.height)
        print(f"{target.name}: {len(target.mesh.faces)} faces, bounding radius {target.bounding_radius:.1f} m -> {path}")
    elif args.command == "rollout":
        if args.envs < 1 or args.seconds <= 0:
            parser.error("--envs must be >= 1 and --seconds > 0")
        print(run_rollout(args.envs, args.team, args.seconds, args.seed, args.threads))
    return 0


if __name__ == "__main__":
    sys.exit(main())
