"""Each agent's goal and spawn: random walks or fixed paths, look-at attitudes, held goals, the curriculum.

The :class:`GoalPlanner` holds every goal of a batch, [N, K, ...], and draws its episodes'
paths, walk starts and spawn states from each env's own generator (passed in by the env), so
env i draws the same in any batch.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from avist_ma.assets.targets import Target
from avist_ma.envs.config import EnvConfig
from avist_ma.envs.orbits import contour_orbit, orbit_normals, smooth_directions
from avist_ma.envs.paths import (
    PATTERNS,
    PathGoals,
    RandomWalkGoals,
    look_rotation,
    pattern_polyline,
    place_pattern,
    random_rotation,
)
from avist_ma.safety.sdf import SignedDistanceField
from avist_ma.sim.rotations import quat_to_matrix

PATH_POINTS = 2048
"""Samples per goal path (equal arc length)."""


class GoalPlanner:
    """Goals of N envs x K agents: position [N, K, 3] m, attitude [N, K, 3, 3] (body to world), velocity [N, K, 3]
    m/s."""

    def __init__(
        self,
        config: EnvConfig,
        n_envs: int,
        target: Target | None,
        field: SignedDistanceField | None,
        largest_radius: float,
        control_dt: float,
    ) -> None:
        n, k = n_envs, config.n_agents
        self.config, self.n_envs, self.n_agents = config, n, k
        self.target, self.field = target, field
        self.standoff = target.standoff if target is not None else 0.0
        self.largest_radius = largest_radius
        """Circumradius of the largest morphology in the set, m (spawns keep it clear of the standoff)."""
        self.control_dt = control_dt
        self.look = config.task == "inspect" or config.look_at_target
        """Goal attitudes point the camera at the target (``look_at``), not along the path."""
        self.kind = config.resolved_goal
        self.walk = RandomWalkGoals(n, k) if self.kind == "random_walk" else None
        self._walk_step_range = self.walk.step_range if self.walk is not None else None
        self.curriculum = 1.0
        """Difficulty in [0, 1] (1: the task as configured); see :meth:`set_curriculum`."""
        self._speed_scale = (
            1.0  # the goal speeds' share of the curriculum (1 where set_curriculum left them as configured)
        )
        self._walk_speed = np.ones((n, 1))  # per env: this episode's factor on the walk's step range
        if self.walk is not None:
            self._set_walk_step_range()
        self.learned = self.kind == "learned"
        """Goals set from outside every step (:meth:`hold_all`: the inspector's decision level)."""
        self.paths = (
            PathGoals(np.zeros((n, k, PATH_POINTS, 3)), np.ones((n, k)), config.goal_speed)
            if self.walk is None and not self.learned
            else None
        )
        if self.kind == "orbit":
            self._orbits = self._build_orbits()
            pts = np.stack([p for p, _ in self._orbits])
            self._orbit_look = smooth_directions(-field.query(pts.reshape(-1, 3))[1].reshape(pts.shape))
        self.up = np.asarray(config.up, dtype=float) / np.linalg.norm(config.up)
        """World vector that fixes the roll of look-at and walk goals (unit)."""
        self._goal_up = np.tile(self.up, (n, k, 1))  # per agent: fixed patterns may use their plane's normal
        mount = quat_to_matrix(np.asarray(config.coverage.camera.mount_quaternion, dtype=float))
        self._camera_mount = mount if self.look and not np.allclose(mount, np.eye(3)) else None
        self.position = np.zeros((n, k, 3))
        self.rotation = np.tile(np.eye(3), (n, k, 1, 1))
        self.velocity = np.zeros((n, k, 3))
        """World-frame velocity of each goal, m/s (zero for held goals)."""
        self.held = np.zeros((n, k), dtype=bool)
        """Agents whose goal is a fixed pose (:meth:`hold`) until their env resets."""
        self._held_position = np.zeros((n, k, 3))
        self._held_rotation = np.tile(np.eye(3), (n, k, 1, 1))
        self._held_velocity = np.zeros((n, k, 3))
        self.forget_noise()

    # ------------------------------------------------------------------ episodes
    def new_episode(self, i: int, rng: np.random.Generator) -> None:
        """Goal paths (or random-walk starts) of env ``i``, agents' starts apart from each other."""
        cfg, k = self.config, self.n_agents
        self.held[i] = False
        if (
            self.walk is not None and cfg.walk_speed_spread > 0
        ):  # drawn only with a spread: the reference streams stay as they were
            self._walk_speed[i] = rng.uniform(1.0 - cfg.walk_speed_spread, 1.0)
            self._set_walk_step_range()
        for _ in range(100):
            if self.learned:  # start off a random stretch of surface (area-weighted), outside the standoff
                mesh = self.target.mesh
                faces = rng.choice(len(mesh.faces), size=k, p=mesh.area_faces / mesh.area_faces.sum())
                lift = self._spawn_clearance(cfg.inspector.clearance)
                starts = self.push_outside(
                    mesh.triangles_center[faces] + mesh.face_normals[faces] * lift, extra=cfg.inspector.clearance
                )
                if not self.outside(starts, extra=cfg.inspector.clearance).all():
                    continue  # lifted into a gap with no room (between parts, in a thin plate's plane): draw again
                self.hold_all(starts, self.look_at_surface(starts), np.zeros((k, 3)), env=i)
            elif self.walk is not None:
                starts = rng.uniform(-cfg.spawn_box, cfg.spawn_box, (k, 3))
                if self.field is not None:
                    starts = self.push_outside(starts)
                    if not self.outside(starts).all():
                        continue
                heading = rng.normal(size=(k, 3))
                heading /= np.linalg.norm(heading, axis=1, keepdims=True)
                self.walk.position[i], self.walk.heading[i] = starts, heading
                lo, hi = self.walk.step_range
                self.walk.step[i] = 0.5 * (lo[i, 0] + hi[i, 0])
                self.walk.forget([i])
            else:
                points, length, phase, normals = self._episode_paths(rng)
                if not self.look and cfg.pattern_up == "plane" and self.kind != "orbit":
                    self._goal_up[i] = normals
                look = None
                if self.look and cfg.look_at == "surface":  # fixed paths: look directions once per episode
                    if self.kind == "orbit":
                        look = self._orbit_look  # the same orbits in every env: computed once
                    else:
                        look = smooth_directions(-self.field.query(points.reshape(-1, 3))[1].reshape(points.shape))
                self.paths.set(i, points, length, phase, look)
                starts = self.paths.sample(np.zeros(self.n_envs))[0][i]
            gaps = np.linalg.norm(starts[:, None] - starts[None], axis=-1) + np.eye(k) * 1e9
            if gaps.min() >= cfg.min_separation + 2 * cfg.spawn_offset * np.sqrt(3):
                return
        raise RuntimeError(
            f"could not place {k} agents {cfg.min_separation} m apart and clear of the target in 100 tries; "
            f"lower min_separation"
        )

    def _spawn_clearance(self, extra: float) -> float:
        return self.standoff + 2.0 * self.config.spawn_offset * np.sqrt(3) + self.largest_radius + extra

    def push_outside(self, points: np.ndarray, extra: float = 0.0) -> np.ndarray:
        """Move points closer than standoff + spawn slack (+ ``extra``) to the target out along the field's gradient."""
        return self.field.push_out(points, self._spawn_clearance(extra), slack=0.1)

    def outside(self, points: np.ndarray, extra: float = 0.0) -> np.ndarray:
        """Whether ``points`` [..., 3] are standoff + spawn slack (+ ``extra``) clear of the target, [...] bool (a
        push along the gradient falls short where the gradient vanishes: midway between parts, in a plate's plane)."""
        d, _, err = self.field.query(points)
        return d - err >= self._spawn_clearance(extra)

    def _episode_paths(self, rng):
        k, cfg = self.n_agents, self.config
        points = np.zeros((k, PATH_POINTS, 3))
        length = np.zeros(k)
        phase = np.zeros(k)
        normals = np.tile([0.0, 0.0, 1.0], (k, 1))
        for j in range(k):
            if self.kind == "orbit":
                points[j], length[j] = self._orbits[j]
                phase[j] = rng.uniform(0.0, length[j])
                continue
            pattern = self.kind if self.kind in PATTERNS else PATTERNS[rng.integers(len(PATTERNS))]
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
        distance = self.standoff + 1.0 + 2.0 * self.config.spawn_offset * np.sqrt(3) + self.largest_radius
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

    def spawn_states(self, ids, rngs: list[np.random.Generator]):
        """Spawn position, quaternion, velocity and angular velocity of envs ``ids``, each [len(ids), K, ...]."""
        cfg, k = self.config, self.n_agents
        motion = (
            self.curriculum if cfg.curriculum_spawn_motion else 1.0
        )  # same draws either way: only their scale changes
        pos, quat, vel, spin = [], [], [], []
        for i in ids:
            rng = rngs[i]
            pos.append(self.position[i] + rng.uniform(-cfg.spawn_offset, cfg.spawn_offset, (k, 3)))
            q = rng.normal(size=(k, 4))
            q /= np.linalg.norm(q, axis=1, keepdims=True)
            if (
                self.curriculum < 1.0 and cfg.curriculum_spawn_attitude
            ):  # near the goal attitude: a turn of up to curriculum x 180 deg
                axis = q[:, 1:] / np.maximum(np.linalg.norm(q[:, 1:], axis=1, keepdims=True), 1e-12)
                angle = rng.uniform(0.0, np.pi * self.curriculum, k)
                xyzw = (Rotation.from_matrix(self.rotation[i]) * Rotation.from_rotvec(axis * angle[:, None])).as_quat()
                q = xyzw[:, [3, 0, 1, 2]]  # MuJoCo's (w, x, y, z)
            quat.append(q)
            vel.append(rng.uniform(-cfg.spawn_speed, cfg.spawn_speed, (k, 3)) * motion)
            spin.append(np.deg2rad(rng.uniform(-cfg.spawn_spin_deg, cfg.spawn_spin_deg, (k, 3))) * motion)
        return np.array(pos), np.array(quat), np.array(vel), np.array(spin)

    # ------------------------------------------------------------------ per step
    def refresh(self, step_count: np.ndarray) -> None:
        """Goal positions and attitudes at each env's current time (``step_count`` [N] control steps)."""
        if self.learned:
            self.position, self.rotation, self.velocity = (
                self._held_position.copy(),
                self._held_rotation.copy(),
                self._held_velocity.copy(),
            )
            return
        surface_look = self.look and self.config.look_at == "surface"
        if self.walk is not None:
            self.position = self.walk.position.copy()
            forward = self.walk.heading
            self.velocity = self.walk.heading * (self.walk.step / self.control_dt)[..., None]
            if surface_look:
                forward = -self.field.query(self.position)[1]
        else:
            t = step_count * self.control_dt
            if surface_look:
                self.position, tangent, forward = self.paths.sample(t, with_attribute=True)
            else:
                self.position, tangent = self.paths.sample(t)
                forward = tangent
            self.velocity = tangent * self.paths.speed
        if self.look and not surface_look:
            forward = self.target.mesh.bounds.mean(axis=0) - self.position
        look = look_rotation(forward, self._goal_up)
        if self._camera_mount is not None:  # the camera, not the body, must look: undo the camera mount
            look = look @ self._camera_mount.T
        self.rotation = look
        if self.held.any():
            self.position = np.where(self.held[..., None], self._held_position, self.position)
            self.rotation = np.where(self.held[..., None, None], self._held_rotation, self.rotation)
            self.velocity = np.where(self.held[..., None], 0.0, self.velocity)

    def propose_walk(self, rngs: list[np.random.Generator]):
        """The random walk's next heading and goal points [N*K, 3] where the field must be read (see
        ``commit_walk``)."""
        return self.walk.propose(self._walk_noise(rngs), self.standoff + 0.5 if self.field is not None else None)

    def commit_walk(self, heading, points, field_values) -> None:
        self.walk.commit(heading, points, field_values, self.standoff + 0.5)

    def _walk_noise(self, rngs: list[np.random.Generator]) -> np.ndarray:
        """[N, K, 4] uniforms for one random-walk step: each env draws blocks of 256 steps from its
        own generator, so the stream of env i does not depend on the batch."""
        if self._noise_pos >= self._noise.shape[1]:
            self._noise = np.stack([r.random((256, self.n_agents, 4)) for r in rngs], axis=0)
            self._noise_pos = 0
        out = self._noise[:, self._noise_pos]
        self._noise_pos += 1
        return out

    def forget_noise(self) -> None:
        """Drop the buffered walk draws (after a reseed)."""
        self._noise, self._noise_pos = np.zeros((self.n_envs, 0, self.n_agents, 4)), 0

    # ------------------------------------------------------------------ set by hand
    def hold(self, env: int, agent: int, position, rotation=None) -> None:
        """Hold one agent's goal at a fixed pose (body-to-world ``rotation``, default: the camera
        looking at the nearest target surface, or identity in free space) until its env resets."""
        position = np.asarray(position, dtype=float).reshape(3)
        if rotation is None:
            rotation = self.look_at_surface(position[None])[0] if self.field is not None else np.eye(3)
        rotation = np.asarray(rotation, dtype=float).reshape(3, 3)
        if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6) or np.linalg.det(rotation) < 0:
            raise ValueError("goal rotation must be a proper rotation matrix")
        self.held[env, agent] = True
        self._held_position[env, agent], self._held_rotation[env, agent] = position, rotation

    def hold_all(
        self, position: np.ndarray, rotation: np.ndarray, velocity: np.ndarray, env: int | None = None
    ) -> None:
        """Set every agent's goal (of env ``env``, or of all envs): position [.., K, 3] m, attitude
        [.., K, 3, 3], velocity [.., K, 3] m/s (``goal=learned``: the decision level's goals)."""
        where = slice(None) if env is None else env
        self._held_position[where], self._held_rotation[where], self._held_velocity[where] = (
            position,
            rotation,
            velocity,
        )
        if self.learned:
            self.refresh(None)

    def look_at_surface(self, points: np.ndarray) -> np.ndarray:
        """Goal attitudes [..., 3, 3] that point the camera at the nearest surface from ``points`` [..., 3]."""
        return self.look_along(self.surface_direction(points))

    def surface_direction(self, points: np.ndarray) -> np.ndarray:
        """Unit vectors [..., 3] from ``points`` [..., 3] toward the nearest surface."""
        return -self.field.query(points.reshape(-1, 3))[1].reshape(points.shape)

    def look_along(self, forward: np.ndarray) -> np.ndarray:
        """Goal attitudes [..., 3, 3] that point the camera along the unit vectors ``forward`` [..., 3]."""
        look = look_rotation(forward, self.up)
        return look @ self._camera_mount.T if self._camera_mount is not None else look

    def set_curriculum(self, scale: float, goal_speeds: bool = True) -> None:
        """Goal speeds at ``scale`` x the configured ones (unless ``goal_speeds`` is false), spawn
        attitudes near the goal's below 1 (see :meth:`avist_ma.envs.core.BatchedEnv.set_curriculum`)."""
        if not (np.isfinite(scale) and 0.0 <= scale <= 1.0):
            raise ValueError(f"curriculum scale must lie in [0, 1], got {scale}")
        self.curriculum = float(scale)
        self._speed_scale = float(scale) if goal_speeds else 1.0
        if self.walk is not None:
            self._set_walk_step_range()
        elif self.paths is not None:
            self.paths.speed = self.config.goal_speed * self._speed_scale

    def _set_walk_step_range(self) -> None:
        """The walk's step range per env, [N, 1] each: the configured one x curriculum x this episode's factor."""
        lo, hi = self._walk_step_range
        scale = self._speed_scale * self._walk_speed
        self.walk.step_range = (lo * scale, hi * scale)
