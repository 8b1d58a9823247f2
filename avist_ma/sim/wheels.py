"""Optional reaction wheels (``env.world.wheels``): attitude without fuel, as most CubeSats fly.

Each craft carries three wheels along its body axes. A wheel torque ``tau`` on the body spins the wheels the other
way (their momentum ``h``, body frame, changes by ``-tau dt``), so the body obeys

    I dw/dt + w x (I w + h) = tau + (thrusters, pushes),

and the body's and wheels' angular momentum together, ``R (I w + h)``, is conserved where nothing else acts. Each
axis gives at most ``max_alpha x I_max`` N m (``I_max`` the craft's largest principal inertia) and holds at most
``max_rate x I_max`` N m s; a saturated wheel gives no more torque its way. The defaults are those of commercial
CubeSat wheels: a 12U of 0.3 kg m^2 with three 7 mN m / 50 mN m s wheels has 0.02 rad/s^2 and 0.17 rad/s.

The attitude controller (:func:`attitude_torque`, the ADCS) flies the goal attitude on the wheels: the thrusters
then only translate, and whatever torque the thrusters' command gives is taken out by the wheels (within their
limits). With wheels off (the default, the paper's model), the thrusters do both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from avist_ma.sim.rotations import clip_norm, shaped_rate


@dataclass(frozen=True)
class WheelConfig:
    """``env.world.wheels``: reaction wheels for attitude (off: the thrusters turn the craft, as in the paper)."""

    enabled: bool = False
    max_alpha: float = 0.02
    """Wheel torque per axis over the craft's largest principal inertia, rad/s^2."""
    max_rate: float = 0.15
    """Wheel momentum per axis over the craft's largest principal inertia, rad/s."""
    bandwidth: float = 1.0
    """Natural frequency of the attitude controller's loop, rad/s (critically damped)."""

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"env.world.wheels.enabled={self.enabled!r} is invalid; expected true or false")
        for key in ("max_alpha", "max_rate", "bandwidth"):
            value = getattr(self, key)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"env.world.wheels.{key}={value!r} is invalid; expected a positive number")


def wheel_limits(inertia: np.ndarray, config: WheelConfig) -> tuple[np.ndarray, np.ndarray]:
    """Per craft, the largest wheel torque (N m) and momentum (N m s) per axis, from inertias [..., 3, 3]."""
    largest = np.linalg.eigvalsh(inertia)[..., -1]
    return config.max_alpha * largest, config.max_rate * largest


def limit_wheel_torque(torque, momentum, torque_max, momentum_max, dt) -> np.ndarray:
    """Body torques [N, K, 3] within each axis's torque limit and what the wheel can still absorb over ``dt``
    (its momentum ``h - tau dt`` within +- ``momentum_max``)."""
    t_max, h_max = torque_max[..., None], momentum_max[..., None]
    torque = np.clip(torque, -t_max, t_max)
    return np.clip(torque, (momentum - h_max) / dt, (momentum + h_max) / dt)


def attitude_torque(rotation, goal_rotation, omega_body, inertia, momentum, config: WheelConfig):
    """The ADCS's wheel torque [N, K, 3] (body frame) that turns each body (``rotation`` [N, K, 3, 3], body to
    world) onto its goal attitude: a shaped, critically damped loop on the rotation vector (the pilot's law, at the
    wheels' authority ``config.max_alpha``), with the gyroscopic terms of the body and its wheels cancelled."""
    n, k = omega_body.shape[:2]
    relative = np.einsum("nkji,nkjl->nkil", rotation, goal_rotation)
    phi = Rotation.from_matrix(relative.reshape(-1, 3, 3)).as_rotvec().reshape(n, k, 3)
    alpha = np.full((n, k), config.max_alpha)
    w_cmd = shaped_rate(phi, config.bandwidth / 2.0, alpha)
    alpha_cmd = clip_norm(2.0 * config.bandwidth * (w_cmd - omega_body), alpha)
    spin = np.einsum("nkij,nkj->nki", inertia, omega_body) + momentum
    return np.einsum("nkij,nkj->nki", inertia, alpha_cmd) + np.cross(omega_body, spin)
