"""What each craft's camera saw during an evaluation: frames of env 0 at a few instants (RGB beside depth and the
seen mask) and, every ``every_seconds`` of the episode, how much of each camera's frame the target fills.

:class:`CameraFrames` watches the core's control steps (``BatchedEnv.step_observers``), so the seen mask is the
team's own at that instant; it builds its own ray imager and renderer, so the env needs no image observation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from avist_ma.coverage.images import TARGET_PART_0, RayImager
from avist_ma.envs.camera_images import ray_images


class CameraFrames:
    """Samples every camera of every env every ``every_seconds`` (the on-target fractions) and env 0's cameras at
    ``instants`` (fractions of the episode) for the picture."""

    def __init__(
        self, env, instants=(0.1, 0.4, 0.7, 1.0), every_seconds: float = 10.0, size: int = 64, rgb: bool = True
    ) -> None:
        self.core = getattr(env, "core", env)
        core = self.core
        self.camera = core.config.coverage.camera
        self.rays = RayImager(core.coverage.mesh, self.camera, size)
        self.renderer = None
        if rgb:
            try:
                from avist_ma.sim.render import CameraBatchRenderer

                self.renderer = CameraBatchRenderer(core.target, core.n_agents, size=size)
            except RuntimeError:  # no OpenGL here: the picture shows depth and the seen mask alone
                self.renderer = None
        dt = core.world.control_dt
        self.every = max(1, int(round(every_seconds / dt)))
        self.picture_steps = sorted({max(1, int(round(f * core.max_steps))) for f in instants})
        self.on_target: list[np.ndarray] = []
        """[N, K] fraction of each frame on the target, one array a sample."""
        self.pictures: list[tuple[float, dict[str, np.ndarray]]] = []
        """(time s, {channel: env 0's [K, ...] images}) at each instant."""

    def attach(self) -> CameraFrames:
        self.core.step_observers.append(self)
        return self

    def detach(self) -> None:
        if self in self.core.step_observers:
            self.core.step_observers.remove(self)
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def __call__(self, core) -> None:
        step = int(core.world.step_count[0])
        sample, picture = step % self.every == 0, step in self.picture_steps
        if not (sample or picture):
            return
        w = core.world
        images = ray_images(self.rays, w, core.coverage.seen)
        if sample:
            self.on_target.append((images["segmentation"] >= TARGET_PART_0).mean(axis=(2, 3)))
        if picture:
            frame = {c: images[c][0] for c in ("depth", "seen", "segmentation")}
            if self.renderer is not None:
                cam_pos, cam_rot = self.camera.world_pose(w.position, w.quaternion)
                frame["rgb"] = self.renderer.render(
                    w.position[:1], w.quaternion[:1], cam_pos[:1], cam_rot[:1], w.morphologies[:1],
                    self.camera.hfov_deg, self.camera.vfov_deg,
                )[0]  # fmt: skip
            self.pictures.append((step * w.control_dt, frame))

    def metrics(self) -> dict:
        """The median over every camera and sample of the fraction of its frame on the target, and per agent."""
        if not self.on_target:
            return {}
        shares = np.stack(self.on_target)  # [S, N, K]
        return {
            "median": float(np.median(shares)),
            "per_agent": np.median(shares, axis=(0, 1)).round(4).tolist(),
            "every_s": self.every * self.core.world.control_dt,
            "samples": int(shares.size),
        }

    def draw(self, path: str | Path, morphologies) -> Path:
        """One row per instant, for each craft RGB (where a renderer started), depth and the seen mask."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        channels = (["rgb"] if self.pictures and "rgb" in self.pictures[0][1] else []) + ["depth", "seen"]
        k = len(morphologies)
        rows, cols = len(self.pictures), k * len(channels)
        fig, axes = plt.subplots(rows, cols, figsize=(1.6 * cols, 1.75 * rows), squeeze=False)
        for r, (t, frame) in enumerate(self.pictures):
            for j, name in enumerate(morphologies):
                for c, channel in enumerate(channels):
                    ax = axes[r, j * len(channels) + c]
                    image = frame[channel][j]
                    if channel == "depth":
                        ax.imshow(image, cmap="viridis_r", vmin=0, vmax=self.camera.range_max)
                    elif channel == "seen":  # grey: target not yet seen, white: seen, black: not the target
                        on = frame["segmentation"][j] >= TARGET_PART_0
                        ax.imshow(np.where(on, 0.45 + 0.55 * image, 0.0), cmap="gray", vmin=0, vmax=1)
                    else:
                        ax.imshow(image)
                    ax.set_xticks([]), ax.set_yticks([])
                    if r == 0:
                        ax.set_title(f"agent {j} ({name})\n{channel}", fontsize=7)
                    if j == 0 and c == 0:
                        ax.set_ylabel(f"{t:.0f} s", fontsize=8)
        fig.suptitle(
            "each craft's camera: RGB, depth (bright: near, dark: nothing in range), "
            "seen mask (white: seen, grey: not yet)",
            fontsize=9,
        )
        fig.tight_layout()
        fig.savefig(path, dpi=100)
        plt.close(fig)
        return Path(path)
