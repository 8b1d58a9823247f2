"""Each craft's delta-v budget: what a control step may spend of it.

Delta-v is counted the way the world counts fuel (:attr:`World.fuel_delta_v`: the sum over thrusters of thrust x
dt / mass, m/s), from the thrust actually applied. A craft flies on ``budget - reserve``; the ``reserve`` is
kept for braking. Once a craft has spent ``budget - reserve`` it is *dry*: its pilot's commands no longer thrust;
it brakes to rest relative to the target on its reserve (a passive hold, as a mission's safe mode would: a dry
craft coasting on would leave the zone or meet the target or a teammate later, with less left to stop), and the
safety filter may spend what is left of the reserve, so that a held craft that is pushed or approached can still
stop. It keeps turning its camera where its goal asks (on its wheels where it has them, ``env.world.wheels``). A
command that would overspend within one control step is scaled down to what is left (thrust fractions are linear
in fuel, so the step spends exactly what is left).

The default reserve is what a mission designer keeps to stop the fastest craft: the filter's brake is a pure
force, which needs opposing thruster pairs and spends 2.0-3.7 m/s of fuel per m/s of velocity it removes
(the worst direction of the 1U-12U morphologies), so the hold from the decision level's 0.5 m/s top speed costs
at most 3.7 x 0.5 = 1.84 m/s: 2 m/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FUEL_SCALE = 10.0
"""m/s: observations give delta-v in units of this (budgets of 5-30 m/s then read 0.5-3)."""


@dataclass(frozen=True)
class FuelConfig:
    """``env.fuel``: each craft's delta-v budget per episode."""

    budget: float | None = None
    """Delta-v each craft may spend per episode, m/s (inf: unlimited). None (the default) is resolved by the env's
    config: 10 m/s for ``task=inspect``, unlimited for ``task=track`` (the paper's tracking task)."""
    reserve: float = 2.0
    """Of the budget, the delta-v kept for the safety filter's brakes, m/s (the module doc says why 2)."""
    budget_range: tuple[float, float] | None = None
    """Draw each env's budget per episode uniformly in [low, high] m/s instead (to train one policy for many
    budgets; the observation tells it what is left). None: every episode has ``budget``."""

    def __post_init__(self) -> None:
        budget, reserve = self.budget, self.reserve
        if budget is not None and not (budget >= 0):  # inf allowed, NaN and negatives not
            raise ValueError(f"env.fuel.budget={budget!r} is invalid; expected delta-v in m/s >= 0, or inf")
        if not (np.isfinite(reserve) and reserve >= 0):
            raise ValueError(f"env.fuel.reserve={reserve!r} is invalid; expected a finite delta-v in m/s >= 0")
        if budget is not None and np.isfinite(budget) and reserve > budget:
            raise ValueError(
                f"env.fuel.reserve={reserve!r} is larger than env.fuel.budget={budget!r}: the reserve is kept out of "
                "the budget for braking"
            )
        if self.budget_range is not None:
            low, high = (float(v) for v in self.budget_range)
            if not (np.isfinite(low) and np.isfinite(high) and reserve <= low <= high):
                raise ValueError(
                    f"env.fuel.budget_range={list(self.budget_range)!r} is invalid; expected [low, high] m/s with "
                    f"env.fuel.reserve ({reserve:g}) <= low <= high, both finite"
                )
            object.__setattr__(self, "budget_range", (low, high))

    @property
    def limited(self) -> bool:
        """Whether any episode can run out of delta-v."""
        return self.budget_range is not None or (self.budget is not None and np.isfinite(self.budget))


def ration(command: np.ndarray, world, available: np.ndarray) -> np.ndarray:
    """Thrust commands [N, K, 8] scaled so that one control step spends at most ``available`` [N, K] m/s each (none
    where nothing is available); commands within it are returned unchanged."""
    u = world.thrust_fraction_from_command(command)
    cost = u.sum(axis=-1) * world.max_thrust * world.control_dt / world.mass  # what the step would spend, m/s
    over = cost > available
    if not over.any():
        return command
    spend = np.where(over & (cost > 0), cost, 1.0)  # a zero command over a negative allowance: scaled to zero
    scale = np.where(over, np.maximum(available, 0.0) / spend, 1.0)[..., None]
    u = u * scale
    return np.where(over[..., None], 2.0 * u - 1.0 if world.config.thrust_map == "affine" else u, command)
