"""Seeded disturbances: random pushes (a force/torque held for a short time) and thruster faults.

Pure sampling functions of one env's generator; the world schedules them, so the draws of
env i depend only on env i's own events (batch size never changes an episode).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avist_ma.assets.spacecraft import NUM_THRUSTERS


def _check_range(name: str, lo_hi: tuple[float, float], lower: float = 0.0) -> tuple[float, float]:
    lo, hi = (float(v) for v in lo_hi)
    if not (np.isfinite(lo) and np.isfinite(hi) and lower <= lo <= hi):
        raise ValueError(f"{name} must be a finite range [lo, hi] with {lower} <= lo <= hi, got {lo_hi}")
    return lo, hi


@dataclass(frozen=True)
class PushConfig:
    """Random pushes on each agent (defaults: the reference waypoint task's disturbances)."""

    enabled: bool = False
    """Off by default."""
    interval: tuple[float, float] = (5.0, 20.0)
    """Time from the end of one push to the start of the next, drawn uniformly, s."""
    max_force: float = 2.0
    """Each world-frame force component is drawn from U(-max_force, max_force), N."""
    max_torque: float = 0.0873
    """Each world-frame torque component is drawn from U(-max_torque, max_torque), N m."""
    duration: float = 0.1
    """How long a push is held, s (rounded to whole control steps, at least one)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "interval", _check_range("pushes.interval", self.interval))
        for key in ("max_force", "max_torque", "duration"):
            value = float(getattr(self, key))
            if not np.isfinite(value) or value < 0.0:
                raise ValueError(f"pushes.{key} must be finite and >= 0, got {value}")


@dataclass(frozen=True)
class FaultConfig:
    """Thruster faults drawn at every reset: each thruster fails independently."""

    probability: float = 0.0
    """Chance that a given thruster fails during an episode (0 = off, the default)."""
    stuck_off_probability: float = 0.5
    """Share of faults that are stuck off; the rest lose efficiency."""
    efficiency: tuple[float, float] = (0.2, 0.8)
    """Remaining thrust fraction of an efficiency-loss fault, drawn uniformly."""
    onset: tuple[float, float] = (0.0, 60.0)
    """Fault onset after reset, drawn uniformly, s."""

    def __post_init__(self) -> None:
        for key in ("probability", "stuck_off_probability"):
            value = float(getattr(self, key))
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"faults.{key} must lie in [0, 1], got {value}")
        lo, hi = _check_range("faults.efficiency", self.efficiency)
        if hi > 1.0:
            raise ValueError(f"faults.efficiency must lie in [0, 1], got {self.efficiency}")
        object.__setattr__(self, "efficiency", (lo, hi))
        object.__setattr__(self, "onset", _check_range("faults.onset", self.onset))


def sample_push_wrench(rng: np.random.Generator, cfg: PushConfig) -> np.ndarray:
    """World-frame [force(3), torque(3)] of one push, N and N m."""
    limits = np.array([cfg.max_force] * 3 + [cfg.max_torque] * 3)
    return rng.uniform(-1.0, 1.0, size=6) * limits


def sample_push_gap(rng: np.random.Generator, cfg: PushConfig, control_dt: float) -> int:
    """Control steps from the end of one push to the start of the next (at least 1)."""
    return max(1, int(round(rng.uniform(*cfg.interval) / control_dt)))


def sample_faults(
    rng: np.random.Generator, cfg: FaultConfig, n_agents: int, control_dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per-thruster efficiency after onset and onset step, each shape [n_agents, 8].

    Healthy thrusters get efficiency 1. Nothing is drawn when faults are off, so enabling
    pushes alone does not change the random stream of an episode.
    """
    shape = (n_agents, NUM_THRUSTERS)
    if cfg.probability == 0.0:
        return np.ones(shape), np.zeros(shape, dtype=np.int64)
    failed = rng.random(shape) < cfg.probability
    stuck = rng.random(shape) < cfg.stuck_off_probability
    partial = rng.uniform(*cfg.efficiency, size=shape)
    onset = np.round(rng.uniform(*cfg.onset, size=shape) / control_dt).astype(np.int64)
    efficiency = np.where(failed, np.where(stuck, 0.0, partial), 1.0)
    return efficiency, onset


NEVER = np.iinfo(np.int64).max
"""A step count no episode reaches: no push scheduled."""


class PushSchedule:
    """Each agent's pushes, [N, K]: when the current or next one starts and ends (control steps
    since reset) and the world-frame wrench [force 3, torque 3] it holds meanwhile."""

    def __init__(self, n_envs: int, n_agents: int, config: PushConfig, control_dt: float) -> None:
        self.config, self.control_dt = config, control_dt
        self.start = np.full((n_envs, n_agents), NEVER)
        self.end = np.full((n_envs, n_agents), NEVER)
        self.wrench = np.zeros((n_envs, n_agents, 6))
        self.count = np.zeros((n_envs, n_agents), dtype=np.int64)
        """Pushes started since reset."""
        self.steps = max(1, int(round(config.duration / control_dt)))
        """Control steps a random push lasts."""

    def reset_env(self, i: int, rng: np.random.Generator) -> None:
        """No push in env ``i``; the first random one (if enabled) drawn from its generator."""
        self.wrench[i] = 0.0
        self.count[i] = 0
        for k in range(self.start.shape[1]):
            self.start[i, k] = sample_push_gap(rng, self.config, self.control_dt) if self.config.enabled else NEVER
            self.end[i, k] = NEVER

    def push_now(self, env: int, agent: int, wrench: np.ndarray, step: int, steps: int | None = None) -> None:
        """Hold ``wrench`` on one agent from control step ``step`` for ``steps`` (default: a random push's length)."""
        self.wrench[env, agent] = wrench
        self.start[env, agent] = step
        self.end[env, agent] = step + (self.steps if steps is None else steps)
        self.count[env, agent] += 1

    def active_wrench(self, step_count: np.ndarray) -> np.ndarray:
        """Push wrench held during the current control step, [N, K, 6] (zero where no push)."""
        step = step_count[:, None]
        active = (step >= self.start) & (step < self.end)
        return np.where(active[..., None], self.wrench, 0.0)

    def advance(self, step_count: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """Start due pushes and schedule the next one after each push ends (rare events only)."""
        step = step_count[:, None]
        for i, k in np.argwhere(step >= self.start):
            if self.end[i, k] == NEVER:  # a push starts at this step
                self.wrench[i, k] = sample_push_wrench(rngs[i], self.config)
                self.end[i, k] = self.start[i, k] + self.steps
                self.count[i, k] += 1
            elif step[i, 0] >= self.end[i, k]:  # it ended: schedule the next
                self.start[i, k] = self.end[i, k] + sample_push_gap(rngs[i], self.config, self.control_dt)
                self.end[i, k] = NEVER
