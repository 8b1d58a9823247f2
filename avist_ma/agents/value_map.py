"""A pointing value map: for each pixel of the panorama, how fast a craft goes on seeing the target if it points there.

With ``env.inspector.action=look`` over the panorama (``env.images.field=sphere``, ``look_field=sphere``: pixel
(r, c) looks along the look action's own (u, v) at its centre) an agent's action counts only where it points, about
one decision in thirty. PPO's actor learns from those rows alone, and at 163,840 decisions (about 5,000
pointings) its Gaussian points no better than a uniform draw, even where a pointing's only reward is the unseen
area in view (docs/results.md). Here each pointing is one labelled sample of a regression instead of one noisy
policy-gradient term: the camera image the agent saw, the pixel it pointed at, and its *hold rate*, the reachable
area it saw first from that pointing until it pointed again, per second of the hold plus ``hold_offset`` (a
pointing that holds one decision, at a viewpoint already seen, rates near zero; a long route rates by what it
saw along the way). :class:`ValueMap` is a small fully convolutional net that gives every pixel its rate at once,
trained only at the pixels pointed at (:func:`fit_value_map`), and :class:`ValueMapPointer` points at the best
pixel. The samples come from uniform random pointing (:class:`PointingRecorder`), so the value map is learned from
the reward alone, with no hand-written rule; ``benchmarks/learn_value_map.py`` collects, fits and flies it.

It reads the camera group as PPO's CNN does (:meth:`CameraImages.cnn_inputs`: depth / sight, seen, target,
teammate), and nothing of the state: a one-step value of each pointing, with no memory.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from avist_ma.cache import atomic_write

FORMAT = 1
"""The layout version of :func:`save_value_map`'s files."""
RATE_SECONDS = 10.0
"""The regression's target is log(1 + hold rate x this): the area a hold sees per this many seconds."""


class ValueMap(nn.Module):
    """Images [B, C, H, W] -> one value per pixel [B, H, W]: two ELU convolutions (5 x 5, then 5 x 5 dilated by 2,
    a 13-pixel reach) and a 1 x 1 read-out. The panorama wraps around in azimuth (its columns), so does the padding;
    its rows (elevation) do not."""

    def __init__(self, channels: int, width: int = 32) -> None:
        super().__init__()
        if channels < 1 or width < 1:
            raise ValueError(f"ValueMap needs channels >= 1 and width >= 1, got {channels} and {width}")
        self.channels, self.width = int(channels), int(width)
        self.near = nn.Conv2d(channels, width, 5)
        self.wide = nn.Conv2d(width, width, 5, dilation=2)
        self.out = nn.Conv2d(width, 1, 1)

    @staticmethod
    def _pad(x: torch.Tensor, p: int) -> torch.Tensor:
        return F.pad(F.pad(x, (p, p, 0, 0), mode="circular"), (0, 0, p, p))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = F.elu(self.near(self._pad(images, 2)))
        x = F.elu(self.wide(self._pad(x, 4)))
        return self.out(x)[:, 0]


def action_pixels(action: np.ndarray, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """The (row, column) of the pixel each look action (u, v) [..., 2] in [-1, 1] points through."""
    col = np.clip(np.floor((action[..., 0] + 1.0) / 2.0 * width).astype(int), 0, width - 1)
    row = np.clip(np.floor((action[..., 1] + 1.0) / 2.0 * height).astype(int), 0, height - 1)
    return row, col


def pixel_actions(index: np.ndarray, height: int, width: int) -> np.ndarray:
    """The look action (u, v) [..., 2] at the centre of each flat pixel index (row-major)."""
    u = (index % width + 0.5) / width * 2.0 - 1.0
    v = (index // width + 0.5) / height * 2.0 - 1.0
    return np.stack([u, v], axis=-1)


class PointingRecorder:
    """Wraps a pointer flown on a look inspector (:func:`benchmarks.learn_inspect.fly`'s ``policy``) and records
    every pointing as (image, action, area first seen during its hold in m^2, hold seconds). A hold ends where its
    agent points again; holds still open when the episode ends are not recorded."""

    def __init__(self, pointer) -> None:
        self.pointer = pointer
        self.samples: list[tuple[np.ndarray, np.ndarray, float, float]] = []
        self._open: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, float, float]] = {}
        self._clock = 0.0

    def reset(self) -> None:
        self._open.clear()
        self._clock = 0.0
        if hasattr(self.pointer, "reset"):
            self.pointer.reset()

    def act(self, env, obs) -> np.ndarray:
        action = np.asarray(self.pointer.act(env, obs), dtype=np.float64)
        area = env.coverage.agent_reachable_area
        images = env.images.cnn_inputs()["camera"]
        for n, k in zip(*np.nonzero(env.choice.choosing)):
            if (n, k) in self._open:
                image, pointed, area0, since = self._open.pop((n, k))
                self.samples.append((image, pointed, float(area[n, k] - area0), self._clock - since))
            self._open[(n, k)] = (images[n, k].copy(), action[n, k].copy(), float(area[n, k]), self._clock)
        self._clock += env.step_seconds
        return action

    def arrays(self, hold_offset: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Images [S, C, H, W], actions [S, 2] and hold rates [S] (m^2 per second of hold + ``hold_offset``)."""
        if not self.samples:
            raise ValueError("PointingRecorder recorded no finished hold: fly longer episodes or more of them")
        images, actions, areas, seconds = zip(*self.samples)
        rates = np.asarray(areas) / (np.asarray(seconds) + hold_offset)
        return np.stack(images), np.stack(actions), rates.astype(np.float32)


def fit_value_map(
    images: np.ndarray,
    actions: np.ndarray,
    rates: np.ndarray,
    epochs: int = 30,
    seed: int = 0,
    width: int = 32,
    learning_rate: float = 1e-3,
    batch: int = 128,
) -> tuple[ValueMap, list[float]]:
    """A :class:`ValueMap` fit by Adam to each sample's log(1 + rate x ``RATE_SECONDS``) at the pixel its action
    pointed through (squared error, every other pixel untrained), and the mean loss of each epoch. The log tames the
    few holds that open on a large unseen face; it keeps the order of the rates, so the best pixel stays the best.
    Deterministic for a seed (on the CPU)."""
    if not len(images) == len(actions) == len(rates):
        raise ValueError(f"fit_value_map: {len(images)} images, {len(actions)} actions, {len(rates)} rates")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = ValueMap(images.shape[1], width)
    optimizer = torch.optim.Adam(net.parameters(), lr=learning_rate)
    rows, cols = (torch.from_numpy(a) for a in action_pixels(actions, *images.shape[-2:]))
    x = torch.from_numpy(np.ascontiguousarray(images, dtype=np.float32))
    y = torch.from_numpy(np.log1p(np.asarray(rates, dtype=np.float32) * RATE_SECONDS))
    losses = []
    for _ in range(epochs):
        order, total = torch.from_numpy(rng.permutation(len(x))), 0.0
        for start in range(0, len(x), batch):
            j = order[start : start + batch]
            loss = F.mse_loss(net(x[j])[torch.arange(len(j)), rows[j], cols[j]], y[j])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(j)
        losses.append(total / len(x))
    return net.eval(), losses


class ValueMapPointer:
    """Points each agent at its value map's best pixel; with probability ``explore`` (seeded) at a uniform draw
    instead, which keeps teammates that see alike from all pointing at one place."""

    def __init__(self, net: ValueMap, explore: float = 0.0, seed: int = 0) -> None:
        if not 0.0 <= explore <= 1.0:
            raise ValueError(f"ValueMapPointer: explore is a probability in [0, 1], got {explore}")
        self.net, self.explore, self.seed = net, float(explore), int(seed)
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    @torch.inference_mode()
    def act(self, env, obs) -> np.ndarray:
        if env.images is None or env.config.images.field != "sphere":
            raise ValueError("ValueMapPointer reads the panorama: env.images.field=sphere with look_field=sphere")
        images = env.images.cnn_inputs()["camera"]
        n, k, c, h, w = images.shape
        if c != self.net.channels:
            raise ValueError(f"this value map reads {self.net.channels} image planes, the env gives {c}")
        values = self.net(torch.from_numpy(images.reshape(n * k, c, h, w))).reshape(n, k, h * w)
        action = pixel_actions(values.argmax(-1).numpy(), h, w)
        drawn = self.rng.uniform(-1.0, 1.0, action.shape)
        return np.where(self.rng.random((n, k, 1)) < self.explore, drawn, action)


def save_value_map(path: str | Path, net: ValueMap, info: dict) -> None:
    """Writes ``net`` and ``info`` (how it was fit) atomically."""
    state = {"format": FORMAT, "kind": "value_map", "channels": net.channels, "width": net.width}
    state.update(weights=net.state_dict(), info=info)
    buffer = io.BytesIO()
    torch.save(state, buffer)
    atomic_write(Path(path), lambda fh: fh.write(buffer.getvalue()))


def load_value_map(path: str | Path) -> tuple[ValueMap, dict]:
    """The net and info :func:`save_value_map` wrote; a clear error for any other file."""
    state = torch.load(Path(path), weights_only=False, map_location="cpu")
    if not isinstance(state, dict) or state.get("kind") != "value_map" or state.get("format") != FORMAT:
        raise ValueError(f"{path} is not a value map written by avist_ma.agents.value_map.save_value_map")
    net = ValueMap(state["channels"], state["width"])
    net.load_state_dict(state["weights"])
    return net.eval(), state["info"]
