"""The classical baseline: shaped PD tracking of position and attitude, then thrust allocation.

No learning. Each control step, per agent:

1. Position loop (world frame): a velocity command toward the goal, linear near it and
   ``sqrt(2 a e)`` far from it (the speed from which the authority ``a`` still stops in
   time), plus the goal's own velocity; the acceleration command is a gain on the velocity
   error plus the goal's acceleration, clipped to the authority. Goal velocity,
   acceleration and angular velocity come from finite differences of the goal stream, so
   the controller works for any goal generator.
2. Attitude loop (body frame): the same shaping on the rotation vector from the body to
   the goal attitude, then torque = I alpha + w x I w.
   With reaction wheels (``env.world.wheels``) the core's attitude controller turns the craft and this
   loop asks the thrusters for no torque.
3. :class:`ThrustAllocator`: the nonnegative thrusts (each at most P) of least total
   thrust that produce the wanted body wrench exactly; where no thrusts in the box can,
   the cheapest nonnegative solution scaled down so the largest thrust is P (the wrench's
   direction is kept).

It acts through the same interface as a learned policy: ``act(env, obs)`` returns actions
[N, K, 8] in [-1, 1] for a :class:`~avist_ma.envs.core.BatchedEnv`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from itertools import combinations

import numba
import numpy as np
from scipy.linalg import null_space
from scipy.spatial.transform import Rotation

from avist_ma.assets.spacecraft import NUM_THRUSTERS, Morphology, max_pure_wrench
from avist_ma.sim.rotations import clip_norm, quat_to_matrix, shaped_rate


@dataclass(frozen=True)
class ControllerConfig:
    """Gains of the tracking controller, as bandwidths so they suit every morphology."""

    position_bandwidth: float = 2.0
    """Natural frequency of the position loop, rad/s (critically damped)."""
    attitude_bandwidth: float = 2.0
    """Natural frequency of the attitude loop, rad/s (critically damped)."""
    authority_fraction: float = 0.9
    """Share of each morphology's pure-force (pure-torque) authority the loops may ask for."""
    feedforward: bool = True
    """Add the goal's velocity, acceleration and angular velocity (finite differences)."""
    translation_feedforward: bool = True
    """With ``feedforward``, add the goal's velocity and acceleration (False: its angular velocity alone). Off,
    the position loop alone pulls the craft along a moving goal, a lag of speed / (bandwidth / 2) behind it, and
    does not chase the steps of a goal's velocity that are beyond the thrusters' authority (the inspector's
    decisions ask up to 0.5 m/s in 1 s of a craft that has about 0.13 m/s^2): chasing them, the craft falls
    behind, then overshoots the goal's speed to catch up and brakes back, half again the goal's own velocity
    change (``env.inspector.pilot_feedforward``)."""
    feedforward_filter_s: float = 0.5
    """Time constant of the low-pass on the fed-forward acceleration and angular velocity, s:
    goal paths are polylines and look-at attitudes switch between surfaces, so the raw
    differences spike, and chasing the spikes burns fuel for no tracking gain."""

    def __post_init__(self) -> None:
        for key in ("position_bandwidth", "attitude_bandwidth"):
            value = getattr(self, key)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"controller.{key} must be a positive frequency in rad/s, got {value}")
        if not (np.isfinite(self.feedforward_filter_s) and self.feedforward_filter_s >= 0):
            raise ValueError(
                f"controller.feedforward_filter_s must be a time >= 0 in s, got {self.feedforward_filter_s}"
            )
        if not 0 < self.authority_fraction <= 1:
            raise ValueError(f"controller.authority_fraction must lie in (0, 1], got {self.authority_fraction}")


# ----------------------------------------------------------------------------- allocation
@cache
def _morphology_tables(m: Morphology) -> dict[str, np.ndarray | float]:
    """Per morphology: wrench matrix, pseudo-inverse, null space and authority limits."""
    w = m.wrench_matrix
    axes = np.vstack([np.eye(6), -np.eye(6)])
    reach = np.array([max_pure_wrench(w, d, m.max_thrust) for d in axes])  # N on 3 force axes, N m on 3 torque axes
    inertia = m.inertia
    return {
        "mass": float(m.mass),
        "pinv": np.linalg.pinv(w),
        "null": null_space(w),  # [8, 2]: the layout spans the wrench space, so rank 6
        "p": float(m.max_thrust),
        "accel": float(reach[[0, 1, 2, 6, 7, 8]].min() / m.mass),
        "alpha": float(reach[[3, 4, 5, 9, 10, 11]].min() / np.linalg.eigvalsh(inertia).max()),
        "inertia": inertia,
    }


_PAIRS = np.array(list(combinations(range(2 * NUM_THRUSTERS), 2)))  # constraint pairs: vertices of the 2D LP
_LOWER_PAIRS = np.array(list(combinations(range(NUM_THRUSTERS), 2)))


def _min_fuel_vertex(f0, null, p, rows, upper: bool):
    """Vertices of {z : lo <= f0 + N z <= hi} from pairs of active constraints, the cheapest feasible one.

    f0 [M, 8], null [M, 8, 2], p [M]; returns thrusts [M, 8] (zeros where none) and which rows had a feasible vertex.
    """
    f = np.zeros_like(f0)
    found = np.zeros(len(f0), dtype=bool)
    _min_fuel_vertex_kernel(
        np.ascontiguousarray(f0),
        np.ascontiguousarray(null),
        np.ascontiguousarray(p, dtype=np.float64),
        rows,
        upper,
        f,
        found,
    )
    return f, found


@numba.njit(cache=True)
def _min_fuel_vertex_kernel(f0, null, p, rows, upper, out, found):
    """Constraint i < T is thrust_i >= 0 (N_i z = -f0_i), i >= T is thrust_(i-T) <= P; each pair in ``rows``
    of active constraints gives one vertex z; the feasible one of least total thrust goes to ``out``."""
    n_thr = f0.shape[1]
    f = np.empty(n_thr)
    for m in range(f0.shape[0]):
        best = np.inf
        tol = 1e-9 * p[m]
        for c in range(rows.shape[0]):
            i, j = rows[c, 0], rows[c, 1]
            a0, a1, b0, b1 = null[m, i % n_thr, 0], null[m, i % n_thr, 1], null[m, j % n_thr, 0], null[m, j % n_thr, 1]
            ra = -f0[m, i] if i < n_thr else p[m] - f0[m, i - n_thr]
            rb = -f0[m, j] if j < n_thr else p[m] - f0[m, j - n_thr]
            det = a0 * b1 - a1 * b0
            if abs(det) <= 1e-12:
                continue
            z0, z1 = (ra * b1 - rb * a1) / det, (a0 * rb - b0 * ra) / det
            cost, feasible = 0.0, True
            for t in range(n_thr):
                v = f0[m, t] + null[m, t, 0] * z0 + null[m, t, 1] * z1
                if v < -tol or (upper and v > p[m] + tol):
                    feasible = False
                    break
                f[t] = v
                cost += v
            if feasible and cost < best:
                best = cost
                out[m, :] = f
        found[m] = best < np.inf


def allocate(wrench: np.ndarray, pinv: np.ndarray, null: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Thrusts [M, 8] in [0, P] for body wrenches [M, 6] ([F; tau] about the centre of mass).

    Exact solutions f = W^+ wrench + N z span a plane (the null space N of the 6 x 8 wrench
    matrix is 2D), so least total thrust is a linear program in z, solved by visiting its
    vertices (two active bounds each), all rows at once. ``pinv`` [M, 8, 6] and ``null``
    [M, 8, 2] come from :func:`_morphology_tables`, ``p`` [M] is each row's thrust limit.
    """
    f0 = np.einsum("mtd,md->mt", pinv, wrench)
    f, inside = _min_fuel_vertex(f0, null, p, _PAIRS, upper=True)
    if not inside.all():  # out of reach: the cheapest nonnegative solution, scaled into the box
        g, _ = _min_fuel_vertex(f0[~inside], null[~inside], p[~inside], _LOWER_PAIRS, upper=False)
        peak = g.max(axis=1)
        f[~inside] = g * np.minimum(1.0, p[~inside] / np.maximum(peak, 1e-300))[:, None]
    return np.clip(f, 0.0, p[:, None])


class ThrustAllocator:
    """Tables of a team layout [N][K] of morphologies, stacked for :func:`allocate`."""

    def __init__(self) -> None:
        self._key = None

    def tables(self, morphologies: list[list[Morphology]]) -> dict[str, np.ndarray]:
        key = tuple(id(m) for team in morphologies for m in team)
        if key != self._key:
            rows = [_morphology_tables(m) for team in morphologies for m in team]
            self._tables = {name: np.array([r[name] for r in rows]) for name in rows[0]}
            self._key = key
        return self._tables

    def __call__(self, morphologies, wrench: np.ndarray) -> np.ndarray:
        """Thrusts in N [N, K, 8] for body wrenches [N, K, 6]."""
        t = self.tables(morphologies)
        n, k = wrench.shape[:2]
        f = allocate(wrench.reshape(n * k, 6), t["pinv"], t["null"], t["p"])
        return f.reshape(n, k, NUM_THRUSTERS)


# ----------------------------------------------------------------------------- control laws
class TrackingController:
    """The baseline controller over a :class:`~avist_ma.envs.core.BatchedEnv` (reads its state and goals)."""

    def __init__(self, config: ControllerConfig = ControllerConfig()) -> None:
        self.config = config
        self.allocator = ThrustAllocator()
        self._previous = None  # goal stream of the last call: (step_count, position, velocity, rotation)

    def reset(self) -> None:
        self._previous = None

    def act(self, env, obs: np.ndarray | None = None) -> np.ndarray:
        """Actions [N, K, 8] for the env's current state and goals."""
        w = env.world
        return self.command(
            w.morphologies,
            w.step_count,
            w.control_dt,
            w.position,
            w.quaternion,
            w.linear_velocity,
            w.angular_velocity_body,
            env.goal_position,
            env.goal_rotation,
            w.config.thrust_map,
            attitude=not w.config.wheels.enabled,
        )

    __call__ = act

    def command(
        self,
        morphologies,
        step_count,
        dt,
        position,
        quaternion,
        velocity,
        omega_body,
        goal_position,
        goal_rotation,
        thrust_map="clip",
        attitude: bool = True,
    ) -> np.ndarray:
        """Actions [N, K, 8] from states and goals given as arrays (the controller's pure core). ``attitude=False``
        (reaction wheels fly the attitude, ``env.world.wheels``): a pure force, no torque."""
        cfg = self.config
        t = self.allocator.tables(morphologies)
        n, k = position.shape[:2]
        accel = cfg.authority_fraction * t["accel"].reshape(n, k)
        alpha = cfg.authority_fraction * t["alpha"].reshape(n, k)
        goal_velocity, goal_accel, goal_omega = self._goal_rates(step_count, dt, goal_position, goal_rotation)
        if not cfg.translation_feedforward:
            goal_velocity, goal_accel = np.zeros_like(goal_velocity), np.zeros_like(goal_accel)
        rotation = quat_to_matrix(quaternion)

        # position loop: critically damped at the bandwidth (velocity gain 2w, position gain w/2)
        wn = cfg.position_bandwidth
        v_cmd = goal_velocity + shaped_rate(goal_position - position, wn / 2.0, accel)
        a_cmd = clip_norm(goal_accel + 2.0 * wn * (v_cmd - velocity), accel)
        force_body = np.einsum("nkji,nkj->nki", rotation, a_cmd * t["mass"].reshape(n, k, 1))

        torque = np.zeros_like(force_body)  # with wheels (attitude=False) the thrusters make a pure force
        if attitude:  # attitude loop on the rotation vector that takes the body onto the goal attitude
            relative = np.einsum("nkji,nkjl->nkil", rotation, goal_rotation)
            phi = Rotation.from_matrix(relative.reshape(-1, 3, 3)).as_rotvec().reshape(n, k, 3)
            wr = cfg.attitude_bandwidth
            omega_goal_body = np.einsum("nkij,nkj->nki", relative, goal_omega)
            w_cmd = omega_goal_body + shaped_rate(phi, wr / 2.0, alpha)
            alpha_cmd = clip_norm(2.0 * wr * (w_cmd - omega_body), alpha)
            inertia = t["inertia"].reshape(n, k, 3, 3)
            i_w = np.einsum("nkij,nkj->nki", inertia, omega_body)
            torque = np.einsum("nkij,nkj->nki", inertia, alpha_cmd) + np.cross(omega_body, i_w)

        thrust = self.allocator(morphologies, np.concatenate([force_body, torque], axis=-1))
        u = thrust / t["p"].reshape(n, k, 1)
        return 2.0 * u - 1.0 if thrust_map == "affine" else u

    def _goal_rates(self, step_count, dt, goal_position, goal_rotation):
        """Goal velocity and acceleration (world) and angular velocity (goal frame) by finite differences,
        acceleration and angular velocity low-passed; zero in envs that just reset (step count did not advance by
        one)."""
        zero = np.zeros_like(goal_position)
        prev, self._previous = self._previous, None
        if not self.config.feedforward:
            return zero, zero, zero
        velocity, accel, omega = zero.copy(), zero.copy(), zero.copy()
        if prev is not None and prev["position"].shape == goal_position.shape:
            cont = (step_count == prev["steps"] + 1)[:, None, None]
            velocity = np.where(cont, (goal_position - prev["position"]) / dt, 0.0)
            raw_accel = np.where(cont & prev["has_velocity"], (velocity - prev["velocity"]) / dt, 0.0)
            step_rot = np.einsum("nkji,nkjl->nkil", prev["rotation"], goal_rotation).reshape(-1, 3, 3)
            raw_omega = np.where(
                cont, Rotation.from_matrix(step_rot).as_rotvec().reshape(goal_position.shape) / dt, 0.0
            )
            keep = self.config.feedforward_filter_s / (self.config.feedforward_filter_s + dt)
            accel = np.where(cont, keep * prev["accel"] + (1 - keep) * raw_accel, 0.0)
            omega = np.where(cont, keep * prev["omega"] + (1 - keep) * raw_omega, 0.0)
            has_velocity = np.broadcast_to(cont, goal_position.shape[:2] + (1,))
        else:
            has_velocity = np.zeros(goal_position.shape[:2] + (1,), dtype=bool)
        self._previous = {
            "steps": np.array(step_count, copy=True),
            "position": goal_position.copy(),
            "velocity": velocity,
            "has_velocity": has_velocity,
            "rotation": goal_rotation.copy(),
            "accel": accel,
            "omega": omega,
        }
        return velocity, accel, omega
