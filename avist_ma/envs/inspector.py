"""The decision level of inspection (``task=inspect env.goal=learned``): each agent picks its next goal, a pilot flies
it.

Every ``decision_seconds`` each agent's action (3 values in [-1, 1]; with ``residual=greedy``, added to the greedy
inspector's, :class:`~avist_ma.agents.inspectors.GreedyInspector`) moves its goal by up to
``max_move`` m (or, with ``action=velocity_change``, changes its goal's velocity by up to
``max_move / decision_seconds``, or ``max_accel * decision_seconds`` where that is less), in its
viewpoint frame (``action_frame=viewpoint``: x toward the best candidate
viewpoint it observes, or its assigned one with ``frame_viewpoint=assigned``, or toward the nearest
surface once no candidate has anything left to see; z as near the outward surface normal as allowed;
the frame depends on nothing the target's orientation changes, so a policy carries over to other
targets) or in the target's axes (``action_frame=target``). The goal is kept outside the standoff
(+ ``clearance``), within ``max_range`` of the target's bounding box and ``max_lead`` of its craft
(off by default) and apart from its teammates' goals (:meth:`InspectorEnv.keep_apart`), its velocity
changes by at most ``max_accel`` per second (off by default), and its attitude points the camera at the
nearest surface. Over the decision the goal ramps from where it was to where it is going and the camera
turns from its old look direction to the new one (a steady velocity and turn the pilot can follow) while
the pilot, the classical controller or a thrust-level PPO policy, flies it at the control rate.

What an agent observes of the unseen surface: the nearest patches with unseen reachable area
(:class:`~avist_ma.coverage.patches.UnseenPatches`) and the candidate viewpoints that would see
the most unseen area per metre of flight from its goal, along routes that keep the standoff
(:class:`~avist_ma.coverage.viewpoints.Viewpoints`). With ``observation=relative`` (the default)
everything it sees is relative to itself (its action frame, distances beyond the standoff and capped
at ``distance_cap``, shares of each viewpoint's own view), so nothing depends on the target's origin,
axes or size.

:class:`InspectorEnv` has the batched core's interface (``reset``, ``step`` -> StepResult,
``observe``, ``state``, arrays [N, K, ...]), so the PettingZoo, gymnasium and rsl-rl adapters serve
it like any task. Its reward per decision is a weighted sum of the terms in ``DECISION_TERMS``
(weights under ``env.inspector.reward`` in ``configs/task/inspect.yaml``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from avist_ma.coverage.assignment import REACH, ViewpointAssignment
from avist_ma.coverage.viewpoints import Viewpoints
from avist_ma.envs import terms
from avist_ma.envs.commands import look_rotation
from avist_ma.envs.config import EnvConfig, task_defaults
from avist_ma.envs.core import BatchedEnv, StepResult
from avist_ma.envs.rewards import proximity_penalty
from avist_ma.sim.rotations import clip_norm, turn_toward
from avist_ma.sim.thrusters import check_array

PILOT_DIR = Path(__file__).resolve().parents[1] / "pilots"
"""The pilots shipped inside the package."""


@dataclass
class DecisionOutcome:
    """What happened over one decision, [N, K] unless noted."""

    new_coverage: np.ndarray
    """Newly seen reachable area / reachable area, per env [N] (the team's)."""
    delta_v: np.ndarray
    """Fuel-equivalent delta-v spent, m/s."""
    clearance: np.ndarray
    """Smallest clearance to the target or a teammate, m."""
    safety_margin: float
    collided: np.ndarray
    goal_delta_v: np.ndarray
    """How much the goal's velocity changed over the decision, m/s (the push-outs at the standoff and the keep-in
    zone's edge included: what the pilot is asked to fly)."""
    action: np.ndarray
    """The policy's action before the clip to [-1, 1] (within +- ``env.action_clip``) [N, K, 3]."""


DECISION_TERMS = {
    "coverage": lambda o: np.broadcast_to(o.new_coverage[:, None], o.collided.shape).copy(),
    "delta_v": lambda o: o.delta_v,
    "goal_delta_v": lambda o: o.goal_delta_v,
    "proximity": lambda o: proximity_penalty(o.clearance, o.safety_margin),
    "collision": lambda o: o.collided.astype(float),
    "action": lambda o: np.linalg.norm(np.clip(o.action, -1.0, 1.0), axis=-1),
    "raw_action": lambda o: np.sum((o.action - np.clip(o.action, -1.0, 1.0)) ** 2, axis=-1),
}
"""Decision-level reward terms by name: the team's new reachable coverage, delta-v, the goal's velocity change (the
delta-v the pilot will spend follows it over the next seconds; this prices it at the decision that asks it),
closeness inside the margin, collisions, the clipped action's size (a goal-velocity change under
``action=velocity_change``, whose fuel grows with its size; not squared, which would price many small changes below
one large one, where a pilot chasing a goal that turns a little every decision spends more than one that turns once)
and the raw action's squared excess beyond [-1, 1] (the clip hides from the other terms whatever a policy asks past
it, so without this a policy's mean can drift out of the box at no cost)."""


class InspectorEnv:
    """N envs x K agents at the decision level over a :class:`BatchedEnv` flown by a pilot."""

    def __init__(self, config: EnvConfig, n_envs: int = 1, seed: int | None = 0, cache_dir=None, pilot=None) -> None:
        if config.resolved_goal != "learned":
            raise ValueError(f"InspectorEnv is the decision level of goal=learned, got goal={config.resolved_goal!r}")
        icfg = config.inspector
        self.config = config
        self.core = BatchedEnv(
            replace(config, auto_reset=False, observe_goal_velocity=True), n_envs=n_envs, seed=seed, cache_dir=cache_dir
        )
        dt = self.core.world.control_dt
        steps = icfg.decision_seconds / dt
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ValueError(
                f"env.inspector.decision_seconds={icfg.decision_seconds!r} is invalid; expected a whole number "
                f"of control steps ({dt:g} s each)"
            )
        self.decision_steps = int(round(steps))
        self.pilot = pilot if pilot is not None else make_pilot(icfg.pilot, feedforward=icfg.pilot_feedforward)
        self.n_envs, self.n_agents = self.core.n_envs, self.core.n_agents
        self.world, self.target, self.coverage, self.active = (
            self.core.world,
            self.core.target,
            self.core.coverage,
            self.core.active,
        )
        self.max_steps = self.core.max_steps // self.decision_steps
        """Decisions per episode."""
        self.episode_limit = np.full(self.n_envs, self.max_steps)
        self.decision_count = np.zeros(self.n_envs, dtype=np.int64)
        self.action_size = 3
        """A goal move (units of ``max_move``) or goal-velocity change (units of :attr:`velocity_step`) in the action
        frame (:attr:`action_frame` or the target's axes)."""
        self.relative = icfg.observation == "relative"
        """Observations relative to each agent (``env.inspector.observation``)."""
        self.velocity_change = icfg.action == "velocity_change"
        """Actions change the goal's velocity (``env.inspector.action``), which the observation then holds."""
        self.velocity_step = min(icfg.max_move / icfg.decision_seconds, icfg.max_accel * icfg.decision_seconds)
        """With ``action=velocity_change``, the goal-velocity change of a unit action, m/s: ``max_move /
        decision_seconds``, or the ``max_accel`` bound's ``max_accel * decision_seconds`` where that is smaller (the
        action's whole range then stays usable)."""
        self.layout = (
            [("position", 3)] * (not self.relative)
            + [("velocity", 3)]
            + [("goal_velocity", 3)] * self.velocity_change
            + [
                ("surface_distance", 1),
                ("surface_direction", 3),
                ("teammates", 7 * config.neighbors),
                ("coverage", 1),
                ("unseen_patches", 5 * icfg.patches),
                ("viewpoints", 5 * icfg.viewpoints),
            ]
            + [("base_action", 3)] * (icfg.residual != "none")
        )
        """Named parts of one agent's observation (``env.inspector.observation`` says in which frame and units)."""
        self.base = None
        """The classical inspector a residual policy's action is added to (``env.inspector.residual``), or None."""
        if icfg.residual == "greedy":
            from avist_ma.agents.inspectors import GreedyInspector  # it imports nothing of envs

            self.base = GreedyInspector()
        self.base_action = np.zeros((self.n_envs, self.n_agents, 3))
        """The base inspector's action for the coming decision [N, K, 3] (zeros without one; as of the last
        observation)."""
        weights = {**task_defaults("inspect").get("inspector", {}).get("reward", {}), **(icfg.reward or {})}
        unknown = sorted(set(weights) - set(DECISION_TERMS))
        if unknown:
            raise ValueError(f"env.inspector.reward: unknown term(s) {unknown}; known: {list(DECISION_TERMS)}")
        self.reward_weights = weights
        reach = self.core.standoff + icfg.clearance + icfg.viewpoint_lift
        if not icfg.max_range > reach:
            raise ValueError(
                f"env.inspector.max_range={icfg.max_range!r} is invalid for target {self.core.target.name!r}: "
                f"its viewpoints lie standoff + clearance + viewpoint_lift = {reach:g} m off the surface"
            )
        bounds = self.core.target.mesh.bounds
        self.keep_in = (bounds[0] - icfg.max_range, bounds[1] + icfg.max_range)
        """The flight zone's box [2, 3] in the target frame, m: goals stay inside it, and with the safety filter on
        (``safety.keep_in``) the crafts too, whatever their pilot commands."""
        self.core.keep_in = self.keep_in
        self.goal = self.core.goal_position.copy()
        """Each agent's goal at the end of the last decision [N, K, 3], m."""
        self.goal_velocity = np.zeros_like(self.goal)
        """The goal's velocity over the last decision [N, K, 3], m/s."""
        self.look = self.core.goals.surface_direction(self.goal)
        """Where each goal points the camera [N, K, 3] (unit vectors in the target frame)."""
        self.viewpoints = self._candidate_viewpoints()
        self.assignment = (
            ViewpointAssignment(self.viewpoints.points, self.n_envs, self.n_agents, REACH * icfg.max_move)
            if icfg.frame_viewpoint == "assigned"
            else None
        )
        """Each agent's assigned viewpoint with ``frame_viewpoint=assigned`` (None with ``best``)."""
        self.observe()  # the first decision's action frame: a step may come before any reset

    def _candidate_viewpoints(self) -> Viewpoints:
        """``candidate_viewpoints`` points off faces drawn area-weighted (seed 0), each with its camera looking at the
        nearest surface."""
        icfg, mesh = self.config.inspector, self.coverage.mesh
        faces = np.random.default_rng(0).choice(
            len(mesh.areas),
            size=icfg.candidate_viewpoints,
            p=mesh.areas / mesh.areas.sum(),
            replace=len(mesh.areas) < icfg.candidate_viewpoints,
        )
        lift = self.core.standoff + icfg.clearance + icfg.viewpoint_lift
        points = self.project(mesh.centroids[faces] + mesh.normals[faces] * lift)
        cam_pos, cam_rot = self.config.coverage.camera.pose(points, self.core.goals.look_at_surface(points))
        return Viewpoints(
            self.coverage,
            points,
            cam_pos,
            cam_rot,
            field=self.core.field if icfg.routes else None,
            clearance=self.core.standoff,
        )

    @property
    def observation_size(self) -> int:
        return sum(size for _, size in self.layout)

    @property
    def observation_slices(self) -> dict[str, slice]:
        """Where each named part lies in an observation vector."""
        return terms.layout_slices(self.layout)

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
        if self.assignment is not None:
            self.assignment.reset(ids)
        if hasattr(self.pilot, "reset"):
            self.pilot.reset()
        return self.observe()

    def stagger_episodes(self, rng: np.random.Generator) -> None:
        """Truncate each env's current episode at a random decision (a learner's batch then holds every phase)."""
        self.episode_limit = np.maximum(self.decision_count + 1, rng.integers(1, self.max_steps + 1, self.n_envs))

    # ------------------------------------------------------------------ step
    def step(self, action: np.ndarray) -> StepResult:
        """One decision for every agent: actions [N, K, 3] in [-1, 1] (clipped), then ``decision_steps`` pilot steps."""
        core, icfg = self.core, self.config.inspector
        raw = check_array("action", action, (self.n_envs, self.n_agents, 3))
        raw = np.clip(
            raw, -self.config.action_clip, self.config.action_clip
        )  # a huge action costs a bounded raw_action
        if self.base is not None:  # residual learning: the policy's action corrects the base inspector's
            raw = self.base_action + icfg.residual_scale * raw
        action = np.clip(raw, -1.0, 1.0)
        move = action * icfg.max_move
        if icfg.action_frame == "viewpoint":
            move = np.einsum("nkij,nkj->nki", self.action_frame, move)
        move = clip_norm(move, icfg.max_move) * self.active[..., None]  # at most max_move in any direction
        if self.velocity_change:  # the action changes the goal's velocity (by up to velocity_step); no action coasts
            change = move / icfg.max_move * self.velocity_step
            velocity = clip_norm(self.goal_velocity + change, icfg.max_move / icfg.decision_seconds)
            move = velocity * icfg.decision_seconds * self.active[..., None]
        elif np.isfinite(icfg.max_accel):  # the goal's velocity turns toward the asked move at a bounded rate
            change = clip_norm(
                move / icfg.decision_seconds - self.goal_velocity, icfg.max_accel * icfg.decision_seconds
            )
            move = (self.goal_velocity + change) * icfg.decision_seconds * self.active[..., None]
        start, end = self.goal, self.project(self.goal + move)
        if np.isfinite(icfg.max_lead):  # pulled back toward where the craft coasts to by the decision's end, kept clear
            coast = self.world.position + self.world.linear_velocity * icfg.decision_seconds
            lead = clip_norm(end - coast, icfg.max_lead)
            end = np.where(self.active[..., None], self.project(coast + lead), end)
        end = self.keep_apart(end)
        look_from, self.look = self.look, core.goals.surface_direction(end)
        turn = np.arccos(np.clip(np.sum(look_from * self.look, axis=-1, keepdims=True), -1.0, 1.0))
        velocity = (end - start) / icfg.decision_seconds
        coverage_before, fuel_before = core.coverage.coverage_reachable(), self.world.fuel_delta_v.copy()
        collided = np.zeros((self.n_envs, self.n_agents), dtype=bool)
        clearance = np.full((self.n_envs, self.n_agents), np.inf)
        for s in range(1, self.decision_steps + 1):
            ramp = end if s == self.decision_steps else self.project(start + (end - start) * (s / self.decision_steps))
            look = core.goals.look_along(turn_toward(look_from, self.look, turn * (s / self.decision_steps)))
            core.set_goals(ramp, look, velocity)
            res = core.step(self.pilot(core, core.observe()))
            collided |= res.terminated
            clearance = np.minimum(clearance, np.minimum(core.status.target_distance, core.status.agent_distance))
        goal_delta_v = np.linalg.norm(velocity - self.goal_velocity, axis=-1) * self.active
        self.goal, self.goal_velocity = end, velocity  # the standoff's push-out stops what it takes off the move
        self.decision_count += 1
        outcome = DecisionOutcome(
            new_coverage=core.coverage.coverage_reachable() - coverage_before,
            delta_v=self.world.fuel_delta_v - fuel_before,
            clearance=clearance,
            safety_margin=self.config.safety_margin,
            collided=collided,
            goal_delta_v=goal_delta_v,
            action=raw,
        )
        components = {name: w * DECISION_TERMS[name](outcome) for name, w in self.reward_weights.items()}
        reward = sum(components.values()) * self.active  # frozen agents earn nothing
        truncated = np.repeat((self.decision_count >= self.episode_limit)[:, None], self.n_agents, axis=1)
        info = {
            "reward_terms": components,
            "collided": collided,
            "active": self.active.copy(),
            "goal_distance": np.linalg.norm(self.world.position - end, axis=-1),
            "coverage": core.coverage.coverage(),
            "coverage_reachable": core.coverage.coverage_reachable(),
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

    def keep_apart(self, goals: np.ndarray, iterations: int = 3) -> np.ndarray:
        """Active agents' goals [N, K, 3] pushed apart to at least :attr:`goal_separation` between each pair (each
        moves half the shortfall, then back into the flight zone; ``iterations`` rounds). Two crafts sent to goals
        closer than the safety filter's margin never settle: the filter brakes one, its pilot pulls it back, and
        the pair spends fuel on that every second (the greedy team on Venus Express spent 60 of its 93 m/s so
        after its coverage was done)."""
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
        """Every agent's observation [N, K, D] float32 (``env.inspector.observation``), in the order of :attr:`layout`
        (with ``residual``, the base inspector's action for this decision is computed here)."""
        core, w = self.core, self.world
        n, k = self.n_envs, self.n_agents
        self.viewpoint_gain = self.viewpoints.gain(self.coverage.seen)
        """Unseen reachable area each candidate viewpoint offers [N, V], m^2 (as of this observation)."""
        self.viewpoint_routes = self.viewpoints.routes_from(self.goal)
        """Flight distance from each goal to every viewpoint [N, K, V] m and each goal's anchor [N, K] (as of this
        observation)."""
        first = None
        if self.assignment is not None:
            first = self.assignment.update(self.goal, self.viewpoint_gain, self.viewpoint_routes[0], self.active)
        best = self.viewpoints.best(
            self.goal,
            self.viewpoint_gain,
            self.config.inspector.viewpoints,
            own_share=self.relative,
            routes=self.viewpoint_routes,
            first=first,
        )
        # the next move's frame: x toward the best viewpoint, z near the outward normal (the target's z where the
        # field gives no normal, as for a frozen agent); with nothing left to see, x toward the nearest surface,
        # so that "keep going" holds the craft at the standoff instead of flying it away
        normal = core.clearance.surface_normal
        up = np.where((np.abs(normal).sum(-1) > 0)[..., None], normal, np.array([0.0, 0.0, 1.0]))
        toward = np.where((np.abs(best[..., :3]).sum(-1) > 0)[..., None], best[..., :3], -up)
        self.action_frame = look_rotation(toward, up)
        """Each agent's frame of its next goal move [N, K, 3, 3] (columns: its axes in the target frame)."""
        cap = self.config.inspector.distance_cap
        if (
            self.relative
        ):  # vectors in the agent's own action frame, the surface distance beyond the standoff, distances capped
            frame = self.action_frame
            best = best.reshape(n, k, -1, 5).copy()
            best[..., :3] = np.einsum("nkji,nkmj->nkmi", frame, best[..., :3])
            best[..., 3] = np.minimum(best[..., 3], cap)
            beyond = np.minimum(core.clearance.surface_distance - core.standoff, cap)
            parts = [np.einsum("nkji,nkj->nki", frame, w.linear_velocity)]
            parts += [np.einsum("nkji,nkj->nki", frame, self.goal_velocity)] * self.velocity_change
            parts += [beyond[..., None], np.einsum("nkji,nkj->nki", frame, -core.clearance.surface_normal)]
        else:
            frame = np.broadcast_to(np.eye(3), (n, k, 3, 3))
            parts = [w.position, w.linear_velocity] + [self.goal_velocity] * self.velocity_change
            parts += [core.clearance.surface_distance[..., None], -core.clearance.surface_normal]
        mates = terms.nearest_teammates(w.position, w.linear_velocity, frame, self.active, self.config.neighbors)
        if self.relative:  # far teammates at teammate_range, in their direction
            gap = np.linalg.norm(mates[..., :3], axis=-1, keepdims=True)
            mates[..., :3] *= np.minimum(1.0, self.config.inspector.teammate_range / np.maximum(gap, 1e-12))
        patches = core.patches.nearest_open(w.position, frame, self.config.inspector.patches)
        if self.relative:
            patches[..., 3::5] = np.minimum(patches[..., 3::5], cap)
        parts += [
            mates.reshape(n, k, -1),
            np.repeat(core.coverage.coverage_reachable()[:, None, None], k, axis=1),
            patches,
            best.reshape(n, k, -1),
        ]
        if (
            self.base is not None
        ):  # what the base inspector would do this decision (its assignment update is idempotent)
            self.base_action = self.base.plan(self)
            parts.append(self.base_action)
        obs = np.concatenate(parts, axis=-1, dtype=np.float32)
        return obs if self.active.all() else np.where(self.active[..., None], obs, np.float32(0.0))

    def state(self, observation: np.ndarray | None = None) -> np.ndarray:
        """Global state for a centralized critic: every agent's observation, every agent's position in the
        target frame (where ``observation=relative`` leaves it out of the observations) and the team
        coverage, [N, K * D + 1] or [N, K * (D + 3) + 1]."""
        obs = (self.observe() if observation is None else observation).reshape(self.n_envs, -1)
        parts = [obs] + [self.world.position.reshape(self.n_envs, -1)] * self.relative
        return np.concatenate(parts + [self.coverage.coverage_reachable()[:, None]], axis=1, dtype=np.float32)

    def close(self) -> None:
        self.core.close()


# ----------------------------------------------------------------------------- pilots
class TorchScriptPilot:
    """A thrust-level policy exported as TorchScript (``avist_ma.agents.ppo.export_policy``): the first
    ``obs_size`` values of the core's observation (the track layout with the goal's velocity) in, 8 thrusts out."""

    def __init__(self, path: str | Path, obs_size: int = 26) -> None:
        import torch

        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"env.inspector.pilot: no pilot file at {path}")
        try:
            self.module = torch.jit.load(str(path), map_location="cpu")
        except Exception as exc:
            raise ValueError(
                f"env.inspector.pilot: {path} is not a TorchScript pilot (export one with "
                f"avist_ma.agents.ppo.export_policy): {exc}"
            ) from None
        self.obs_size = obs_size

    def __call__(self, env, obs: np.ndarray) -> np.ndarray:
        import torch

        n, k, _ = obs.shape
        with torch.inference_mode():
            rows = torch.as_tensor(np.ascontiguousarray(obs[..., : self.obs_size]).reshape(n * k, -1))
            return self.module(rows).double().numpy().reshape(n, k, -1)


def make_pilot(spec: str, feedforward: bool = True):
    """``controller`` (the classical controller; ``feedforward``: of the goal's velocity and acceleration too),
    ``default`` (the shipped PPO pilot) or a TorchScript pilot file."""
    if spec == "controller":
        from avist_ma.agents.controller import (
            ControllerConfig,
            TrackingController,
        )  # the classical pilot (it imports nothing of envs)

        return TrackingController(ControllerConfig(translation_feedforward=feedforward))
    if spec == "default":
        return TorchScriptPilot(PILOT_DIR / "track_ppo.pt")
    return TorchScriptPilot(spec)
