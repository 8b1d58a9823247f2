"""Each agent's clearance to the target and teammates, queried from the distance field only where it can matter.

The field's distance is 1-Lipschitz: a clearance bound taken at one point, less the distance
moved since, is still a bound. :class:`ClearanceMonitor` keeps one such bound per agent and
queries the field only for agents whose bound has come within ``margin + 1`` m; fcl then
decides exactly where the field says an agent is close (:class:`CollisionChecker`).
"""

from __future__ import annotations

import numba
import numpy as np

from avist_ma.safety.collision import CollisionChecker, CollisionStatus
from avist_ma.safety.sdf import SignedDistanceField


class ClearanceMonitor:
    """Collision status of every agent of a batch, with cached clearance bounds [N, K]."""

    def __init__(
        self,
        checker: CollisionChecker,
        field: SignedDistanceField | None,
        n_envs: int,
        n_agents: int,
        margin: float,
        query_all: bool = False,
    ) -> None:
        self.checker, self.field, self.margin = checker, field, float(margin)
        self.query_all = query_all
        """Query the field for every agent every step (inspect: the observation needs each agent's surface
        direction)."""
        self._bound = np.full((n_envs, n_agents), -np.inf)  # clearance lower bounds and where they were taken
        self._bound_at = np.zeros((n_envs, n_agents, 3))
        self.surface_distance = np.full((n_envs, n_agents), np.inf)
        """Field distance from each agent's centre to the target [N, K] m (``query_all`` only)."""
        self.surface_normal = np.zeros((n_envs, n_agents, 3))
        """Unit direction away from the nearest surface [N, K, 3] (``query_all`` only)."""

    def forget(self, env_ids=None) -> None:
        """Drop the bounds of envs ``env_ids`` (all by default): their agents were moved by hand or teleported."""
        if env_ids is None:
            self._bound[:] = -np.inf
        else:
            self._bound[env_ids] = -np.inf

    def check(self, world, rotation: np.ndarray, also_at: np.ndarray | None = None):
        """Collision status of every agent, and the field (distance, gradient, error) at the points
        ``also_at`` [S, 3] when given (None otherwise), from the same field query."""
        radius = world.circumradius
        pos = world.position
        if self.field is None:
            return self.checker.check(pos, world.quaternion, world.morphologies, radius, rotation=rotation), None
        extra = None if also_at is None or len(also_at) == 0 else also_at
        if self.query_all:
            queried = np.ones(pos.shape[:2], dtype=bool)
        else:
            d, err, queried = np.empty(pos.shape[:2]), np.zeros(pos.shape[:2]), np.empty(pos.shape[:2], dtype=bool)
            clearance_from_bounds(pos, self._bound, self._bound_at, radius, self.margin + 1.0, d, queried)
        m = int(queried.sum())
        points = pos[queried] if extra is None else np.concatenate([pos[queried], extra])
        found = None
        if len(points):
            dq, normal, eq = self.field.query(points)
            found = (dq[m:], normal[m:], eq[m:]) if extra is not None else None
            if self.query_all:
                d, err = dq[:m].reshape(pos.shape[:2]), eq[:m].reshape(pos.shape[:2])
                self.surface_distance, self.surface_normal = d, normal[:m].reshape(pos.shape)
            elif m:
                fold_in_queries(queried, dq, eq, pos, radius, d, err, self._bound, self._bound_at)
        status = self.checker.check(
            pos, world.quaternion, world.morphologies, radius, field_values=(d, err), rotation=rotation
        )
        return status, found

    def target_normal(self, world) -> np.ndarray:
        """Unit direction away from the target at each agent [N, K, 3] (zeros in free space)."""
        if self.field is None:
            return np.zeros(world.position.shape)
        return self.surface_normal if self.query_all else self.field.query(world.position)[1]


@numba.njit(cache=True)
def clearance_from_bounds(pos, bound, bound_at, radius, within, d, queried):
    """Field distances [N, K] implied by each agent's clearance bound less the distance moved
    since it was taken (into ``d``), and which agents must query the field instead (the bound
    is under ``within``)."""
    for i in range(pos.shape[0]):
        for j in range(pos.shape[1]):
            g0, g1, g2 = (
                pos[i, j, 0] - bound_at[i, j, 0],
                pos[i, j, 1] - bound_at[i, j, 1],
                pos[i, j, 2] - bound_at[i, j, 2],
            )
            b = bound[i, j] - np.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
            queried[i, j] = b < within
            d[i, j] = b + radius[i, j]


@numba.njit(cache=True)
def fold_in_queries(queried, dq, eq, pos, radius, d, err, bound, bound_at):
    """Write the field's answers (in order, for the agents marked ``queried``) into ``d`` and
    ``err``, and take fresh clearance bounds there."""
    q = 0
    for i in range(queried.shape[0]):
        for j in range(queried.shape[1]):
            if queried[i, j]:
                d[i, j], err[i, j] = dq[q], eq[q]
                bound[i, j] = dq[q] - eq[q] - radius[i, j]
                for c in range(3):
                    bound_at[i, j, c] = pos[i, j, c]
                q += 1


__all__ = ["ClearanceMonitor", "CollisionStatus"]
