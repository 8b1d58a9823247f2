"""Hand-written image rules in the camera inspector's look action: how far pointing from the images alone gets.

    python benchmarks/look_rules.py [--episodes 10] [--targets gateway iss venus_express] [--set KEY=VALUE ...]

Flies ``experiment=inspector_camera`` (``env.inspector.action=look``: each agent points its camera where to look next,
and its goal flies the route to the candidate viewpoint that looks nearest there) with three pointers that read only
the camera's seen mask and segmentation, and the craft's own velocity:

- ``random``: a uniform direction in the field of view (with ``--set env.inspector.look_field=sphere``, a uniform
  azimuth and elevation around the camera; the image rules then point where they did, in those coordinates);
- ``unseen``: the centre of the 4 x 4-pixel block with the most target pixels the team has not seen; with none in
  view, on along the craft's velocity as it shows in the image (at the image's edge);
- ``unseen ahead``: the same, each block's count weighted by 1 + 0.5 x its alignment with that velocity direction
  (fewer turns, less fuel);
- ``unseen near``: ``unseen ahead`` with each pixel counted as exp(-depth / 25 m), so a near patch outweighs a far
  one of as many pixels (shorter routes); it reads depth as well.

With ``--set env.images.field=sphere env.inspector.look_field=sphere`` the images are panoramas about the camera in
the action's own azimuth and elevation, and the image rules point at a block anywhere around the craft; adding
``env.images.sight=50`` lets the images (and the pointing) see surface up to 50 m off, beyond the 10 m within which
it counts as inspected.

Each flies ``--episodes`` episodes of 600 s on each target (one batch, ``--seed`` 1000; ``random`` draws afresh per
target, as ``learn_inspect.py``'s random baseline does) and prints the median reachable
coverage at 600 s (min in brackets), delta-v per craft and collisions. These are hand-written planners: they bound
what the action space gives a policy that reads the same images, and a learned camera inspector is read beside them.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import composed  # noqa: E402
from learn_inspect import fly  # noqa: E402

from avist_ma.agents.value_map import RandomPointer  # noqa: E402
from avist_ma.coverage.images import TARGET_PART_0, sphere_coordinates, sphere_direction  # noqa: E402

BLOCK = 4
"""Pixels per side of the blocks an ``unseen`` rule counts."""
AHEAD = 0.5
"""Weight of a block's alignment with the velocity's direction in the image (``unseen ahead``)."""
NEAR = 25.0
"""Depth over which an unseen pixel's weight falls by e (``unseen near``), m."""


class UnseenPointer:
    """Points at the block with the most unseen target pixels (weighted toward the motion with ``ahead``, and each
    pixel by exp(-depth / ``near``) with ``near``)."""

    def __init__(self, ahead: float = 0.0, near: float | None = None) -> None:
        self.ahead, self.near = ahead, near

    def act(self, env, obs) -> np.ndarray:
        images = env.images.latest
        unseen = ((images["segmentation"] >= TARGET_PART_0) & (images["seen"] == 0)).astype(float)
        if self.near is not None:
            unseen *= np.exp(-images["depth"] / self.near)
        n, k, h, w = unseen.shape
        count = unseen.reshape(n, k, h // BLOCK, BLOCK, w // BLOCK, BLOCK).sum(axis=(3, 5))
        u = (np.arange(w // BLOCK) + 0.5) / (w // BLOCK) * 2 - 1  # block centres, left to right and top to bottom
        v = (np.arange(h // BLOCK) + 0.5) / (h // BLOCK) * 2 - 1
        _, cam_rot = env.config.coverage.camera.world_pose(env.world.position, env.world.quaternion)
        motion = np.einsum("nkji,nkj->nki", cam_rot, env.world.linear_velocity)
        if env.config.images.field == "sphere":  # block centres are directions; align = cosine to the motion
            motion /= np.linalg.norm(motion, axis=-1, keepdims=True) + 1e-9
            centres = sphere_direction(*np.meshgrid(u, v))  # [h', w', 3]
            align = np.einsum("hwc,nkc->nkhw", centres, motion)
            onward = sphere_coordinates(motion)
        else:
            along = np.stack([-motion[..., 1], -motion[..., 2]], axis=-1)  # camera y is left, z up: image u, v
            along /= np.linalg.norm(along, axis=-1, keepdims=True) + 1e-9
            align = u[None, None, None, :] * along[..., 0, None, None]
            align = align + v[None, None, :, None] * along[..., 1, None, None]
            onward = np.clip(3.0 * along, -1.0, 1.0)
        score = (count * (1.0 + self.ahead * align)).reshape(n, k, -1)
        best = score.argmax(axis=-1)
        pointed = np.stack([u[best % len(u)], v[best // len(u)]], axis=-1)
        return np.where((count.reshape(n, k, -1).max(axis=-1) > 0)[..., None], pointed, onward)


class InSphere:
    """A view pointer's image coordinates as ``env.inspector.look_field=sphere``'s azimuth and elevation: the same
    direction, so the image rules point where they did."""

    def __init__(self, pointer) -> None:
        self.pointer = pointer

    def act(self, env, obs) -> np.ndarray:
        action, camera = self.pointer.act(env, obs), env.config.coverage.camera
        th, tv = np.tan(np.deg2rad(camera.hfov_deg) / 2), np.tan(np.deg2rad(camera.vfov_deg) / 2)
        return sphere_coordinates(
            np.stack([np.ones(action.shape[:-1]), -action[..., 0] * th, -action[..., 1] * tv], -1)
        )


RULES = ("random", "unseen", "unseen ahead", "unseen near")


def pointing(cfg):
    """``cfg`` as the image rules fly it: no residual under the pointing."""
    return replace(cfg, inspector=replace(cfg.inspector, residual="none"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1000, help="the evaluation batch's seed")
    parser.add_argument("--targets", nargs="+", default=["gateway", "iss", "venus_express"])
    parser.add_argument("--rules", nargs="+", default=list(RULES), choices=RULES)
    parser.add_argument("--set", nargs="*", default=[], help="config overrides (KEY=VALUE)")
    args = parser.parse_args()
    print(f"{'target':<14} {'rule':<13} coverage (min)   delta-v  collisions")
    for target in args.targets:
        rules = {
            "random": RandomPointer(),
            "unseen": UnseenPointer(),
            "unseen ahead": UnseenPointer(AHEAD),
            "unseen near": UnseenPointer(AHEAD, NEAR),
        }
        rules = {name: rules[name] for name in args.rules}
        cfg, _ = composed(["experiment=inspector_camera", f"target={target}", *args.set])
        if cfg.inspector.action != "look":
            raise SystemExit(f"look_rules.py flies env.inspector.action=look, got {cfg.inspector.action!r}")
        if cfg.images.field == "sphere" and cfg.inspector.look_field != "sphere":
            raise SystemExit("images.field=sphere (a panorama) is read in look_field=sphere's coordinates")
        if cfg.inspector.look_field == "sphere" and cfg.images.field == "view":  # image rules point where they did
            rules = {name: rule if name == "random" else InSphere(rule) for name, rule in rules.items()}
        for name, rule in rules.items():
            flown = fly(pointing(cfg), rule, args.episodes, args.seed)
            final = flown["curve"][-1]
            print(
                f"{target:<14} {name:<13} {np.median(final):.3f} ({final.min():.3f})    "
                f"{flown['delta_v']:.1f} m/s  {flown['collisions']}",
                flush=True,
            )


if __name__ == "__main__":
    main()
