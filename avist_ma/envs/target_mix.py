"""Several targets in one batch (``env.target_mix``): the envs are split over the targets, one core each.

A learner that trains on one station learns that station: its route lengths, its module spacing, how
soon the team's coverage saturates. Spread over several (the built-ins, ``station-<seed>`` procedural
stations, mesh files), the same batch teaches what carries over to a target never seen.
:class:`TargetMix` has the interface of the core it splits (:class:`~avist_ma.envs.core.BatchedEnv` or
:class:`~avist_ma.envs.inspector.InspectorEnv`): arrays [N, K, ...] with env ``i`` of target
``j`` at rows ``offsets[j] <= i < offsets[j + 1]``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from avist_ma.envs.config import EnvConfig
from avist_ma.envs.core import StepResult
from avist_ma.sim.world_config import env_seed_sequences


class TargetMix:
    """``n_envs`` envs split as evenly as possible over ``config.target_mix`` (the first targets get the remainder)."""

    def __init__(self, config: EnvConfig, build, n_envs: int, seed=0, cache_dir=None) -> None:
        """``build(config, n_envs=, seed=, cache_dir=)`` builds one target's core
        (``avist_ma.envs.factory.build_core``)."""
        targets = list(config.target_mix)
        if n_envs < len(targets):
            raise ValueError(
                f"env.target_mix has {len(targets)} targets but only {n_envs} envs: each target needs at least one env "
                f"(env.target_mix=[] flies env.target alone)"
            )
        shares = [n_envs // len(targets) + (j < n_envs % len(targets)) for j in range(len(targets))]
        self.offsets = np.concatenate([[0], np.cumsum(shares)])
        """Env ``i`` flies target ``j`` for ``offsets[j] <= i < offsets[j + 1]``."""
        self._spans = list(zip(self.offsets[:-1].tolist(), self.offsets[1:].tolist()))
        seeds = env_seed_sequences(seed, n_envs)  # the same per-env streams as one core of n_envs
        self.cores = [
            build(replace(config, target=t, target_mix=()), n_envs=b - a, seed=seeds[a:b], cache_dir=cache_dir)
            for t, (a, b) in zip(targets, self._spans)
        ]
        first = self.cores[0]
        for t, core in zip(targets, self.cores):
            for key in ("observation_size", "action_size", "max_steps"):
                if getattr(core, key) != getattr(first, key):
                    raise ValueError(
                        f"env.target_mix: target {t!r} has {key}={getattr(core, key)} but {targets[0]!r} has "
                        f"{getattr(first, key)}; every target of a mix needs the same spaces and episode length"
                    )
        self.config, self.targets = config, targets
        self.n_envs, self.n_agents = n_envs, first.n_agents
        self.action_size, self.max_steps = first.action_size, first.max_steps
        self.observation_size, self.observation_slices, self.step_seconds = (
            first.observation_size,
            first.observation_slices,
            first.step_seconds,
        )

    def _split(self, array: np.ndarray) -> list[np.ndarray]:
        return [array[a:b] for a, b in self._spans]

    @property
    def active(self) -> np.ndarray:
        return np.concatenate([c.active for c in self.cores])

    @property
    def curriculum(self) -> float:
        return self.cores[0].curriculum

    def set_curriculum(self, scale: float) -> None:
        for core in self.cores:
            core.set_curriculum(scale)

    def reseed(self, seed) -> None:
        seeds = env_seed_sequences(seed, self.n_envs)
        for core, (a, b) in zip(self.cores, self._spans):
            core.reseed(seeds[a:b])

    def stagger_episodes(self, rng: np.random.Generator) -> None:
        for core in self.cores:
            core.stagger_episodes(rng)

    def reset(self, env_ids=None) -> np.ndarray:
        ids = np.arange(self.n_envs) if env_ids is None else np.asarray(env_ids, dtype=np.int64).reshape(-1)
        for core, (a, b) in zip(self.cores, self._spans):
            mine = ids[(ids >= a) & (ids < b)] - a
            if len(mine):
                core.reset(mine)
        return self.observe()

    def observe(self) -> np.ndarray:
        return np.concatenate([c.observe() for c in self.cores])

    def state(self, observation: np.ndarray | None = None) -> np.ndarray:
        parts = self._split(observation) if observation is not None else [None] * len(self.cores)
        return np.concatenate([c.state(o) for c, o in zip(self.cores, parts)])

    def step(self, action: np.ndarray) -> StepResult:
        """Each core steps its own envs' rows of ``action`` [N, K, A]; the results are joined along the envs."""
        action = np.asarray(action)
        if action.shape[:1] != (self.n_envs,):
            raise ValueError(
                f"action has shape {action.shape}; expected ({self.n_envs}, {self.n_agents}, {self.action_size})"
            )
        results = [c.step(a) for c, a in zip(self.cores, self._split(action))]
        return StepResult(
            *(
                np.concatenate([getattr(r, f) for r in results])
                for f in ("observation", "reward", "terminated", "truncated")
            ),
            info=_join([r.info for r in results]),
        )

    @property
    def images(self):
        """The cores' latest camera images together (None: ``env.images`` off)."""
        if self.cores[0].images is None:
            return None
        from avist_ma.envs.camera_images import MixedImages

        return MixedImages([c.images for c in self.cores])

    def close(self) -> None:
        for core in self.cores:
            core.close()


def _join(infos: list[dict]) -> dict:
    """Per-core info dicts as one: arrays joined along the envs, dicts of arrays key by key."""
    out = {}
    for key, first in infos[0].items():
        if isinstance(first, dict):
            out[key] = _join([i[key] for i in infos])
        elif isinstance(first, np.ndarray) and first.ndim > 0:
            out[key] = np.concatenate([i[key] for i in infos])
        else:
            out[key] = [i[key] for i in infos]
    return out
