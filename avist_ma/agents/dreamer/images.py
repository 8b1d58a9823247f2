"""DreamerV3's image encoder and decoder, for observations with camera images (``env.images``).

Each image group (``camera``: the ray channels, ``rgb``: colour) is [C, H, W] in [0, 1] with H = W a power of two of
at least 8. The encoder halves it with stride-2 convolutions (kernel 4) down to 4 x 4, doubling the channels from
``cnn_depth``, each followed by a normalization over the channels and SiLU, then flattens: its token joins the vector
encoder's. The decoder mirrors it from the model's features with transposed convolutions and predicts the pixels;
its loss is the squared error summed over every pixel and channel, as DreamerV3's image loss. Pixels are centred
(minus 0.5) on the way in and out. The replay keeps images as uint8 (a 256th of the range: the depth channel to
1/256 of the camera's range), a quarter of float32's memory.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn


def _check(name: str, shape: tuple[int, int, int]) -> int:
    c, h, w = shape
    if h != w or h < 8 or h & (h - 1):
        raise ValueError(f"dreamer: image group {name!r} is {h} x {w}; its encoder needs a square power of two >= 8")
    return int(np.log2(h)) - 2  # stride-2 layers down to 4 x 4


class ChannelNorm(nn.Module):
    """RMS normalization over the channels of [B, C, H, W] (DreamerV3 normalizes its conv layers per position)."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.norm = nn.RMSNorm(channels, eps=1e-4)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.norm(x.movedim(1, -1)).movedim(-1, 1)


class ConvEncoder(nn.Module):
    """Images [..., C, H, W] in [0, 1] -> tokens [..., out_size]."""

    def __init__(self, name: str, shape: tuple[int, int, int], depth: int) -> None:
        super().__init__()
        layers, channels = [], shape[0]
        for i in range(_check(name, shape)):
            out = depth * 2**i
            layers += [nn.Conv2d(channels, out, 4, 2, 1), ChannelNorm(out), nn.SiLU()]
            channels = out
        self.net = nn.Sequential(*layers)
        self.out_size = channels * 16

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        lead = images.shape[:-3]
        x = self.net(images.reshape(-1, *images.shape[-3:]) - 0.5)
        return x.reshape(*lead, -1)


class ConvDecoder(nn.Module):
    """Features [..., F] -> predicted images [..., C, H, W]."""

    def __init__(self, name: str, feat_size: int, shape: tuple[int, int, int], depth: int) -> None:
        super().__init__()
        n = _check(name, shape)
        self.top = depth * 2 ** (n - 1)
        self.linear = nn.Linear(feat_size, self.top * 16)
        layers, channels = [], self.top
        for i in reversed(range(n)):
            last = i == 0
            out = shape[0] if last else depth * 2 ** (i - 1)
            layers.append(nn.ConvTranspose2d(channels, out, 4, 2, 1))
            if not last:
                layers += [ChannelNorm(out), nn.SiLU()]
            channels = out
        self.net = nn.Sequential(*layers)
        self.shape = tuple(shape)

    def forward(self, feat: torch.Tensor) -> torch.Tensor:
        lead = feat.shape[:-1]
        x = self.linear(feat.reshape(-1, feat.shape[-1])).reshape(-1, self.top, 4, 4)
        return self.net(x).reshape(*lead, *self.shape) + 0.5


def to_uint8(images: np.ndarray) -> np.ndarray:
    """Images in [0, 1] as the replay keeps them."""
    return np.clip(np.rint(np.asarray(images) * 255.0), 0, 255).astype(np.uint8)


def from_uint8(images: torch.Tensor) -> torch.Tensor:
    """Replayed uint8 images back in [0, 1] (float32)."""
    return images.float() / 255.0
