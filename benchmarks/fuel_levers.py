"""Where an inspector's fuel goes: each lever of the action, the pilot and the attitude model, measured alone.

    python benchmarks/fuel_levers.py [--target gateway] [--episodes 4] [--budgets inf 10] [--levers NAME ...]

The greedy next-best-view planner (``policy=greedy``, the same plan for every lever) flies ``--episodes`` episodes
of 600 s (one batch, seed 1000) under each lever, at each ``--budgets`` delta-v budget per craft (``inf``: the fuel
the plan takes unbounded). A lever is one set of overrides; the first row is ``experiment=inspector`` without its
levers, and each row adds one change to the row it names (``builds on``); "reaction wheels" is
``experiment=inspector``'s own decision level. Prints per lever and budget the median reachable coverage at 600 s,
the mean delta-v per craft, its net part (the thrusts' vector sum: what the path itself takes), the crafts that ran
dry and the collisions. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import composed  # noqa: E402

from avist_ma.envs.factory import build_core  # noqa: E402
from avist_ma.eval.policies import make_policy  # noqa: E402

BOUNDED_PLAN = (
    "env.inspector.max_accel=0.01",
    "env.inspector.greedy.turn_cost=true",
    "env.inspector.greedy.pass_radius=2",
    "env.inspector.greedy.cruise=0.7",
    "env.inspector.greedy.coverage_goal=0.95",
)
"""The greedy planner of ``experiment=inspector_bounded``: the goal's acceleration bounded, turns priced in time,
viewpoints flown through at 0.7 of the top speed, the team holding at 0.95 of the reachable area."""

UNBOUNDED_PLAN = (
    "env.inspector.max_accel=inf",
    "env.inspector.pilot_feedforward=true",
    "env.world.wheels.enabled=false",
    "env.inspector.greedy.turn_cost=false",
    "env.inspector.greedy.pass_radius=0",
    "env.inspector.greedy.cruise=1",
    "env.inspector.greedy.coverage_goal=1",
)
"""``experiment=inspector``'s decision level without its levers: plain next-best-view, each decision's velocity
change at once, the feed-forward pilot, the paper's all-thruster attitude."""

LEVERS = {  # name: (the row it changes, its overrides, what it asks)
    "unbounded plan": (None, UNBOUNDED_PLAN, "plain next-best-view, each decision's velocity change at once"),
    "bounded plan": ("unbounded plan", BOUNDED_PLAN, "the goal's acceleration bounded (0.01 m/s^2), turns priced"),
    "no feed-forward": (
        "bounded plan",
        ("env.inspector.pilot_feedforward=false",),
        "the pilot follows the goal's position alone",
    ),  # fmt: skip
    "camera slew 5 deg/s": ("no feed-forward", ("env.inspector.max_slew=5",), "the camera turns at most 5 deg/s"),
    "reaction wheels": (
        "no feed-forward",
        ("env.world.wheels.enabled=true",),
        "wheels turn the craft, thrusters translate",
    ),  # fmt: skip
    "orbit (Hill frame, LEO)": (
        "reaction wheels",
        ("env.world.orbit.enabled=true",),
        "Clohessy-Wiltshire relative motion at a low Earth orbit's rate (one orbit in 92.6 min)",
    ),  # fmt: skip
    "wheels + feed-forward": (
        "reaction wheels",
        ("env.inspector.pilot_feedforward=true",),
        "with wheels, the feed-forward back on",
    ),  # fmt: skip
}


def overrides(name: str) -> list[str]:
    """Every override of lever ``name``, those of the rows it builds on first."""
    parent, own, _ = LEVERS[name]
    return (overrides(parent) if parent else []) + list(own)


def fly(name: str, target: str, budget: float, episodes: int) -> dict:
    cfg, _ = composed(["experiment=inspector", f"target={target}", f"env.fuel.budget={budget}", *overrides(name)])
    env = build_core(replace(cfg, auto_reset=False, target_mix=()), n_envs=episodes, seed=1000)
    policy, obs, collisions = make_policy("greedy"), env.observe(), 0
    for _ in range(env.max_steps):
        res = env.step(np.asarray(policy(env, obs), dtype=np.float64))
        obs, collisions = res.observation, collisions + int(res.terminated.sum())
    out = {
        "coverage": round(float(np.median(env.coverage.coverage_reachable())), 4),
        "delta_v": round(float(env.world.fuel_delta_v.mean()), 2),
        "net_delta_v": round(float(env.world.net_delta_v.mean()), 2),
        "dry": int(env.dry.sum()),
        "collisions": collisions,
    }
    env.close()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", default="gateway")
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--budgets", type=float, nargs="+", default=[float("inf"), 10.0])
    parser.add_argument("--levers", nargs="+", default=list(LEVERS), choices=list(LEVERS))
    args = parser.parse_args()
    results = {}
    print(f"| lever ({args.target}, greedy, {args.episodes} episodes) | builds on | " + " | ".join(
        f"budget {b:g} m/s: coverage, delta-v (net), dry" for b in args.budgets) + " | collisions |")  # fmt: skip
    print("|---|---|" + "---|" * len(args.budgets) + "---|")
    for name in args.levers:
        rows = {f"{b:g}": fly(name, args.target, b, args.episodes) for b in args.budgets}
        results[name] = rows
        cells = " | ".join(
            f"{r['coverage']:.3f}, {r['delta_v']:.1f} ({r['net_delta_v']:.1f}) m/s, {r['dry']}" for r in rows.values()
        )
        print(f"| {name} | {LEVERS[name][0] or '-'} | {cells} | {sum(r['collisions'] for r in rows.values())} |",
              flush=True)  # fmt: skip
    print(json.dumps({"target": args.target, "episodes": args.episodes, "levers": results}))


if __name__ == "__main__":
    main()
