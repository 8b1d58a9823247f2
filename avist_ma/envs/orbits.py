"""Inspection orbits: closed paths that hug a target at a set distance, one plane per agent.

In each orbit plane (through the target's centre, normals spread over inclinations about
the target's x axis), the path is the outermost contour at ``distance`` from the surface:
along each of ``n_angles`` rays from the centre, the farthest point whose distance to the
target is at most ``distance``. So the path stays outside the standoff and close enough
for the cameras' range band, on long stations as on small probes.
"""

from __future__ import annotations

import numpy as np

from avist_ma.safety.sdf import SignedDistanceField


def orbit_normals(n_agents: int) -> np.ndarray:
    """Plane normals [K, 3]: inclinations (k + 0.5) pi / K about the x axis."""
    inc = (np.arange(n_agents) + 0.5) * np.pi / n_agents
    return np.stack([np.zeros(n_agents), np.sin(inc), np.cos(inc)], axis=1)


def contour_orbit(field: SignedDistanceField, centre: np.ndarray, normal: np.ndarray, distance: float, reach: float, n_angles: int = 720) -> np.ndarray:
    """Closed path [n_angles, 3] in the plane through ``centre`` with ``normal``."""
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
    return centre + rays * radii[last][:, None]
