"""The batched task env: N envs x K CubeSats over the physics world, safety and coverage.

Everything an agent sees or is rewarded for is computed here, once, on arrays [N, K, ...];
the PettingZoo, gymnasium and rsl-rl adapters only reshape. A step, top to bottom:

1. check and clip the action; on a delta-v budget (``env.fuel``, :mod:`avist_ma.sim.fuel`) the command is held to
   what the craft has left above its braking reserve, and a dry craft brakes to a hold; the optional safety filter
   edits the thrust command;
2. the physics world advances one control step (with reaction wheels, ``env.world.wheels``, the attitude
   controller's wheel torque flies the goal attitude);
3. goals move on (:mod:`avist_ma.envs.goals`) and every agent's clearance is checked
   (:mod:`avist_ma.safety.clearance`);
4. the reward terms the task's config names are computed and weighted (:mod:`avist_ma.envs.rewards`),
   with the coverage update when a camera frame is due (:mod:`avist_ma.coverage`);
5. collided agents are handled per ``EnvConfig.collision`` (respawned near their goal, their
   env reset, or frozen and masked for PettingZoo), ended episodes auto-reset, and the next
   observation is assembled from the named parts of :func:`avist_ma.envs.observations.observation_layout`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from avist_ma.assets.spacecraft import NUM_THRUSTERS, get_morphology
from avist_ma.assets.targets import get_target
from avist_ma.coverage.patches import UnseenPatches
from avist_ma.coverage.tracker import CoverageTracker
from avist_ma.envs import observations, rewards
from avist_ma.envs.camera_images import CameraImages
from avist_ma.envs.config import EnvConfig
from avist_ma.envs.goals import GoalPlanner
from avist_ma.safety.clearance import ClearanceMonitor
from avist_ma.safety.collision import CollisionChecker, CollisionMonitor, CollisionStatus
from avist_ma.safety.filter import SafetyFilter
from avist_ma.safety.sdf import SignedDistanceField
from avist_ma.sim.fuel import ration
from avist_ma.sim.rotations import quat_to_matrix
from avist_ma.sim.threads import single_threaded_blas
from avist_ma.sim.thrusters import check_array
from avist_ma.sim.wheels import attitude_torque
from avist_ma.sim.world import World, env_seed_sequences


@dataclass
class StepResult:
    """What one batched step returns; arrays [N, K, ...] unless noted."""

    observation: np.ndarray
    """float32 [N, K, obs_size]; after an auto-reset, the first observation of the new episode."""
    reward: np.ndarray
    terminated: np.ndarray
    """Agent collided this step."""
    truncated: np.ndarray
    """Episode reached its time limit this step."""
    info: dict
    """``reward_terms`` (dict of [N, K]), ``goal_distance`` [N, K] m, ``coverage`` [N], ``coverage_reachable`` [N],
    ``collided`` [N, K], ``active`` [N, K], ``reset_envs`` [N] bool; with auto-reset ``final_observation``
    [N, K, D]: every agent's observation before this step's resets and respawns (the last frame of an
    ended episode or of a collided agent)."""


class BatchedEnv:
    """Track or inspect, batched; see :class:`EnvConfig`."""

    def __init__(
        self,
        config: EnvConfig = EnvConfig(),
        n_envs: int = 1,
        seed: int | None = 0,
        cache_dir: str | Path | None = None,
    ) -> None:
        if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs={n_envs!r} is invalid; expected an integer >= 1")
        self.config = config
        self.n_envs, self.n_agents = int(n_envs), int(config.n_agents)
        n, k = self.n_envs, self.n_agents
        self._seed_envs(seed)
        self._morph_set = [get_morphology(m) for m in config.morphologies]
        teams = [[self._morph_set[j % len(self._morph_set)] for j in range(k)] for _ in range(n)]
        world = replace(config.world, n_threads=config.world.n_threads or config.threads)
        self.world = World(n, teams, world, seed=[r.bit_generator.seed_seq for r in self._world_rngs])
        self.reward_weights = config.resolved_reward
        """Weight of each reward term by name (the task's config with overrides merged)."""
        self.reward_params = config.resolved_reward_params
        self._reward = rewards.WeightedReward(self.reward_weights, self.reward_params)
        self.max_steps = int(round(config.resolved_episode_seconds / self.world.control_dt))
        self.episode_limit = np.full(n, self.max_steps)
        """Per env: the step count at which the current episode truncates (``max_steps`` after a reset)."""
        self.inspect = config.task == "inspect"
        self.layout = observations.observation_layout(config)
        """Named parts of one agent's observation, in order: [(name, size)]."""
        self.action_size = NUM_THRUSTERS
        """One thrust command per thruster, in [-1, 1]."""

        self._build_target_and_safety(cache_dir)
        self.coverage = (
            CoverageTracker(n, k, self.target, config.coverage, cache_dir, threads=config.threads)
            if self.inspect
            else None
        )
        self.patches = UnseenPatches(self.coverage, config.unseen_patches) if self.inspect else None
        self._coverage_every = config.coverage.interval_steps(self.world.control_dt)
        self.goals = GoalPlanner(
            config, n, self.target, self.field, max(m.circumradius for m in self._morph_set), self.world.control_dt
        )

        self._init_agent_state()
        self.images = CameraImages(config.images, self) if config.images.enabled else None
        """The latest camera images (``env.images``; None: off), :class:`~avist_ma.envs.camera_images.CameraImages`."""
        self.images_each_step = True
        self.images_next_step = False
        """Take images after the next control step, before its observers run (the decision level's last step)."""
        """Images every ``images.every`` control steps (the decision level turns it off: one set a decision)."""
        self.reset()

    def _build_target_and_safety(self, cache_dir) -> None:
        """The target, its distance field, the collision checks and the safety filter (none without a target)."""
        config, n, k = self.config, self.n_envs, self.n_agents
        target_name = config.resolved_target
        self.target = get_target(target_name) if target_name is not None else None
        self.field = (
            SignedDistanceField.for_target(self.target, config.sdf, cache_dir) if self.target is not None else None
        )
        self.standoff = self.target.standoff if self.target is not None else 0.0
        self.checker = CollisionChecker(self.target, self.field, margin=config.safety_margin)
        self.clearance = ClearanceMonitor(self.checker, self.field, n, k, config.safety_margin, query_all=self.inspect)
        self.monitor = CollisionMonitor(n, k)
        decision_level = config.resolved_goal == "learned"
        self.keep_in = flight_zone(self.target, config.inspector.max_range) if decision_level else None
        """The flight zone's (low, high) corners [3] in the target frame, m, or None: at the decision level
        (``goal=learned``) the box ``inspector.max_range`` around the target's bounding box, where goals stay and
        the safety filter (``safety.keep_in``) keeps every craft's centre."""
        self.safety_enabled = bool(config.safety.enabled)
        """Whether the safety filter acts (``safety.enabled``; :class:`EnvConfig` sets it on at the decision level
        unless told otherwise)."""
        self.safety = SafetyFilter(config.safety)

    def _init_agent_state(self) -> None:
        """The per-agent arrays a step reads and writes (each reset fills them)."""
        n, k = self.n_envs, self.n_agents
        self.active = np.ones((n, k), dtype=bool)
        """Agents still flying (False: frozen after a collision, ``collision="freeze"``)."""
        self.previous_action = np.zeros((n, k, NUM_THRUSTERS))
        self.previous_thrust = np.zeros((n, k, NUM_THRUSTERS))
        self.episode_return = np.zeros((n, k))
        self.status: CollisionStatus | None = None
        """Every agent's clearance to the target and its teammates after the last step or reset."""
        self.goal_distance = np.zeros((n, k))
        """Distance of each agent to its goal after the last step, m."""
        self._rotation = np.tile(np.eye(3), (n, k, 1, 1))
        self._goal_error_cache = None  # the step's goal errors, shared by rewards and the observation that follows
        self._frozen_pose: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self.safety_intervened = np.zeros((n, k), dtype=bool)
        self.safety_interventions = np.zeros((n, k), dtype=np.int64)
        """Control steps this episode in which the safety filter changed each agent's command."""
        self.camera_on = np.ones((n, k), dtype=bool)
        """Cameras that count toward coverage (scenarios switch one off); all on after a reset."""
        self.fuel_budget = np.full((n, k), float(self.config.fuel.budget))
        """Each craft's delta-v budget this episode, m/s (``env.fuel``; inf: unlimited)."""
        self.step_observers: list = []
        """Callables ``observe(env)`` run after every control step (the ROS 2 recorder, avist_ma/ros/recorder.py)."""

    # ------------------------------------------------------------------ sizes and goals
    @property
    def observation_size(self) -> int:
        return sum(size for _, size in self.layout)

    @property
    def observation_slices(self) -> dict[str, slice]:
        """Where each named part lies in an observation vector."""
        return observations.layout_slices(self.layout)

    @property
    def step_seconds(self) -> float:
        """Simulated time per :meth:`step`, s (one control step)."""
        return self.world.control_dt

    @property
    def goal_position(self) -> np.ndarray:
        return self.goals.position

    @property
    def goal_rotation(self) -> np.ndarray:
        return self.goals.rotation

    @property
    def goal_velocity(self) -> np.ndarray:
        return self.goals.velocity

    @property
    def curriculum(self) -> float:
        return self.goals.curriculum

    @property
    def fuel_remaining(self) -> np.ndarray:
        """Delta-v each craft has left of its budget this episode, the braking reserve included, [N, K] m/s."""
        return self.fuel_budget - self.world.fuel_delta_v

    @property
    def dry(self) -> np.ndarray:
        """Crafts down to their braking reserve [N, K] bool: their pilot's commands no longer thrust."""
        return self.fuel_remaining <= self.config.fuel.reserve + 1e-12

    @property
    def time_left(self) -> np.ndarray:
        """Share of each env's episode still to fly [N], in [0, 1]."""
        return np.clip(1.0 - self.world.step_count / self.max_steps, 0.0, 1.0)

    # ------------------------------------------------------------------ seeding and reset
    def _seed_envs(self, seed) -> None:
        seqs = env_seed_sequences(seed, self.n_envs)
        children = [
            s.spawn(2) for s in seqs
        ]  # per env: one child for the physics world (pushes, faults), one for spawns and goals
        self._world_rngs = [np.random.default_rng(c[0]) for c in children]
        self._rngs = [np.random.default_rng(c[1]) for c in children]

    def reseed(self, seed: int | list) -> None:
        """New random streams for every env (the world's too): the same seed replays the same episodes."""
        self._seed_envs(seed)
        self.goals.forget_noise()
        self.world.reseed([r.bit_generator.seed_seq for r in self._world_rngs])

    def reset(self, env_ids=None) -> np.ndarray:
        """Reset envs (all by default) and return the observation of every env [N, K, D]."""
        ids = np.arange(self.n_envs) if env_ids is None else np.asarray(env_ids, dtype=np.int64).reshape(-1)
        if len(ids) == 0:
            return self.observe()
        teams = None
        if self.config.morphology_draw == "random":
            teams = [
                [self._morph_set[j] for j in self._rngs[i].integers(0, len(self._morph_set), self.n_agents)]
                for i in ids
            ]
        self.world.reset(ids, morphologies=teams)
        self.camera_on[ids] = True
        self.safety_interventions[ids] = 0
        if self.config.fuel.budget_range is not None:  # one budget per env and episode, from the env's own stream
            self.fuel_budget[ids] = np.array([self._rngs[i].uniform(*self.config.fuel.budget_range) for i in ids])[
                :, None
            ]
        for i in ids:
            self.goals.new_episode(i, self._rngs[i])
        self.goals.refresh(self.world.step_count)
        pos, quat, vel, spin = self.goals.spawn_states(ids, self._rngs)
        self.world.reset(ids, position=pos, quaternion=quat, linear_velocity=vel, angular_velocity=spin)
        self.active[ids] = True
        self.episode_limit[ids] = self.max_steps
        for key in [key for key in self._frozen_pose if key[0] in set(ids.tolist())]:
            del self._frozen_pose[key]
        self.previous_action[ids] = 0.0
        self.previous_thrust[ids] = 0.0
        self.episode_return[ids] = 0.0
        self.monitor.reset(ids)
        if self.coverage is not None:
            self.coverage.reset(ids)
            self.patches.reset(ids)
        self.clearance.forget(ids)  # teleported: query the field afresh
        self.sync(forget_bounds=False)
        if self.images is not None:
            self.images.update(self)
        return self.observe()

    def stagger_episodes(self, rng: np.random.Generator) -> None:
        """Truncate each env's current episode at a random step, so later resets are spread out
        in time (a learner's batch then holds every phase of an episode, not all envs in step)."""
        self.episode_limit = np.maximum(self.world.step_count + 1, rng.integers(1, self.max_steps + 1, self.n_envs))

    # ------------------------------------------------------------------ set by hand
    def set_goal(self, env: int, agent: int, position, rotation=None) -> None:
        """Hold one agent's goal at a fixed pose (body-to-world ``rotation``, default: the camera
        looking at the nearest target surface, or identity in free space) until its env resets."""
        env, agent = int(env), int(agent)
        if not (0 <= env < self.n_envs and 0 <= agent < self.n_agents):
            raise ValueError(f"no agent {agent} in env {env}")
        self.goals.hold(env, agent, position, rotation)
        self.goals.refresh(self.world.step_count)
        self._goal_error_cache = None

    def set_goals(self, position: np.ndarray, rotation: np.ndarray, velocity: np.ndarray) -> None:
        """Every agent's goal at once (``goal=learned``: the inspector's decision level sets them each step):
        position [N, K, 3] m, body-to-world attitude [N, K, 3, 3], velocity [N, K, 3] m/s."""
        if not self.goals.learned:
            raise ValueError(
                f"set_goals is for goal=learned (this env's goals are {self.goals.kind!r}); use set_goal to hold one"
            )
        self.goals.hold_all(position, rotation, velocity)
        self._goal_error_cache = None

    def set_curriculum(self, scale: float, goal_speeds: bool = True) -> None:
        """Set the task's difficulty in [0, 1] for a training curriculum: goal speeds (the random
        walk's step range, or the speed along paths) are ``scale`` times the configured ones, and
        below 1 each spawn attitude is the goal's turned by an angle up to ``scale`` x 180 deg
        about a random axis (at 1: uniformly random, as configured; ``curriculum_spawn_attitude=false``:
        uniformly random at any scale); with ``curriculum_spawn_motion`` the spawn speed and spin are
        ``scale`` times the configured ones too. 0: still goals, spawned aligned (and at rest).
        ``goal_speeds=False`` leaves the goal speeds as configured (the spawns alone at ``scale``)."""
        self.goals.set_curriculum(scale, goal_speeds)

    def sync(self, forget_bounds: bool = True) -> None:
        """Recompute derived state after the world was edited directly (poses set by hand)."""
        self._rotation = quat_to_matrix(self.world.quaternion)
        if forget_bounds:
            self.clearance.forget()
        self.status = self.clearance.check(self.world, self._rotation)[0]
        self._goal_error_cache = None

    # ------------------------------------------------------------------ step
    def step(self, action: np.ndarray) -> StepResult:
        """Advance every env by one control step under actions [N, K, 8] in [-1, 1]."""
        with (
            single_threaded_blas()
        ):  # threaded products (coverage culling, patch distances) would slow the physics: sim/threads.py
            result = self._step(action)
            if self.images is not None and self.images_next_step:  # the decision level's one set a decision
                self.images.update(self)
                self.images_next_step = False
            elif self.images is not None and self.images_each_step:
                self.images.tick(self)
        for observe in self.step_observers:
            observe(self)
        return result

    def _step(self, action: np.ndarray) -> StepResult:
        action = check_array("action", action, (self.n_envs, self.n_agents, NUM_THRUSTERS))
        action = np.clip(action, -self.config.action_clip, self.config.action_clip)
        all_active = self.active.all()
        self._fly(action, all_active)
        newly = self.monitor.update(self.status, self.world.step_count) & self.active
        components = self._reward(self._reward_inputs(action, newly))
        reward = sum(components.values())
        if not all_active:  # frozen agents earn nothing
            reward = reward * self.active
            for key in components:
                components[key] = components[key] * self.active
        self.episode_return += reward
        self.previous_action = action if all_active else np.where(self.active[..., None], action, 0.0)
        self.previous_thrust = self.world.thrust_fraction.copy()
        return self._finish(reward, components, newly)

    def _fly(self, action: np.ndarray, all_active: bool) -> None:
        """One control step of physics under the (safety-filtered) thrust commands, then the clearances and goals."""
        command = action if all_active else np.where(self.active[..., None], action, -1.0)  # frozen agents fire nothing
        limited = self.config.fuel.limited
        if limited:  # the pilot flies on what is left above the braking reserve; a dry craft brakes to a hold
            command = ration(command, self.world, self.fuel_remaining - self.config.fuel.reserve)
            dry = self.dry & self.active
            if dry.any():
                hold = self.safety.hold(self.world)
                hold = 2.0 * hold - 1.0 if self.world.config.thrust_map == "affine" else hold
                command = np.where(dry[..., None], hold, command)
        if self.safety_enabled:
            normal = self.clearance.target_normal(self.world)
            command, self.safety_intervened = self.safety.apply(
                self.world, command, self.status.target_distance, normal, self.keep_in
            )
            self.safety_interventions += self.safety_intervened
        if limited:  # the hold and the filter's brakes may spend the reserve, never more
            command = ration(command, self.world, self.fuel_remaining)
        self.world.advance(command, self._wheel_torque(command))  # checked above
        if not all_active:
            self._freeze_inactive()
        self._rotation = quat_to_matrix(self.world.quaternion)
        if self.goals.walk is not None:  # the goals' field query rides along with the agents' (one call)
            heading, goal_points = self.goals.propose_walk(self._rngs)
            self.status, goal_field = self.clearance.check(self.world, self._rotation, goal_points)
            self.goals.commit_walk(heading, goal_points, goal_field)
        else:  # paths: goals follow from each env's time
            self.status = self.clearance.check(self.world, self._rotation)[0]
        self.goals.refresh(self.world.step_count)

    def _wheel_torque(self, command: np.ndarray) -> np.ndarray | None:
        """With reaction wheels (``env.world.wheels``), the attitude controller's wheel torques [N, K, 3]: the goal
        attitude flown on the wheels, the thrusters' own torque taken out."""
        w = self.world
        if not w.config.wheels.enabled:
            return None
        torque = attitude_torque(
            self._rotation,
            self.goals.rotation,
            w.angular_velocity_body,
            w.inertia,
            w.wheel_momentum,
            w.config.wheels,
        )
        return torque - w.thruster_torque(command)

    def _finish(self, reward: np.ndarray, components: dict, newly: np.ndarray) -> StepResult:
        """The step's result: truncation, info, collided agents handled, the next observation (and resets)."""
        terminated = newly.copy()
        truncated = np.repeat((self.world.step_count >= self.episode_limit)[:, None], self.n_agents, axis=1)
        info = {
            "reward_terms": components,
            "collided": newly,
            "active": self.active.copy(),
            "goal_distance": self.goal_distance,
            "fuel_remaining": self.fuel_remaining,
            "dry": self.dry,
        }
        if self.coverage is not None:
            info["coverage"] = self.coverage.coverage()
            info["coverage_reachable"] = self.coverage.coverage_reachable()

        # what a collided agent saw before it respawns (or its env resets): the last frame of its stream
        before = (
            self.observe() if self.config.auto_reset and newly.any() and self.config.collision != "freeze" else None
        )
        self._handle_collisions(newly)
        done_envs = truncated[:, 0] | (~self.active).all(axis=1)
        observation = self.observe()
        info["reset_envs"] = np.zeros(self.n_envs, dtype=bool)
        if self.config.auto_reset:
            final = observation.copy()
            if before is not None:
                ended = (
                    np.repeat(newly.any(axis=1, keepdims=True), self.n_agents, axis=1)
                    if self.config.collision == "reset_env"
                    else newly
                )
                final[ended] = before[ended]
            info["final_observation"] = final
            if done_envs.any():
                info["reset_envs"] = done_envs
                observation = self.reset(np.flatnonzero(done_envs))
        return StepResult(observation, reward.astype(np.float32), terminated, truncated, info)

    def _reward_inputs(self, action: np.ndarray, collided: np.ndarray) -> rewards.RewardInputs:
        """What the reward terms read this step (runs the coverage update when a camera frame is due)."""
        offset, rel = self._goal_error_cache = self._goal_error()
        new_area = None
        if self.inspect:
            new_area = np.zeros(self.n_envs)
            due = self.world.step_count % self._coverage_every == 0
            if due.any():
                upd = self.coverage.update(
                    self.world.position,
                    self.world.quaternion,
                    self.world.time,
                    active=self.active & self.camera_on & due[:, None],
                )
                new_area = upd.new_area_fraction
                self.patches.update(upd)
        return rewards.RewardInputs(
            self.reward_params,
            action,
            self.world.thrust_fraction,
            self.previous_thrust,
            offset,
            rel,
            self.world.angular_velocity_body,
            self.status.target_distance,
            self.status.agent_distance,
            self.config.safety_margin,
            collided,
            new_area,
        )

    def _goal_error(self) -> tuple[np.ndarray, np.ndarray]:
        """Goal offset [N, K, 3] and goal attitude [N, K, 3, 3] in the body frame (and the distance, m, in
        ``goal_distance``)."""
        offset, rel, self.goal_distance = observations.goal_error(
            self._rotation, self.world.position, self.goals.position, self.goals.rotation
        )
        return offset, rel

    # ------------------------------------------------------------------ collisions
    def _freeze_inactive(self) -> None:
        for i, j in np.argwhere(~self.active):
            self.world.set_agent_state(i, j, self._frozen_pose[(i, j)][0], self._frozen_pose[(i, j)][1])

    def _handle_collisions(self, newly: np.ndarray) -> None:
        if not newly.any():
            return
        self._goal_error_cache = None  # agents move below
        rule = self.config.collision
        if rule == "reset_env":
            self.reset(np.flatnonzero(newly.any(axis=1)))
            return
        for i, j in np.argwhere(newly):
            if rule == "freeze":
                self.active[i, j] = False
                self._frozen_pose[(i, j)] = (self.world.position[i, j], self.world.quaternion[i, j])
                self.world.set_agent_state(i, j, *self._frozen_pose[(i, j)])
            else:
                self._respawn(i, j)
        self.sync(forget_bounds=False)

    def _respawn(self, i: int, j: int) -> None:
        """Agent j of env i near its goal, clear of its teammates, at a random attitude and at rest."""
        rng, cfg = self._rngs[i], self.config
        others = np.delete(self.world.position[i], j, axis=0)
        for _ in range(50):
            p = self.goals.position[i, j] + rng.uniform(-cfg.spawn_offset, cfg.spawn_offset, 3)
            if len(others) == 0 or np.linalg.norm(others - p, axis=1).min() >= cfg.min_separation:
                break
        q = rng.normal(size=4)
        self.world.set_agent_state(i, j, p, q / np.linalg.norm(q))
        self.monitor.collided[i, j] = False

    # ------------------------------------------------------------------ observation
    def observe(self) -> np.ndarray:
        """Every agent's observation [N, K, D] float32, in the order of :attr:`layout` (zeros for frozen agents)."""
        w, rotation = self.world, self._rotation
        cached, self._goal_error_cache = self._goal_error_cache, None
        offset, rel = cached if cached is not None else self._goal_error()
        parts = [
            observations.tracking_observation(
                self.previous_action,
                observations.to_body(rotation, w.linear_velocity),
                w.angular_velocity_body,
                offset,
                rel,
            )
        ]
        if self.config.observe_goal_velocity:
            parts.append(observations.to_body(rotation, self.goals.velocity))
        if self.inspect:
            n, k = self.n_envs, self.n_agents
            surface = np.concatenate(
                [
                    self.clearance.surface_distance[..., None],
                    observations.to_body(rotation, -self.clearance.surface_normal),
                ],
                axis=-1,
            )
            mates = observations.nearest_teammates(
                w.position, w.linear_velocity, rotation, self.active, self.config.neighbors
            )
            progress = np.repeat(self.coverage.coverage_reachable()[:, None, None], k, axis=1)
            inspect = [surface, mates.reshape(n, k, -1), progress, self.patches.nearest_open(w.position, rotation)]
            if self.config.fuel.limited:
                inspect.append(self.fuel_observation())
            parts.append(np.concatenate(inspect, axis=-1))
        obs = np.concatenate(parts, axis=-1, dtype=np.float32) if len(parts) > 1 else parts[0]
        return obs if self.active.all() else np.where(self.active[..., None], obs, np.float32(0.0))

    def fuel_observation(self) -> np.ndarray:
        """The ``fuel`` observation part [N, K, 2] (:func:`~avist_ma.envs.observations.fuel_left`)."""
        return observations.fuel_left(self.fuel_remaining, self.config.fuel.reserve, self.time_left)

    def state(self, observation: np.ndarray | None = None) -> np.ndarray:
        """Global state for centralized critics: every agent's observation and the team coverage, [N, S].
        ``observation`` [N, K, D], if given, is the current one (a step's result): not computed again."""
        obs = (self.observe() if observation is None else observation).reshape(self.n_envs, -1)
        if self.inspect:
            obs = np.concatenate([obs, self.coverage.coverage_reachable()[:, None].astype(np.float32)], axis=1)
        return obs

    def close(self) -> None:
        if self.images is not None:
            self.images.close()
        self.world.close()


def flight_zone(target, max_range: float) -> tuple[np.ndarray, np.ndarray]:
    """The box [low, high] (each [3], m) within ``max_range`` of ``target``'s bounding box."""
    bounds = target.mesh.bounds
    return (bounds[0] - max_range, bounds[1] + max_range)
