"""Checkpoints of any registered learner (:mod:`avist_ma.agents.learners`): which one wrote it, its env config, its
history, its policy."""

from __future__ import annotations

from pathlib import Path

from avist_ma.agents.checkpoint_file import load_file
from avist_ma.agents.learners import LEARNERS


def checkpoint_info(path: str | Path) -> dict:
    """``{"algo": learner name, "env": env config dict, "history": [...], "agent_steps": done}``; a clear error for
    anything else."""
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
