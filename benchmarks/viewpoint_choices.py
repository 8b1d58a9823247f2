"""What a learned viewpoint chooser adds: its choices against fixed rules over the same candidates.

    python benchmarks/viewpoint_choices.py --checkpoints runs/learn_inspect_viewpoint/ppo_seed*/checkpoint.pt
                                           [--target gateway] [--budget 10] [--episodes 10] [--set KEY=VALUE ...]

Flies ``experiment=inspector_viewpoints`` (the action scores the observed candidate viewpoints; the route to the
chosen one is flown for the agent) on ``--target`` at ``--budget`` m/s per craft: each checkpoint, then two rules over
the same candidates, always the first (the most unseen area per metre of flight, the plain next-best-view choice)
and a uniformly random one. Prints per flyer the median (min) reachable coverage at 600 s, collisions, delta-v per
craft and how often each candidate slot was chosen. ``--set`` passes config overrides (those the checkpoints were
trained with). The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import composed  # noqa: E402

from avist_ma.agents.learners import load_checkpoint_policy  # noqa: E402
from avist_ma.envs.factory import build_core  # noqa: E402
from avist_ma.eval.policies import RandomPolicy  # noqa: E402


def first_candidate(env, obs):
    """The rule that always takes the best candidate per metre (slot 0)."""
    scores = np.zeros((env.n_envs, env.n_agents, env.action_size))
    scores[..., 0] = 1.0
    return scores


def fly_choices(env_cfg, policy, episodes: int, budget: float, seed: int = 1000) -> dict:
    """``episodes`` episodes in one batch on ``budget``: final reachable coverage [E], collisions, delta-v per craft and
    the count of choices per candidate slot."""
    from dataclasses import replace

    cfg = replace(
        env_cfg, auto_reset=False, target_mix=(), fuel=replace(env_cfg.fuel, budget=budget, budget_range=None)
    )
    env = build_core(cfg, n_envs=episodes, seed=seed)
    obs = env.reset()
    slots = np.zeros(env.action_size, dtype=np.int64)
    collisions = 0
    for _ in range(env.max_steps):
        act = policy.act(env, obs) if hasattr(policy, "act") else policy(env, obs)
        res = env.step(np.asarray(act, dtype=np.float64))
        obs = res.observation
        collisions += int(res.terminated.sum())
        chosen = env.choice.chosen_slot[env.choice.chosen_slot >= 0]
        slots += np.bincount(chosen, minlength=env.action_size)
    out = {
        "coverage": env.coverage.coverage_reachable().copy(),
        "collisions": collisions,
        "delta_v": float(env.world.fuel_delta_v.mean()),
        "slots": slots,
    }
    env.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoints", nargs="*", default=[])
    parser.add_argument("--target", default="gateway")
    parser.add_argument("--budget", type=float, default=10.0)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--set", nargs="*", default=[], help="config overrides, KEY=VALUE")
    args = parser.parse_args()
    env_cfg, _ = composed(["experiment=inspector_viewpoints", f"target={args.target}", *args.set])
    flyers = {Path(c).parent.name: load_checkpoint_policy(c) for c in args.checkpoints}
    flyers.update({"first candidate": first_candidate, "random candidate": RandomPolicy(0)})
    summary = {"target": args.target, "budget": args.budget, "episodes": args.episodes, "overrides": args.set}
    for name, policy in flyers.items():
        r = fly_choices(env_cfg, policy, args.episodes, args.budget)
        share = r["slots"] / max(r["slots"].sum(), 1)
        print(
            f"{name:>16}: reachable coverage at 600 s median {np.median(r['coverage']):.3f} (min "
            f"{r['coverage'].min():.3f}), collisions {r['collisions']}, delta-v {r['delta_v']:.1f} m/s per craft, "
            f"choices {int(r['slots'].sum())} by slot " + " / ".join(f"{s:.2f}" for s in share),
            flush=True,
        )
        summary[name] = {
            "coverage": round(float(np.median(r["coverage"])), 4),
            "min": round(float(r["coverage"].min()), 4),
            "collisions": r["collisions"],
            "delta_v": round(r["delta_v"], 2),
            "slot_share": [round(float(s), 3) for s in share],
        }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
