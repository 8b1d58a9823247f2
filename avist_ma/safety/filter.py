"""Optional safety filter: keep every agent stoppable short of a margin around the target and its teammates.

The condition is a braking-distance barrier, checked one control step ahead. With d the
clearance, n the unit direction away from the obstacle, v_c = -n . v the closing speed and
a_b the braking acceleration the filter counts on, a state is safe when

    d - margin >= max(v_c, 0)^2 / (2 a_b).

Under constant braking a_b along n, d - v_c^2 / (2 a_b) is exactly invariant over a step,
so a safe state stays safe by braking. Each step the command is tested on the predicted
next state (d' = d - v_c T + a_n T^2 (s + 1) / (2 s) for s semi-implicit Euler substeps,
v_c' = v_c - a_n T, a_n = n . thrust acceleration; braking only adds to the invariant then);
if it fails, it is blended with a brake command, u = (1 - lam) u_cmd + lam u_brake, with the
smallest lam in [0, 1] that passes (bisection; a_n is linear in lam). A convex blend of
feasible thrusts stays within [0, 1], and a command that already passes is returned
unchanged. ``u_brake`` is a pure force along n (zero torque) at the largest scale the
thrusters allow; a_b is ``braking_fraction`` of its smallest magnitude over all directions.

Obstacles: the target (clearance from the collision checker, direction from the field's
gradient) and, of each agent's teammates (bounding-sphere gaps), the one whose barrier has the
least slack, target first.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from avist_ma.assets.spacecraft import NUM_THRUSTERS, Morphology, max_pure_wrench
from avist_ma.sim.rotations import rotate, rotate_inverse
from avist_ma.sim.world import World


@dataclass(frozen=True)
class SafetyFilterConfig:
    enabled: bool = False
    """Off by default."""
    margin: float = 1.0
    """Clearance to keep from the target surface and between agent boxes, m."""
    braking_fraction: float = 0.7
    """Share of the worst-direction brake acceleration the barrier counts on (slack for rotation and curvature)."""
    bisection_steps: int = 16

    def __post_init__(self) -> None:
        if not np.isfinite(self.margin) or self.margin < 0:
            raise ValueError(f"safety.margin must be a finite distance >= 0, got {self.margin}")
        if not 0 < self.braking_fraction <= 1:
            raise ValueError(f"safety.braking_fraction must lie in (0, 1], got {self.braking_fraction}")
        if self.bisection_steps < 1:
            raise ValueError(f"safety.bisection_steps must be >= 1, got {self.bisection_steps}")


@lru_cache(maxsize=64)
def brake_basis(m: Morphology) -> tuple[np.ndarray, float]:
    """Thrust fractions [6, 8] making 1 N of pure force along +x, -x, +y, -y, +z, -z, and the
    smallest brake acceleration over all directions (m/s^2) that blending them reaches."""
    basis = np.zeros((6, NUM_THRUSTERS))
    for axis in range(3):
        for s_i, sign in enumerate((1.0, -1.0)):
            target = np.zeros(6)
            target[axis] = sign
            f_max, thrusts = max_pure_wrench(m.wrench_matrix, target, m.max_thrust, return_thrusts=True)
            basis[2 * axis + s_i] = thrusts / m.max_thrust / f_max
    directions = _fibonacci_sphere(2000)
    scale = 1.0 / _combine(basis, directions).max(axis=-1)
    return basis, float(scale.min() / m.mass)


def _fibonacci_sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z * z)
    phi = np.pi * (1 + 5**0.5) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


def _combine(basis: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Thrust fractions making 1 N along unit body-frame ``direction`` [..., 3] -> [..., 8]."""
    pos, neg = np.maximum(direction, 0.0), np.maximum(-direction, 0.0)
    return pos @ basis[0::2] + neg @ basis[1::2]


class SafetyFilter:
    """Applies the barrier of the module doc to a batch of commands."""

    def __init__(self, config: SafetyFilterConfig = SafetyFilterConfig()) -> None:
        self.config = config
        self._key = None

    def _tables(self, teams) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per agent of the team layout: brake basis [N, K, 6, 8], counted brake acceleration [N, K],
        force rows [N, K, 3, 8] (N per unit thrust fraction) and bounding radius [N, K]; rebuilt when the layout changes."""
        key = tuple(id(m) for team in teams for m in team)
        if key != self._key:
            self._cached = (np.array([[brake_basis(m)[0] for m in team] for team in teams]),
                            self.config.braking_fraction * np.array([[brake_basis(m)[1] for m in team] for team in teams]),
                            np.array([[m.wrench_matrix[:3] * m.max_thrust for m in team] for team in teams]),
                            np.array([[m.circumradius for m in team] for team in teams]))
            self._key = key
        return self._cached

    def apply(
        self,
        world: World,
        command: np.ndarray,
        target_clearance: np.ndarray,
        target_normal: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Filtered command [N, K, 8] and whether the filter changed it, [N, K] bool.

        ``target_clearance`` [N, K] (m) and ``target_normal`` [N, K, 3] (unit, away from the
        surface) come from the collision checker and the distance field.
        """
        u = world.thrust_fraction_from_command(world.check_command(command))
        intervened = np.zeros(u.shape[:2], dtype=bool)
        if not self.config.enabled:
            return command, intervened
        pos, vel, quat = world.position, world.linear_velocity, world.quaternion
        u, hit = self._enforce(world, u, quat, target_clearance, target_normal, vel)
        intervened |= hit
        if world.n_agents > 1:
            _, a_b, _, radius = self._tables(world.morphologies)
            offset = pos[:, :, None] - pos[:, None]  # [N, K, K, 3]: from teammate j to agent i
            dist = np.linalg.norm(offset, axis=-1)
            gap = dist - radius[:, :, None] - radius[:, None]
            normal = offset / np.maximum(dist[..., None], 1e-9)
            rel_vel = vel[:, :, None] - vel[:, None]
            closing = np.maximum(-np.einsum("nijd,nijd->nij", normal, rel_vel), 0.0)
            # the teammate whose barrier is nearest to failing, not the nearest one: a farther teammate closing
            # fast is the threat (checking only the nearest let a craft fly into a second one behind it)
            slack = gap - self.config.margin - closing ** 2 / (2.0 * a_b[:, :, None])
            k = np.arange(world.n_agents)
            slack[:, k, k] = np.inf
            critical = slack.argmin(axis=2)[:, :, None]
            take = lambda a: np.take_along_axis(a, critical[..., None], axis=2)[:, :, 0]  # noqa: E731
            gap_c = np.take_along_axis(gap, critical, axis=2)[..., 0]
            u, hit = self._enforce(world, u, quat, gap_c, take(normal), take(rel_vel))
            intervened |= hit
        if world.config.thrust_map == "affine":
            return np.where(intervened[..., None], 2.0 * u - 1.0, command), intervened
        return np.where(intervened[..., None], u, command), intervened

    def _enforce(self, world, u, quat, clearance, normal, rel_vel):
        """Blend ``u`` toward braking along ``normal`` wherever the one-step check fails."""
        cfg, dt = self.config, world.control_dt
        basis, a_b, force_rows, _ = self._tables(world.morphologies)
        mass = world.mass
        normal_body = rotate_inverse(quat, normal)
        pos_part, neg_part = np.maximum(normal_body, 0.0), np.maximum(-normal_body, 0.0)
        per_newton = np.einsum("nkd,nkdt->nkt", pos_part, basis[:, :, 0::2]) + np.einsum("nkd,nkdt->nkt", neg_part, basis[:, :, 1::2])
        # no obstacle (zero normal, infinite clearance, as in free space): nothing to enforce
        obstacle = (np.abs(normal).sum(-1) > 1e-12) & np.isfinite(clearance)
        peak = per_newton.max(axis=-1)
        brake_force = np.where(obstacle, 1.0 / np.where(obstacle, peak, 1.0), 0.0)  # N along the normal, largest feasible scale
        brake = per_newton * brake_force[..., None]
        brake_accel = brake_force / mass
        thrust_body = np.einsum("nkdt,nkt->nkd", force_rows, u)
        accel_cmd = np.einsum("nkd,nkd->nk", normal, rotate(quat, thrust_body)) / mass
        closing = -np.einsum("nkd,nkd->nk", normal, rel_vel)

        # position gain of a constant acceleration over one control step as the integrator
        # takes it: n substeps of semi-implicit Euler give a T^2 (n + 1) / (2 n), not a T^2 / 2
        n_sub = world.config.decimation
        gain = dt * dt * (n_sub + 1) / (2 * n_sub)

        def safe(a_n):
            v_next = closing - a_n * dt
            d_next = clearance - closing * dt + a_n * gain
            return d_next - cfg.margin >= np.maximum(v_next, 0.0) ** 2 / (2.0 * a_b)

        with np.errstate(invalid="ignore"):  # inf clearance rows are masked by ``obstacle``
            ok = safe(accel_cmd) | ~obstacle
        lam = np.where(ok, 0.0, 1.0)
        lo, hi = np.zeros_like(lam), np.ones_like(lam)
        if not ok.all():
            for _ in range(cfg.bisection_steps):
                mid = 0.5 * (lo + hi)
                good = safe((1 - mid) * accel_cmd + mid * brake_accel)
                hi = np.where(good, mid, hi)
                lo = np.where(good, lo, mid)
            lam = np.where(ok, 0.0, hi)
        blended = (1 - lam[..., None]) * u + lam[..., None] * brake
        return blended, lam > 0
