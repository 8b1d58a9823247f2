"""Where unseen surface lies: the coverage faces grouped into patches, and each env's unseen area per patch.

The patches are an area-weighted k-means of the face centroids (seeded, built once per
target); the unseen reachable area per (env, patch) is kept up to date from each coverage
update's new faces: O(new faces) per update instead of an [N, F] x [F, P] product (whose
threaded BLAS workers would spin and take a core from the physics).
"""

from __future__ import annotations

import numba
import numpy as np

from avist_ma.coverage.tracker import CoverageTracker, CoverageUpdate


class UnseenPatches:
    """Patch centres [P, 3] m and the unseen reachable area of each env's patches [N, P] m^2."""

    def __init__(self, tracker: CoverageTracker, n_patches: int, iterations: int = 20) -> None:
        mesh = tracker.mesh
        c = mesh.centroids
        rng = np.random.default_rng(0)
        centres = c[rng.choice(len(c), size=min(n_patches, len(c)), replace=False, p=mesh.areas / mesh.areas.sum())]
        for _ in range(iterations):
            label = np.argmin(((c[:, None] - centres[None]) ** 2).sum(-1), axis=1)
            for j in range(len(centres)):
                members = label == j
                if members.any():
                    centres[j] = np.average(c[members], axis=0, weights=mesh.areas[members])
        self.n_faces = len(c)
        self.centres = centres
        """Patch centres [P, 3], m (target frame)."""
        self.face_patch = label
        """Patch of each coverage face [F]."""
        self.face_weight = mesh.areas * tracker.reachable
        """Reachable area of each face [F], m^2 (0 for faces no admissible viewpoint sees)."""
        self.reachable = np.bincount(label, weights=self.face_weight, minlength=len(centres))
        """Reachable area of each patch [P], m^2."""
        self._area = np.maximum(self.reachable, 1e-12)
        self.unseen_area = np.tile(self.reachable, (tracker.n_envs, 1))
        """Unseen reachable area [N, P], m^2."""

    def reset(self, env_ids) -> None:
        self.unseen_area[env_ids] = self.reachable

    def update(self, update: CoverageUpdate) -> None:
        """Take the faces a coverage update saw for the first time off their patches' unseen area."""
        n, p = self.unseen_area.shape
        env, face = np.divmod(update.new_faces, self.n_faces)
        self.unseen_area -= np.bincount(
            env * p + self.face_patch[face], weights=self.face_weight[face], minlength=n * p
        ).reshape(n, p)

    @property
    def unseen_fraction(self) -> np.ndarray:
        """Unseen share of each patch's reachable area [N, P]."""
        return self.unseen_area / self._area

    def nearest_open(self, position: np.ndarray, rotation: np.ndarray | None = None, count: int = 1) -> np.ndarray:
        """For each agent the ``count`` nearest patches with unseen reachable area, nearest first: each
        one's direction (in the frame of ``rotation`` [N, K, 3, 3], body to world; world if None),
        distance (m) and unseen fraction, [N, K, 5 * count] (zeros past the open patches)."""
        n, k = np.shape(position)[:2]
        out = np.zeros((n, k, count, 5))
        rotation = np.broadcast_to(np.eye(3), (n, k, 3, 3)) if rotation is None else rotation
        _nearest_open_patches(position, rotation, self.centres, self.unseen_fraction, out)
        return out.reshape(n, k, 5 * count)


@numba.njit(cache=True)
def _nearest_open_patches(pos, rotation, centres, unseen_fraction, out):
    """:meth:`UnseenPatches.nearest_open` into ``out`` [N, K, M, 5] (zeros); a patch is open above 1e-9 unseen."""
    taken = np.zeros(centres.shape[0], dtype=np.bool_)
    for i in range(pos.shape[0]):
        for a in range(pos.shape[1]):
            taken[:] = False
            for slot in range(out.shape[2]):
                best, best_d2 = -1, np.inf
                for p in range(centres.shape[0]):
                    if unseen_fraction[i, p] > 1e-9 and not taken[p]:
                        d0, d1, d2 = (
                            centres[p, 0] - pos[i, a, 0],
                            centres[p, 1] - pos[i, a, 1],
                            centres[p, 2] - pos[i, a, 2],
                        )
                        dist2 = d0 * d0 + d1 * d1 + d2 * d2
                        if dist2 < best_d2:
                            best, best_d2 = p, dist2
                if best < 0:
                    break
                taken[best] = True
                d0, d1, d2 = (
                    centres[best, 0] - pos[i, a, 0],
                    centres[best, 1] - pos[i, a, 1],
                    centres[best, 2] - pos[i, a, 2],
                )
                dist = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                size = max(dist, 1e-9)
                u0, u1, u2 = d0 / size, d1 / size, d2 / size
                for c in range(3):
                    out[i, a, slot, c] = (
                        rotation[i, a, 0, c] * u0 + rotation[i, a, 1, c] * u1 + rotation[i, a, 2, c] * u2
                    )
                out[i, a, slot, 3], out[i, a, slot, 4] = dist, unseen_fraction[i, best]
