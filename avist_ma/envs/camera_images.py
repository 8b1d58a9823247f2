"""The image observations of a batched core (``env.images``): each craft's camera, computed from the world's state
once per decision at the decision level and every ``images.every`` control steps at the thrust level.

The channels and their conventions are :mod:`avist_ma.coverage.images`'s; this module holds the latest images of
every env and agent and says what each channel's observation space is.
"""

from __future__ import annotations

import numpy as np

from avist_ma.coverage.images import TARGET_PART_0, TEAMMATE, ImagesConfig, RayImager
from avist_ma.sim.rotations import quat_to_matrix


class CameraImages:
    """``latest[channel]``: depth [N, K, H, W] float32 m, seen and segmentation [N, K, H, W] uint8, rgb
    [N, K, H', W', 3] uint8."""

    def __init__(self, config: ImagesConfig, core) -> None:
        if core.coverage is None:
            raise ValueError("images.channels needs task=inspect (the images are the inspection camera's)")
        self.config = config
        self.camera = config.seeing(core.config.coverage.camera)
        self.rays = None
        if config.ray_channels:
            self.rays = RayImager(core.coverage.mesh, self.camera, config.size, config.field)
        self.rgb = None
        if "rgb" in config.channels:
            from avist_ma.sim.render import CameraBatchRenderer

            self.rgb = CameraBatchRenderer(core.target, core.n_agents, size=config.rgb_size)
        self.n_labels = TARGET_PART_0 + len(core.coverage.mesh.part_names)
        """Segmentation labels: 0 background, 1 teammate, 2 + each target part."""
        self._clock = 0
        self.latest: dict[str, np.ndarray] = {}
        self.version = 0
        """Counts the image sets taken (a recorder publishes each set once)."""

    def spaces(self) -> dict[str, tuple[tuple[int, ...], np.dtype, float, float]]:
        """Per channel, one agent's image: (shape, dtype, low, high)."""
        s, r = self.config.size, self.config.rgb_size
        table = {
            "depth": ((s, s), np.float32, 0.0, self.camera.range_max),
            "seen": ((s, s), np.uint8, 0, 1),
            "segmentation": ((s, s), np.uint8, 0, self.n_labels - 1),
            "rgb": ((r, r, 3), np.uint8, 0, 255),
        }
        return {c: table[c] for c in self.config.channels}

    def cnn_inputs(self) -> dict[str, np.ndarray]:
        """The images as a CNN reads them, [N, K, C, H, W] float32 in [0, 1]: ``camera`` stacks the ray channels
        (depth / range_max; seen; segmentation as two masks, target and teammate, the same on every target),
        ``rgb`` the colour channels / 255."""
        return cnn_inputs(self.latest, self.camera.range_max)

    def tick(self, core) -> None:
        """A control step went by (the thrust level): new images every ``every`` steps."""
        self._clock += 1
        if self._clock % self.config.every == 0:
            self.update(core)

    def update(self, core) -> None:
        w = core.world
        cam_pos, cam_rot = self.camera.world_pose(w.position, w.quaternion)
        images = {}
        if self.rays is not None:
            seen = core.coverage.seen if "seen" in self.config.channels else None
            images.update(ray_images(self.rays, w, seen))
        if self.rgb is not None:
            images["rgb"] = self.rgb.render(
                w.position, w.quaternion, cam_pos, cam_rot, w.morphologies, self.camera.hfov_deg, self.camera.vfov_deg
            )
        self.latest = {c: images[c] for c in self.config.channels}
        self.version += 1

    def close(self) -> None:
        if self.rgb is not None:
            self.rgb.close()


def ray_images(rays: RayImager, world, seen: np.ndarray | None) -> dict[str, np.ndarray]:
    """The ray channels of every craft's camera of ``world`` as it is now, among its crafts' boxes."""
    rotation = quat_to_matrix(world.quaternion)
    cam_pos, cam_rot = rays.camera.pose(world.position, rotation)
    half = np.array([[m.half_extents for m in team] for team in world.morphologies])
    centre = np.array([[m.box_center for m in team] for team in world.morphologies])
    box_pos = world.position + np.einsum("nkij,nkj->nki", rotation, centre)
    return rays.render(cam_pos, cam_rot, box_pos, rotation, half, seen)


def cnn_inputs(latest: dict[str, np.ndarray], range_max: float) -> dict[str, np.ndarray]:
    planes = []
    if "depth" in latest:
        planes.append(latest["depth"] / np.float32(range_max))
    if "seen" in latest:
        planes.append(latest["seen"].astype(np.float32))
    if "segmentation" in latest:
        seg = latest["segmentation"]
        planes += [(seg >= TARGET_PART_0).astype(np.float32), (seg == TEAMMATE).astype(np.float32)]
    out = {"camera": np.stack(planes, axis=2)} if planes else {}
    if "rgb" in latest:
        out["rgb"] = np.moveaxis(latest["rgb"], -1, 2).astype(np.float32) / np.float32(255.0)
    return out


class MixedImages:
    """The images of a target mix's cores (:class:`~avist_ma.envs.target_mix.TargetMix`), envs in order; one space
    for all (segmentation up to the largest target's labels)."""

    def __init__(self, parts: list[CameraImages]) -> None:
        self.parts = parts
        self.config, self.camera = parts[0].config, parts[0].camera

    @property
    def latest(self) -> dict[str, np.ndarray]:
        return {c: np.concatenate([p.latest[c] for p in self.parts]) for c in self.config.channels}

    def spaces(self) -> dict:
        out = self.parts[0].spaces()
        if "segmentation" in out:
            shape, dtype, low, _ = out["segmentation"]
            out["segmentation"] = (shape, dtype, low, max(p.n_labels for p in self.parts) - 1)
        return out

    def cnn_inputs(self) -> dict[str, np.ndarray]:
        return cnn_inputs(self.latest, self.camera.range_max)
