"""How a track policy's capsule error grows with the capsule's speed: is it the speed it trained on?

A policy that ends its training curriculum at level L has only met random-walk goals up to L m/s
(the walk's steps at L x 0.1 m per 0.1 s); the paper's capsule runs at 0.25 m/s. This flies each
checkpoint on the capsule (L = 10 m, r = 2 m, 4 envs x the checkpoint's team, 60 s, seed 1000, the
task's full level: spawn attitudes uniformly random) at each speed asked for, and prints the
settled position error (after the 20 s spawn transient) per speed.

    python benchmarks/capsule_speeds.py CHECKPOINT [CHECKPOINT ...] [--speeds 0.0625 0.125 0.25]

The last line is one JSON object: {"speeds": [...], "<checkpoint>": [error per speed, m], ...}.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from paper import load, pattern_config  # noqa: E402

from avist_ma.agents.checkpoints import checkpoint_info  # noqa: E402
from avist_ma.envs.config_io import env_config_from_dict  # noqa: E402
from avist_ma.envs.cores import build_core  # noqa: E402
from avist_ma.eval.metrics import compute_metrics  # noqa: E402
from avist_ma.eval.rollout import rollout  # noqa: E402


def capsule_error(ckpt: str, speed: float, n_envs: int = 4, seed: int = 1000) -> float:
    """Settled mean position error (m) of the checkpoint's policy on the capsule flown at ``speed`` m/s."""
    cfg = pattern_config(env_config_from_dict(checkpoint_info(ckpt)["env"]), "capsule", auto_reset=False)
    env = build_core(replace(cfg, goal_speed=speed), n_envs=n_envs, seed=seed)
    try:
        return float(compute_metrics(rollout(env, load(ckpt)))["position_error_settled_mean_m"]["mean"])
    finally:
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+")
    parser.add_argument("--speeds", type=float, nargs="+", default=[0.0625, 0.125, 0.25], help="capsule speeds, m/s")
    args = parser.parse_args()
    result = {"speeds": args.speeds}
    for ckpt in args.checkpoints:
        result[ckpt] = [round(capsule_error(ckpt, v), 3) for v in args.speeds]
        print(f"{ckpt}: " + ", ".join(f"{e:.3f} m at {v} m/s" for e, v in zip(result[ckpt], args.speeds)), flush=True)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
