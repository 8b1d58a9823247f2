"""The learners ``avist-ma train`` knows, by name: where each one lives and how it counts its budget.

A learner is a module with

    check_agent_config(agent: dict) -> None        a ValueError naming the bad ``agent.<key>``
    train(env_config, agent, run_dir, seed=, resume=, wall_seconds=, agent_steps=, <own budget>=) -> checkpoint.pt
    wrote(state) -> bool                           whether a loaded checkpoint file is this learner's
    checkpoint_summary(state) -> {"env": env config dict, "history": [...], "agent_steps": done}
    load_policy(path, device="cpu") -> a policy with act(env, obs)
    check_env_config(env_config) -> None           optional: a ValueError naming the env keys it cannot learn on

Every learner counts its budget in ``agent_steps`` (rows x env steps: decisions at the decision level) and
``wall_seconds``, with the same meaning for all; a learner may have a count of its own beside them (PPO's
``iterations``). Each takes ``agent.device`` (``avist_ma.agents.training.resolve_device``).

and one entry in :data:`LEARNERS` (plus ``configs/agent/<name>.yaml``): the CLI, checkpoint
reading (:func:`checkpoint_info`, :func:`load_checkpoint_policy`) and evaluation look learners up here, never by name
in their own code.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType


@dataclass(frozen=True)
class Learner:
    name: str
    module: str
    """Import path of the module with the functions of the module doc."""
    budgets: tuple[str, ...] = ("agent_steps",)
    """The ``avist-ma train`` keys that count its budget: ``agent_steps`` for every learner, then its own."""

    def api(self) -> ModuleType:
        return importlib.import_module(self.module)


LEARNERS = {
    learner.name: learner
    for learner in (
        Learner("ppo", "avist_ma.agents.ppo", ("agent_steps", "iterations")),
        Learner("dreamer", "avist_ma.agents.dreamer.trainer"),
        Learner("td3", "avist_ma.agents.td3.trainer"),
        Learner("value_map", "avist_ma.agents.value_map_trainer", ("agent_steps", "rounds")),
    )
}
"""Every learner by name."""


def get_learner(name: str) -> Learner:
    """The learner called ``name``; a ValueError listing the known ones otherwise."""
    try:
        return LEARNERS[name]
    except KeyError:
        raise ValueError(f"no learner called {name!r}; known: {sorted(LEARNERS)}") from None


def checkpoint_info(path: str | Path) -> dict:
    """``{"algo": learner name, "env": env config dict, "history": [...], "agent_steps": done}`` of any registered
    learner's checkpoint; a clear error for anything else."""
    from avist_ma.agents.training import load_file

    state = load_file(path)
    for learner in LEARNERS.values():
        api = learner.api()
        if api.wrote(state):
            return {"algo": learner.name, **api.checkpoint_summary(state)}
    raise ValueError(
        f"{path} is not an avist_ma checkpoint (written by `avist-ma train agent=NAME`, NAME one of {sorted(LEARNERS)})"
    )


def load_checkpoint_policy(path: str | Path, device: str = "cpu"):
    """The deterministic policy of a checkpoint on ``device``, loaded by the learner that wrote it."""
    return LEARNERS[checkpoint_info(path)["algo"]].api().load_policy(path, device=device)
