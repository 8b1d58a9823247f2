"""Batched quaternion and vector helpers. Quaternions are (w, x, y, z), as in MuJoCo; arrays [..., 4]."""

from __future__ import annotations

import numba
import numpy as np


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices [..., 3, 3] (body to world, float64) from unit quaternions [..., 4] (w, x, y, z)."""
    q = np.asarray(q, dtype=np.float64)
    out = np.empty(q.shape[:-1] + (3, 3))
    _quat_to_matrix(np.ascontiguousarray(q.reshape(-1, 4)), out.reshape(-1, 3, 3))
    return out


@numba.njit(cache=True)
def _quat_to_matrix(q, out):
    for m in range(q.shape[0]):
        w, x, y, z = q[m, 0], q[m, 1], q[m, 2], q[m, 3]
        xx, yy, zz, xy, xz, yz, wx, wy, wz = x * x, y * y, z * z, x * y, x * z, y * z, w * x, w * y, w * z
        out[m, 0, 0], out[m, 0, 1], out[m, 0, 2] = 1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)
        out[m, 1, 0], out[m, 1, 1], out[m, 1, 2] = 2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)
        out[m, 2, 0], out[m, 2, 1], out[m, 2, 2] = 2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v [..., 3] from body to world frame by quaternions q [..., 4]."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v [..., 3] from world to body frame (by the conjugate of q)."""
    w = q[..., :1]
    u = -q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_from_z_axis(z: np.ndarray) -> np.ndarray:
    """Shortest-arc unit quaternions [..., 4] turning body +z onto the unit vectors z [..., 3]."""
    z = np.asarray(z, dtype=float)
    w = 1.0 + z[..., 2]
    xyz = np.stack([-z[..., 1], z[..., 0], np.zeros_like(w)], axis=-1)
    q = np.concatenate([w[..., None], xyz], axis=-1)
    antiparallel = w < 1e-12  # z = -e_z: any half turn about a horizontal axis
    q = np.where(antiparallel[..., None], np.array([0.0, 1.0, 0.0, 0.0]), q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def turn_toward(current: np.ndarray, desired: np.ndarray, max_angle) -> np.ndarray:
    """Unit vectors [..., 3] turned from ``current`` toward ``desired`` (unit, [..., 3]) by at most ``max_angle`` rad
    (a number or [..., 1]), in their common plane (about any axis across ``current`` where the two are opposite)."""
    cos = np.clip(np.sum(current * desired, axis=-1, keepdims=True), -1.0, 1.0)
    across = desired - cos * current
    norm = np.linalg.norm(across, axis=-1, keepdims=True)
    other = np.where(np.abs(current[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    fallback = np.cross(current, other)  # opposite vectors: any axis across current
    fallback /= np.maximum(np.linalg.norm(fallback, axis=-1, keepdims=True), 1e-12)
    across = np.where(norm > 1e-9, across / np.maximum(norm, 1e-12), fallback)
    turn = np.minimum(np.arccos(cos), max_angle)
    turned = np.cos(turn) * current + np.sin(turn) * across
    return np.where(np.arccos(cos) <= max_angle, desired, turned)


def clip_norm(v: np.ndarray, limit) -> np.ndarray:
    """Vectors [..., 3] scaled down where longer than ``limit`` (a scalar or [...]), directions kept."""
    size = np.linalg.norm(v, axis=-1, keepdims=True)
    return v * np.minimum(1.0, np.asarray(limit)[..., None] / np.maximum(size, 1e-12))


def shaped_rate(error: np.ndarray, gain: float, accel: np.ndarray) -> np.ndarray:
    """Rate command toward zero error [..., 3]: gain * e near it, sqrt(2 a |e|) far from it (the rate from which the
    authority ``accel`` [...] still stops in time)."""
    size = np.linalg.norm(error, axis=-1, keepdims=True)
    speed = np.minimum(gain * size, np.sqrt(2.0 * accel[..., None] * size))
    return error / np.maximum(size, 1e-12) * speed
