"""Env throughput at N = 64 envs x K = 4 agents, and peak memory, on the Gateway (and the ISS).

(a) the raw physics limit: the bare MuJoCo rollout of the env's own physics models;
(b) the full track step and (c) the full inspect step (coverage at its 1 Hz default), in
agent-steps per second; (d) env-steps per second of the PettingZoo env with 4 agents on
inspect. Peak resident memory of a process that builds and runs the inspect env, for the
Gateway and for the ISS (each in its own process, caches warm).

    python benchmarks/env_throughput.py [--steps 300] [--rounds 3] [--skip-iss] [--threads 1 2]

``--threads 1 2`` measures (a)-(c) instead at each ``env.threads`` (the rollout's threads; the coverage rays' for
their largest batches) and prints the scaling: each rate and its ratio to the first count's, measured side by side.

Each rate is the best of ``--rounds`` interleaved runs (the limit gets one more run at the
end): on a shared machine noise only ever slows a run down, so the best is the closest to
what the code costs (timeit reports its best repeat for the same reason).

The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import mujoco
import numpy as np
from mujoco import rollout

from avist_ma.envs import BatchedEnv, EnvConfig
from avist_ma.envs.adapters.pettingzoo_env import AvistParallelEnv

N, K = 64, 4


def raw_limit(env: BatchedEnv, steps: int) -> float:
    w = env.world
    models, dec = w.models, w.config.decimation
    datas = [mujoco.MjData(models[0]) for _ in range(len(w._datas))]
    runner = rollout.Rollout(nthread=len(datas))
    state = w.get_state()
    traj = np.zeros((N, dec, state.shape[1]))
    sens = np.zeros((N, dec, 0))
    ctrl = np.random.default_rng(0).uniform(0, 1, (steps, N, 1, models[0].nu)).repeat(dec, axis=2)
    t0 = time.perf_counter()
    for i in range(steps):
        runner.rollout(
            models,
            datas,
            state,
            ctrl[i],
            control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
            skip_checks=True,
            nstep=dec,
            state=traj,
            sensordata=sens,
        )
        state = traj[:, -1].copy()
    runner.close()
    return steps * N * K / (time.perf_counter() - t0)


def batched_rate(env: BatchedEnv, steps: int) -> float:
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, N, K, 8)) * 0.3
    env.step(actions[0])
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    return steps * N * K / (time.perf_counter() - t0)


def pettingzoo_rate(steps: int) -> float:
    env = AvistParallelEnv(EnvConfig(task="inspect", target="gateway", n_agents=K))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    done = 0
    t0 = time.perf_counter()
    while done < steps:
        if not env.agents:
            env.reset()
        env.step({a: rng.uniform(-1, 1, 8).astype(np.float32) * 0.3 for a in env.agents})
        done += 1
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def peak_rss_of(target: str, steps: int) -> float:
    """Peak RSS (MB) of a fresh process that builds and steps the inspect env on ``target``."""
    code = (
        "import resource, numpy as np\n"
        "from avist_ma.envs import BatchedEnv, EnvConfig\n"
        f"env = BatchedEnv(EnvConfig(task='inspect', target='{target}', n_agents={K}), n_envs={N}, seed=0)\n"
        f"for _ in range({steps}): env.step(np.random.default_rng(0).uniform(-1, 1, ({N}, {K}, 8)) * 0.3)\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    return float(out.strip().splitlines()[-1])


def thread_scaling(counts: list[int], steps: int, rounds: int) -> dict:
    """The bare rollout, the track step and the inspect step at each thread count, interleaved; the best of
    ``rounds`` each."""
    envs = {
        t: {
            task: BatchedEnv(EnvConfig(task=task, target="gateway", n_agents=K, threads=t), n_envs=N, seed=0)
            for task in ("track", "inspect")
        }
        for t in counts
    }
    best = {t: {"limit": 0.0, "track": 0.0, "inspect": 0.0} for t in counts}
    for _ in range(rounds):
        for t, env in envs.items():
            best[t]["limit"] = max(best[t]["limit"], raw_limit(env["track"], steps))
            best[t]["track"] = max(best[t]["track"], batched_rate(env["track"], steps))
            best[t]["inspect"] = max(best[t]["inspect"], batched_rate(env["inspect"], steps))
    first = best[counts[0]]
    for t in counts:
        row = best[t]
        print(
            f"env.threads={t}: limit {row['limit']:,.0f} ({row['limit'] / first['limit']:.2f}x), track "
            f"{row['track']:,.0f} ({row['track'] / first['track']:.2f}x), inspect {row['inspect']:,.0f} "
            f"({row['inspect'] / first['inspect']:.2f}x) agent-steps/s",
            flush=True,
        )
        for env in envs[t].values():
            env.close()
    return {str(t): {k: round(v) for k, v in row.items()} for t, row in best.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=3, help="interleaved repeats; each figure is the best")
    parser.add_argument("--skip-iss", action="store_true")
    parser.add_argument("--threads", type=int, nargs="+", default=None, help="env.threads counts to compare")
    args = parser.parse_args()
    if args.threads:
        if any(t < 1 for t in args.threads):
            parser.error("--threads counts must be >= 1")
        print(f"cores: {os.cpu_count()}", flush=True)
        print(json.dumps({"threads": thread_scaling(args.threads, args.steps, args.rounds)}))
        return

    track = BatchedEnv(EnvConfig(task="track", target="gateway", n_agents=K), n_envs=N, seed=0)
    inspect = BatchedEnv(EnvConfig(task="inspect", target="gateway", n_agents=K), n_envs=N, seed=0)
    limit = track_rate = inspect_rate = pz = 0.0
    for _ in range(args.rounds):  # interleaved; the best of each, as timeit: noise only ever slows a run
        limit = max(limit, raw_limit(track, args.steps))
        track_rate = max(track_rate, batched_rate(track, args.steps))
        inspect_rate = max(inspect_rate, batched_rate(inspect, args.steps))
        pz = max(pz, pettingzoo_rate(args.steps * 2))
    limit = max(limit, raw_limit(track, args.steps))  # once more after, so noise cannot flatter the ratios
    print(
        f"N={N} K={K} on the gateway: limit {limit:,.0f}, track {track_rate:,.0f} ({track_rate / limit:.2f}), "
        f"inspect {inspect_rate:,.0f} ({inspect_rate / limit:.2f}) agent-steps/s; PettingZoo inspect {pz:,.0f} "
        f"env-steps/s"
    )
    track.close()
    inspect.close()
    rss = peak_rss_of("gateway", 50)
    result = {
        "limit": round(limit),
        "track": round(track_rate),
        "inspect": round(inspect_rate),
        "track_ratio": round(track_rate / limit, 3),
        "inspect_ratio": round(inspect_rate / limit, 3),
        "pettingzoo_env_steps_per_s": round(pz),
        "peak_rss_mb": round(rss),
    }
    if not args.skip_iss:
        result["peak_rss_mb_iss"] = round(peak_rss_of("iss", 50))
    print(
        f"peak RSS: gateway {result['peak_rss_mb']} MB"
        + (f", iss {result['peak_rss_mb_iss']} MB" if "peak_rss_mb_iss" in result else "")
    )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
