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
teammate), and nothing of the state. The rate is a one-step value of each pointing; :func:`fit_value_map_returns`
fits its return instead (fitted Q-iteration over the pointings: the hold's area plus the discounted best value at
the next pointing's image), so a pointing that sees little but sets up the next one is worth what it sets up.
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


class RandomPointer:
    """Points every agent through a uniform draw of (u, v) in [-1, 1] each decision; its generator runs on across
    episodes (``state`` is its bit generator's state)."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    @property
    def state(self) -> dict:
        return self.rng.bit_generator.state

    @state.setter
    def state(self, value: dict) -> None:
        self.rng.bit_generator.state = value

    def act(self, env, obs) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, (env.n_envs, env.n_agents, 2))


class PointingRecorder:
    """Wraps a pointer flown on a look inspector (:func:`~avist_ma.agents.value_map_trainer.fly_batch`'s
    ``pointer``, or ``benchmarks/learn_inspect.py``'s ``fly``) and records
    every pointing as (image, action, area first seen during its hold in m^2, hold seconds, the image at the next
    pointing). A hold ends where its agent points again; holds still open when the episode ends are not recorded."""

    def __init__(self, pointer) -> None:
        self.pointer = pointer
        self.samples: list[tuple[np.ndarray, np.ndarray, float, float, np.ndarray]] = []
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
            image = images[n, k].copy()
            if (n, k) in self._open:
                before, pointed, area0, since = self._open.pop((n, k))
                self.samples.append((before, pointed, float(area[n, k] - area0), self._clock - since, image))
            self._open[(n, k)] = (image, action[n, k].copy(), float(area[n, k]), self._clock)
        self._clock += env.step_seconds
        return action

    def state(self) -> dict:
        """The finished samples as arrays, each image stored once: a hold's next image is the image its agent's next
        hold opened on, so ``next`` and ``image`` index one table."""
        table, index = [], {}

        def row(image: np.ndarray) -> int:
            if id(image) not in index:
                index[id(image)] = len(table)
                table.append(image)
            return index[id(image)]

        rows = [(row(before), row(after)) for before, _, _, _, after in self.samples]
        image, after = (np.asarray(r, dtype=np.int64) for r in zip(*rows)) if rows else (np.zeros(0, int),) * 2
        return {
            "images": np.stack(table) if table else None,
            "image": image,
            "next": after,
            "actions": np.asarray([s[1] for s in self.samples]),
            "areas": np.asarray([s[2] for s in self.samples]),
            "seconds": np.asarray([s[3] for s in self.samples]),
        }

    def load_state(self, state: dict) -> None:
        """The samples of :meth:`state`, the open holds dropped (a new episode opens its own)."""
        table = list(state["images"]) if state["images"] is not None else []
        rows = zip(state["image"], state["next"], state["actions"], state["areas"], state["seconds"])
        self.samples = [(table[i], a.copy(), float(area), float(sec), table[j]) for i, j, a, area, sec in rows]
        self._open.clear()

    def arrays(self, hold_offset: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Images [S, C, H, W], actions [S, 2] and hold rates [S] (m^2 per second of hold + ``hold_offset``)."""
        images, actions, areas, seconds, _ = self.transitions()
        return images, actions, (areas / (seconds + hold_offset)).astype(np.float32)

    def transitions(self) -> tuple[np.ndarray, ...]:
        """Images [S, C, H, W], actions [S, 2], areas [S] m^2, hold seconds [S] and next images [S, C, H, W]."""
        if not self.samples:
            raise ValueError("PointingRecorder recorded no finished hold: fly longer episodes or more of them")
        images, actions, areas, seconds, after = zip(*self.samples)
        return np.stack(images), np.stack(actions), np.asarray(areas), np.asarray(seconds), np.stack(after)


def _regress(net, optimizer, x, rows, cols, y, epochs: int, rng, batch: int) -> list[float]:
    """Adam epochs of squared error between ``net``'s value at each sample's pointed pixel and its target ``y``."""
    losses = []
    for _ in range(epochs):
        order, total = torch.from_numpy(rng.permutation(len(x))).to(x.device), 0.0
        for start in range(0, len(x), batch):
            j = order[start : start + batch]
            loss = F.mse_loss(net(x[j])[torch.arange(len(j), device=x.device), rows[j], cols[j]], y[j])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += loss.item() * len(j)
        losses.append(total / len(x))
    return losses


def _setup(images, actions, seed: int, width: int, learning_rate: float, device):
    """A seeded fresh net on ``device``, its optimizer, the images as a tensor there, the pointed pixels and the
    batch-order RNG (the net's initial weights are drawn on the CPU, so every device starts from the same ones)."""
    torch.manual_seed(seed)
    net = ValueMap(images.shape[1], width).to(device)
    rows, cols = (torch.from_numpy(a).to(device) for a in action_pixels(actions, *images.shape[-2:]))
    x = torch.from_numpy(np.ascontiguousarray(images, dtype=np.float32)).to(device)
    return net, torch.optim.Adam(net.parameters(), lr=learning_rate), x, rows, cols, np.random.default_rng(seed)


def fit_value_map(
    images: np.ndarray,
    actions: np.ndarray,
    rates: np.ndarray,
    epochs: int = 30,
    seed: int = 0,
    width: int = 32,
    learning_rate: float = 1e-3,
    batch: int = 128,
    device: str | torch.device = "cpu",
) -> tuple[ValueMap, list[float]]:
    """A :class:`ValueMap` fit by Adam to each sample's log(1 + rate x ``RATE_SECONDS``) at the pixel its action
    pointed through (squared error, every other pixel untrained), and the mean loss of each epoch. The log tames the
    few holds that open on a large unseen face; it keeps the order of the rates, so the best pixel stays the best.
    Deterministic for a seed (on the CPU)."""
    if not len(images) == len(actions) == len(rates):
        raise ValueError(f"fit_value_map: {len(images)} images, {len(actions)} actions, {len(rates)} rates")
    net, optimizer, x, rows, cols, rng = _setup(images, actions, seed, width, learning_rate, device)
    y = torch.from_numpy(np.log1p(np.asarray(rates, dtype=np.float32) * RATE_SECONDS)).to(device)
    losses = _regress(net, optimizer, x, rows, cols, y, epochs, rng, batch)
    return net.cpu().eval(), losses


@torch.no_grad()  # not inference_mode: the regression's targets are built from these
def best_values(net: ValueMap, images: torch.Tensor, batch: int = 512) -> torch.Tensor:
    """Each image's largest pixel value [S]."""
    return torch.cat([net(images[i : i + batch]).flatten(1).amax(1) for i in range(0, len(images), batch)])


def fit_value_map_returns(
    images: np.ndarray,
    actions: np.ndarray,
    areas: np.ndarray,
    seconds: np.ndarray,
    next_images: np.ndarray,
    discount: float = 0.99,
    sweeps: int = 3,
    epochs: int = 30,
    sweep_epochs: int = 10,
    seed: int = 0,
    width: int = 32,
    learning_rate: float = 1e-3,
    batch: int = 128,
    device: str | torch.device = "cpu",
) -> tuple[ValueMap, list[float]]:
    """A :class:`ValueMap` of each pointing's return, by fitted Q-iteration: first ``epochs`` fit log(1 + area) (the
    hold's own area, m^2); then each of ``sweeps`` fits ``sweep_epochs`` more to log(1 + G), G = area +
    ``discount`` ** hold seconds x the net's best value (as area, fixed for the sweep) at the next pointing's image. The
    discount is per second, so a long hold defers what follows it. The net's value is log(1 + return), monotone in
    the return, so :class:`ValueMapPointer` flies it as it flies a rate map. Returns the net and every epoch's loss.
    Deterministic for a seed (on the CPU)."""
    n = len(images)
    if not n == len(actions) == len(areas) == len(seconds) == len(next_images):
        raise ValueError(
            f"fit_value_map_returns: {n} images, {len(actions)} actions, {len(areas)} areas, "
            f"{len(seconds)} hold seconds, {len(next_images)} next images"
        )
    if not 0.0 <= discount < 1.0 or sweeps < 0:
        raise ValueError(f"fit_value_map_returns: discount in [0, 1) and sweeps >= 0, got {discount} and {sweeps}")
    net, optimizer, x, rows, cols, rng = _setup(images, actions, seed, width, learning_rate, device)
    after = torch.from_numpy(np.ascontiguousarray(next_images, dtype=np.float32)).to(device)
    area = torch.from_numpy(np.asarray(areas, dtype=np.float32)).to(device)
    deferred = np.power(discount, np.asarray(seconds, dtype=np.float64)).astype(np.float32)
    deferred = torch.from_numpy(deferred).to(device)
    losses = _regress(net, optimizer, x, rows, cols, torch.log1p(area), epochs, rng, batch)
    for _ in range(sweeps):  # the targets are fixed for the sweep: computed once from the net as it stands
        target = torch.log1p(area + deferred * torch.expm1(best_values(net, after)).clamp(min=0.0))
        losses += _regress(net, optimizer, x, rows, cols, target, sweep_epochs, rng, batch)
    return net.cpu().eval(), losses


def pointing_rows(env, obs) -> np.ndarray | None:
    """The agents [N, K] whose look action counts this decision, from the observation's ``choosing`` flag (None
    where the observation has none)."""
    slices = getattr(env, "observation_slices", {})
    if obs is None or "choosing" not in slices:
        return None
    return np.asarray(obs)[..., slices["choosing"].start] > 0.5


class ValueMapPointer:
    """Points each agent at its value map's best pixel; with probability ``explore`` (seeded) at a uniform draw
    instead, which keeps teammates that see alike from all pointing at one place."""

    def __init__(self, net: ValueMap, explore: float = 0.0, seed: int = 0, device: str | torch.device = "cpu") -> None:
        if not 0.0 <= explore <= 1.0:
            raise ValueError(f"ValueMapPointer: explore is a probability in [0, 1], got {explore}")
        self.device = torch.device(device)
        self.net, self.explore, self.seed = net.to(self.device).eval(), float(explore), int(seed)
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    @torch.inference_mode()
    def best(self, env, rows: np.ndarray | None = None) -> np.ndarray:
        """Every agent's look action [N, K, 2] at its map's best pixel; given ``rows`` [N, K] (bool), only those
        agents' (the others look ahead, (0, 0)): a look action counts only where its agent points, about one
        decision in thirty, and the map's convolutions are most of a flight's time."""
        if env.images is None or env.config.images.field != "sphere":
            raise ValueError("ValueMapPointer reads the panorama: env.images.field=sphere with look_field=sphere")
        images = env.images.cnn_inputs()["camera"]
        n, k, c, h, w = images.shape
        if c != self.net.channels:
            raise ValueError(f"this value map reads {self.net.channels} image planes, the env gives {c}")
        pick = np.arange(n * k) if rows is None else np.flatnonzero(np.asarray(rows).reshape(-1))
        action = np.zeros((n * k, 2))
        if len(pick):
            values = self.net(torch.from_numpy(images.reshape(n * k, c, h, w)[pick]).to(self.device))
            action[pick] = pixel_actions(values.reshape(len(pick), h * w).argmax(-1).cpu().numpy(), h, w)
        return action.reshape(n, k, 2)

    def act(self, env, obs) -> np.ndarray:
        return self.explored(self.best(env, pointing_rows(env, obs)))

    def explored(self, action: np.ndarray) -> np.ndarray:
        """The best-pixel actions [N, K, 2], each replaced by a uniform draw with probability ``explore``."""
        n, k = action.shape[:2]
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
