"""Inspection camera model: mount, field of view, range band, incidence limit, optional sun.

Camera frame: +x is the boresight, +y left, +z up (the body convention). The default mount
is the agent's centre of mass with the boresight along body +x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avist_ma.sim.rotations import quat_to_matrix


@dataclass(frozen=True)
class CameraConfig:
    """One camera per agent, the same model for every agent."""

    mount_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Camera position in the body frame, m."""
    mount_quaternion: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    """Camera-to-body rotation (w, x, y, z); identity: boresight along body +x."""
    hfov_deg: float = 60.0
    """Full horizontal field of view, degrees."""
    vfov_deg: float = 45.0
    """Full vertical field of view, degrees."""
    range_min: float = 0.5
    """Nearest distance at which a face counts as inspected, m."""
    range_max: float = 10.0
    """Farthest distance at which a face counts as inspected, m."""
    max_incidence_deg: float = 60.0
    """Largest angle between the view ray (face to camera) and the face normal, degrees."""
    sun_direction: tuple[float, float, float] | None = None
    """Unit vector toward the sun in the world frame; None: lighting is ignored."""
    max_sun_incidence_deg: float = 90.0
    """With a sun: largest angle between the sun direction and a face normal for the face to count as lit."""
    sun_shadows: bool = True
    """With a sun: a face shadowed by another part is not lit (one extra ray per candidate face)."""

    def __post_init__(self) -> None:
        for key, lo, hi in (
            ("hfov_deg", 0, 180),
            ("vfov_deg", 0, 180),
            ("max_incidence_deg", 0, 90),
            ("max_sun_incidence_deg", 0, 90),
        ):
            value = getattr(self, key)
            if not (np.isfinite(value) and lo < value <= hi) or (key.endswith("fov_deg") and value >= 180):
                raise ValueError(
                    f"camera.{key} must lie in ({lo}, {hi}{')' if key.endswith('fov_deg') else ']'}, got {value}"
                )
        if not (np.isfinite(self.range_min) and np.isfinite(self.range_max) and 0 <= self.range_min < self.range_max):
            raise ValueError(
                f"camera range band must satisfy 0 <= range_min < range_max, got [{self.range_min}, {self.range_max}]"
            )
        q = np.asarray(self.mount_quaternion, dtype=float)
        if q.shape != (4,) or not np.isfinite(q).all() or abs(np.linalg.norm(q) - 1) > 1e-6:
            raise ValueError(
                f"camera.mount_quaternion must be a unit quaternion (w, x, y, z), got {self.mount_quaternion}"
            )
        if np.asarray(self.mount_position, dtype=float).shape != (3,):
            raise ValueError(f"camera.mount_position must be 3 values in m, got {self.mount_position}")
        if self.sun_direction is not None:
            s = np.asarray(self.sun_direction, dtype=float)
            if s.shape != (3,) or not np.isfinite(s).all() or np.linalg.norm(s) < 1e-9:
                raise ValueError(f"camera.sun_direction must be a nonzero 3-vector or None, got {self.sun_direction}")
            object.__setattr__(self, "sun_direction", tuple(s / np.linalg.norm(s)))

    @property
    def cos_max_incidence(self) -> float:
        return float(np.cos(np.deg2rad(self.max_incidence_deg)))

    def world_pose(self, position: np.ndarray, quaternion: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Camera positions [..., 3] and camera-to-world rotations [..., 3, 3] from agent poses."""
        return self.pose(position, quat_to_matrix(quaternion))

    def pose(self, position: np.ndarray, body_rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`world_pose` from body-to-world rotation matrices [..., 3, 3]."""
        mount = quat_to_matrix(np.asarray(self.mount_quaternion, dtype=float))
        return position + body_rotation @ np.asarray(self.mount_position, dtype=float), body_rotation @ mount
