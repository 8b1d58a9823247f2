"""What a camera inspector's pointing chooses: how often, how far, and whether anything was left to see there.

    python benchmarks/look_choices.py [CHECKPOINT ...] [--value-maps FILE ...] [--rules random "unseen near"]
        [--target gateway] [--episodes 5] [--seed 1000] [--set KEY=VALUE ...]

Flies ``experiment=inspector_camera`` (``env.inspector.action=look``) on ``--target``: each checkpoint with its mean
action, each value map of ``learn_value_map.py`` as it flies there (``--explore``), then the image rules of
``look_rules.py``, ``--episodes`` episodes each (one batch seeded ``--seed``). At
every decision where an agent points (its viewpoint is done, so it chooses again), it logs the viewpoint its pointing
took. Prints per pointer the median reachable coverage at 600 s, then over all its choices:

- choices per agent and episode;
- the share whose viewpoint had no unseen reachable area in its camera's view when chosen (so it is done at once);
- the share followed by another choice at the very next decision (a pointing that held for one decision);
- the median route length from the goal to the chosen viewpoint, m, and the mean unseen area in its view, m^2.

``--set`` passes config overrides: a checkpoint's own, unless it was trained with ``experiment=inspector_camera``'s.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import composed  # noqa: E402
from learn_inspect import fly  # noqa: E402
from look_rules import AHEAD, NEAR, RandomPointer, UnseenPointer  # noqa: E402

from avist_ma.agents.learners import load_checkpoint_policy  # noqa: E402
from avist_ma.agents.value_map import ValueMapPointer, load_value_map  # noqa: E402

RULES = {"random": lambda: RandomPointer(), "unseen near": lambda: UnseenPointer(AHEAD, NEAR)}


class ChoiceLog:
    """Wraps a pointer: at each decision, logs the choices the previous one made (the env has taken them by now)."""

    def __init__(self, pointer) -> None:
        self.pointer, self.before, self.rows = pointer, None, []

    def act(self, env, obs) -> np.ndarray:
        if self.before is not None:
            choosing, gain, lengths = self.before
            n, k = np.nonzero(choosing)
            chosen = env.choice.target[n, k]
            again = env.choice.choosing[n, k]  # due again at once
            self.rows.append(np.stack([gain[n, chosen], lengths[n, k, chosen], again], axis=-1))
        self.before = (env.choice.choosing.copy(), env.viewpoint_gain.copy(), env.viewpoint_routes[0].copy())
        return self.pointer.act(env, obs) if hasattr(self.pointer, "act") else self.pointer(env, obs)

    def summary(self, agent_episodes: int) -> str:
        rows = np.concatenate(self.rows)
        return (
            f"{len(rows) / agent_episodes:5.1f} choices per agent-episode, {np.mean(rows[:, 0] <= 1e-9):.2f} with "
            f"nothing unseen, {np.mean(rows[:, 2]):.2f} chosen again at once, route {np.median(rows[:, 1]):.1f} m, "
            f"unseen in view {rows[:, 0].mean():.2f} m^2"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="*", type=Path)
    parser.add_argument("--value-maps", nargs="*", default=[], type=Path)
    parser.add_argument("--explore", type=float, default=0.2, help="the value maps' share of uniform pointings")
    parser.add_argument("--rules", nargs="*", default=list(RULES), choices=list(RULES))
    parser.add_argument("--target", default="gateway")
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--set", nargs="*", default=[], help="config overrides (KEY=VALUE)")
    args = parser.parse_args()
    missing = [str(p) for p in [*args.checkpoints, *args.value_maps] if not p.is_file()]
    if missing:
        parser.error(f"no checkpoint or value map file at {missing}")
    cfg, _ = composed(["experiment=inspector_camera", f"target={args.target}", *args.set])
    if cfg.inspector.action != "look":
        raise SystemExit(f"look_choices.py flies env.inspector.action=look, got {cfg.inspector.action!r}")
    pointers = {str(p): load_checkpoint_policy(p) for p in args.checkpoints}
    pointers.update({str(p): ValueMapPointer(load_value_map(p)[0], args.explore) for p in args.value_maps})
    pointers.update({name: RULES[name]() for name in args.rules})
    for name, pointer in pointers.items():
        log = ChoiceLog(pointer)
        flown_cfg = cfg if name not in RULES else replace(cfg, inspector=replace(cfg.inspector, residual="none"))
        final = fly(flown_cfg, log, args.episodes, args.seed)["curve"][-1]
        print(f"{name}: coverage {np.median(final):.3f}; {log.summary(args.episodes * cfg.n_agents)}", flush=True)


if __name__ == "__main__":
    main()
