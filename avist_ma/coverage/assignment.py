"""Which candidate viewpoint each agent is heading for: next-best-view assignment, teammates' viewpoints excluded.

The greedy planner (:mod:`avist_ma.coverage.greedy`) flies each agent to its assigned viewpoint; an assignment is
kept until it is reached or mostly seen, so that an agent's heading neither jumps each time another viewpoint scores
best nor leads the whole team to the same one.
"""

from __future__ import annotations

import numpy as np

KEEP = 0.3
"""An assigned viewpoint is kept while it still offers at least this share of the unseen area it offered when chosen."""
REACH = 0.25
"""A goal within this many goal moves (``max_move``) of its viewpoint has reached it."""


class ViewpointAssignment:
    """Each agent's assigned viewpoint [N, K] (-1: none left to see) over V candidate ``points`` [V, 3].

    Every :meth:`update` each agent (in index order) keeps its viewpoint while it still offers at least
    ``keep`` of what it offered when chosen, is not reached (its goal within ``reach`` m) and no teammate
    before it took it; otherwise it takes the free viewpoint with the most unseen reachable area per metre
    of flight from its goal (gain / (flight + 1 m), so that near viewpoints do not win on distance alone).

    Where the goal's acceleration is bounded (``accel``, m/s^2, with its top ``speed``), a metre of flight no
    longer says how long a viewpoint takes: turning the goal's velocity ``v`` toward a viewpoint in direction
    ``u`` (the straight line to it) takes ``|speed u - v| / accel``, 200 s to reverse 0.5 m/s at 0.005 m/s^2,
    the time of 100 m of flight. The score is then the unseen area per second,
    gain / (flight / speed + |speed u - v| / accel + 1 m / speed); unbounded it is gain / (flight + 1 m).
    """

    def __init__(
        self,
        points: np.ndarray,
        n_envs: int,
        n_agents: int,
        reach: float,
        keep: float = KEEP,
        speed: float = np.inf,
        accel: float = np.inf,
    ) -> None:
        self.points = np.asarray(points, dtype=np.float64)
        self.reach, self.keep = float(reach), float(keep)
        self.speed, self.accel = float(speed), float(accel)
        if np.isfinite(self.accel) and not (np.isfinite(self.speed) and self.speed > 0 and self.accel > 0):
            raise ValueError(
                f"a bounded acceleration ({accel!r} m/s^2) needs a positive finite top speed, got {speed!r}"
            )
        self.target = np.full((n_envs, n_agents), -1, dtype=np.int64)
        """Each agent's viewpoint index, -1 where none is assigned."""
        self.offered = np.zeros((n_envs, n_agents))
        """Unseen area (m^2) each assigned viewpoint offered when it was chosen."""

    def reset(self, env_ids=None) -> None:
        ids = slice(None) if env_ids is None else np.asarray(env_ids, dtype=np.int64).reshape(-1)
        self.target[ids] = -1
        self.offered[ids] = 0.0

    def update(
        self,
        goal: np.ndarray,
        gain: np.ndarray,
        flight: np.ndarray,
        active: np.ndarray | None = None,
        velocity: np.ndarray | None = None,
    ) -> np.ndarray:
        """Assign from goals [N, K, 3], each viewpoint's unseen gain [N, V] (m^2) and flight distances
        [N, K, V] (m, inf: unreachable); frozen agents (``active`` False) hold none; ``velocity`` [N, K, 3]: the
        goals' velocities, which a bounded ``accel`` needs. Returns :attr:`target`."""
        n, k = self.target.shape
        rows = np.arange(n)
        taken = np.zeros(gain.shape, dtype=bool)
        score_all = np.where(np.isfinite(flight), gain[:, None, :] / self.cost(goal, flight, velocity), -np.inf)
        due = self.due(goal, gain)
        for j in range(k):
            t = self.target[:, j]
            held = np.maximum(t, 0)
            renew = due[:, j] | taken[rows, held]
            score = np.where(taken, -np.inf, score_all[:, j])
            pick = np.argmax(score, axis=-1)
            ok = np.isfinite(score[rows, pick]) & (gain[rows, pick] > 0)
            new_t = np.where(ok, pick, -1)
            self.target[:, j] = np.where(renew, new_t, t)
            self.offered[:, j] = np.where(renew & ok, gain[rows, pick], self.offered[:, j])
            if active is not None:
                self.target[~active[:, j], j] = -1
            assigned = self.target[:, j] >= 0
            taken[rows[assigned], self.target[assigned, j]] = True
        return self.target

    def due(self, goal: np.ndarray, gain: np.ndarray) -> np.ndarray:
        """Agents whose viewpoint is done [N, K]: none held, reached (the goal [N, K, 3] within ``reach``), or
        offering (``gain`` [N, V] m^2) less than ``keep`` of what it offered when chosen, or nothing."""
        held = np.maximum(self.target, 0)
        held_gain = np.take_along_axis(gain, held, axis=1)
        reached = np.linalg.norm(self.points[held] - goal, axis=-1) < self.reach
        return (self.target < 0) | reached | (held_gain < self.keep * self.offered) | (held_gain <= 0)

    def choose(self, choosing: np.ndarray, pick: np.ndarray, gain: np.ndarray) -> None:
        """Agents ``choosing`` [N, K] take viewpoints ``pick`` [N, K] (-1: none), offering ``gain`` [N, V] m^2."""
        self.target = np.where(choosing, pick, self.target)
        offered = np.take_along_axis(gain, np.maximum(pick, 0), axis=1)
        self.offered = np.where(choosing & (pick >= 0), offered, self.offered)

    def cost(self, goal: np.ndarray, flight: np.ndarray, velocity: np.ndarray | None = None) -> np.ndarray:
        """What reaching each viewpoint costs [N, K, V]: flight + 1 m, or where the acceleration is bounded the
        seconds of flight and of turning the goal's velocity toward it, + 1 m at top speed (the class's docstring)."""
        if not np.isfinite(self.accel):
            return flight + 1.0
        if velocity is None:
            raise ValueError("a bounded acceleration's assignment needs the goals' velocities (velocity=[N, K, 3])")
        toward = self.points[None, None] - goal[:, :, None]  # [N, K, V, 3]
        toward /= np.maximum(np.linalg.norm(toward, axis=-1, keepdims=True), 1e-9)
        turn = np.linalg.norm(self.speed * toward - velocity[:, :, None], axis=-1) / self.accel
        return (flight + 1.0) / self.speed + turn
