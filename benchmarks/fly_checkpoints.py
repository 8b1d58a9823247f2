"""Fly saved checkpoints on a target, as learn_inspect.py flies a finished run: how far a run had come at an earlier
checkpoint (``model_<iteration>.pt``), or any checkpoint beside the others.

    python benchmarks/fly_checkpoints.py RUN/ppo_seed0/model_60.pt [...] [--target gateway] [--episodes 10]
        [--seeds 0 ...] [--set KEY=VALUE ...] [--record benchmarks/records/NAME.json]

Each checkpoint flies ``--episodes`` episodes of ``experiment=inspector`` on ``--target`` with ``--set`` (give the
run's own overrides), one batch seeded 1000 + its ``--seeds`` entry (learn_inspect.py's seed for that run; default
0, 1, 2, ... in order), its mean action. Prints per checkpoint its decisions, the median reachable coverage at the
episode's end (min in brackets), delta-v per craft and collisions, then the median over all episodes. ``--record``
keeps what it flew as JSON (atomically): the settings, and per checkpoint its decisions and each episode's reachable
coverage at the end, delta-v and collisions, so a table built from checkpoints stands on a tracked file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import composed, write_record  # noqa: E402
from learn_inspect import fly  # noqa: E402

from avist_ma.agents.learners import checkpoint_info, load_checkpoint_policy  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+", type=Path)
    parser.add_argument("--target", default="gateway")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seeds", type=int, nargs="+", default=None, help="each checkpoint's run seed")
    parser.add_argument("--set", nargs="*", default=[], help="config overrides (KEY=VALUE), the run's own")
    parser.add_argument("--record", type=Path, default=None, help="write what was flown to this JSON file")
    args = parser.parse_args()
    seeds = args.seeds if args.seeds is not None else list(range(len(args.checkpoints)))
    if len(seeds) != len(args.checkpoints):
        parser.error(f"--seeds gives {len(seeds)} seeds for {len(args.checkpoints)} checkpoints")
    missing = [str(p) for p in args.checkpoints if not p.is_file()]
    if missing:
        parser.error(f"no checkpoint file at {missing}")
    cfg, _ = composed(["experiment=inspector", f"target={args.target}", *args.set])
    finals, flights = [], []
    for path, seed in zip(args.checkpoints, seeds):
        decisions = checkpoint_info(path)["agent_steps"]
        flown = fly(cfg, load_checkpoint_policy(path), args.episodes, 1000 + seed)
        final = flown["curve"][-1]
        finals.append(final)
        flights.append(
            {
                "checkpoint": str(path),
                "seed": seed,
                "agent_steps": decisions,
                "coverage": [round(float(c), 4) for c in final],
                "delta_v": round(flown["delta_v"], 4),
                "collisions": flown["collisions"],
            }
        )
        print(
            f"{path}: {decisions:,} decisions, coverage {np.median(final):.3f} ({final.min():.3f}), "
            f"{flown['delta_v']:.1f} m/s, collisions {flown['collisions']}",
            flush=True,
        )
    print(f"median over {sum(len(f) for f in finals)} episodes: {np.median(np.concatenate(finals)):.3f}")
    if args.record is not None:
        settings = {"target": args.target, "episodes": args.episodes, "overrides": args.set}
        write_record(args.record, {"settings": settings, "checkpoints": flights})
        print(f"record: {args.record}")


if __name__ == "__main__":
    main()
