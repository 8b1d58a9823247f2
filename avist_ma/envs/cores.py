"""The batched env a config asks for: the task core, or the inspector's decision level over it (``goal=learned``)."""

from __future__ import annotations

from avist_ma.envs.config import EnvConfig
from avist_ma.envs.core import BatchedEnv


def build_core(config: EnvConfig, n_envs: int = 1, seed: int | None = 0, cache_dir=None):
    """A :class:`BatchedEnv`, or for ``goal=learned`` an :class:`~avist_ma.envs.inspector.InspectorEnv`
    (the same interface; actions are goal moves, not thrusts); with ``target_mix`` a
    :class:`~avist_ma.envs.target_mix.TargetMix` of one such core per target."""
    if config.target_mix:
        from avist_ma.envs.target_mix import TargetMix

        return TargetMix(config, build_core, n_envs=n_envs, seed=seed, cache_dir=cache_dir)
    if config.resolved_goal == "learned":
        from avist_ma.envs.inspector import InspectorEnv

        return InspectorEnv(config, n_envs=n_envs, seed=seed, cache_dir=cache_dir)
    return BatchedEnv(config, n_envs=n_envs, seed=seed, cache_dir=cache_dir)
