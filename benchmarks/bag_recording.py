"""What recording an episode as a ROS 2 bag costs: the same episode flown with and without the recorder, side by side.

    python benchmarks/bag_recording.py [--target gateway] [--seconds 600] [--rate 10] [--set KEY=VALUE ...]

The greedy next-best-view planner (``experiment=inspector``, 4 crafts, seed 0) flies one episode twice in one
process: first bare, then recorded into a bag at ``--rate`` Hz (the control rate by default). Prints both wall
times, their ratio, the bag's size and its message count per topic group, and checks that the recorded episode is the
bare one (the recorder only reads). The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import composed  # noqa: E402

from avist_ma.envs.factory import build_core  # noqa: E402
from avist_ma.eval import rollout  # noqa: E402
from avist_ma.eval.policies import make_policy  # noqa: E402
from avist_ma.ros import record_rollout  # noqa: E402
from avist_ma.ros.bag_view import read_bag  # noqa: E402


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--target", default="gateway")
    parser.add_argument("--seconds", type=float, default=600.0)
    parser.add_argument("--rate", type=float, default=None, help="Hz (default: the control rate)")
    parser.add_argument("--set", nargs="*", default=[], help="more overrides")
    args = parser.parse_args(argv)
    from dataclasses import replace

    cfg, _ = composed(
        ["experiment=inspector", f"target={args.target}", f"env.episode_seconds={args.seconds}", *args.set]
    )
    cfg = replace(
        cfg, auto_reset=False, target_mix=(), coverage=replace(cfg.coverage, count_views=True)
    )  # as eval flies it
    folder = Path(tempfile.mkdtemp(prefix="avist_ma_bag_"))
    try:
        times, trajectories = {}, {}
        for mode in ("bare", "recorded"):
            env = build_core(cfg, n_envs=1, seed=0)
            policy = make_policy("greedy")
            t0 = time.perf_counter()
            if mode == "bare":
                trajectories[mode] = rollout(env, policy, reset=False)
            else:
                trajectories[mode] = record_rollout(env, policy, folder / "bag", reset=False, rate=args.rate)
            times[mode] = time.perf_counter() - t0
            env.close()
        same = np.array_equal(trajectories["bare"].position, trajectories["recorded"].position)
        bag = read_bag(folder / "bag")
        size = sum(f.stat().st_size for f in (folder / "bag").iterdir())
        groups = {}
        for topic, (_, n) in bag.topics.items():
            key = topic if not topic.startswith("/cubesat_") else "/<agent>/" + topic.split("/")[-1]
            groups[key] = groups.get(key, 0) + n
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    result = {
        "target": args.target,
        "seconds": args.seconds,
        "rate_hz": args.rate,
        "bare_s": round(times["bare"], 2),
        "recorded_s": round(times["recorded"], 2),
        "ratio": round(times["recorded"] / times["bare"], 3),
        "bag_mb": round(size / 2**20, 2),
        "messages": groups,
        "same_episode": bool(same),
    }
    print(
        f"{args.target}, {args.seconds:g} s episode, greedy planner: bare {times['bare']:.1f} s, recorded "
        f"{times['recorded']:.1f} s ({result['ratio']:.2f}x), bag {result['bag_mb']:.1f} MB, "
        f"{sum(groups.values())} messages, same episode: {same}"
    )
    for topic, n in sorted(groups.items()):
        print(f"  {topic:<28} {n:>7}")
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
