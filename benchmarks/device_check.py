"""Each learner on the CPU and on CUDA, side by side: agent-steps/s and gradient updates/s of the same training.

    python benchmarks/device_check.py [--seconds 120] [--learners ppo dreamer td3] [--devices cpu cuda]
                                      [--task track|inspect]

Trains every learner with its shipped agent config (``configs/agent/<name>.yaml``) for ``--seconds`` of wall clock on
each device (``agent.device``), one run after another in this process, on the paper's tracking task (``track``: the
thrust level) or the inspector's decision level (``inspect``: ``experiment=inspector``, or
``experiment=inspector_dreamer`` for DreamerV3). The env steps on the CPU either way; only the learner moves. Prints
one line per learner and device and, where both ran, the CUDA / CPU ratios. A device torch does not see is reported as
not measured, not as an error. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from common import composed  # noqa: E402

from avist_ma.agents.learners import LEARNERS, checkpoint_info  # noqa: E402

EXPERIMENTS = {"ppo": "experiment=inspector", "dreamer": "experiment=inspector_dreamer"}


def config(learner: str, task: str):
    if task == "track":
        return composed(["task=track", f"agent={learner}"])
    return composed([EXPERIMENTS.get(learner, "experiment=inspector"), f"agent={learner}"])


def updates_of(learner: str, agent: dict, last: dict) -> int:
    """Gradient steps of a run: PPO makes epochs x mini-batches a learning iteration."""
    if learner == "ppo":
        algo = agent["algorithm"]
        return int(last["iteration"]) * int(algo["num_learning_epochs"]) * int(algo["num_mini_batches"])
    return int(last["updates"])


def measure(learner: str, device: str, seconds: float, task: str) -> dict:
    env_cfg, agent = config(learner, task)
    agent = {**agent, "device": device}
    with tempfile.TemporaryDirectory() as run_dir:
        t0 = time.perf_counter()
        budget = {"iterations": 10**9} if learner == "ppo" else {"agent_steps": 10**12}
        ckpt = (
            LEARNERS[learner]
            .api()
            .train(env_cfg, agent, Path(run_dir), seed=0, wall_seconds=seconds, progress=False, **budget)
        )
        wall = time.perf_counter() - t0
        info = checkpoint_info(ckpt)
    last = info["history"][-1]
    return {
        "agent_steps_per_s": round(info["agent_steps"] / wall, 1),
        "updates_per_s": round(updates_of(learner, agent, last) / wall, 2),
        "wall_s": round(wall, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=120.0, help="wall clock per learner and device")
    parser.add_argument("--learners", nargs="+", default=sorted(LEARNERS), choices=sorted(LEARNERS))
    parser.add_argument("--devices", nargs="+", default=["cpu", "cuda"])
    parser.add_argument("--task", choices=("track", "inspect"), default="track")
    args = parser.parse_args()
    card = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    print(f"torch {torch.__version__}; CUDA device: {card or 'none'}", flush=True)
    results: dict = {"card": card, "task": args.task, "seconds": args.seconds, "learners": {}}
    for learner in args.learners:
        rows = results["learners"][learner] = {}
        for device in args.devices:
            if device.startswith("cuda") and not torch.cuda.is_available():
                rows[device] = None
                print(f"{learner:>7} on {device}: not measured (torch sees no CUDA device)", flush=True)
                continue
            rows[device] = measure(learner, device, args.seconds, args.task)
            r = rows[device]
            print(
                f"{learner:>7} on {device}: {r['agent_steps_per_s']:,.0f} agent-steps/s, "
                f"{r['updates_per_s']:,.1f} updates/s",
                flush=True,
            )
        if rows.get("cpu") and rows.get("cuda"):
            ratio = {k: round(rows["cuda"][k] / rows["cpu"][k], 2) for k in ("agent_steps_per_s", "updates_per_s")}
            rows["cuda_over_cpu"] = ratio
            print(
                f"{learner:>7} cuda / cpu: {ratio['agent_steps_per_s']}x agent-steps/s, "
                f"{ratio['updates_per_s']}x updates/s",
                flush=True,
            )
    print(json.dumps(results))


if __name__ == "__main__":
    main()
