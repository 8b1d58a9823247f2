"""Team inspection coverage per env: seen faces, first-seer credit, rewards, milestones.

Coverage is seen area over area, against the total area and against the reachable area
(faces some admissible viewpoint can see). The team reward of an update is the newly seen
area over the total area. Updates run at the camera rate (``rate_hz``), which the env core
schedules independently of the control rate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from avist_ma.assets.targets import Target, coverage_mesh
from avist_ma.coverage.camera import CameraConfig
from avist_ma.coverage.visibility import Visibility, reachable_faces


@dataclass(frozen=True)
class CoverageConfig:
    max_edge: float = 1.25
    """Longest edge of the coverage mesh, m (about 12k faces on the Gateway)."""
    rate_hz: float = 1.0
    """Coverage updates per second of simulated time."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    milestones: tuple[float, ...] = (0.5, 0.9, 0.95)
    """Fractions of the reachable area whose first time is recorded."""
    count_views: bool = True
    """Ray-test views of faces already seen too, for ``view_count`` and ``redundant_views``. Off,
    only unseen faces get rays: the coverage, reward and credit are the same, much cheaper late
    in an episode, but ``view_count`` then counts first views only and ``redundant_views`` stays 0."""

    def __post_init__(self) -> None:
        if not np.isfinite(self.max_edge) or self.max_edge <= 0:
            raise ValueError(f"coverage.max_edge must be a positive length in m, got {self.max_edge}")
        if not np.isfinite(self.rate_hz) or self.rate_hz <= 0:
            raise ValueError(f"coverage.rate_hz must be positive, got {self.rate_hz}")
        if any(not 0 < m <= 1 for m in self.milestones):
            raise ValueError(f"coverage.milestones must lie in (0, 1], got {self.milestones}")

    def interval_steps(self, control_dt: float) -> int:
        """Control steps between updates (at least 1)."""
        return max(1, int(round(1.0 / (self.rate_hz * control_dt))))


@dataclass
class CoverageUpdate:
    """What one update added, per env."""

    new_area_fraction: np.ndarray
    """Newly seen area / total area, [N]: the team reward."""
    new_area_per_agent: np.ndarray
    """Newly seen area credited to each agent (first seer), [N, K] m^2."""
    views: np.ndarray
    """Faces each camera saw in this update, [N, K]."""
    new_faces: np.ndarray
    """Faces first seen in this update, as flat indices env * F + face into [N, F]."""


class CoverageTracker:
    """Seen-face state of N envs x K cameras over one target."""

    def __init__(
        self,
        n_envs: int,
        n_agents: int,
        target: Target,
        config: CoverageConfig = CoverageConfig(),
        cache_dir: str | Path | None = None,
        threads: int = 1,
    ) -> None:
        self.n_envs, self.n_agents, self.config = n_envs, n_agents, config
        self.mesh = coverage_mesh(target, config.max_edge)
        self.visibility = Visibility(self.mesh, target.mesh, config.camera, threads=threads)
        self.reachable = reachable_faces(target, self.mesh, config.camera, cache_dir)
        """Faces some admissible viewpoint sees, [F]."""
        self.area = self.mesh.areas
        self.total_area = float(self.area.sum())
        self.reachable_area = float(self.area[self.reachable].sum())
        f = len(self.mesh.faces)
        self.seen = np.zeros((n_envs, f), dtype=bool)
        """Face seen since reset, [N, F]."""
        self.first_seer = np.full((n_envs, f), -1, dtype=np.int16)
        """Agent that saw each face first (lowest index on a tie), -1 if unseen, [N, F]."""
        self.view_count = np.zeros((n_envs, f), dtype=np.int32)
        """Camera updates in which each face was seen, [N, F]."""
        self.agent_area = np.zeros((n_envs, n_agents))
        """Area each agent saw first, [N, K] m^2."""
        self.agent_reachable_area = np.zeros((n_envs, n_agents))
        """Reachable area each agent saw first, [N, K] m^2 (an env's agents sum to its seen reachable area)."""
        self.redundant_views = np.zeros(n_envs, dtype=np.int64)
        """Views of faces already seen (earlier, or by a lower-index teammate in the same update)."""
        self.milestone_time = np.full((n_envs, len(config.milestones)), np.nan)
        """Time at which reachable coverage first reached each milestone, [N, M] s (nan: not yet)."""
        self._seen_area = np.zeros(n_envs)  # running sums, so coverage() costs O(N)
        self._seen_reachable_area = np.zeros(n_envs)
        self._reachable_area_of_face = np.where(self.reachable, self.area, 0.0)

    def coverage(self) -> np.ndarray:
        """Seen area / total area, [N]."""
        return self._seen_area / self.total_area

    def coverage_reachable(self) -> np.ndarray:
        """Seen reachable area / reachable area, [N]."""
        return self._seen_reachable_area / self.reachable_area

    def update(
        self, position: np.ndarray, quaternion: np.ndarray, time: np.ndarray, active: np.ndarray | None = None
    ) -> CoverageUpdate:
        """Look through every active camera (agents at ``position`` [N, K, 3], ``quaternion``
        [N, K, 4]); ``time`` [N] s stamps milestones; ``active`` [N, K] masks cameras off."""
        n, k = self.n_envs, self.n_agents
        cam_pos, cam_rot = self.config.camera.world_pose(position, quaternion)
        cam_pos, cam_rot = cam_pos.reshape(n * k, 3), cam_rot.reshape(n * k, 3, 3)
        cams = None if active is None or np.all(active) else np.flatnonzero(np.asarray(active, dtype=bool).reshape(-1))
        keep = None
        if not self.config.count_views:

            def keep(c, f):  # only faces this env has not seen yet need a ray
                c = c if cams is None else cams[c]
                return ~self.seen[c // k, f]

        if cams is None:
            cam_idx, face_idx = self.visibility.visible(cam_pos, cam_rot, keep)
        else:
            cam_idx, face_idx = self.visibility.visible(cam_pos[cams], cam_rot[cams], keep)
            cam_idx = cams[cam_idx]
        env, agent = cam_idx // k, cam_idx % k

        views = np.bincount(cam_idx, minlength=n * k).reshape(n, k)
        new_area, new_reachable = np.zeros((n, k)), np.zeros((n, k))
        redundant = np.zeros(n, dtype=np.int64)
        # agents in index order, so a face two teammates see in one update goes to the lower
        # index; one camera sees a face at most once, so (env, face) pairs of one agent are unique
        order = np.argsort(agent.astype(np.int16), kind="stable")  # radix sort: agent-major, cheap
        bounds = np.searchsorted(agent[order], np.arange(k + 1))
        n_faces = self.seen.shape[1]
        seen, first, count = self.seen.reshape(-1), self.first_seer.reshape(-1), self.view_count.reshape(-1)  # views
        flat_all = env * n_faces + face_idx  # 1-D indices: cheaper than (env, face) pairs
        new_flat = []
        for a in range(k):
            mine = order[bounds[a] : bounds[a + 1]]
            e, flat = env[mine], flat_all[mine]
            count[flat] += 1
            new = ~seen[flat]
            ne, nflat = e[new], flat[new]
            seen[nflat] = True
            first[nflat] = a
            new_flat.append(nflat)
            nf = nflat - ne * n_faces
            new_area[:, a] = np.bincount(ne, weights=self.area[nf], minlength=n)
            new_reachable[:, a] = np.bincount(ne, weights=self._reachable_area_of_face[nf], minlength=n)
            self._seen_reachable_area += new_reachable[:, a]
            redundant += np.bincount(e[~new], minlength=n)
        self.agent_area += new_area
        self.agent_reachable_area += new_reachable
        self._seen_area += new_area.sum(axis=1)
        self.redundant_views += redundant

        reached = self.coverage_reachable()[:, None] >= np.asarray(self.config.milestones)[None] - 1e-12
        self.milestone_time = np.where(
            reached & np.isnan(self.milestone_time), np.asarray(time, dtype=float)[:, None], self.milestone_time
        )
        return CoverageUpdate(new_area.sum(axis=1) / self.total_area, new_area, views, np.concatenate(new_flat))

    def reset(self, env_ids) -> None:
        """Forget everything seen in the given envs."""
        state = (
            self.seen,
            self.first_seer,
            self.view_count,
            self.agent_area,
            self.agent_reachable_area,
            self.redundant_views,
            self.milestone_time,
            self._seen_area,
            self._seen_reachable_area,
        )
        for arr in state:
            arr[env_ids] = np.nan if arr is self.milestone_time else 0
        self.first_seer[env_ids] = -1
