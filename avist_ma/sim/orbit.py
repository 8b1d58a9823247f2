"""Clohessy-Wiltshire relative dynamics about a target on a circular orbit.

World frame = Hill frame of the target: x radial (away from the planet), y along-track,
z orbit normal. Mean motion n in rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ISS_MEAN_MOTION = 2.0 * np.pi / 5554.0
"""Mean motion of a ~92.6 min low Earth orbit such as the ISS's, rad/s."""


@dataclass(frozen=True)
class OrbitConfig:
    """Optional relative orbital dynamics (off by default: free space, as in the paper)."""

    enabled: bool = False
    mean_motion: float = ISS_MEAN_MOTION
    """Target's orbital rate n, rad/s."""

    def __post_init__(self) -> None:
        if not np.isfinite(self.mean_motion) or self.mean_motion <= 0.0:
            raise ValueError(f"orbit.mean_motion must be positive and finite (rad/s), got {self.mean_motion}")


def cw_acceleration(position: np.ndarray, velocity: np.ndarray, mean_motion: float) -> np.ndarray:
    """Apparent acceleration in the Hill frame, [..., 3] m/s^2, from position and velocity [..., 3].

    x'' = 3 n^2 x + 2 n y',  y'' = -2 n x',  z'' = -n^2 z.
    """
    n = mean_motion
    x, z = position[..., 0], position[..., 2]
    vx, vy = velocity[..., 0], velocity[..., 1]
    return np.stack([3.0 * n * n * x + 2.0 * n * vy, -2.0 * n * vx, -n * n * z], axis=-1)
