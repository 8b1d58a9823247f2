"""What no learning scores on ``learn_compare``'s task: zero thrust and the classical controller.

The episode return (unscaled reward, mean over agents) of one 60 s episode of ``track``
(random-walk goals, the mixed team) at each curriculum level asked for, with the curriculum's
spawn-motion ramp on (as ``learn_compare`` trains) or off. Zero thrust is the floor a learner
must leave; the controller (``pilots/controller.py``, no learning) shows what tracking earns.

    python benchmarks/track_references.py [--levels 0 0.125 1] [--spawn-motion-curriculum on|off] [--envs 8] [--seed 3]

The last line is one JSON object: {"spawn_motion_curriculum": ..., "levels": [...], "zero_thrust": [...], "controller":
[...]}.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from common import episode_return, track_task  # noqa: E402  (the same task as learn_compare)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--levels",
        type=float,
        nargs="+",
        default=[0.0, 0.125, 1.0],
        help="curriculum levels (learn_compare ends at 0.125)",
    )
    parser.add_argument("--spawn-motion-curriculum", choices=("on", "off"), default="on")
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args()
    env_cfg, _ = track_task("ppo", args.spawn_motion_curriculum == "on")
    result = {
        "spawn_motion_curriculum": args.spawn_motion_curriculum,
        "levels": args.levels,
        "zero_thrust": [],
        "controller": [],
    }
    for level in args.levels:
        for policy, key in (("zero", "zero_thrust"), ("controller", "controller")):
            result[key].append(round(episode_return(env_cfg, level, policy, args.envs, args.seed), 1))
        print(
            f"curriculum {level:.3f}: zero thrust {result['zero_thrust'][-1]:.1f}, controller "
            f"{result['controller'][-1]:.1f}",
            flush=True,
        )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
