"""Inspection orbits: closed paths that hug a target at a set distance, one plane per agent.

In each orbit plane (through the target's centre, normals spread over inclinations about
the target's x axis), the path is the outermost contour at ``distance`` from the surface:
along each of ``n_angles`` rays from the centre, the farthest point whose distance to the
target is at most ``distance``. So the path stays outside the standoff and close enough
for the cameras' range band, on long stations as on small probes.

The radius along each ray is refined between samples, then smoothed over a few degrees
without ever moving inward (a dilation, then a Gaussian, then the larger of that and the
raw contour): a jagged path makes every controller chase centimetre wiggles at full thrust.
"""

from __future__ import annotations

import numpy as np

from avist_ma.safety.sdf import SignedDistanceField


def orbit_normals(n_agents: int) -> np.ndarray:
    """Plane normals [K, 3]: inclinations (k + 0.5) pi / K about the x axis."""
    inc = (np.arange(n_agents) + 0.5) * np.pi / n_agents
    return np.stack([np.zeros(n_agents), np.sin(inc), np.cos(inc)], axis=1)


def _circular(values: np.ndarray, kernel: np.ndarray, reduce) -> np.ndarray:
    """Apply a window (odd length) around a closed loop of values."""
    h = len(kernel) // 2
    padded = np.r_[values[-h:], values, values[:h]]
    windows = np.lib.stride_tricks.sliding_window_view(padded, len(kernel))
    return reduce(windows, kernel)


def smooth_outward(radius: np.ndarray, half_width: int = 8) -> np.ndarray:
    """Smoothed radii around a loop that are never smaller than ``radius``."""
    if half_width < 1:
        return radius
    box = np.ones(2 * half_width + 1)
    dilated = _circular(radius, box, lambda w, k: w.max(axis=1))
    x = np.arange(-half_width, half_width + 1)
    gauss = np.exp(-0.5 * (x / (half_width / 2.0)) ** 2)
    smooth = _circular(dilated, gauss / gauss.sum(), lambda w, k: w @ k)
    return np.maximum(smooth, radius)


def contour_orbit(
    field: SignedDistanceField,
    centre: np.ndarray,
    normal: np.ndarray,
    distance: float,
    reach: float,
    n_angles: int = 720,
    smoothing: int = 8,
) -> np.ndarray:
    """Closed path [n_angles, 3] in the plane through ``centre`` with ``normal`` (``smoothing``: half-width in rays)."""
    normal = normal / np.linalg.norm(normal)
    e1 = np.cross(normal, [1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.cross(normal, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    theta = np.linspace(0.0, 2 * np.pi, n_angles, endpoint=False)
    rays = np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2
    radii = np.arange(0.0, reach, 0.1)
    pts = centre + rays[:, None] * radii[None, :, None]
    d = field.distance(pts)
    close = d <= distance
    # farthest radius still within ``distance``; rays that never come that close keep the reach
    last = np.where(close.any(axis=1), len(radii) - 1 - np.argmax(close[:, ::-1], axis=1), len(radii) - 1)
    # between the last sample within ``distance`` and the next, where the distance crosses it
    nxt = np.minimum(last + 1, len(radii) - 1)
    rows = np.arange(n_angles)
    d0, d1 = d[rows, last], d[rows, nxt]
    frac = np.where((nxt > last) & (d1 > d0), np.clip((distance - d0) / np.maximum(d1 - d0, 1e-12), 0.0, 1.0), 0.0)
    r = radii[last] + frac * (radii[nxt] - radii[last])
    return centre + rays * smooth_outward(r, smoothing)[:, None]


def smooth_directions(directions: np.ndarray, half_width: int = 24) -> np.ndarray:
    """Unit vectors [..., M, 3] along a closed path, Gaussian-averaged over +-``half_width`` points:
    the nearest-surface direction jumps where the nearest part changes, and a look-at goal
    that jumps asks for a flip at full torque."""
    if half_width < 1:
        return directions
    x = np.arange(-half_width, half_width + 1)
    kernel = np.exp(-0.5 * (x / (half_width / 2.0)) ** 2)
    kernel /= kernel.sum()
    m = directions.shape[-2]
    idx = (np.arange(m)[:, None] + x[None, :]) % m  # [M, W] neighbours around the loop
    out = np.einsum("...mwc,w->...mc", directions[..., idx, :], kernel)
    size = np.linalg.norm(out, axis=-1, keepdims=True)
    return np.where(size > 1e-6, out / np.maximum(size, 1e-12), directions)
