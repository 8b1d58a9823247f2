"""The decision level of inspection (``task=inspect env.goal=learned``): each agent picks its next goal, a pilot
flies it.

Every ``decision_seconds`` each agent's action (3 values in [-1, 1]; with ``residual=greedy``, added to the greedy
planner's, :class:`~avist_ma.coverage.greedy.GreedyPlanner`) moves its goal by up to ``max_move`` m (or, with
``action=velocity_change``, changes its goal's velocity by up to ``max_move / decision_seconds``, or
``max_accel * decision_seconds`` where that is less), in its viewpoint frame: x toward the best candidate viewpoint
it observes (toward the nearest surface once no candidate has anything left to see), z as near the outward surface
normal as allowed. The frame depends on nothing the target's orientation changes, so a policy carries over to other
targets. The goal is kept outside the standoff (+ ``clearance``), within ``max_range`` of the target's bounding box
and ``max_lead`` of its craft and apart from its teammates' goals (:meth:`InspectorEnv.keep_apart`); its velocity
changes by at most ``max_accel`` per second, and its attitude points the camera at the nearest surface. With
``action=viewpoint`` the action is instead a score per observed candidate viewpoint, which chooses the route its goal
flies (:class:`~avist_ma.coverage.choice.ViewpointChoice`); with ``action=look``, a direction in the camera's field
of view or around it (``look_field``), where the agent asks to look next
(:class:`~avist_ma.coverage.choice.PointedChoice`). Over the decision the goal ramps from where it was to where it is
going and the camera turns from its old look direction to the new one (a steady velocity and turn the pilot can
follow) while the pilot (:mod:`avist_ma.pilots`) flies it at the control rate.

What an agent observes, all relative to itself (its action frame, the surface distance beyond the standoff, each
viewpoint's unseen share of its own view), so that nothing depends on the target's origin, axes or size: its
velocity, the nearest surface, its teammates, the team's coverage, the nearest patches with unseen reachable area
(:class:`~avist_ma.coverage.patches.UnseenPatches`), the candidate viewpoints that would see the most unseen area
per metre of flight from its goal along routes that keep the standoff
(:class:`~avist_ma.coverage.viewpoints.Viewpoints`) and, on a delta-v budget (``env.fuel``), the delta-v it has left
and the share of the episode still to fly.

:class:`InspectorEnv` has the batched core's interface (``reset``, ``step`` -> StepResult, ``observe``, ``state``,
arrays [N, K, ...]), so the PettingZoo, gymnasium and rsl-rl adapters serve it like any task. Its reward per
decision is a weighted sum of the decision-level terms of :mod:`avist_ma.envs.rewards` (weights under
``env.inspector.reward`` in ``configs/task/inspect.yaml``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from avist_ma.coverage.choice import PointedChoice, ViewpointChoice
from avist_ma.coverage.greedy import GreedyPlanner
from avist_ma.coverage.viewpoints import Viewpoints
from avist_ma.envs import observations
from avist_ma.envs.config import EnvConfig
from avist_ma.envs.core import BatchedEnv, StepResult
from avist_ma.envs.paths import look_rotation
from avist_ma.envs.rewards import DecisionInputs, WeightedReward
from avist_ma.pilots import make_pilot
from avist_ma.sim.rotations import clip_norm, turn_toward
from avist_ma.sim.thrusters import check_array

ROUTE_CAP = 200.0
"""Route lengths beyond this (or none: inf) enter the critic's state as this, m."""


@dataclass
class Flight:
    """What happened while the pilot flew one decision, [N, K]."""

    collided: np.ndarray
    """Agents that collided during the decision."""
    clearance: np.ndarray
    """Smallest clearance to the target or a teammate during the decision, m."""
    new_coverage: np.ndarray
    """Newly seen reachable area / reachable area, per env [N]."""
    own_coverage: np.ndarray
    """Reachable area each agent saw first / reachable area (summed over the agents: ``new_coverage``)."""
    delta_v: np.ndarray
    """Fuel-equivalent delta-v spent, m/s."""


class InspectorEnv:
    """N envs x K agents at the decision level over a :class:`BatchedEnv` flown by a pilot."""

    config: EnvConfig
    core: BatchedEnv
    """The thrust-level env the pilot flies."""
    decision_steps: int
    """Control steps per decision."""
    action_size: int
    """3: a goal move (units of ``max_move``) or goal-velocity change (units of :attr:`velocity_step`) in the
    action frame; with ``action=viewpoint``, a score for each of the ``viewpoints`` candidates observed; 2 with
    ``action=look``: a direction in the camera's field of view or around it (``env.inspector.look_field``)."""
    goal: np.ndarray
    """Each agent's goal at the end of the last decision [N, K, 3], m."""
    goal_velocity: np.ndarray
    """The goal's velocity over the last decision [N, K, 3], m/s."""
    look: np.ndarray
    """Where each goal points the camera [N, K, 3] (unit vectors in the target frame)."""
    action_frame: np.ndarray
    """Each agent's frame of its next goal move [N, K, 3, 3] (columns: its axes in the target frame), as of the
    last observation."""
    viewpoint_gain: np.ndarray
    """Unseen reachable area each candidate viewpoint offers [N, V], m^2, as of the last observation."""
    viewpoint_routes: tuple[np.ndarray, np.ndarray]
    """Flight distance from each goal to every viewpoint [N, K, V] m and each goal's anchor [N, K], as of the last
    observation."""
    base_action: np.ndarray
    """With ``residual=greedy``, the greedy planner's action for the coming decision [N, K, 3] (zeros without)."""

    def __init__(self, config: EnvConfig, n_envs: int = 1, seed: int | None = 0, cache_dir=None, pilot=None) -> None:
        if config.resolved_goal != "learned":
            raise ValueError(f"InspectorEnv is the decision level of goal=learned, got goal={config.resolved_goal!r}")
        icfg = config.inspector
        self.config = config
        self.core = BatchedEnv(
            replace(config, auto_reset=False, observe_goal_velocity=True), n_envs=n_envs, seed=seed, cache_dir=cache_dir
        )
        self.core.images_each_step = False  # one set of images a decision (fly asks for them), not one a step
        self.decision_steps = decision_steps(icfg.decision_seconds, self.core.world.control_dt)
        self.pilot = pilot if pilot is not None else make_pilot(icfg.pilot, feedforward=icfg.pilot_feedforward)
        self.n_envs, self.n_agents = self.core.n_envs, self.core.n_agents
        self.world, self.target, self.coverage = self.core.world, self.core.target, self.core.coverage
        self.active = self.core.active
        self.max_steps = self.core.max_steps // self.decision_steps
        """Decisions per episode."""
        self.episode_limit = np.full(self.n_envs, self.max_steps)
        self.decision_count = np.zeros(self.n_envs, dtype=np.int64)
        self.velocity_change = icfg.action == "velocity_change"
        """Actions change the goal's velocity (``env.inspector.action``), which the observation then holds."""
        self.choosing_viewpoints = icfg.action == "viewpoint"
        """Actions choose the viewpoint each goal flies the route to (``env.inspector.action``)."""
        self.pointing = icfg.action == "look"
        """Actions point the camera at where to look next (``env.inspector.action``)."""
        self.action_size = (
            2 if self.pointing else icfg.viewpoints + len(icfg.route_speeds) if self.choosing_viewpoints else 3
        )
        self.velocity_step = min(icfg.max_move / icfg.decision_seconds, icfg.max_accel * icfg.decision_seconds)
        """With ``action=velocity_change``, the goal-velocity change of a unit action, m/s: ``max_move /
        decision_seconds``, or the ``max_accel`` bound's ``max_accel * decision_seconds`` where that is smaller (the
        action's whole range then stays usable)."""
        self.layout = observations.decision_layout(config)
        """Named parts of one agent's observation."""
        self.reward_weights = config.resolved_decision_reward
        self.reward = WeightedReward(self.reward_weights, None, level="decision")
        reach = self.core.standoff + icfg.clearance + icfg.viewpoint_lift
        if not icfg.max_range > reach:
            raise ValueError(
                f"env.inspector.max_range={icfg.max_range!r} is invalid for target {self.core.target.name!r}: "
                f"its viewpoints lie standoff + clearance + viewpoint_lift = {reach:g} m off the surface"
            )
        self.keep_in = self.core.keep_in
        """The flight zone's box [2, 3] in the target frame, m (the core's): goals stay inside it, and with the
        safety filter on (``safety.keep_in``) the crafts too, whatever their pilot commands."""
        self.goal = self.core.goal_position.copy()
        self.goal_velocity = np.zeros_like(self.goal)
        self.look = self.core.goals.surface_direction(self.goal)
        faces = self._candidate_faces()
        self.viewpoints = self._candidate_viewpoints(faces)
        self.planner: GreedyPlanner | None = None
        """The greedy planner (``residual=greedy``, or made by the first :meth:`greedy_action`)."""
        self.residual = icfg.residual == "greedy"
        """The policy's action corrects the greedy planner's (``env.inspector.residual``)."""
        self.base_action = np.zeros((self.n_envs, self.n_agents, 3))
        self.choice = self._make_choice(faces)
        """With ``action=viewpoint`` or ``look``: who chooses, the candidates offered, the choices and their routes."""
        self.observe()  # the first decision's action frame: a step may come before any reset

    def _candidate_faces(self) -> np.ndarray:
        """The faces the ``candidate_viewpoints`` are lifted off, drawn area-weighted (seed 0)."""
        icfg, mesh = self.config.inspector, self.coverage.mesh
        return np.random.default_rng(0).choice(
            len(mesh.areas),
            size=icfg.candidate_viewpoints,
            p=mesh.areas / mesh.areas.sum(),
            replace=len(mesh.areas) < icfg.candidate_viewpoints,
        )

    def _candidate_viewpoints(self, faces: np.ndarray) -> Viewpoints:
        """Points off ``faces`` [V], each with its camera looking at the nearest surface."""
        icfg, mesh = self.config.inspector, self.coverage.mesh
        lift = self.core.standoff + icfg.clearance + icfg.viewpoint_lift
        points = self.project(mesh.centroids[faces] + mesh.normals[faces] * lift)
        cam_pos, cam_rot = self.config.coverage.camera.pose(points, self.core.goals.look_at_surface(points))
        return Viewpoints(self.coverage, points, cam_pos, cam_rot, field=self.core.field, clearance=self.core.standoff)

    def _make_choice(self, faces: np.ndarray) -> ViewpointChoice | None:
        """Who chooses the viewpoints the goals fly to: scores (``action=viewpoint``), the camera's pointing
        (``action=look``; each candidate looks at the centre of the face in ``faces`` it was lifted off), or none."""
        icfg, mesh = self.config.inspector, self.coverage.mesh
        if self.pointing:
            camera = self.config.images.seeing(self.config.coverage.camera)  # points as far as the images see
            rays = self.coverage.visibility.rays
            looks = mesh.centroids[faces]
            return PointedChoice(self._make_planner(), looks, rays, camera, self.n_envs, self.n_agents, icfg.look_field)
        if self.choosing_viewpoints:
            return ViewpointChoice(self._make_planner(), self.n_envs, self.n_agents, icfg.viewpoints, icfg.route_speeds)
        return None

    def _make_planner(self) -> GreedyPlanner:
        icfg = self.config.inspector
        return GreedyPlanner(
            self.viewpoints,
            self.n_envs,
            self.n_agents,
            icfg.greedy,
            icfg.max_move,
            icfg.decision_seconds,
            icfg.max_accel,
        )

    @property
    def observation_size(self) -> int:
        return sum(size for _, size in self.layout)

    @property
    def observation_slices(self) -> dict[str, slice]:
        """Where each named part lies in an observation vector."""
        return observations.layout_slices(self.layout)

    @property
    def goal_separation(self) -> np.ndarray:
        """Least distance between two agents' goals [N, K, K], m: their bounding spheres (this episode's team), the
        safety filter's margin and ``clearance`` (:meth:`keep_apart`)."""
        radius = self.world.circumradius
        return radius[:, :, None] + radius[:, None] + self.config.safety.margin + self.config.inspector.clearance

    @property
    def step_seconds(self) -> float:
        """Simulated time per :meth:`step` (one decision), s."""
        return self.config.inspector.decision_seconds

    # what evaluation and scenarios read of the env under the decision level
    status = property(lambda self: self.core.status, doc="Every agent's clearance after the last control step.")
    goals = property(lambda self: self.core.goals, doc="The core's goal planner (its goals are this level's).")
    goal_position = property(lambda self: self.core.goal_position)
    goal_rotation = property(lambda self: self.core.goal_rotation)
    fuel_budget = property(lambda self: self.core.fuel_budget, doc="Each craft's delta-v budget, [N, K] m/s.")
    fuel_remaining = property(lambda self: self.core.fuel_remaining, doc="What is left of it, [N, K] m/s.")
    dry = property(lambda self: self.core.dry, doc="Crafts down to their braking reserve, [N, K] bool.")
    images = property(lambda self: self.core.images, doc="The latest camera images (None: ``env.images`` off).")

    @property
    def curriculum(self) -> float:
        return self.core.curriculum

    def set_curriculum(self, scale: float) -> None:
        """The core's curriculum (spawn attitudes and motion; the goals are the decision level's own)."""
        self.core.set_curriculum(scale)

    # ------------------------------------------------------------------ episodes
    def reseed(self, seed) -> None:
        self.core.reseed(seed)

    def reset(self, env_ids=None) -> np.ndarray:
        ids = np.arange(self.n_envs) if env_ids is None else np.asarray(env_ids, dtype=np.int64).reshape(-1)
        self.core.reset(ids)
        self.goal[ids] = self.core.goal_position[ids]
        self.goal_velocity[ids] = 0.0
        self.look[ids] = self.core.goals.surface_direction(self.goal[ids])
        self.decision_count[ids] = 0
        self.episode_limit[ids] = self.max_steps
        if self.choice is not None:
            self.choice.reset(ids)
        if hasattr(self.pilot, "reset"):
            self.pilot.reset()
        return self.observe()

    def stagger_episodes(self, rng: np.random.Generator) -> None:
        """Truncate each env's current episode at a random decision (a learner's batch then holds every phase)."""
        self.episode_limit = np.maximum(self.decision_count + 1, rng.integers(1, self.max_steps + 1, self.n_envs))

    # ------------------------------------------------------------------ step
    def step(self, action: np.ndarray) -> StepResult:
        """One decision for every agent: actions [N, K, 3] in [-1, 1] (clipped), then ``decision_steps`` pilot
        steps."""
        move = self.goal_move(self.shape_action(action))
        chosen_unseen = self.chosen_unseen()  # as the choice saw it, before the flight sees any of it
        end = self.next_goal(move)
        flight = self.fly(end)
        components = self.reward(
            DecisionInputs(
                new_coverage=flight.new_coverage,
                own_coverage=flight.own_coverage,
                chosen_unseen=chosen_unseen,
                delta_v=flight.delta_v,
                clearance=flight.clearance,
                safety_margin=self.config.safety_margin,
                collided=flight.collided,
            )
        )
        reward = sum(components.values()) * self.active  # frozen agents earn nothing
        return self._finish(reward, components, flight.collided, end)

    def chosen_unseen(self) -> np.ndarray:
        """Each agent that chose a viewpoint this decision: the unseen reachable area in that viewpoint's view as of
        the last :meth:`observe` / reachable area, [N, K] (0 for the others, and without action viewpoint or look)."""
        if self.choice is None:
            return np.zeros((self.n_envs, self.n_agents))
        target = self.choice.target
        gain = np.take_along_axis(self.viewpoint_gain, np.maximum(target, 0), axis=1)
        return np.where(self.choice.choosing & (target >= 0), gain, 0.0) / max(self.viewpoints.reachable_area, 1e-12)

    def shape_action(self, action: np.ndarray) -> np.ndarray:
        """The policy's actions [N, K, 3] checked, bounded by ``env.action_clip``, added to the base planner's (with
        ``residual=greedy``) and clipped to [-1, 1]; with ``action=viewpoint``, scores [N, K, C] that choose the
        viewpoints the goals fly to (:class:`~avist_ma.coverage.choice.ViewpointChoice`), turned into the move
        there."""
        raw = check_array("action", action, (self.n_envs, self.n_agents, self.action_size))
        if self.pointing:  # where the cameras point picks the viewpoints; the goal flies the route to each
            cam_pos, cam_rot = self.config.coverage.camera.world_pose(self.world.position, self.world.quaternion)
            self.choice.choose(self.choice.point(np.clip(raw, -1.0, 1.0), cam_pos, cam_rot), self.viewpoint_gain)
            return np.clip(self.action_from_move(self.choice.move(self.goal, self.viewpoint_routes[1])), -1, 1)
        if self.choice is not None:  # the scores choose where due; the goal flies the route to each choice
            self.choice.choose(raw, self.viewpoint_gain)
            return np.clip(self.action_from_move(self.choice.move(self.goal, self.viewpoint_routes[1])), -1, 1)
        raw = np.clip(raw, -self.config.action_clip, self.config.action_clip)
        if self.residual:
            raw = self.base_action + self.config.inspector.residual_scale * raw
        return np.clip(raw, -1.0, 1.0)

    def goal_move(self, action: np.ndarray) -> np.ndarray:
        """What actions in [-1, 1] ask of each goal [N, K, 3]: its move over the decision in the target frame, m
        (at most ``max_move``; with ``action=velocity_change`` or a finite ``max_accel``, through the goal's
        velocity)."""
        icfg, active = self.config.inspector, self.active[..., None]
        move = np.einsum("nkij,nkj->nki", self.action_frame, action * icfg.max_move)
        move = clip_norm(move, icfg.max_move) * active  # at most max_move in any direction
        if self.velocity_change:  # the action changes the goal's velocity (by up to velocity_step); no action coasts
            change = move / icfg.max_move * self.velocity_step
            velocity = clip_norm(self.goal_velocity + change, icfg.max_move / icfg.decision_seconds)
            return velocity * icfg.decision_seconds * active
        if np.isfinite(icfg.max_accel):  # the goal's velocity turns toward the asked move at a bounded rate
            change = clip_norm(
                move / icfg.decision_seconds - self.goal_velocity, icfg.max_accel * icfg.decision_seconds
            )
            return (self.goal_velocity + change) * icfg.decision_seconds * active
        return move

    def next_goal(self, move: np.ndarray) -> np.ndarray:
        """Where each goal ends the decision [N, K, 3]: moved, kept in the flight zone and clear of the standoff,
        within ``max_lead`` of its craft and apart from its teammates' goals."""
        icfg = self.config.inspector
        end = self.project(self.goal + move)
        if np.isfinite(icfg.max_lead):  # pulled back toward where the craft coasts to by the decision's end, kept clear
            coast = self.world.position + self.world.linear_velocity * icfg.decision_seconds
            lead = clip_norm(end - coast, icfg.max_lead)
            end = np.where(self.active[..., None], self.project(coast + lead), end)
        return self.keep_apart(end)

    def fly(self, end: np.ndarray) -> Flight:
        """The pilot flies every goal from where it is to ``end`` [N, K, 3] over ``decision_steps`` control steps, the
        camera turning toward the nearest surface of ``end``; the goal state then moves on to ``end``."""
        core, seconds, steps = self.core, self.config.inspector.decision_seconds, self.decision_steps
        start = self.goal
        look_from, toward = self.look, core.goals.surface_direction(end)
        turn = np.arccos(np.clip(np.sum(look_from * toward, axis=-1, keepdims=True), -1.0, 1.0))
        turn = np.minimum(turn, np.radians(self.config.inspector.max_slew) * seconds)  # the camera's slew bound
        self.look = turn_toward(look_from, toward, turn)
        velocity = (end - start) / seconds
        coverage_before, fuel_before = core.coverage.coverage_reachable(), self.world.fuel_delta_v.copy()
        first_seen_before = core.coverage.agent_reachable_area.copy()
        collided = np.zeros((self.n_envs, self.n_agents), dtype=bool)
        clearance = np.full((self.n_envs, self.n_agents), np.inf)
        for s in range(1, steps + 1):
            ramp = end if s == steps else self.project(start + (end - start) * (s / steps))
            look = core.goals.look_along(turn_toward(look_from, self.look, turn * (s / steps)))
            core.set_goals(ramp, look, velocity)
            core.images_next_step = s == steps and core.images is not None  # one set a decision, at its end
            res = core.step(self.pilot(core, core.observe()))
            collided |= res.terminated
            clearance = np.minimum(clearance, np.minimum(core.status.target_distance, core.status.agent_distance))
        self.goal, self.goal_velocity = end, velocity  # the standoff's push-out stops what it takes off the move
        self.decision_count += 1
        return Flight(
            collided=collided,
            clearance=clearance,
            new_coverage=core.coverage.coverage_reachable() - coverage_before,
            own_coverage=(core.coverage.agent_reachable_area - first_seen_before) / core.coverage.reachable_area,
            delta_v=self.world.fuel_delta_v - fuel_before,
        )

    def _finish(self, reward, components, collided, end) -> StepResult:
        """The decision's result: truncation, info, the next observation (and the reset of finished envs)."""
        core = self.core
        truncated = np.repeat((self.decision_count >= self.episode_limit)[:, None], self.n_agents, axis=1)
        info = {
            "reward_terms": components,
            "collided": collided,
            "active": self.active.copy(),
            "goal_distance": np.linalg.norm(self.world.position - end, axis=-1),
            "coverage": core.coverage.coverage(),
            "coverage_reachable": core.coverage.coverage_reachable(),
            "fuel_remaining": core.fuel_remaining,
            "dry": core.dry,
            "reset_envs": np.zeros(self.n_envs, dtype=bool),
        }
        observation = self.observe()
        if self.config.auto_reset:
            info["final_observation"] = observation.copy()
            done = truncated[:, 0] | (~self.active).all(axis=1)
            if done.any():
                info["reset_envs"] = done
                observation = self.reset(np.flatnonzero(done))
        return StepResult(observation, reward.astype(np.float32), collided, truncated, info)

    # ------------------------------------------------------------------ the greedy planner
    def greedy_action(self) -> np.ndarray:
        """The greedy planner's action [N, K, 3] for the coming decision, in this env's action units (as of the
        last observation; envs at their first decision start its assignments afresh)."""
        if self.choice is not None:
            raise ValueError(
                "the greedy planner's actions are goal moves; this env's actions choose viewpoints "
                f"(env.inspector.action={self.config.inspector.action}): fly it with action=velocity_change or move"
            )
        if self.planner is None:
            self.planner = self._make_planner()
        self.planner.reset(np.flatnonzero(self.decision_count == 0))
        move = self.planner.plan(
            self.goal,
            self.goal_velocity,
            self.viewpoint_gain,
            self.viewpoint_routes,
            self.coverage.coverage_reachable(),
        )
        return self.action_from_move(move)

    def action_from_move(self, move: np.ndarray) -> np.ndarray:
        """The action [N, K, 3] that asks for goal moves ``move`` [N, K, 3] (target frame, units of ``max_move``):
        with ``action=velocity_change`` the change from the goal's last velocity, in the action frame."""
        icfg = self.config.inspector
        if self.velocity_change:
            move = clip_norm(
                (move * icfg.max_move / icfg.decision_seconds - self.goal_velocity) / self.velocity_step, 1.0
            )
        return np.einsum("nkji,nkj->nki", self.action_frame, move)

    def keep_apart(self, goals: np.ndarray, iterations: int = 3) -> np.ndarray:
        """Active agents' goals [N, K, 3] pushed apart to at least :attr:`goal_separation` between each pair (each
        moves half the shortfall, then back into the flight zone; ``iterations`` rounds). Two crafts sent to goals
        closer than the safety filter's margin never settle: the filter brakes one, its pilot pulls it back, and
        the pair spends fuel on that every second."""
        k, separation = np.arange(self.n_agents), self.goal_separation
        for _ in range(iterations):
            offset = goals[:, :, None] - goals[:, None]  # [N, K, K, 3]: from goal j to goal i
            dist = np.linalg.norm(offset, axis=-1)
            short = np.maximum(separation - dist, 0.0)
            short[:, k, k] = 0.0
            if not short.any():
                break
            side = np.sign(k[:, None] - k[None, :])[None, :, :, None] * np.array([1.0, 0.0, 0.0])  # goals that coincide
            away = np.where(dist[..., None] > 1e-9, offset / np.maximum(dist[..., None], 1e-9), side)
            push = 0.5 * np.einsum("nij,nijd->nid", short, away) * self.active[..., None]
            goals = np.where(self.active[..., None], self.project(goals + push), goals)
        return goals

    def project(self, points: np.ndarray) -> np.ndarray:
        """``points`` [..., 3] in the flight zone: within ``max_range`` of the target's bounding box (clamped onto
        it), then moved out along the distance field's gradient to at least standoff + clearance (which stays
        inside the zone: ``max_range`` is checked to exceed standoff + clearance at construction)."""
        return self.core.field.push_out(
            np.clip(points, *self.keep_in), self.core.standoff + self.config.inspector.clearance, slack=1e-3
        )

    # ------------------------------------------------------------------ observation
    def observe(self) -> np.ndarray:
        """Every agent's observation [N, K, D] float32 in the order of :attr:`layout` (with ``residual=greedy``,
        the greedy planner's action for this decision is computed here)."""
        core, w, icfg = self.core, self.world, self.config.inspector
        n, k = self.n_envs, self.n_agents
        self.viewpoint_gain = self.viewpoints.gain(self.coverage.seen)
        self.viewpoint_routes = self.viewpoints.routes_from(self.goal)
        if not icfg.map_features:  # a camera inspector: its action frame follows its camera
            _, camera = self.config.coverage.camera.world_pose(w.position, w.quaternion)
            self.action_frame = frame = viewpoint_frame(camera[..., :, 0], core.clearance.surface_normal)
        elif self.choosing_viewpoints:  # the candidates leave out what teammates fly to
            offered = self.choice.offer(self.goal, self.viewpoint_gain, self.viewpoint_routes, self.active)
            best = self.viewpoints.describe(self.goal, offered, self.viewpoint_gain, self.viewpoint_routes)
        else:
            best = self.viewpoints.best(self.goal, self.viewpoint_gain, icfg.viewpoints, routes=self.viewpoint_routes)
        if icfg.map_features:
            self.action_frame = frame = viewpoint_frame(best[..., :3], core.clearance.surface_normal)
        parts = [np.einsum("nkji,nkj->nki", frame, w.linear_velocity)]
        parts += [np.einsum("nkji,nkj->nki", frame, self.goal_velocity)] * self.velocity_change
        beyond = core.clearance.surface_distance - core.standoff
        parts += [beyond[..., None], np.einsum("nkji,nkj->nki", frame, -core.clearance.surface_normal)]
        mates = observations.nearest_teammates(w.position, w.linear_velocity, frame, self.active, self.config.neighbors)
        gap = np.linalg.norm(mates[..., :3], axis=-1, keepdims=True)  # far teammates at teammate_range
        mates[..., :3] *= np.minimum(1.0, icfg.teammate_range / np.maximum(gap, 1e-12))
        parts += [mates.reshape(n, k, -1), np.repeat(core.coverage.coverage_reachable()[:, None, None], k, axis=1)]
        if icfg.map_features:
            parts.append(self._map_part(frame, best))
        else:  # the camera's boresight and up in the action frame; the map for the critic alone
            parts += [np.einsum("nkji,nkj->nki", frame, camera[..., :, a]) for a in (0, 2)]
            if icfg.critic_map:
                routes = self.viewpoint_routes
                best = self.viewpoints.best(self.goal, self.viewpoint_gain, icfg.viewpoints, routes=routes)
                self.critic_map = self._map_part(frame, best)
        if self.config.fuel.limited:
            parts.append(core.fuel_observation())
        if self.pointing:  # who points this decision
            self.choice.offer(self.goal, self.viewpoint_gain, self.viewpoint_routes, self.active)
        if self.choice is not None:
            parts.append(self.choice.choosing[..., None].astype(float))
        if self.residual:  # what the greedy planner would do this decision (its assignment update is idempotent)
            self.base_action = self.greedy_action()
            parts.append(self.base_action)
        obs = np.concatenate(parts, axis=-1, dtype=np.float32)
        return obs if self.active.all() else np.where(self.active[..., None], obs, np.float32(0.0))

    def _map_part(self, frame: np.ndarray, viewpoints: np.ndarray) -> np.ndarray:
        """The map's part of an observation [N, K, 5 * (patches + C)]: each agent's nearest unseen patches, then
        ``viewpoints`` [N, K, 5 * C] (:meth:`Viewpoints.describe`'s rows), vectors in ``frame`` [N, K, 3, 3]."""
        n, k = self.n_envs, self.n_agents
        rows = viewpoints.reshape(n, k, -1, 5).copy()
        rows[..., :3] = np.einsum("nkji,nkmj->nkmi", frame, rows[..., :3])
        patches = self.core.patches.nearest_open(self.world.position, frame, self.config.inspector.patches)
        return np.concatenate([patches, rows.reshape(n, k, -1)], axis=-1)

    def state(self, observation: np.ndarray | None = None) -> np.ndarray:
        """Global state for a centralized critic: every agent's observation, every agent's position in the target
        frame (which the observations leave out) and the team coverage, [N, K * (D + 3) + 1]; with
        ``critic_choice`` then each agent's held viewpoint as :meth:`Viewpoints.describe` gives it from its goal
        (next waypoint's direction, route length, unseen share; zeros where none is held), [N, K * 5] more; with
        ``critic_map`` then each agent's map as of the last :meth:`observe` (:meth:`_map_part`), [N, K * 5 * (patches +
        viewpoints)] more."""
        obs = (self.observe() if observation is None else observation).reshape(self.n_envs, -1)
        parts = [obs, self.world.position.reshape(self.n_envs, -1), self.coverage.coverage_reachable()[:, None]]
        if self.config.inspector.critic_choice:  # the gain and routes of the last observe(), as the choice saw them
            held = self.viewpoints.describe(
                self.goal, self.choice.target[..., None], self.viewpoint_gain, self.viewpoint_routes
            ).reshape(self.n_envs, self.n_agents, 5)
            held[..., 3] = np.minimum(held[..., 3], ROUTE_CAP)  # a pointed viewpoint may have no route (inf)
            parts.append(held.reshape(self.n_envs, -1))
        if self.config.inspector.critic_map:
            parts.append(self.critic_map.reshape(self.n_envs, -1))
        return np.concatenate(parts, axis=1, dtype=np.float32)

    def close(self) -> None:
        self.core.close()


def viewpoint_frame(toward_best: np.ndarray, surface_normal: np.ndarray) -> np.ndarray:
    """Each agent's action frame [N, K, 3, 3] (columns: its axes in the target frame): x toward the best
    viewpoint's next waypoint ``toward_best`` [N, K, 3], z near the outward normal ``surface_normal`` [N, K, 3] (the
    target's z where the field gives none, as for a frozen agent). With nothing left to see (``toward_best`` zero),
    x points at the nearest surface, so that "keep going" holds the craft at the standoff instead of flying it
    away."""
    up = np.where((np.abs(surface_normal).sum(-1) > 0)[..., None], surface_normal, np.array([0.0, 0.0, 1.0]))
    toward = np.where((np.abs(toward_best).sum(-1) > 0)[..., None], toward_best, -up)
    return look_rotation(toward, up)


def decision_steps(decision_seconds: float, control_dt: float) -> int:
    """Control steps per decision; a clear error unless ``decision_seconds`` is a whole number of them."""
    steps = decision_seconds / control_dt
    if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
        raise ValueError(
            f"env.inspector.decision_seconds={decision_seconds!r} is invalid; expected a whole number "
            f"of control steps ({control_dt:g} s each)"
        )
    return int(round(steps))
