"""Classical inspectors on the decision level (``goal=learned``): the anchors a learned inspector is judged against.

:class:`GreedyInspector` is next-best-view planning: each agent flies to the reachable viewpoint
that would see the most unseen area per metre of travel, teammates' targets excluded.
:class:`RandomInspector` moves each goal in a uniformly random direction (uniform in any frame). Both act on an
:class:`~avist_ma.envs.inspector.InspectorEnv`: ``act(env, obs) -> [N, K, 3]`` actions in the env's units
(goal moves in units of ``max_move``, or with ``action=velocity_change`` velocity changes in units of ``max_move /
decision_seconds``).
"""

from __future__ import annotations

import numpy as np

from avist_ma.coverage.assignment import KEEP, REACH, ViewpointAssignment
from avist_ma.sim.rotations import clip_norm


class RandomInspector:
    """Uniform goal moves in [-1, 1]^3, seeded."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, env, obs) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, (env.n_envs, env.n_agents, 3))

    __call__ = act


class GreedyInspector:
    """Next-best-view over the env's candidate viewpoints (:class:`~avist_ma.coverage.viewpoints.Viewpoints`).

    Every decision each agent keeps its viewpoint while it still offers at least ``keep`` of the
    unseen area it offered when chosen (and is not reached); otherwise it takes the free viewpoint
    (no teammate's) with the most unseen reachable area per metre of flight from its goal (+ 1 m, so
    that near viewpoints do not win on distance alone). It flies toward the next waypoint of the
    route there (:meth:`~avist_ma.coverage.viewpoints.Viewpoints.waypoints`: the viewpoint itself
    where the straight line is clear or the env has ``routes`` off). ``env.inspector.greedy``
    (:class:`~avist_ma.envs.config.GreedyConfig`) says how: ranked per metre or per second (turns included),
    braking at each viewpoint or flying through, at what speed, and until what coverage.
    """

    def __init__(self, keep: float = KEEP) -> None:
        self.keep = keep
        self._env_id = None

    def _prepare(self, env) -> None:
        icfg = env.config.inspector
        reach = max(REACH * icfg.max_move, icfg.greedy.pass_radius)
        accel = icfg.max_accel if icfg.greedy.turn_cost else np.inf
        self.assignment = ViewpointAssignment(
            env.viewpoints.points,
            env.n_envs,
            env.n_agents,
            reach,
            self.keep,
            speed=icfg.max_move / icfg.decision_seconds,
            accel=accel,
        )
        self._env_id = id(env)

    def reset(self) -> None:
        if self._env_id is not None:
            self.assignment.reset()

    @property
    def target(self) -> np.ndarray:
        """Each agent's viewpoint [N, K] (-1: none)."""
        return self.assignment.target

    def act(self, env, obs) -> np.ndarray:
        if getattr(env, "base", None) is not None:
            raise ValueError(
                f"the greedy inspector's actions are whole actions; this env adds them to its "
                f"env.inspector.residual={env.config.inspector.residual!r} inspector's: fly it with residual=none"
            )
        return self.plan(env)

    def plan(self, env) -> np.ndarray:
        """The next action [N, K, 3] from the env's state (its goals, viewpoints and their routes as of its last
        observation)."""
        if self._env_id != id(env):
            self._prepare(env)
        icfg = env.config.inspector
        how = icfg.greedy  # how this planner plans (env.inspector.greedy)
        max_move = icfg.max_move
        goal = env.goal
        flight, anchor = env.viewpoint_routes  # [N, K, V] m along routes that keep the standoff, from the observation
        self.assignment.reset(np.flatnonzero(env.decision_count == 0))
        # the gain [N, V]: m^2 each viewpoint would add (with turn_cost, per second of flight and turn)
        self.assignment.update(goal, env.viewpoint_gain, flight, velocity=env.goal_velocity)
        heading = self.target >= 0
        heading &= (env.coverage.coverage_reachable() < how.coverage_goal)[:, None]  # the mission's coverage seen: hold
        waypoint = env.viewpoints.waypoints(goal, anchor, np.maximum(self.target, 0))
        offset = np.where(heading[..., None], waypoint - goal, 0.0)
        distance = np.linalg.norm(offset, axis=-1, keepdims=True)
        # a full step (at cruise speed) toward the waypoint, or the rest of the way; unless it flies through, no
        # faster than the goal can stop there
        step = np.minimum(max_move * how.cruise, distance)
        if np.isfinite(icfg.max_accel) and how.pass_radius <= 0:
            step = np.minimum(step, np.sqrt(2.0 * icfg.max_accel * distance) * icfg.decision_seconds)
        action = offset / np.maximum(distance, 1e-12) * step / max_move
        if icfg.action == "velocity_change":  # the env reads the change from the goal's last velocity
            action = clip_norm((action * max_move / icfg.decision_seconds - env.goal_velocity) / env.velocity_step, 1.0)
        if icfg.action_frame == "viewpoint":  # the env reads moves in each agent's frame
            action = np.einsum("nkji,nkj->nki", env.action_frame, action)
        return action

    __call__ = act
