"""Speed of the decision level: wall time per decision of ``experiment=inspector`` (random goal moves).

    python benchmarks/inspector_throughput.py [--envs 16] [--decisions 50] [--target gateway] [--pilot controller]
                                              [--routes on|off|both]

Each decision is ``decision_seconds / control_dt`` (10) control steps of the pilot, the safety
filter, the physics and the coverage cameras for every agent. Prints ms per decision and
agent-decisions per second (one process; set OMP_NUM_THREADS=1 to match training), and the time to
build the env (the viewpoints' flight routes are built then); ``--routes both`` measures without
and with routes side by side. The last line is one JSON object.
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
    parser.add_argument("--routes", choices=("on", "off", "both"), default="on", help="viewpoint flight routes (env.inspector.routes)")
    args = parser.parse_args()
    cfg, _ = composed(["experiment=inspector", f"target={args.target}"])
    results = {}
    for routes in ((False, True) if args.routes == "both" else (args.routes == "on",)):
        t0 = time.perf_counter()
        env = build_core(replace(cfg, target_mix=(), inspector=replace(cfg.inspector, pilot=args.pilot, routes=routes)),
                        n_envs=args.envs, seed=0)  # one target: --target
        build = time.perf_counter() - t0
        rng = np.random.default_rng(0)
        env.step(rng.uniform(-1, 1, (env.n_envs, env.n_agents, 3)))  # compile and warm up
        t0 = time.perf_counter()
        for _ in range(args.decisions):
            env.step(rng.uniform(-1, 1, (env.n_envs, env.n_agents, 3)))
        wall = time.perf_counter() - t0
        env.close()
        ms = 1000 * wall / args.decisions
        rate = args.decisions * env.n_envs * env.n_agents / wall
        name = "routes" if routes else "straight"
        print(f"{args.target}, {args.envs} envs x {env.n_agents} agents, pilot {args.pilot}, {name}: {ms:.1f} ms per decision, "
              f"{rate:.0f} agent-decisions/s; env built in {build:.1f} s")
        results[name] = {"ms_per_decision": round(ms, 2), "agent_decisions_per_s": round(rate), "build_s": round(build, 2)}
    print(json.dumps({"target": args.target, "envs": args.envs, "pilot": args.pilot, **results}))


if __name__ == "__main__":
    main()
