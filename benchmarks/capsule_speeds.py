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
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from learn_compare import capsule_at_level  # noqa: E402


def capsule_error(ckpt: str, speed: float) -> float:
    """Settled mean position error (m) of the checkpoint's policy on the capsule flown at ``speed`` m/s, full level."""
    return float(capsule_at_level(ckpt, 1.0, 0, speed=speed))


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
