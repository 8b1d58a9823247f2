"""Goals, batched over envs and agents: fixed trajectories, random walks, inspection orbits.

Every generator answers ``position(step)`` style queries with arrays [N, K, 3] and keeps
its random draws per env (one generator per env), so env i behaves the same in any batch.
Goal attitudes are rotation matrices [N, K, 3, 3] (columns: body x, y, z in the world).
"""

from __future__ import annotations

import numba
import numpy as np

PATTERNS = ("circle", "rectangle", "capsule", "lemniscate", "lissajous", "spiral")
"""Fixed trajectory patterns (planar in a local frame, then placed in 3D)."""

DEFAULT_PATTERN_PARAMS = {
    "circle": {"radius": 5.0},
    "rectangle": {"width": 8.0, "height": 4.0},
    "capsule": {"length": 10.0, "radius": 2.0},
    "lemniscate": {"scale": 7.0},
    "lissajous": {"scale": 4.0},
    "spiral": {"radius": 6.0, "turns": 2.0},
}
"""The reference evaluation values, m."""


def _dense_pattern(pattern: str, params: dict, n: int = 20001) -> np.ndarray:
    """Closed planar curve [n, 2] (first point repeated at the end), densely sampled."""
    t = np.linspace(0.0, 2.0 * np.pi, n)
    if pattern == "circle":
        r = params["radius"]
        return np.c_[r * np.cos(t), r * np.sin(t)]
    if pattern == "lemniscate":
        s, d = params["scale"], 1.0 + np.sin(t) ** 2
        return np.c_[s * np.cos(t) / d, s * np.sin(t) * np.cos(t) / d]
    if pattern == "lissajous":
        s = params["scale"]
        return np.c_[s * np.sin(2 * t), s * np.sin(t)]
    if pattern == "spiral":
        big_r, turns = params["radius"], params["turns"]
        p = np.linspace(0.0, 2.0, n)
        r = np.where(p <= 1.0, big_r * p, big_r * (2.0 - p))  # out, then back in
        theta = 2 * np.pi * turns * p
        return np.c_[r * np.cos(theta), r * np.sin(theta)]
    if pattern == "rectangle":
        w, h = params["width"] / 2, params["height"] / 2
        corners = np.array([[w, -h], [w, h], [-w, h], [-w, -h], [w, -h]])
        return _polyline(corners, n)
    if pattern == "capsule":
        length, r = params["length"], params["radius"]
        half = length / 2
        arc = np.linspace(-np.pi / 2, np.pi / 2, 200)
        right = np.c_[half + r * np.cos(arc), r * np.sin(arc)]
        left = np.c_[-half - r * np.cos(arc), -r * np.sin(arc)]
        return _polyline(np.vstack([right, left, right[:1]]), n)
    raise ValueError(f"unknown pattern {pattern!r}; allowed: {PATTERNS}")


def _polyline(vertices: np.ndarray, n: int) -> np.ndarray:
    seg = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    u = np.linspace(0.0, s[-1], n)
    return np.c_[np.interp(u, s, vertices[:, 0]), np.interp(u, s, vertices[:, 1])]


def pattern_polyline(pattern: str, params: dict | None = None, n_points: int = 1024) -> tuple[np.ndarray, float]:
    """``n_points`` points [n, 2] equally spaced in arc length around a closed pattern, and its length (m).

    Point i is at arc length i * length / n_points; the point after the last is the first.
    """
    params = {**DEFAULT_PATTERN_PARAMS.get(pattern, {}), **(params or {})}
    for key, value in params.items():
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"pattern {pattern}: {key} must be positive, got {value}")
    dense = _dense_pattern(pattern, params)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]
    length = float(s[-1])
    u = np.arange(n_points) * length / n_points
    return np.c_[np.interp(u, s, dense[:, 0]), np.interp(u, s, dense[:, 1])], length


def look_rotation(forward: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotations [..., 3, 3] with body x along ``forward`` and body z as close to ``up`` as allowed
    (looking straight along ``up``, the roll is fixed with world y instead, or world z when looking along y;
    a zero ``forward`` looks along world x)."""
    forward = np.asarray(forward, dtype=np.float64)
    up = np.asarray(up, dtype=np.float64)
    if up.shape != forward.shape:
        up = np.broadcast_to(up, forward.shape)
    out = np.empty(forward.shape + (3,))
    _look_rotation(forward.reshape(-1, 3), up.reshape(-1, 3), out.reshape(-1, 3, 3))  # the kernel takes any layout
    return out


@numba.njit(cache=True)
def _look_rotation(forward, up, out):
    for m in range(forward.shape[0]):
        f0, f1, f2 = forward[m, 0], forward[m, 1], forward[m, 2]
        length = np.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        if length > 1e-12:
            x0, x1, x2 = f0 / length, f1 / length, f2 / length
        else:  # no direction (a zero normal where the distance field has no gradient): world x
            x0, x1, x2 = 1.0, 0.0, 0.0
        u0, u1, u2 = up[m, 0], up[m, 1], up[m, 2]
        along = x0 * u0 + x1 * u1 + x2 * u2
        if abs(along) > 0.999 or u0 * u0 + u1 * u1 + u2 * u2 < 1e-24:
            u0, u1, u2 = 0.0, 1.0, 0.0
            along = x1
            if abs(along) > 0.999:  # looking along world y as well: world z
                u0, u1, u2 = 0.0, 0.0, 1.0
                along = x2
        z0, z1, z2 = u0 - along * x0, u1 - along * x1, u2 - along * x2
        length = np.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
        z0, z1, z2 = z0 / length, z1 / length, z2 / length
        out[m, 0, 0], out[m, 1, 0], out[m, 2, 0] = x0, x1, x2
        out[m, 0, 1], out[m, 1, 1], out[m, 2, 1] = z1 * x2 - z2 * x1, z2 * x0 - z0 * x2, z0 * x1 - z1 * x0  # z x x
        out[m, 0, 2], out[m, 1, 2], out[m, 2, 2] = z0, z1, z2


class PathGoals:
    """Goals moving at constant speed around closed polylines, one per (env, agent).

    ``points`` [N, K, M, 3] are equally spaced in arc length; ``length`` [N, K] m; the goal
    starts at point 0 (plus ``phase`` m) and moves at ``speed`` m/s.
    """

    def __init__(self, points: np.ndarray, length: np.ndarray, speed: float, phase: np.ndarray | None = None) -> None:
        self.points = np.asarray(points, dtype=np.float64)
        self.length = np.asarray(length, dtype=np.float64)
        self.speed = float(speed)
        self.phase = np.zeros(self.length.shape) if phase is None else np.asarray(phase, dtype=np.float64)
        self.attribute = np.zeros_like(self.points)
        """A per-point vector [N, K, M, 3] interpolated with the goal (e.g. a precomputed look direction)."""

    def set(
        self, env_ids, points: np.ndarray, length: np.ndarray, phase: np.ndarray, attribute: np.ndarray | None = None
    ) -> None:
        self.points[env_ids], self.length[env_ids], self.phase[env_ids] = points, length, phase
        if attribute is not None:
            self.attribute[env_ids] = attribute

    def sample(self, time: np.ndarray, with_attribute: bool = False):
        """Goal positions and unit tangents [N, K, 3] at each env's ``time`` [N] s (and the
        interpolated attribute, with ``with_attribute``)."""
        n, k, m = self.points.shape[:3]
        position, tangent, attribute = (
            np.empty((n, k, 3)),
            np.empty((n, k, 3)),
            np.empty((n, k, 3) if with_attribute else (0, 0, 3)),
        )
        _sample_paths(
            self.points,
            self.length,
            self.phase,
            self.speed,
            np.ascontiguousarray(np.broadcast_to(np.asarray(time, dtype=np.float64), (n,))),
            self.attribute,
            position,
            tangent,
            attribute,
        )
        return (position, tangent, attribute) if with_attribute else (position, tangent)


@numba.njit(cache=True)
def _sample_paths(points, length, phase, speed, time, attribute, position, tangent, attribute_out):
    """Each goal's position and unit tangent at arc length phase + speed x time around its closed
    polyline of equally spaced points, linearly between the two points about it (and the
    attribute likewise, when ``attribute_out`` has rows)."""
    m = points.shape[2]
    for i in range(points.shape[0]):
        for j in range(points.shape[1]):
            s = np.mod(phase[i, j] + speed * time[i], length[i, j])
            f = s / length[i, j] * m
            i0 = int(np.floor(f)) % m
            i1 = (i0 + 1) % m
            w = f - np.floor(f)
            t0, t1, t2 = (
                points[i, j, i1, 0] - points[i, j, i0, 0],
                points[i, j, i1, 1] - points[i, j, i0, 1],
                points[i, j, i1, 2] - points[i, j, i0, 2],
            )
            for c in range(3):
                position[i, j, c] = points[i, j, i0, c] + (points[i, j, i1, c] - points[i, j, i0, c]) * w
                if attribute_out.shape[0]:
                    attribute_out[i, j, c] = (
                        attribute[i, j, i0, c] + (attribute[i, j, i1, c] - attribute[i, j, i0, c]) * w
                    )
            size = max(np.sqrt(t0 * t0 + t1 * t1 + t2 * t2), 1e-12)
            tangent[i, j, 0], tangent[i, j, 1], tangent[i, j, 2] = t0 / size, t1 / size, t2 / size


def place_pattern(points2d: np.ndarray, centre: np.ndarray, rotation: np.ndarray, clockwise: bool) -> np.ndarray:
    """Planar points [M, 2] placed in 3D: ``centre + rotation @ [x, y, 0]``; clockwise reverses the sense."""
    pts = points2d[::-1] if clockwise else points2d
    pts = np.roll(pts, 1, axis=0) if clockwise else pts  # keep point 0 as the start
    return centre + np.c_[pts, np.zeros(len(pts))] @ rotation.T


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


class RandomWalkGoals:
    """The generalist regime: each control step the goal moves by a smoothed random step.

    Step length is smoothed toward U(step_min, step_max) with factor ``step_smoothing``,
    the heading toward a random unit vector with ``heading_smoothing`` (reference: 0.01-0.1 m
    per 0.1 s, 0.8, 0.96); goals reflect off the +-``bound`` box and, with a distance field,
    off the target's standoff. ``step_range`` holds two floats, or two [N, 1] arrays for a
    range per env (the env's curriculum and per-episode speed factor).
    """

    def __init__(
        self, n_envs: int, n_agents: int, step_range=(0.01, 0.1), step_smoothing=0.8, heading_smoothing=0.96, bound=50.0
    ) -> None:
        self.position = np.zeros((n_envs, n_agents, 3))
        self.heading = np.tile([1.0, 0.0, 0.0], (n_envs, n_agents, 1))
        self.step = np.full((n_envs, n_agents), np.mean(step_range))
        self.step_range, self.step_smoothing, self.heading_smoothing, self.bound = (
            step_range,
            step_smoothing,
            heading_smoothing,
            bound,
        )
        self._bound = np.full((n_envs, n_agents), -np.inf)  # lower bounds of the goals' clearance
        self._bound_at = np.zeros((n_envs, n_agents, 3))

    @property
    def step_range(self):
        """(lo, hi) of the step length, m: two floats, or two [N, 1] arrays (kept as [N] arrays for the kernel)."""
        return self._step_range

    @step_range.setter
    def step_range(self, value) -> None:
        n = self.step.shape[0]
        self._step_range = value
        self._lo, self._hi = (
            np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=np.float64), (n, 1))[:, 0]) for x in value
        )

    def forget(self, env_ids) -> None:
        """Drop the clearance bounds of envs whose goals jumped (a reset)."""
        self._bound[env_ids] = -np.inf

    def advance(self, noise: np.ndarray, field=None, standoff: float = 0.0) -> None:
        """One control step; ``noise`` [N, K, 4] uniform in [0, 1) from each env's generator."""
        h, query_at = self.propose(noise, standoff if field is not None else None)
        self.commit(h, query_at, field.query(query_at) if query_at is not None and len(query_at) else None, standoff)

    def propose(self, noise: np.ndarray, standoff: float | None):
        """First half of :meth:`advance`: the new headings [N, K, 3] and the points where the
        distance field is needed ([S, 3]; None without a field, ``standoff`` None), so a caller
        can batch that query with others."""
        n, k = self.step.shape
        h, nxt, near = np.empty((n, k, 3)), np.empty((n, k, 3)), np.zeros((n, k), dtype=np.bool_)
        _walk_propose(
            np.ascontiguousarray(noise, dtype=np.float64),
            self.position,
            self.heading,
            self.step,
            self._lo,
            self._hi,
            self.step_smoothing,
            self.heading_smoothing,
            self.bound,
            self._bound,
            self._bound_at,
            -np.inf if standoff is None else standoff + 1.0,
            h,
            nxt,
            near,
        )
        if standoff is None:
            self._near = None
            return h, None
        self._near = near
        return h, nxt[near]

    def commit(self, h: np.ndarray, query_at, field_values, standoff: float) -> None:
        """Second half of :meth:`advance`, after :meth:`propose` (which marks the goals that
        ``query_at`` belongs to): reflect off the standoff where the field (distance, unit
        gradient, error at ``query_at``; None if nothing was queried) says so, then move."""
        if field_values is not None:
            d, normal, err = field_values
            _reflect_off_standoff(h, self._near, query_at, d, normal, err, standoff, self._bound, self._bound_at)
        self.heading = h
        self.position = self.position + h * self.step[..., None]


@numba.njit(cache=True)
def _walk_propose(
    noise,
    position,
    heading,
    step,
    lo,
    hi,
    step_smoothing,
    heading_smoothing,
    box,
    bound,
    bound_at,
    near_within,
    h,
    nxt,
    near,
):
    """The smoothed step (``step`` in place) and heading (into ``h``) of every goal, reflected off the
    box; with a field (``near_within`` finite) the next points and which of them need the field:
    distance is 1-Lipschitz, so a bound taken earlier, less the distance moved since, still bounds it."""
    for i in range(step.shape[0]):
        for j in range(step.shape[1]):
            step[i, j] = step_smoothing * step[i, j] + (1 - step_smoothing) * (lo[i] + (hi[i] - lo[i]) * noise[i, j, 0])
            k0, k1, k2 = noise[i, j, 1] * 2.0 - 1.0, noise[i, j, 2] * 2.0 - 1.0, noise[i, j, 3] * 2.0 - 1.0
            length = max(np.sqrt(k0 * k0 + k1 * k1 + k2 * k2), 1e-9)
            k0, k1, k2 = k0 / length, k1 / length, k2 / length
            a = 1 - heading_smoothing
            h0 = heading_smoothing * heading[i, j, 0] + a * k0
            h1 = heading_smoothing * heading[i, j, 1] + a * k1
            h2 = heading_smoothing * heading[i, j, 2] + a * k2
            length = np.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
            h[i, j, 0], h[i, j, 1], h[i, j, 2] = h0 / length, h1 / length, h2 / length
            moved = 0.0
            for c in range(3):
                p, hc = position[i, j, c], h[i, j, c]
                if abs(p + hc * step[i, j]) > box and np.sign(hc) == np.sign(p):  # reflect off the box
                    h[i, j, c] = -hc
                nxt[i, j, c] = p + h[i, j, c] * step[i, j]
                g = nxt[i, j, c] - bound_at[i, j, c]
                moved += g * g
            near[i, j] = bound[i, j] - np.sqrt(moved) < near_within


@numba.njit(cache=True)
def _reflect_off_standoff(h, near, points, d, normal, err, standoff, bound, bound_at):
    """For the goals marked ``near`` (their field values in order, queried at ``points``): take fresh
    clearance bounds, and reflect the headings that head into the standoff."""
    q = 0
    for i in range(near.shape[0]):
        for j in range(near.shape[1]):
            if not near[i, j]:
                continue
            bound[i, j] = d[q] - err[q]
            for c in range(3):
                bound_at[i, j, c] = points[q, c]
            toward = h[i, j, 0] * normal[q, 0] + h[i, j, 1] * normal[q, 1] + h[i, j, 2] * normal[q, 2]
            if d[q] < standoff and toward < 0:
                for c in range(3):
                    h[i, j, c] -= 2 * toward * normal[q, c]
            q += 1
