"""The learners ``avist-ma train`` knows, by name: where each one lives and how it counts its budget.

A learner is a module with

    check_agent_config(agent: dict) -> None        a ValueError naming the bad ``agent.<key>``
    train(env_config, agent, run_dir, seed=, resume=, wall_seconds=, <budget>=) -> Path of checkpoint.pt
    wrote(state) -> bool                           whether a loaded checkpoint file is this learner's
    checkpoint_summary(state) -> {"env": env config dict, "history": [...], "agent_steps": done}
    load_policy(path) -> a policy with act(env, obs)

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
    budget: str
    """The ``avist-ma train`` key that counts its budget (``iterations``, ``agent_steps``)."""

    def api(self) -> ModuleType:
        return importlib.import_module(self.module)


LEARNERS = {
    learner.name: learner
    for learner in (
        Learner("ppo", "avist_ma.agents.ppo", "iterations"),
        Learner("dreamer", "avist_ma.agents.dreamer.trainer", "agent_steps"),
        Learner("td3", "avist_ma.agents.td3.trainer", "agent_steps"),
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


def load_checkpoint_policy(path: str | Path):
    """The deterministic policy of a checkpoint, loaded by the learner that wrote it."""
    return LEARNERS[checkpoint_info(path)["algo"]].api().load_policy(path)
