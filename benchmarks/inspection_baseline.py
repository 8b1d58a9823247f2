"""The scripted inspection baseline on every built-in target: coverage, collisions, clearance.

Each of 4 agents (the mixed 1U/3U/6U/12U team) flies its assigned look-at orbit with the
classical controller, safety filter on, for one 600 s inspect episode; one report folder per
target under ``--out``.

    python benchmarks/inspection_baseline.py [--out runs/inspection_baseline] [--targets gateway iss venus_express]

The last line is one JSON object: reachable-area coverage per target.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from avist_ma.envs.config import EnvConfig
from avist_ma.envs.config_io import env_config_from_dict
from avist_ma.envs.factory import load_config
from avist_ma.eval import evaluate, make_policy


def baseline_config(target: str) -> tuple[EnvConfig, dict]:
    cfg = load_config(["experiment=inspection_baseline", f"target={target}"])
    return env_config_from_dict(cfg["env"]), cfg["agent"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/inspection_baseline")
    parser.add_argument("--targets", nargs="+", default=["gateway", "iss", "venus_express"])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    result = {}
    for target in args.targets:
        env_cfg, agent = baseline_config(target)
        t0 = time.perf_counter()
        m = evaluate(env_cfg, make_policy("controller", controller=agent), Path(args.out) / target, seed=args.seed)
        c = m["coverage"]
        print(
            f"{target:>14}: reachable coverage {c['reachable_final']:.3f} (total {c['total_final']:.3f}), 90% at "
            f"{c['time_to_90_reachable_s'][0]} s, collisions {m['collisions']['total']}, min clearance "
            f"{m['min_target_distance_m']['min']:.2f} m, delta-v {m['delta_v_m_s']['mean']:.2f} m/s per agent "
            f"[{time.perf_counter() - t0:.0f} s]",
            flush=True,
        )
        result[target] = {
            "coverage_reachable": round(c["reachable_final"], 4),
            "coverage_total": round(c["total_final"], 4),
            "collisions": m["collisions"]["total"],
            "min_clearance_m": round(m["min_target_distance_m"]["min"], 3),
        }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
