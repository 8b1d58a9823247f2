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

Obstacles: the walls of the flight zone where the task has one (``keep_in``: an axis-aligned box the
craft's centre stays in, each axis's nearer-to-failing wall with no margin, so that a goal on the zone's
edge stays reachable; at an edge or a corner one brake along the walls' summed normals keeps them all,
each wall counting on 1/sqrt(3) of the brake), the target (clearance from the collision checker, direction from the
field's
gradient) and, of each agent's teammates (bounding-sphere gaps), the one whose barrier has the
least slack, in that order (the last one enforced holds for certain; each holds when they do not
conflict).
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
    enabled: bool | None = None
    """Whether the filter acts. None (the default) is resolved by the env's config: on at the decision level
    (``env.goal=learned``), where the goals a policy or planner sets are flown by a pilot that can overshoot them,
    off at the thrust level; a filter built on its own with None does not act."""
    margin: float = 1.0
    """Clearance to keep from the target surface and between agent boxes, m."""
    braking_fraction: float = 0.7
    """Share of the worst-direction brake acceleration the barrier counts on (slack for rotation and curvature)."""
    bisection_steps: int = 16
    keep_in: bool = True
    """Also brake short of the flight zone's walls where the env has a zone (the inspector's ``max_range``): a
    craft whose pilot overshoots or loses its goal stays inside, whatever the pilot commands."""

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
        force rows [N, K, 3, 8] (N per unit thrust fraction) and bounding radius [N, K]; rebuilt when the layout
        changes."""
        key = tuple(id(m) for team in teams for m in team)
        if key != self._key:
            self._cached = (
                np.array([[brake_basis(m)[0] for m in team] for team in teams]),
                self.config.braking_fraction * np.array([[brake_basis(m)[1] for m in team] for team in teams]),
                np.array([[m.wrench_matrix[:3] * m.max_thrust for m in team] for team in teams]),
                np.array([[m.circumradius for m in team] for team in teams]),
            )
            self._key = key
        return self._cached

    def apply(
        self,
        world: World,
        command: np.ndarray,
        target_clearance: np.ndarray,
        target_normal: np.ndarray,
        keep_in: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Filtered command [N, K, 8] and whether the filter changed it, [N, K] bool.

        ``target_clearance`` [N, K] (m) and ``target_normal`` [N, K, 3] (unit, away from the
        surface) come from the collision checker and the distance field; ``keep_in`` is the flight
        zone's (low, high) corners [3] in the world frame, or None (free space).
        """
        u = world.thrust_fraction_from_command(world.check_command(command))
        intervened = np.zeros(u.shape[:2], dtype=bool)
        if not self.config.enabled:
            return command, intervened
        pos, vel, quat = world.position, world.linear_velocity, world.quaternion
        if keep_in is not None and self.config.keep_in:
            u, hit = self._keep_in(world, u, quat, keep_in)
            intervened |= hit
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
            slack = gap - self.config.margin - closing**2 / (2.0 * a_b[:, :, None])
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

    def _keep_in(self, world, u, quat, keep_in):
        """Brake short of the zone's walls, every axis at once (a craft near an edge or a corner has two or three walls
        to keep): per axis the wall nearer to failing (that of the way the craft moves), no margin, and one brake, a
        pure
        force along the sum of the inward normals of the axes at risk, blended in until every one of them passes."""
        cfg, dt = self.config, world.control_dt
        _, a_b, force_rows, _ = self._tables(world.morphologies)
        # a pure force along the sum of m <= 3 unit normals gives each of them >= 1/sqrt(m) of what one direction's
        # brake gives: the walls count on that share, so that one brake keeps up to three of them at once
        a_wall = (a_b * min(1.0, 1.0 / (cfg.braking_fraction * np.sqrt(3.0))))[..., None]
        pos, vel = world.position, world.linear_velocity
        low, high = (np.asarray(c, dtype=float) for c in keep_in)
        wall_gap = np.stack([pos - low, high - pos])  # [2, N, K, 3]: to the low and the high wall
        closing = np.maximum(np.stack([-vel, vel]), 0.0)
        high_wall = np.argmin(wall_gap - closing**2 / (2.0 * a_wall), axis=0) == 1  # [N, K, 3]
        gap, closing = np.where(high_wall, wall_gap[1], wall_gap[0]), np.where(high_wall, closing[1], closing[0])
        inward = np.where(high_wall, -1.0, 1.0)  # each axis's normal into the zone, [N, K, 3]
        gain = dt * dt * (world.config.decimation + 1) / (2 * world.config.decimation)  # as in ``_enforce``

        def safe(a_in):  # per axis, under an inward acceleration a_in [N, K, 3]
            v_next = closing - a_in * dt
            return gap - closing * dt + a_in * gain >= np.maximum(v_next, 0.0) ** 2 / (2.0 * a_wall)

        # the most any command can push outward over a step (every thruster's force along one line): if even that
        # passes for every craft, nothing to do (the common case, far from the walls)
        a_max = (np.linalg.norm(force_rows, axis=2).sum(-1) / world.mass)[..., None]
        intervened = np.zeros(u.shape[:2], dtype=bool)
        if safe(-a_max).all():
            return u, intervened
        a_cmd = inward * rotate(quat, np.einsum("nkdt,nkt->nkd", force_rows, u)) / world.mass[..., None]
        # at risk: the axes that fail under the command's outward part (the brake takes the rest away, so an axis
        # that passes only thanks to an inward push is at risk too)
        risk = ~safe(np.minimum(a_cmd, 0.0))
        if not risk.any():
            return u, intervened
        normal = inward * risk
        normal /= np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-12)
        brake, brake_force = self._brake(world, quat, normal)
        a_brake = np.abs(normal) * (brake_force / world.mass)[..., None]  # inward, per axis
        passes = lambda a_in: (safe(a_in) | ~risk).all(-1)  # noqa: E731
        ok = passes(a_cmd)
        lo, hi = np.zeros(ok.shape), np.ones(ok.shape)
        for _ in range(cfg.bisection_steps):  # the inward acceleration is linear in the blend, so the check is monotone
            mid = 0.5 * (lo + hi)
            good = passes((1 - mid[..., None]) * a_cmd + mid[..., None] * a_brake)
            hi, lo = np.where(good, mid, hi), np.where(good, lo, mid)
        lam = np.where(ok, 0.0, hi)
        return (1 - lam[..., None]) * u + lam[..., None] * brake, lam > 0

    def hold(self, world: World) -> np.ndarray:
        """Thrust fractions [N, K, 8] that brake every craft toward rest relative to the target within one control
        step where its thrusters can (a pure force against its velocity, at most the brake's full scale): how a dry
        craft (:mod:`avist_ma.sim.fuel`) spends its reserve."""
        vel = world.linear_velocity
        speed = np.linalg.norm(vel, axis=-1)
        against = -vel / np.maximum(speed, 1e-12)[..., None]
        brake, force = self._brake(world, world.quaternion, against)
        wanted = world.mass * speed / world.control_dt  # N that bring the craft to rest in one step
        return brake * np.minimum(1.0, wanted / np.maximum(force, 1e-12))[..., None]

    def _brake(self, world, quat, normal):
        """Thrust fractions [N, K, 8] of a pure force along the unit world-frame ``normal`` [N, K, 3] at the largest
        scale the thrusters allow, and that force, N (0 where the normal is zero)."""
        basis, _, _, _ = self._tables(world.morphologies)
        normal_body = rotate_inverse(quat, normal)
        pos_part, neg_part = np.maximum(normal_body, 0.0), np.maximum(-normal_body, 0.0)
        per_newton = np.einsum("nkd,nkdt->nkt", pos_part, basis[:, :, 0::2]) + np.einsum(
            "nkd,nkdt->nkt", neg_part, basis[:, :, 1::2]
        )
        peak = per_newton.max(axis=-1)
        some = peak > 0
        brake_force = np.where(some, 1.0 / np.where(some, peak, 1.0), 0.0)
        return per_newton * brake_force[..., None], brake_force

    def _enforce(self, world, u, quat, clearance, normal, rel_vel):
        """Blend ``u`` toward braking along ``normal`` wherever the one-step check fails."""
        cfg, dt = self.config, world.control_dt
        _, a_b, force_rows, _ = self._tables(world.morphologies)
        mass = world.mass
        # no obstacle (zero normal, infinite clearance, as in free space): nothing to enforce
        obstacle = (np.abs(normal).sum(-1) > 1e-12) & np.isfinite(clearance)
        brake, brake_force = self._brake(world, quat, normal)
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
