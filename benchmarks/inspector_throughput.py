"""Speed of the decision level: wall time per decision of ``experiment=inspector`` (random goal moves).

    python benchmarks/inspector_throughput.py [--envs 16 ...] [--decisions 50] [--target gateway] [--mix] [--pilot
    controller] [--keep-in on|off|both]

Each decision is ``decision_seconds / control_dt`` (10) control steps of the pilot, the safety
filter, the physics and the coverage cameras for every agent. Prints ms per decision and
agent-decisions per second (one process; set OMP_NUM_THREADS=1 to match training), and the time to
build the env (the viewpoints' flight routes are built then); ``--keep-in both`` measures the safety filter's
flight-zone barrier off and on side by side (``safety.keep_in``), ``--envs 16 64`` several batch sizes.
``--mix`` measures ``experiment=inspector``'s target mix (one core per target, the envs split over them) instead of
``--target`` alone. The last line is one JSON object.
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

from avist_ma.envs.factory import build_core  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, nargs="+", default=[16])
    parser.add_argument("--decisions", type=int, default=50)
    parser.add_argument("--target", default="gateway")
    parser.add_argument("--mix", action="store_true", help="the experiment's env.target_mix instead of --target alone")
    parser.add_argument("--pilot", default="controller")
    parser.add_argument(
        "--keep-in",
        choices=("on", "off", "both"),
        default="on",
        help="the safety filter's flight-zone barrier (env.safety.keep_in)",
    )
    args = parser.parse_args()
    cfg, _ = composed(["experiment=inspector", f"target={args.target}"])
    where = "+".join(cfg.target_mix) if args.mix else args.target
    results = {}
    for n_envs in args.envs:
        choices = lambda flag: (False, True) if flag == "both" else (flag == "on",)  # noqa: E731
        for keep_in in choices(args.keep_in):
            t0 = time.perf_counter()
            env = build_core(
                replace(
                    cfg,
                    target_mix=cfg.target_mix if args.mix else (),
                    safety=replace(cfg.safety, keep_in=keep_in),
                    inspector=replace(cfg.inspector, pilot=args.pilot),
                ),
                n_envs=n_envs,
                seed=0,
            )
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
            variant = "keep_in" if keep_in else "no_keep_in"
            name = f"{n_envs}_envs_{variant}"
            print(
                f"{where}, {n_envs} envs x {env.n_agents} agents, pilot {args.pilot}, {variant.replace('_', ' ')}: "
                f"{ms:.1f} ms per decision, {rate:.0f} agent-decisions/s; env built in {build:.1f} s",
                flush=True,
            )
            results[name] = {
                "ms_per_decision": round(ms, 2),
                "agent_decisions_per_s": round(rate),
                "build_s": round(build, 2),
            }
    print(json.dumps({"target": where, "envs": args.envs, "pilot": args.pilot, **results}))


if __name__ == "__main__":
    main()
