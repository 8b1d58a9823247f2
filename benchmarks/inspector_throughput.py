"""Speed of the decision level: wall time per decision of ``experiment=inspector`` (random goal moves).

    python benchmarks/inspector_throughput.py [--envs 16] [--decisions 50] [--target gateway] [--pilot controller]

Each decision is ``decision_seconds / control_dt`` (10) control steps of the pilot, the safety
filter, the physics and the coverage cameras for every agent. Prints ms per decision and
agent-decisions per second (one process; set OMP_NUM_THREADS=1 to match training); the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import composed  # noqa: E402

from avist_ma.envs.cores import build_core  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--decisions", type=int, default=50)
    parser.add_argument("--target", default="gateway")
    parser.add_argument("--pilot", default="controller")
    args = parser.parse_args()
    cfg, _ = composed(["experiment=inspector", f"target={args.target}"])
    cfg = replace(cfg, inspector=replace(cfg.inspector, pilot=args.pilot))
    env = build_core(cfg, n_envs=args.envs, seed=0)
    rng = np.random.default_rng(0)
    env.step(rng.uniform(-1, 1, (env.n_envs, env.n_agents, 3)))  # compile and warm up
    t0 = time.perf_counter()
    for _ in range(args.decisions):
        env.step(rng.uniform(-1, 1, (env.n_envs, env.n_agents, 3)))
    wall = time.perf_counter() - t0
    ms = 1000 * wall / args.decisions
    rate = args.decisions * env.n_envs * env.n_agents / wall
    print(f"{args.target}, {args.envs} envs x {env.n_agents} agents, pilot {args.pilot}: {ms:.1f} ms per decision, {rate:.0f} agent-decisions/s")
    print(json.dumps({"target": args.target, "envs": args.envs, "pilot": args.pilot, "ms_per_decision": round(ms, 2),
                      "agent_decisions_per_s": round(rate)}))


if __name__ == "__main__":
    main()
