"""``avist-ma rollout``: a seeded batch of CubeSat teams flown under random thrust, pushes and faults, summarised per
craft with a digest of the final state (a quick check that the physics runs, and runs the same for a seed)."""

from __future__ import annotations

import hashlib
import time

import numpy as np

from avist_ma.sim.disturbances import FaultConfig, PushConfig
from avist_ma.sim.world import World, WorldConfig


def _random_unit_quaternions(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def run_rollout(n_envs: int, team: list[str], seconds: float, seed: int, threads: int) -> str:
    """Fly a seeded batch under random thrust with pushes and faults on; return the printed summary."""
    cfg = WorldConfig(
        n_threads=threads, pushes=PushConfig(enabled=True), faults=FaultConfig(probability=0.1, onset=(0.0, seconds))
    )
    world = World(n_envs, team, cfg, seed=seed)
    rng = np.random.default_rng(seed)
    k = len(team)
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
        f"{'env':>3} {'agent':>5} {'morph':>5} {'moved m':>8} {'speed m/s':>9} {'spin deg/s':>10} {'fuel dv':>8} "
        f"{'net dv':>7} {'pushes':>6} {'faulty':>6}",
    ]
    moved = np.linalg.norm(world.position - start, axis=-1)
    speed = np.linalg.norm(world.linear_velocity, axis=-1)
    spin = np.rad2deg(np.linalg.norm(world.angular_velocity, axis=-1))
    faulty = (world.fault_efficiency < 1.0).sum(-1)
    for i in range(n_envs):
        for j in range(k):
            lines.append(
                f"{i:>3} {j:>5} {world.morphologies[i][j].name:>5} {moved[i, j]:>8.2f} {speed[i, j]:>9.3f} "
                f"{spin[i, j]:>10.1f} "
                f"{world.fuel_delta_v[i, j]:>8.3f} {world.net_delta_v[i, j]:>7.3f} {world.push_count[i, j]:>6d} "
                f"{faulty[i, j]:>6d}"
            )
    digest = hashlib.sha256(world.get_state().tobytes()).hexdigest()[:16]
    lines.append(
        f"simulated {steps * world.control_dt:.1f} s in {wall:.2f} s wall ({steps * n_envs * k / wall:,.0f} "
        f"agent-steps/s); final state sha256 {digest}"
    )
    world.close()
    return "\n".join(lines)
