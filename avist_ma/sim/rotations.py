"""Batched quaternion helpers. Quaternions are (w, x, y, z), as in MuJoCo; arrays [..., 4]."""

from __future__ import annotations

import numpy as np


# R (flattened row-major) = 1 + 2 * (q q^T flattened) @ _QQ_TO_R: each entry of R is a signed sum of
# products of two quaternion components, so one outer product and one small matmul build every matrix.
_QQ_TO_R = np.zeros((16, 9))
for _entry, _terms in enumerate([
    [(-1, 2, 2), (-1, 3, 3)], [(1, 1, 2), (-1, 0, 3)], [(1, 1, 3), (1, 0, 2)],
    [(1, 1, 2), (1, 0, 3)], [(-1, 1, 1), (-1, 3, 3)], [(1, 2, 3), (-1, 0, 1)],
    [(1, 1, 3), (-1, 0, 2)], [(1, 2, 3), (1, 0, 1)], [(-1, 1, 1), (-1, 2, 2)],
]):
    for _sign, _a, _b in _terms:
        _QQ_TO_R[4 * _a + _b, _entry] += 2.0 * _sign
_IDENTITY_FLAT = np.eye(3).reshape(9)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices [..., 3, 3] (body to world) from unit quaternions [..., 4] (w, x, y, z)."""
    q = np.asarray(q, dtype=np.float64)
    outer = (q[..., :, None] * q[..., None, :]).reshape(-1, 16)
    return (outer @ _QQ_TO_R + _IDENTITY_FLAT).reshape(q.shape[:-1] + (3, 3))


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
