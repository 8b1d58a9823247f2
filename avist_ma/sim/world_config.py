"""Physics settings of the world and the seeding and team specs it accepts."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from avist_ma.assets.spacecraft import Morphology, get_morphology
from avist_ma.sim.disturbances import FaultConfig, PushConfig
from avist_ma.sim.mjcf import INTEGRATORS
from avist_ma.sim.orbit import OrbitConfig
from avist_ma.sim.wheels import WheelConfig

THRUST_MAPS = ("clip", "affine")
"""``clip``: u = clip(a, 0, 1) (negative commands are off); ``affine``: u = (clip(a, -1, 1) + 1) / 2."""


@dataclass(frozen=True)
class WorldConfig:
    """Physics settings of a :class:`World`. Validated at construction."""

    physics_dt: float = 0.025
    """Physics substep, s (40 Hz, as the reference task)."""
    decimation: int = 4
    """Physics substeps per control step (control at 10 Hz by default)."""
    integrator: str = "implicitfast"
    """MuJoCo integrator: one of ``INTEGRATORS`` (see the module doc for the choice)."""
    n_threads: int = 0
    """Threads for the rollout; 0 = all cores."""
    thrust_map: str = "clip"
    """How a command a in [-1, 1] becomes an applied thrust fraction (see ``THRUST_MAPS``)."""
    pushes: PushConfig = field(default_factory=PushConfig)
    faults: FaultConfig = field(default_factory=FaultConfig)
    orbit: OrbitConfig = field(default_factory=OrbitConfig)
    wheels: WheelConfig = field(default_factory=WheelConfig)
    """Reaction wheels for attitude (:mod:`avist_ma.sim.wheels`; off: the paper's all-thruster model)."""

    def __post_init__(self) -> None:
        if not np.isfinite(self.physics_dt) or self.physics_dt <= 0.0:
            raise ValueError(f"physics_dt must be a positive time step in s, got {self.physics_dt}")
        if int(self.decimation) != self.decimation or self.decimation < 1:
            raise ValueError(f"decimation must be an integer >= 1, got {self.decimation}")
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {sorted(INTEGRATORS)}, got {self.integrator!r}")
        if int(self.n_threads) != self.n_threads or self.n_threads < 0:
            raise ValueError(f"n_threads must be an integer >= 0 (0 = all cores), got {self.n_threads}")
        if self.thrust_map not in THRUST_MAPS:
            raise ValueError(f"thrust_map must be one of {THRUST_MAPS}, got {self.thrust_map!r}")
        for key, cls in (
            ("pushes", PushConfig),
            ("faults", FaultConfig),
            ("orbit", OrbitConfig),
            ("wheels", WheelConfig),
        ):
            if not isinstance(getattr(self, key), cls):
                raise ValueError(f"{key} must be a {cls.__name__}, got {type(getattr(self, key)).__name__}")

    @property
    def control_dt(self) -> float:
        """Control period, s."""
        return self.physics_dt * self.decimation


def env_seed_sequences(
    seed: int | Sequence[int | np.random.SeedSequence] | None, n_envs: int
) -> list[np.random.SeedSequence]:
    """One SeedSequence per env: ``SeedSequence(seed).spawn(n_envs)`` for an int, or the given list."""
    if seed is None or isinstance(seed, (int, np.integer)):
        return np.random.SeedSequence(seed).spawn(n_envs)
    seeds = [s if isinstance(s, np.random.SeedSequence) else np.random.SeedSequence(s) for s in seed]
    if len(seeds) != n_envs:
        raise ValueError(f"got {len(seeds)} per-env seeds for {n_envs} envs")
    return seeds


def resolve_team(spec, n_envs: int) -> list[list[Morphology]]:
    """Morphologies [n_envs][n_agents] from one team (shared by all envs) or one team per env."""
    if isinstance(spec, (str, Morphology)) or not isinstance(spec, Sequence) or len(spec) == 0:
        raise ValueError("morphologies must be a non-empty list of agents' morphologies (or one such list per env)")
    per_env = all(isinstance(t, Sequence) and not isinstance(t, str) for t in spec)
    teams = [list(t) for t in spec] if per_env else [list(spec)] * n_envs
    if len(teams) != n_envs:
        raise ValueError(f"got morphologies for {len(teams)} envs, expected {n_envs}")
    if len({len(t) for t in teams}) != 1:
        raise ValueError("every env must hold the same number of agents")
    return [[get_morphology(m) for m in team] for team in teams]
