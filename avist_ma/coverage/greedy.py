"""The greedy next-best-view planner: each agent flies to the viewpoint that sees the most unseen area per metre.

It plans over explicit arrays (goals, their velocities, each viewpoint's unseen gain and the flight routes to it),
never over an env object: the decision level (:class:`~avist_ma.envs.inspector.InspectorEnv`) hands it what it
observed and turns its moves into actions. ``policy=greedy`` flies it alone; ``env.inspector.residual=greedy``
adds a learned correction to it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avist_ma.coverage.assignment import KEEP, REACH, ViewpointAssignment
from avist_ma.coverage.viewpoints import Viewpoints


@dataclass(frozen=True)
class GreedyConfig:
    """How the greedy planner plans (``env.inspector.greedy``). The defaults are plain next-best-view: the most
    unseen area per metre of flight, stopping at each viewpoint, flying all episode. The other settings matter
    where ``max_accel`` bounds the goal: turning 0.5 m/s around at 0.01 m/s^2 takes 100 s, and stopping at every
    viewpoint spends the episode braking."""

    turn_cost: bool = False
    """Under ``max_accel``, rank viewpoints by unseen area per second: the flight at top speed plus the time
    to turn the goal's velocity toward each (:class:`~avist_ma.coverage.assignment.ViewpointAssignment`);
    unbounded it ranks them as per metre."""
    pass_radius: float = 0.0
    """A viewpoint counts as reached within this many metres, and the goal does not brake for it: it flies
    through toward the next (0: brake to rest at each, reached within a quarter ``max_move``)."""
    cruise: float = 1.0
    """The goal's speed toward a viewpoint as a share of the top speed ``max_move / decision_seconds``: a
    slower goal turns in less time under ``max_accel``."""
    coverage_goal: float = 1.0
    """The mission's reachable coverage: once an env's team has seen this share, its goals stop and hold
    (1: fly all episode)."""

    def __post_init__(self) -> None:
        if not isinstance(self.turn_cost, bool):
            raise ValueError(f"turn_cost={self.turn_cost!r} is invalid; expected true or false")
        if not (np.isfinite(self.pass_radius) and self.pass_radius >= 0):
            raise ValueError(f"pass_radius={self.pass_radius!r} is invalid; expected a length >= 0 (m)")
        if not (np.isfinite(self.cruise) and 0 < self.cruise <= 1):
            raise ValueError(f"cruise={self.cruise!r} is invalid; expected a share of the top speed in (0, 1]")
        if not (np.isfinite(self.coverage_goal) and 0 < self.coverage_goal <= 1):
            raise ValueError(f"coverage_goal={self.coverage_goal!r} is invalid; expected a share in (0, 1]")


class GreedyPlanner:
    """Next-best-view over V candidate viewpoints for N envs x K agents.

    Every decision each agent keeps its viewpoint while it still offers at least ``keep`` of the unseen area it
    offered when chosen (and is not reached); otherwise it takes the free viewpoint (no teammate's) with the most
    unseen reachable area per metre of flight from its goal (+ 1 m, so that near viewpoints do not win on distance
    alone). It flies toward the next waypoint of the route there
    (:meth:`~avist_ma.coverage.viewpoints.Viewpoints.waypoints`). :class:`GreedyConfig` says how: ranked per metre
    or per second (turns included), braking at each viewpoint or flying through, at what speed, until what coverage.
    """

    viewpoints: Viewpoints
    """The candidate viewpoints and their routes."""
    assignment: ViewpointAssignment
    """Each agent's viewpoint, kept between decisions."""

    def __init__(
        self,
        viewpoints: Viewpoints,
        n_envs: int,
        n_agents: int,
        settings: GreedyConfig,
        max_move: float,
        decision_seconds: float,
        max_accel: float = float("inf"),
        keep: float = KEEP,
    ) -> None:
        self.viewpoints, self.settings = viewpoints, settings
        self.max_move, self.decision_seconds, self.max_accel = max_move, decision_seconds, max_accel
        reach = max(REACH * max_move, settings.pass_radius)
        accel = max_accel if settings.turn_cost else np.inf
        self.assignment = ViewpointAssignment(
            viewpoints.points, n_envs, n_agents, reach, keep, speed=max_move / decision_seconds, accel=accel
        )

    @property
    def target(self) -> np.ndarray:
        """Each agent's viewpoint [N, K] (-1: none)."""
        return self.assignment.target

    def reset(self, env_ids=None) -> None:
        """Forget the assignments of ``env_ids`` (all envs by default): their next plan starts afresh."""
        self.assignment.reset(env_ids)

    def plan(
        self,
        goal: np.ndarray,
        goal_velocity: np.ndarray,
        gain: np.ndarray,
        routes: tuple[np.ndarray, np.ndarray],
        coverage_reachable: np.ndarray,
    ) -> np.ndarray:
        """The next goal moves [N, K, 3] in the target frame, in units of ``max_move``.

        ``goal`` [N, K, 3] m and ``goal_velocity`` [N, K, 3] m/s: where each goal is and how it moves; ``gain``
        [N, V] m^2: the unseen reachable area each viewpoint offers; ``routes``: flight distances along routes that
        keep the standoff [N, K, V] m and each goal's anchor [N, K] (:meth:`Viewpoints.routes_from`);
        ``coverage_reachable`` [N]: the team's reachable coverage (at ``coverage_goal`` its goals hold)."""
        flight, anchor = routes
        self.assignment.update(goal, gain, flight, velocity=goal_velocity)
        hold = coverage_reachable >= self.settings.coverage_goal  # the mission's coverage seen: hold
        return self.steer(goal, anchor, np.where(hold[:, None], -1, self.target))

    def steer(
        self, goal: np.ndarray, anchor: np.ndarray, target: np.ndarray, cruise: np.ndarray | None = None
    ) -> np.ndarray:
        """The goal moves [N, K, 3] (target frame, units of ``max_move``) along the routes from ``goal`` [N, K, 3]
        (joining the flight graph at ``anchor`` [N, K]) to viewpoints ``target`` [N, K] (-1: hold), as
        :class:`GreedyConfig` says (``cruise``, or each agent's own share of the top speed ``cruise`` [N, K];
        braking to stop there under ``max_accel`` unless it flies through)."""
        how, max_move = self.settings, self.max_move
        speed = how.cruise if cruise is None else cruise[..., None]
        heading = target >= 0
        waypoint = self.viewpoints.waypoints(goal, anchor, np.maximum(target, 0))
        offset = np.where(heading[..., None], waypoint - goal, 0.0)
        distance = np.linalg.norm(offset, axis=-1, keepdims=True)
        # a full step (at cruise speed) toward the waypoint, or the rest of the way; unless it flies through, no
        # faster than the goal can stop there
        step = np.minimum(max_move * speed, distance)
        if np.isfinite(self.max_accel) and how.pass_radius <= 0:
            step = np.minimum(step, np.sqrt(2.0 * self.max_accel * distance) * self.decision_seconds)
        return offset / np.maximum(distance, 1e-12) * step / max_move
