"""Checkpoints of either learner (PPO or Dreamer): which one wrote it, its env config, its history, its policy."""

from __future__ import annotations

from pathlib import Path

from avist_ma.agents.checkpoint_file import load_file


def checkpoint_info(path: str | Path) -> dict:
    """``{"algo": "ppo"|"dreamer", "env": env config dict, "history": [...]}``; a clear error for anything else."""
    state = load_file(path)
    if isinstance(state, dict) and state.get("algo") == "dreamer":
        from avist_ma.agents.dreamer.trainer import read_checkpoint

        state = read_checkpoint(path)
        return {"algo": "dreamer", "env": state["env"], "history": state["history"]}
    from avist_ma.agents.ppo import read_checkpoint

    state = read_checkpoint(path)  # raises naming both kinds when it is neither
    return {"algo": "ppo", "env": state["infos"]["env"], "history": state["infos"]["history"]}


def load_checkpoint_policy(path: str | Path):
    """The deterministic policy of a PPO or Dreamer checkpoint."""
    algo = checkpoint_info(path)["algo"]
    if algo == "dreamer":
        from avist_ma.agents.dreamer.trainer import load_policy

        return load_policy(path)
    from avist_ma.agents.ppo import load_policy

    return load_policy(path)
