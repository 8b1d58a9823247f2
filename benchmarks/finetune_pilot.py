"""Fine-tune the generalist pilot on the Gateway's scripted orbits (the paper's specialist): does it stay on them?

    python benchmarks/finetune_pilot.py CHECKPOINT [--minutes 5] [--out runs/finetune_pilot] [--seconds 120]

CHECKPOINT is the rsl-rl checkpoint that ``benchmarks/learn_track.py`` writes (the shipped pilot,
``avist_ma/pilots/track_ppo.pt``, is its exported actor). PPO resumes from it with
``configs/agent/ppo.yaml`` as it is, on ``task=track target=gateway env.goal=orbit``: the checkpoint's
env (the track rewards, the goal's velocity observed) with the mixed team flying the Gateway's
look-at orbits, for ``--minutes`` of wall clock. Before and after, the same seeded episodes
(4 envs x the team, ``--seconds`` s) are flown: the position error to the orbit (mean after the
20 s spawn transient, and the worst agent's mean), orientation error, delta-v and the mean
episode return per agent. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

from avist_ma.agents.ppo import load_policy, read_checkpoint, train
from avist_ma.envs.config_io import env_config_from_dict
from avist_ma.envs.factory import load_config
from avist_ma.eval import evaluate


def measure(env_cfg, checkpoint: Path, out: Path, seconds: float) -> dict:
    m = evaluate(replace(env_cfg, episode_seconds=seconds), load_policy(checkpoint), out, n_envs=4, seed=1000)
    return {
        "position_error_m": round(m["position_error_settled_mean_m"]["mean"], 4),
        "worst_agent_position_error_m": round(max(m["position_error_settled_mean_m"]["per_agent"]), 4),
        "orientation_error_deg": round(m["orientation_error_settled_mean_deg"]["mean"], 2),
        "delta_v_m_s": round(m["delta_v_m_s"]["mean"], 2),
        "return": round(m["return"]["mean"], 1),
        "collisions": m["collisions"]["total"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--minutes", type=float, default=5.0)
    parser.add_argument("--seconds", type=float, default=120.0, help="length of each evaluation episode, s")
    parser.add_argument("--out", type=Path, default=Path("runs/finetune_pilot"))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    saved = env_config_from_dict(read_checkpoint(args.checkpoint)["infos"]["env"])
    env_cfg = replace(saved, target="gateway", goal="orbit")
    agent = dict(load_config(["task=track", "agent=ppo"])["agent"])
    agent["curriculum_steps"] = 0  # the orbits at their own speed from the first step
    before = measure(env_cfg, args.checkpoint, args.out / "eval_before", args.seconds)
    print("before:", before, flush=True)
    t0 = time.perf_counter()
    ckpt = train(
        env_cfg,
        agent,
        args.out / "ppo",
        seed=args.seed,
        resume=args.checkpoint,
        iterations=10**9,
        wall_seconds=args.minutes * 60,
        progress=False,
    )
    history = read_checkpoint(ckpt)["infos"]["history"]
    after = measure(env_cfg, ckpt, args.out / "eval_after", args.seconds)
    print("after: ", after, flush=True)
    steps = history[-1]["agent_steps"] - read_checkpoint(args.checkpoint)["infos"]["history"][-1]["agent_steps"]
    print(
        json.dumps(
            {
                "minutes": args.minutes,
                "agent_steps": steps,
                "wall_s": round(time.perf_counter() - t0),
                **{f"before_{k}": v for k, v in before.items()},
                **{f"after_{k}": v for k, v in after.items()},
            }
        )
    )


if __name__ == "__main__":
    main()
