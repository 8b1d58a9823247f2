"""Agent-steps per second of ``World.step`` against the bare MuJoCo rollout of the same models.

The limit is ``mujoco.rollout`` on the very models the world holds (same integrator, same
threads, same decimation), fed fresh random controls each control step and nothing else:
no validation, no thrust mapping, no bookkeeping. The two are timed in alternating rounds so
machine noise hits both alike; each figure is the median round.

    python benchmarks/physics.py [--threads 2] [--steps 200] [--rounds 5]

The last line is one JSON object for N = 64 envs.
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import numpy as np
from mujoco import rollout

from avist_ma.sim.world import World, WorldConfig

TEAM = ["1U", "3U", "6U", "12U"]


def bench(n_envs: int, threads: int, steps: int, rounds: int, integrator: str) -> dict:
    world = World(n_envs, TEAM, WorldConfig(n_threads=threads, integrator=integrator), seed=0)
    rng = np.random.default_rng(0)
    commands = rng.uniform(-1.0, 1.0, size=(steps, n_envs, len(TEAM), 8))

    dec = world.config.decimation
    models = world.models
    datas = [mujoco.MjData(models[0]) for _ in range(threads)]
    runner = rollout.Rollout(nthread=threads)
    nu = models[0].nu
    state = world.get_state()
    trajectory = np.zeros((n_envs, dec, state.shape[1]))
    sensordata = np.zeros((n_envs, dec, 0))
    controls = rng.uniform(0.0, 1.0, size=(steps, n_envs, 1, nu)).repeat(dec, axis=2)

    def run_limit() -> float:
        nonlocal state
        t0 = time.perf_counter()
        for i in range(steps):
            runner.rollout(
                models,
                datas,
                state,
                controls[i],
                control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
                skip_checks=True,
                nstep=dec,
                state=trajectory,
                sensordata=sensordata,
            )
            state = trajectory[:, -1].copy()
        return time.perf_counter() - t0

    def run_world() -> float:
        t0 = time.perf_counter()
        for i in range(steps):
            world.step(commands[i])
        return time.perf_counter() - t0

    run_limit(), run_world()  # warm up
    t_limit, t_world = [], []
    for _ in range(rounds):
        t_limit.append(run_limit())
        t_world.append(run_world())
        world.reset(np.arange(n_envs))
    agent_steps = steps * n_envs * len(TEAM)
    world.close()
    runner.close()
    world_rate = agent_steps / float(np.median(t_world))
    limit_rate = agent_steps / float(np.median(t_limit))
    return {
        "n_envs": n_envs,
        "agents": len(TEAM),
        "integrator": integrator,
        "threads": threads,
        "agent_steps_per_s": round(world_rate),
        "limit_agent_steps_per_s": round(limit_rate),
        "ratio": round(world_rate / limit_rate, 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--steps", type=int, default=200, help="control steps per timed round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--integrator", default=WorldConfig().integrator)
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 16, 64, 256])
    args = parser.parse_args()
    results = []
    for n in args.envs:
        steps = max(20, args.steps * 64 // max(n, 64)) if n > 64 else args.steps
        r = bench(n, args.threads, steps, args.rounds, args.integrator)
        results.append(r)
        print(
            f"N={n:4d} K={r['agents']}  world {r['agent_steps_per_s']:>8d}  limit {r['limit_agent_steps_per_s']:>8d}"
            f"  agent-steps/s  ratio {r['ratio']:.3f}",
            flush=True,
        )
    final = next((r for r in results if r["n_envs"] == 64), results[-1])
    print(json.dumps(final))


if __name__ == "__main__":
    main()
