"""What a trained inspector does by how far its viewpoint is: its mean move and height by route length.

    python benchmarks/inspector_actions.py CHECKPOINT|greedy|random|zero [--target iss] [--episodes 4] [--set
    KEY=VALUE ...]

Flies ``--episodes`` episodes of 600 s (one batch, seed 1000) and bins every decision of every agent by the route
length to the viewpoint its action frame points at (the first viewpoint it observes): the mean action in its frame
(x toward the viewpoint, z near the outward normal), its size, and the mean surface distance beyond the standoff.
Prints a table, the final reachable coverage per episode, and where the fuel goes: delta-v per agent against the
summed change of its goal's velocity (what the pilot is asked to fly) and the mean norm of the clipped action, the
net delta-v (the thrusts' vector sum, what the path itself needs) and the share of control steps in which the safety
filter changed the pilot's command, and minute by minute the fuel spent, the coverage and the goal's mean speed
(``zero``: the zero action, a goal that holds still from the start, or coasts under ``action=velocity_change``). The
actions are what ``experiment=inspector``'s ``env.inspector.action`` says (a goal-velocity change by default;
``--set env.inspector.action=move`` for a checkpoint trained on goal moves).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import composed  # noqa: E402

from avist_ma.agents.learners import load_checkpoint_policy  # noqa: E402
from avist_ma.envs.factory import build_core  # noqa: E402
from avist_ma.eval.policies import make_policy, policy_actions  # noqa: E402

BINS = [(0, 2), (2, 5), (5, 10), (10, 20), (20, 40), (40, np.inf)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint")
    parser.add_argument("--target", default="iss")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    cfg, _ = composed(["experiment=inspector", f"target={args.target}", *args.set])
    env = build_core(replace(cfg, auto_reset=False, target_mix=()), n_envs=args.episodes, seed=1000)
    if args.checkpoint == "zero":
        policy = lambda env, obs: np.zeros((env.n_envs, env.n_agents, 3))  # noqa: E731
    elif args.checkpoint in ("greedy", "random"):
        policy = make_policy(args.checkpoint)
    else:
        policy = load_checkpoint_policy(args.checkpoint)
    per_minute = max(1, int(round(60.0 / env.step_seconds)))
    sl = env.observation_slices
    obs = env.observe()
    velocity_change, last_velocity = np.zeros((env.n_envs, env.n_agents)), env.goal_velocity.copy()
    actions, routes, shares, heights, minutes = [], [], [], [], []
    for step in range(env.max_steps):
        action = np.asarray(policy_actions(policy, env, obs), dtype=np.float64)
        first = obs[..., sl["viewpoints"]][..., :5]
        actions.append(np.clip(action, -1.0, 1.0))
        routes.append(first[..., 3])
        shares.append(first[..., 4])
        heights.append(obs[..., sl["surface_distance"]][..., 0])
        obs = env.step(action).observation
        velocity_change += np.linalg.norm(env.goal_velocity - last_velocity, axis=-1)
        last_velocity = env.goal_velocity.copy()
        if (step + 1) % per_minute == 0:
            minutes.append(
                (
                    (step + 1) * env.step_seconds,
                    env.world.fuel_delta_v.mean(),
                    env.coverage.coverage_reachable().mean(),
                    np.linalg.norm(env.goal_velocity, axis=-1).mean(),
                )
            )
    a, d, valid, h = np.array(actions), np.array(routes), np.array(shares) > 0, np.array(heights)
    print(
        f"{args.target}, {args.checkpoint}: reachable coverage at 600 s per episode "
        f"{np.round(env.coverage.coverage_reachable(), 3).tolist()}, delta-v {env.world.fuel_delta_v.mean():.1f} m/s "
        f"per agent "
        f"for {velocity_change.mean():.1f} m/s of goal-velocity change, mean action norm "
        f"{np.linalg.norm(a, axis=-1).mean():.2f}"
    )
    print(
        f"net delta-v (the thrusts' vector sum) {env.world.net_delta_v.mean():.1f} m/s per agent; the safety filter "
        f"changed "
        f"{env.core.safety_interventions.mean() / (env.max_steps * env.decision_steps):.1%} of the control steps' "
        f"commands"
    )
    print("| route length (m) | decisions | forward | y | z (normal) | move size | surface distance (m) |")
    print("|---|---|---|---|---|---|---|")
    for lo, hi in BINS:
        m = valid & (d >= lo) & (d < hi)
        if m.any():
            mean = a[m].mean(0)
            print(
                f"| {lo:g}-{hi:g} | {m.sum()} | {mean[0]:+.2f} | {mean[1]:+.2f} | {mean[2]:+.2f} | "
                f"{np.linalg.norm(a[m], axis=-1).mean():.2f} | {h[m].mean():.1f} |"
            )
    print("| time (s) | delta-v so far (m/s per agent) | reachable coverage | goal speed (m/s) |")
    print("|---|---|---|---|")
    for t, fuel, cov, speed in minutes:
        print(f"| {t:g} | {fuel:.1f} | {cov:.3f} | {speed:.2f} |")
    env.close()


if __name__ == "__main__":
    main()
