"""The batched task env: N envs x K CubeSats over the physics world, safety and coverage.

Everything an agent sees or is rewarded for is computed here, once, on arrays [N, K, ...];
the PettingZoo, gymnasium and rsl-rl adapters only reshape. One rule for collisions: the
agent is reported terminated and then, per ``EnvConfig.collision``, respawned near its
goal, its whole env reset, or frozen and masked (PettingZoo).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
from scipy.spatial.transform import Rotation

from avist_ma.assets.spacecraft import NUM_THRUSTERS, get_morphology
from avist_ma.assets.targets import get_target
from avist_ma.coverage.tracker import CoverageTracker
from avist_ma.envs import terms
from avist_ma.envs.commands import PATTERNS, PathGoals, RandomWalkGoals, look_rotation, pattern_polyline, place_pattern, random_rotation
from avist_ma.envs.config import EnvConfig
from avist_ma.envs.orbits import contour_orbit, orbit_normals, smooth_directions
from avist_ma.safety.collision import CollisionChecker, CollisionMonitor
from avist_ma.safety.filter import SafetyFilter
from avist_ma.safety.sdf import SignedDistanceField
from avist_ma.sim.rotations import quat_to_matrix
from avist_ma.sim.threads import single_threaded_blas
from avist_ma.sim.world import World, env_seed_sequences

PATH_POINTS = 2048
"""Samples per goal path (equal arc length)."""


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

    def __init__(self, config: EnvConfig = EnvConfig(), n_envs: int = 1, seed: int | None = 0, cache_dir: str | Path | None = None) -> None:
        self.config = config
        self.n_envs, self.n_agents = int(n_envs), int(config.n_agents)
        n, k = self.n_envs, self.n_agents
        self._seed_envs(seed)
        self._morph_set = [get_morphology(m) for m in config.morphologies]
        teams = [[self._morph_set[j % len(self._morph_set)] for j in range(k)] for _ in range(n)]
        self.world = World(n, teams, config.world, seed=[r.bit_generator.seed_seq for r in self._world_rngs])
        self.weights = config.resolved_reward
        self.max_steps = int(round(config.resolved_episode_seconds / self.world.control_dt))
        self.episode_limit = np.full(n, self.max_steps)
        """Per env: the step count at which the current episode truncates (``max_steps`` after a reset)."""
        self.inspect = config.task == "inspect"

        target_name = config.resolved_target
        self.target = get_target(target_name) if target_name is not None else None
        self.field = SignedDistanceField.for_target(self.target, config.sdf, cache_dir) if self.target is not None else None
        self.standoff = self.target.standoff if self.target is not None else 0.0
        self.checker = CollisionChecker(self.target, self.field, margin=config.safety_margin)
        self.monitor = CollisionMonitor(n, k)
        self.safety = SafetyFilter(config.safety)
        self.coverage = CoverageTracker(n, k, self.target, config.coverage, cache_dir) if self.inspect else None
        self._coverage_every = config.coverage.interval_steps(self.world.control_dt)
        if self.inspect:
            self._build_unseen_patches()

        self.goal_kind = config.resolved_goal
        self.walk = RandomWalkGoals(n, k) if self.goal_kind == "random_walk" else None
        self._walk_step_range = self.walk.step_range if self.walk is not None else None
        self.curriculum = 1.0
        """Difficulty in [0, 1] (1: the task as configured); see :meth:`set_curriculum`."""
        self._walk_speed = np.ones((n, 1))  # per env: this episode's factor on the walk's step range
        if self.walk is not None:
            self._set_walk_step_range()
        self.paths = PathGoals(np.zeros((n, k, PATH_POINTS, 3)), np.ones((n, k)), config.goal_speed) if self.walk is None else None
        if self.goal_kind == "orbit":
            self._orbits = self._build_orbits()
            pts = np.stack([p for p, _ in self._orbits])
            self._orbit_look = smooth_directions(-self.field.query(pts.reshape(-1, 3))[1].reshape(pts.shape))
        self._up = np.asarray(config.up, dtype=float) / np.linalg.norm(config.up)
        self._goal_up = np.tile(self._up, (n, k, 1))  # per agent: fixed patterns may use their plane's normal
        mount = quat_to_matrix(np.asarray(config.coverage.camera.mount_quaternion, dtype=float))
        self._camera_mount = mount if self.inspect and not np.allclose(mount, np.eye(3)) else None

        self.active = np.ones((n, k), dtype=bool)
        """Agents still flying (False: frozen after a collision, ``collision="freeze"``)."""
        self.previous_action = np.zeros((n, k, NUM_THRUSTERS))
        self.previous_thrust = np.zeros((n, k, NUM_THRUSTERS))
        self.episode_return = np.zeros((n, k))
        self.goal_position = np.zeros((n, k, 3))
        self.goal_rotation = np.tile(np.eye(3), (n, k, 1, 1))
        self.goal_velocity = np.zeros((n, k, 3))
        """World-frame velocity of each goal, m/s (zero for held goals)."""
        self._status = None
        self._bound = np.full((n, k), -np.inf)  # clearance lower bounds and where they were taken
        self._bound_at = np.zeros((n, k, 3))
        self._rotation = np.tile(np.eye(3), (n, k, 1, 1))
        self._goal_error_cache = None  # the step's goal errors, shared by rewards and observation
        self._frozen_pose: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self.safety_intervened = np.zeros((n, k), dtype=bool)
        self.camera_on = np.ones((n, k), dtype=bool)
        """Cameras that count toward coverage (scenarios switch one off); all on after a reset."""
        self._held = np.zeros((n, k), dtype=bool)  # agents whose goal is a fixed pose (set_goal)
        self._held_position = np.zeros((n, k, 3))
        self._held_rotation = np.tile(np.eye(3), (n, k, 1, 1))
        self.reset()

    # ------------------------------------------------------------------ sizes
    @property
    def observation_size(self) -> int:
        base = 23 + (3 if self.config.observe_goal_velocity else 0)
        if not self.inspect:
            return base
        return base + 4 + 7 * self.config.neighbors + 1 + 5

    @property
    def state_size(self) -> int:
        return self.n_agents * self.observation_size + (1 if self.inspect else 0)

    # ------------------------------------------------------------------ seeding
    def _seed_envs(self, seed) -> None:
        seqs = env_seed_sequences(seed, self.n_envs)
        # per env: one child for the physics world (pushes, faults), one for spawns and goals
        children = [s.spawn(2) for s in seqs]
        self._world_rngs = [np.random.default_rng(c[0]) for c in children]
        self._rngs = [np.random.default_rng(c[1]) for c in children]
        self._noise, self._noise_pos = np.zeros((self.n_envs, 0, self.n_agents, 4)), 0  # random-walk draws

    def reseed(self, seed: int | list) -> None:
        """New random streams for every env (the world's too): the same seed replays the same episodes."""
        self._seed_envs(seed)
        self.world.reseed([r.bit_generator.seed_seq for r in self._world_rngs])

    # ------------------------------------------------------------------ reset
    def reset(self, env_ids=None) -> np.ndarray:
        """Reset envs (all by default) and return the observation of every env [N, K, D]."""
        ids = np.arange(self.n_envs) if env_ids is None else np.asarray(env_ids, dtype=np.int64).reshape(-1)
        if len(ids) == 0:
            return self._observe()
        if self.config.morphology_draw == "random":
            teams = [[self._morph_set[j] for j in self._rngs[i].integers(0, len(self._morph_set), self.n_agents)] for i in ids]
        else:
            teams = None
        self.world.reset(ids, morphologies=teams)
        self._held[ids] = False
        self.camera_on[ids] = True
        for i in ids:
            self._new_episode_goals(i)
        self._refresh_goals()
        pos, quat, vel, spin = self._spawn_states(ids)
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
            self._unseen_area[ids] = self._patch_reachable
        self._bound[ids] = -np.inf  # teleported: query the field afresh
        self._goal_error_cache = None
        self._rotation = quat_to_matrix(self.world.quaternion)
        self._status = self._check_collisions()[0]
        return self._observe()

    def stagger_episodes(self, rng: np.random.Generator) -> None:
        """Truncate each env's current episode at a random step, so later resets are spread out
        in time (a learner's batch then holds every phase of an episode, not all envs in step)."""
        self.episode_limit = np.maximum(self.world.step_count + 1, rng.integers(1, self.max_steps + 1, self.n_envs))

    def _new_episode_goals(self, i: int) -> None:
        """Goal paths (or random-walk starts) of env ``i``, agents' starts apart from each other."""
        rng, cfg, k = self._rngs[i], self.config, self.n_agents
        if self.walk is not None and cfg.walk_speed_spread > 0:  # drawn only with a spread: the reference streams stay as they were
            self._walk_speed[i] = rng.uniform(1.0 - cfg.walk_speed_spread, 1.0)
            self._set_walk_step_range()
        for _ in range(100):
            if self.walk is not None:
                starts = rng.uniform(-cfg.spawn_box, cfg.spawn_box, (k, 3))
                if self.field is not None:
                    starts = self._push_outside(starts)
                heading = rng.normal(size=(k, 3))
                heading /= np.linalg.norm(heading, axis=1, keepdims=True)
                self.walk.position[i], self.walk.heading[i] = starts, heading
                lo, hi = self.walk.step_range
                self.walk.step[i] = 0.5 * (lo[i, 0] + hi[i, 0])
                self.walk.forget([i])
            else:
                points, length, phase, normals = self._episode_paths(rng)
                if not self.inspect and cfg.pattern_up == "plane" and self.goal_kind != "orbit":
                    self._goal_up[i] = normals
                look = None
                if self.inspect and self.config.look_at == "surface":  # fixed paths: look directions once per episode
                    if self.goal_kind == "orbit":
                        look = self._orbit_look  # the same orbits in every env: computed once
                    else:
                        look = smooth_directions(-self.field.query(points.reshape(-1, 3))[1].reshape(points.shape))
                self.paths.set(i, points, length, phase, look)
                starts = self.paths.sample(np.zeros(self.n_envs))[0][i]
            gaps = np.linalg.norm(starts[:, None] - starts[None], axis=-1) + np.eye(k) * 1e9
            if gaps.min() >= cfg.min_separation + 2 * cfg.spawn_offset * np.sqrt(3):
                return
        raise RuntimeError(f"could not place {k} agents {cfg.min_separation} m apart in 100 tries; lower min_separation")

    def _push_outside(self, points: np.ndarray) -> np.ndarray:
        """Move points closer than standoff + spawn slack to the target out along the field's gradient."""
        need = self.standoff + 2.0 * self.config.spawn_offset * np.sqrt(3) + max(m.circumradius for m in self._morph_set)
        for _ in range(50):
            d, grad, err = self.field.query(points)
            short = d - err < need
            if not short.any():
                return points
            points = np.where(short[:, None], points + grad * (need - d + err + 0.1)[:, None], points)
        return points

    def _episode_paths(self, rng):
        k, cfg = self.n_agents, self.config
        points = np.zeros((k, PATH_POINTS, 3))
        length = np.zeros(k)
        phase = np.zeros(k)
        normals = np.tile([0.0, 0.0, 1.0], (k, 1))
        for j in range(k):
            if self.goal_kind == "orbit":
                points[j], length[j] = self._orbits[j]
                phase[j] = rng.uniform(0.0, length[j])
                continue
            pattern = self.goal_kind if self.goal_kind in PATTERNS else PATTERNS[rng.integers(len(PATTERNS))]
            pts2d, length[j] = pattern_polyline(pattern, n_points=PATH_POINTS)
            extent = np.linalg.norm(pts2d, axis=1).max()
            if self.target is None:
                centre = rng.uniform(-cfg.spawn_box, cfg.spawn_box, 3)
            else:  # outside the target's bounding sphere by the standoff, so no goal comes inside it
                direction = rng.normal(size=3)
                direction /= np.linalg.norm(direction)
                centre = direction * (self.target.bounding_radius + self.standoff + extent + 2.0)
            rotation = random_rotation(rng)
            points[j] = place_pattern(pts2d, centre, rotation, clockwise=bool(rng.integers(2)))
            normals[j] = rotation[:, 2]
        return points, length, phase, normals

    def _build_orbits(self) -> list[tuple[np.ndarray, float]]:
        """One contour orbit per agent index, resampled to equal arc length (same for every env)."""
        distance = self.standoff + 1.0 + 2.0 * self.config.spawn_offset * np.sqrt(3) + max(m.circumradius for m in self._morph_set)
        centre = self.target.mesh.bounds.mean(axis=0)
        reach = self.target.bounding_radius + distance + 5.0
        orbits = []
        for normal in orbit_normals(self.n_agents):
            loop = contour_orbit(self.field, centre, normal, distance, reach)
            closed = np.vstack([loop, loop[:1]])
            s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))]
            u = np.arange(PATH_POINTS) * s[-1] / PATH_POINTS
            pts = np.stack([np.interp(u, s, closed[:, a]) for a in range(3)], axis=1)
            orbits.append((pts, float(s[-1])))
        return orbits

    def _spawn_states(self, ids):
        cfg, k = self.config, self.n_agents
        motion = self.curriculum if cfg.curriculum_spawn_motion else 1.0  # same draws either way: only their scale changes
        pos, quat, vel, spin = [], [], [], []
        for i in ids:
            rng = self._rngs[i]
            pos.append(self.goal_position[i] + rng.uniform(-cfg.spawn_offset, cfg.spawn_offset, (k, 3)))
            q = rng.normal(size=(k, 4))
            q /= np.linalg.norm(q, axis=1, keepdims=True)
            if self.curriculum < 1.0:  # near the goal attitude: a turn of up to curriculum x 180 deg
                axis = q[:, 1:] / np.maximum(np.linalg.norm(q[:, 1:], axis=1, keepdims=True), 1e-12)
                angle = rng.uniform(0.0, np.pi * self.curriculum, k)
                xyzw = (Rotation.from_matrix(self.goal_rotation[i]) * Rotation.from_rotvec(axis * angle[:, None])).as_quat()
                q = xyzw[:, [3, 0, 1, 2]]  # MuJoCo's (w, x, y, z)
            quat.append(q)
            vel.append(rng.uniform(-cfg.spawn_speed, cfg.spawn_speed, (k, 3)) * motion)
            spin.append(np.deg2rad(rng.uniform(-cfg.spawn_spin_deg, cfg.spawn_spin_deg, (k, 3))) * motion)
        return np.array(pos), np.array(quat), np.array(vel), np.array(spin)

    # ------------------------------------------------------------------ goals
    def _refresh_goals(self) -> None:
        """Goal positions and attitudes at each env's current time."""
        surface_look = self.inspect and self.config.look_at == "surface"
        if self.walk is not None:
            self.goal_position = self.walk.position.copy()
            forward = self.walk.heading
            self.goal_velocity = self.walk.heading * (self.walk.step / self.world.control_dt)[..., None]
            if surface_look:
                forward = -self.field.query(self.goal_position)[1]
        else:
            t = self.world.step_count * self.world.control_dt
            if surface_look:
                self.goal_position, tangent, forward = self.paths.sample(t, with_attribute=True)
            else:
                self.goal_position, tangent = self.paths.sample(t)
                forward = tangent
            self.goal_velocity = tangent * self.paths.speed
        if self.inspect and not surface_look:
            forward = self.target.mesh.bounds.mean(axis=0) - self.goal_position
        look = look_rotation(forward, self._goal_up)
        if self._camera_mount is not None:  # the camera, not the body, must look: undo the camera mount
            look = look @ self._camera_mount.T
        self.goal_rotation = look
        if self._held.any():
            self.goal_position = np.where(self._held[..., None], self._held_position, self.goal_position)
            self.goal_rotation = np.where(self._held[..., None, None], self._held_rotation, self.goal_rotation)
            self.goal_velocity = np.where(self._held[..., None], 0.0, self.goal_velocity)

    def set_goal(self, env: int, agent: int, position, rotation=None) -> None:
        """Hold one agent's goal at a fixed pose (body-to-world ``rotation``, default: the camera
        looking at the nearest target surface, or identity in free space) until its env resets."""
        env, agent = int(env), int(agent)
        if not (0 <= env < self.n_envs and 0 <= agent < self.n_agents):
            raise ValueError(f"no agent {agent} in env {env}")
        position = np.asarray(position, dtype=float).reshape(3)
        if rotation is None:
            rotation = np.eye(3)
            if self.field is not None:
                rotation = look_rotation(-self.field.query(position[None])[1][0], self._up)
                if self._camera_mount is not None:
                    rotation = rotation @ self._camera_mount.T
        rotation = np.asarray(rotation, dtype=float).reshape(3, 3)
        if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) or np.linalg.det(rotation) < 0:
            raise ValueError("goal rotation must be a proper rotation matrix")
        self._held[env, agent] = True
        self._held_position[env, agent], self._held_rotation[env, agent] = position, rotation
        self._refresh_goals()
        self._goal_error_cache = None

    def set_curriculum(self, scale: float) -> None:
        """Set the task's difficulty in [0, 1] for a training curriculum: goal speeds (the random
        walk's step range, or the speed along paths) are ``scale`` times the configured ones, and
        below 1 each spawn attitude is the goal's turned by an angle up to ``scale`` x 180 deg
        about a random axis (at 1: uniformly random, as configured); with ``curriculum_spawn_motion``
        the spawn speed and spin are ``scale`` times the configured ones too. 0: still goals, spawned
        aligned (and at rest)."""
        if not (np.isfinite(scale) and 0.0 <= scale <= 1.0):
            raise ValueError(f"curriculum scale must lie in [0, 1], got {scale}")
        self.curriculum = float(scale)
        if self.walk is not None:
            self._set_walk_step_range()
        else:
            self.paths.speed = self.config.goal_speed * scale

    def _set_walk_step_range(self) -> None:
        """The walk's step range per env, [N, 1] each: the configured one x curriculum x this episode's factor."""
        lo, hi = self._walk_step_range
        scale = self.curriculum * self._walk_speed
        self.walk.step_range = (lo * scale, hi * scale)

    def _walk_noise(self) -> np.ndarray:
        """[N, K, 4] uniforms for one random-walk step: each env draws blocks of 256 steps from its
        own generator, so the stream of env i does not depend on the batch."""
        if self._noise_pos >= self._noise.shape[1]:
            self._noise = np.stack([r.random((256, self.n_agents, 4)) for r in self._rngs], axis=0)
            self._noise_pos = 0
        out = self._noise[:, self._noise_pos]
        self._noise_pos += 1
        return out

    # ------------------------------------------------------------------ step
    def step(self, action: np.ndarray) -> StepResult:
        """Advance every env by one control step under actions [N, K, 8] in [-1, 1]."""
        with single_threaded_blas():  # threaded products (coverage culling, patch distances) would slow the physics: sim/threads.py
            return self._step(action)

    def _step(self, action: np.ndarray) -> StepResult:
        action = self.world._check_array("action", action, (self.n_envs, self.n_agents, NUM_THRUSTERS))
        all_active = self.active.all()
        command = action if all_active else np.where(self.active[..., None], action, -1.0)  # frozen agents fire nothing
        if self.config.safety.enabled:
            command, self.safety_intervened = self.safety.apply(self.world, command, *self._target_clearance_and_normal())
        self.world._advance(command)  # checked above
        if not all_active:
            self._freeze_inactive()
        self._rotation = quat_to_matrix(self.world.quaternion)
        if self.walk is not None:  # the goals' field query rides along with the agents' (one call)
            heading, goal_points = self.walk.propose(self._walk_noise(), self.standoff + 0.5 if self.field is not None else None)
            status, goal_field = self._check_collisions(goal_points)
            self.walk.commit(heading, goal_points, goal_field, self.standoff + 0.5)
        else:  # paths: goals follow from each env's time
            status = self._check_collisions()[0]
        self._refresh_goals()
        self._status = status
        newly = self.monitor.update(status, self.world.step_count) & self.active
        u = self.world.thrust_fraction
        components = self._rewards(action, u)
        if self.inspect:
            components["collision"] = self.weights.collision * newly
        reward = sum(components.values())
        if not all_active:  # frozen agents earn nothing
            reward = reward * self.active
            for key in components:
                components[key] = components[key] * self.active
        self.episode_return += reward
        self.previous_action = action.copy() if all_active else np.where(self.active[..., None], action, 0.0)
        self.previous_thrust = u.copy()

        terminated = newly.copy()
        truncated = np.repeat((self.world.step_count >= self.episode_limit)[:, None], self.n_agents, axis=1)
        info = {"reward_terms": components, "collided": newly, "active": self.active.copy(),
                "goal_distance": self._goal_distance}  # from the rewards' goal errors: nothing has moved since
        if self.coverage is not None:
            info["coverage"] = self.coverage.coverage()
            info["coverage_reachable"] = self.coverage.coverage_reachable()

        # what a collided agent saw before it respawns (or its env resets): the last frame of its stream
        before = self._observe() if self.config.auto_reset and newly.any() and self.config.collision != "freeze" else None
        self._handle_collisions(newly)
        done_envs = truncated[:, 0] | (~self.active).all(axis=1)
        observation = self._observe()
        info["reset_envs"] = np.zeros(self.n_envs, dtype=bool)
        if self.config.auto_reset:
            final = observation.copy()
            if before is not None:
                ended = np.repeat(newly.any(axis=1, keepdims=True), self.n_agents, axis=1) if self.config.collision == "reset_env" else newly
                final[ended] = before[ended]
            info["final_observation"] = final
            if done_envs.any():
                info["reset_envs"] = done_envs
                observation = self.reset(np.flatnonzero(done_envs))
        return StepResult(observation, reward.astype(np.float32), terminated, truncated, info)

    def _target_clearance_and_normal(self) -> tuple[np.ndarray, np.ndarray]:
        """Each agent's clearance to the target [N, K] m and the unit direction away from it [N, K, 3]."""
        if self.field is None:  # free space: only teammates to keep clear of
            return np.full((self.n_envs, self.n_agents), np.inf), np.zeros((self.n_envs, self.n_agents, 3))
        # inspect already queried the field at these positions for the observation
        normal = self._surface_normal if self.inspect else self.field.query(self.world.position)[1]
        return self._status.target_distance, normal

    def _check_collisions(self, also_at: np.ndarray | None = None):
        """Collision status of every agent, and the field (distance, gradient, error) at the
        points ``also_at`` [S, 3] when given (None otherwise), from the same query. The field
        is queried only where it can matter: the distance is 1-Lipschitz, so a clearance bound
        minus the distance moved since it was taken stays a bound (inspect queries everyone
        anyway, for the observation)."""
        w, radius = self.world, self.world._radius
        pos = w.position
        if self.field is None:
            return self.checker.check(pos, w.quaternion, w.morphologies, radius, rotation=self._rotation), None
        extra = None if also_at is None or len(also_at) == 0 else also_at
        if self.inspect:
            queried = np.ones(pos.shape[:2], dtype=bool)
        else:
            d, err, queried = np.empty(pos.shape[:2]), np.zeros(pos.shape[:2]), np.empty(pos.shape[:2], dtype=bool)
            _clearance_from_bounds(pos, self._bound, self._bound_at, radius, self.config.safety_margin + 1.0, d, queried)
        m = int(queried.sum())
        points = pos[queried] if extra is None else np.concatenate([pos[queried], extra])
        found = None
        if len(points):
            dq, normal, eq = self.field.query(points)
            found = (dq[m:], normal[m:], eq[m:]) if extra is not None else None
            if self.inspect:
                d, err = dq[:m].reshape(pos.shape[:2]), eq[:m].reshape(pos.shape[:2])
                self._surface_distance, self._surface_normal = d, normal[:m].reshape(pos.shape)
            elif m:
                _fold_in_queries(queried, dq, eq, pos, radius, d, err, self._bound, self._bound_at)
        status = self.checker.check(pos, w.quaternion, w.morphologies, radius, field_values=(d, err), rotation=self._rotation)
        return status, found

    def sync(self) -> None:
        """Recompute derived state after the world was edited directly (poses set by hand)."""
        self._rotation = quat_to_matrix(self.world.quaternion)
        self._bound[:] = -np.inf
        self._status = self._check_collisions()[0]

    def _freeze_inactive(self) -> None:
        if self.active.all():
            return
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
            else:  # respawn near the goal, clear of teammates
                self._respawn(i, j)
        self._rotation = quat_to_matrix(self.world.quaternion)
        self._status = self._check_collisions()[0]

    def _respawn(self, i: int, j: int) -> None:
        rng, cfg = self._rngs[i], self.config
        others = np.delete(self.world.position[i], j, axis=0)
        for _ in range(50):
            p = self.goal_position[i, j] + rng.uniform(-cfg.spawn_offset, cfg.spawn_offset, 3)
            if len(others) == 0 or np.linalg.norm(others - p, axis=1).min() >= cfg.min_separation:
                break
        q = rng.normal(size=4)
        self.world.set_agent_state(i, j, p, q / np.linalg.norm(q))
        self.monitor.collided[i, j] = False

    # ------------------------------------------------------------------ rewards
    def _goal_error(self) -> tuple[np.ndarray, np.ndarray]:
        """Goal offset in the body frame [N, K, 3] and goal attitude in the body frame [N, K, 3, 3]
        (and, in ``_goal_distance``, the distance [N, K] m)."""
        offset, rel, self._goal_distance = terms.goal_error(self._rotation, self.world.position, self.goal_position, self.goal_rotation)
        return offset, rel

    def _rewards(self, action: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
        offset, rel = self._goal_error()
        self._goal_error_cache = (offset, rel)
        out = terms.tracking_rewards(self.weights, action, u, self.previous_thrust, offset, rel, self.world.angular_velocity_body)
        if self.inspect:
            out["coverage"] = np.zeros((self.n_envs, self.n_agents))
            due = self.world.step_count % self._coverage_every == 0
            if due.any():
                upd = self.coverage.update(self.world.position, self.world.quaternion, self.world.time, active=self.active & self.camera_on & due[:, None])
                out["coverage"] = self.weights.coverage * np.broadcast_to(upd.new_area_fraction[:, None], out["coverage"].shape).copy()
                env, face = np.divmod(upd.new_faces, self.coverage.seen.shape[1])
                n_patch = len(self.patch_centres)
                self._unseen_area -= np.bincount(env * n_patch + self._face_patch[face], weights=self._face_weight[face],
                                                 minlength=self.n_envs * n_patch).reshape(self.n_envs, n_patch)
            clearance = np.minimum(self._status.target_distance, self._status.agent_distance)
            out["proximity"] = self.weights.proximity * terms.proximity_penalty(clearance, self.config.safety_margin)
        return out

    # ------------------------------------------------------------------ observations
    def _observe(self) -> np.ndarray:
        w = self.world
        rotation = self._rotation
        cached, self._goal_error_cache = self._goal_error_cache, None
        offset, rel = cached if cached is not None else self._goal_error()
        v_body = terms.to_body(rotation, w.linear_velocity)
        parts = [terms.tracking_observation(self.previous_action, v_body, w.angular_velocity_body, offset, rel)]
        if self.config.observe_goal_velocity:
            parts.append(terms.to_body(rotation, self.goal_velocity))
        if self.inspect:
            parts.append(self._inspect_observation(rotation))
        obs = np.concatenate(parts, axis=-1, dtype=np.float32) if len(parts) > 1 else parts[0]
        return obs if self.active.all() else np.where(self.active[..., None], obs, np.float32(0.0))

    def _inspect_observation(self, rotation: np.ndarray) -> np.ndarray:
        w, n, k = self.world, self.n_envs, self.n_agents
        pos, vel = w.position, w.linear_velocity
        d, grad = self._surface_distance, self._surface_normal
        surface = np.concatenate([d[..., None], terms.to_body(rotation, -grad)], axis=-1)
        # nearest teammates: relative position and velocity in the body frame, and a mask
        m = self.config.neighbors
        mates = terms.nearest_teammates(pos, vel, rotation, self.active, m)
        progress = np.repeat(self.coverage.coverage_reachable()[:, None, None], k, axis=1)
        return np.concatenate([surface, mates.reshape(n, k, -1), progress, self._unseen_direction(rotation)], axis=-1)

    def _build_unseen_patches(self) -> None:
        """Group the coverage faces into clusters once (area-weighted k-means, seeded)."""
        mesh, p = self.coverage.mesh, self.config.unseen_patches
        c = mesh.centroids
        rng = np.random.default_rng(0)
        centres = c[rng.choice(len(c), size=min(p, len(c)), replace=False, p=mesh.areas / mesh.areas.sum())]
        for _ in range(20):
            label = np.argmin(((c[:, None] - centres[None]) ** 2).sum(-1), axis=1)
            for j in range(len(centres)):
                members = label == j
                if members.any():
                    centres[j] = np.average(c[members], axis=0, weights=mesh.areas[members])
        self.patch_centres = centres
        self._face_patch = label
        self._face_weight = mesh.areas * self.coverage.reachable  # reachable area of each face
        self._patch_reachable = np.bincount(label, weights=self._face_weight, minlength=len(centres))
        self._patch_area = np.maximum(self._patch_reachable, 1e-12)
        # unseen reachable area per (env, patch), kept up to date from each update's new faces:
        # O(new faces) per update instead of a [N, F] x [F, P] product (whose threaded BLAS
        # workers then spin and take a core from the physics)
        self._unseen_area = np.tile(self._patch_reachable, (self.n_envs, 1))

    def _unseen_direction(self, rotation: np.ndarray) -> np.ndarray:
        """Body-frame direction [3], distance and unseen fraction of the nearest patch with unseen reachable area."""
        self._unseen_fraction = self._unseen_area / self._patch_area
        return terms.nearest_open_patch(self.world.position, rotation, self.patch_centres, self._unseen_fraction)

    def state(self, observation: np.ndarray | None = None) -> np.ndarray:
        """Global state for centralized critics: every agent's observation and the team coverage, [N, S].
        ``observation`` [N, K, D], if given, is the current one (a step's result): not computed again."""
        obs = (self._observe() if observation is None else observation).reshape(self.n_envs, -1)
        if self.inspect:
            obs = np.concatenate([obs, self.coverage.coverage_reachable()[:, None].astype(np.float32)], axis=1)
        return obs

    def close(self) -> None:
        self.world.close()


@numba.njit(cache=True)
def _clearance_from_bounds(pos, bound, bound_at, radius, within, d, queried):
    """Field distances [N, K] implied by each agent's clearance bound less the distance moved
    since it was taken (into ``d``), and which agents must query the field instead (the bound
    is under ``within``)."""
    for i in range(pos.shape[0]):
        for j in range(pos.shape[1]):
            g0, g1, g2 = pos[i, j, 0] - bound_at[i, j, 0], pos[i, j, 1] - bound_at[i, j, 1], pos[i, j, 2] - bound_at[i, j, 2]
            b = bound[i, j] - np.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
            queried[i, j] = b < within
            d[i, j] = b + radius[i, j]


@numba.njit(cache=True)
def _fold_in_queries(queried, dq, eq, pos, radius, d, err, bound, bound_at):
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
