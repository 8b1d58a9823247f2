"""Candidate inspection viewpoints: points off the surface, the faces each one's camera would see, and what is left to see from each.

Built once per target (the visibility of V cameras, one ray cast); afterwards the unseen reachable
area each viewpoint offers is a sum over its visible faces (a compiled loop over a CSR list,
O(N x visible pairs), no [N, F] x [F, V] product whose BLAS threads would take a core from the
physics). The greedy next-best-view inspector plans over them, and the learned inspector observes
the best few (``env.inspector.viewpoints``).
"""

from __future__ import annotations

import numba
import numpy as np

from avist_ma.coverage.tracker import CoverageTracker


class Viewpoints:
    """V viewpoints [V, 3] m (target frame) with the reachable faces their cameras see."""

    def __init__(self, tracker: CoverageTracker, points: np.ndarray, cam_pos: np.ndarray, cam_rot: np.ndarray) -> None:
        cam_idx, face_idx = tracker.visibility.visible(cam_pos, cam_rot)
        weight = tracker.mesh.areas * tracker.reachable
        keep = weight[face_idx] > 0  # an unreachable face is never counted: drop it once here
        cam_idx, face_idx = cam_idx[keep], face_idx[keep]
        order = np.lexsort((face_idx, cam_idx))
        self.points = np.ascontiguousarray(points, dtype=np.float64)
        """Viewpoint positions [V, 3], m."""
        self.faces = np.ascontiguousarray(face_idx[order], dtype=np.int64)
        """Faces seen from each viewpoint, concatenated (viewpoint v's are ``faces[indptr[v]:indptr[v + 1]]``)."""
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(cam_idx, minlength=len(points)))]).astype(np.int64)
        self.weight = weight
        """Reachable area of each face [F], m^2."""
        self.reachable_area = float(weight.sum())

    def __len__(self) -> int:
        return len(self.points)

    def gain(self, seen: np.ndarray) -> np.ndarray:
        """Unseen reachable area each viewpoint's camera would see, [N, V] m^2, for ``seen`` [N, F] (bool)."""
        out = np.zeros((seen.shape[0], len(self.points)))
        _gains(np.ascontiguousarray(seen), self.indptr, self.faces, self.weight, out)
        return out

    def best(self, origin: np.ndarray, gain: np.ndarray, count: int) -> np.ndarray:
        """For each agent the ``count`` viewpoints with the most unseen area per metre from ``origin`` [N, K, 3]
        (gain / (distance + 1 m)), best first: direction (target frame), distance (m) and the share of the
        reachable area it would add, [N, K, 5 * count] (zeros past the viewpoints with anything left to see)."""
        n, k = origin.shape[:2]
        out = np.zeros((n, k, count, 5))
        _best_viewpoints(np.ascontiguousarray(origin, dtype=np.float64), self.points, gain / max(self.reachable_area, 1e-12), out)
        return out.reshape(n, k, 5 * count)


@numba.njit(cache=True)
def _gains(seen, indptr, faces, weight, out):
    for i in range(seen.shape[0]):
        for v in range(indptr.shape[0] - 1):
            total = 0.0
            for j in range(indptr[v], indptr[v + 1]):
                if not seen[i, faces[j]]:
                    total += weight[faces[j]]
            out[i, v] = total


@numba.njit(cache=True)
def _best_viewpoints(origin, points, share, out):
    """:meth:`Viewpoints.best` into ``out`` [N, K, M, 5] (zeros); a viewpoint counts above 1e-9 of the area."""
    n_points = points.shape[0]
    score = np.empty(n_points)
    dist = np.empty(n_points)
    for i in range(origin.shape[0]):
        for a in range(origin.shape[1]):
            for v in range(n_points):
                d0, d1, d2 = points[v, 0] - origin[i, a, 0], points[v, 1] - origin[i, a, 1], points[v, 2] - origin[i, a, 2]
                dist[v] = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                score[v] = share[i, v] / (dist[v] + 1.0) if share[i, v] > 1e-9 else -1.0
            for slot in range(out.shape[2]):
                best = np.argmax(score)
                if score[best] < 0.0:
                    break
                score[best] = -1.0
                size = max(dist[best], 1e-9)
                for c in range(3):
                    out[i, a, slot, c] = (points[best, c] - origin[i, a, c]) / size
                out[i, a, slot, 3], out[i, a, slot, 4] = dist[best], share[i, best]
