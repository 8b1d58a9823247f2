"""DreamerV3 building blocks: symlog, two-hot, RMSNorm-SiLU MLPs, block-diagonal linear layers, distributions.

Follows the 2024+ revision of the method (Hafner et al., "Mastering diverse control tasks through world models",
Nature 2025, and its public code, github.com/danijar/dreamerv3): RMSNorm and SiLU
in every hidden layer, truncated-normal fan-in initialization whose output layers can be scaled
(``outscale``; 0 gives the zero-initialized reward and value heads), 255 symexp-spaced two-hot bins.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F


def symlog(x: torch.Tensor) -> torch.Tensor:
    """sign(x) log(1 + |x|): squashes large magnitudes, identity-like near zero."""
    return torch.sign(x) * torch.log1p(x.abs())


def symexp(x: torch.Tensor) -> torch.Tensor:
    """The inverse of :func:`symlog`."""
    return torch.sign(x) * torch.expm1(x.abs())


def init_linear(layer: nn.Linear, scale: float = 1.0) -> nn.Linear:
    """Truncated normal (2 std) with variance ``scale / fan_in``; zero bias. ``scale=0`` zeroes the layer."""
    fan_in = layer.weight.shape[1]
    with torch.no_grad():
        if scale == 0.0:
            layer.weight.zero_()
        else:
            std = math.sqrt(scale / fan_in) / 0.87962566103423978  # std of a unit normal truncated at +-2
            nn.init.trunc_normal_(layer.weight, 0.0, std, -2.0 * std, 2.0 * std)
        if layer.bias is not None:
            layer.bias.zero_()
    return layer


class NormAct(nn.Sequential):
    """Linear, RMSNorm, SiLU: every hidden layer of the method."""

    def __init__(self, n_in: int, n_out: int) -> None:
        super().__init__(init_linear(nn.Linear(n_in, n_out)), nn.RMSNorm(n_out, eps=1e-4), nn.SiLU())


class MLP(nn.Module):
    """``layers`` hidden NormAct layers of ``units``, then a linear output layer scaled by ``outscale``."""

    def __init__(self, n_in: int, n_out: int | None, layers: int, units: int, outscale: float = 1.0) -> None:
        super().__init__()
        hidden = [NormAct(n_in if i == 0 else units, units) for i in range(layers)]
        self.hidden = nn.Sequential(*hidden)
        width = units if layers else n_in
        self.out = init_linear(nn.Linear(width, n_out), outscale) if n_out is not None else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.hidden(x)
        return self.out(x) if self.out is not None else x


class BlockLinear(nn.Module):
    """A linear layer with a block-diagonal weight of ``blocks`` blocks (the block GRU's layers)."""

    def __init__(self, n_in: int, n_out: int, blocks: int) -> None:
        super().__init__()
        if n_in % blocks or n_out % blocks:
            raise ValueError(f"BlockLinear: sizes {n_in} -> {n_out} must divide into {blocks} blocks")
        self.blocks = blocks
        fan_in = n_in // blocks
        std = math.sqrt(1.0 / fan_in) / 0.87962566103423978
        weight = torch.empty(blocks, fan_in, n_out // blocks)
        nn.init.trunc_normal_(weight, 0.0, std, -2.0 * std, 2.0 * std)
        self.weight = nn.Parameter(weight)
        self.bias = nn.Parameter(torch.zeros(n_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x.reshape(*x.shape[:-1], self.blocks, -1)
        y = torch.einsum("...gi,gio->...go", x, self.weight)
        return y.reshape(*y.shape[:-2], -1) + self.bias


# ----------------------------------------------------------------------------- two-hot
class TwoHot(nn.Module):
    """Two-hot encoding over ``bins`` symexp-spaced, symmetric bins (0 in the middle, +-symexp(20) at the ends).

    A value between two bins puts weight on both in proportion to closeness; its expectation
    decodes back to the value. The loss is the cross-entropy of predicted logits to that target.
    """

    def __init__(self, bins: int = 255, limit: float = 20.0) -> None:
        super().__init__()
        if bins < 3 or bins % 2 == 0:
            raise ValueError(f"two-hot needs an odd number of bins >= 3, got {bins}")
        half = symexp(torch.linspace(-limit, 0.0, (bins - 1) // 2 + 1, dtype=torch.float64))
        values = torch.cat([half, -half[:-1].flip(0)])
        self.register_buffer("bins", values.float(), persistent=False)

    def _neighbours(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """The bins either side of each value and their weights: (below, above, w_below, w_above).

        ``below`` is the last bin <= x, ``above`` the next one (both clamped to the ends, where all
        weight goes to the end bin); a value on a bin gets all its weight there.
        """
        n = len(self.bins)
        right = torch.searchsorted(self.bins, x.contiguous(), right=True)
        below, above = (right - 1).clamp(0, n - 1), right.clamp(0, n - 1)
        equal = (below == above) & ~torch.isnan(x)  # a NaN stays NaN in the weights (and the loss), never one-hot
        to_below = torch.where(equal, 1.0, (self.bins[below] - x).abs())
        to_above = torch.where(equal, 1.0, (self.bins[above] - x).abs())
        total = to_below + to_above
        return below, above, to_above / total, to_below / total

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """Target weights [..., bins] of values ``x`` [...]."""
        below, above, w_below, w_above = self._neighbours(x)
        n = len(self.bins)
        return F.one_hot(below, n) * w_below[..., None] + F.one_hot(above, n) * w_above[..., None]

    def decode(self, probs: torch.Tensor) -> torch.Tensor:
        """Expected value of bin weights [..., bins]; summed symmetrically so uniform weights give exactly 0."""
        m = (len(self.bins) - 1) // 2
        b = self.bins
        outer = (probs[..., :m] * b[:m]).flip(-1) + probs[..., m + 1 :] * b[m + 1 :]
        return probs[..., m] * b[m] + outer.sum(-1)

    def pred(self, logits: torch.Tensor) -> torch.Tensor:
        return self.decode(torch.softmax(logits, -1))

    def loss(self, logits: torch.Tensor, target: torch.Tensor, logp: torch.Tensor | None = None) -> torch.Tensor:
        """Cross-entropy of logits [..., bins] against the two-hot of ``target`` [...] (no gradient into target).

        Reads the two target bins of each value (the dense two-hot is zero elsewhere); ``logp``, the
        log-softmax of ``logits``, may be passed in when several targets share the logits.
        """
        logp = torch.log_softmax(logits, -1) if logp is None else logp
        below, above, w_below, w_above = self._neighbours(target.detach())
        at = lambda index: logp.gather(-1, index[..., None])[..., 0]
        return -(w_below * at(below) + w_above * at(above))


# ----------------------------------------------------------------------------- distributions
def unimix_logits(logits: torch.Tensor, unimix: float) -> torch.Tensor:
    """Log of (1 - unimix) softmax(logits) + unimix / classes: no class ever has probability 0."""
    if unimix <= 0:
        return torch.log_softmax(logits, -1)
    probs = torch.softmax(logits, -1)
    probs = (1.0 - unimix) * probs + unimix / logits.shape[-1]
    return torch.log(probs)


def sample_onehot(logp: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
    """One-hot sample of categorical log-probabilities [..., classes], straight-through gradients.

    Inverse-CDF sampling (one uniform per latent): several times faster on CPU than
    ``torch.multinomial`` for the method's few classes.
    """
    probs = logp.exp()
    u = torch.rand((*probs.shape[:-1], 1), generator=generator, dtype=probs.dtype, device=probs.device)
    cdf = probs.detach().cumsum(-1)
    index = (cdf < u * cdf[..., -1:]).sum(-1).clamp(max=probs.shape[-1] - 1)
    sample = F.one_hot(index, probs.shape[-1]).to(probs.dtype)
    return sample + probs - probs.detach() if probs.requires_grad else sample


def categorical_kl(lhs: torch.Tensor, rhs: torch.Tensor) -> torch.Tensor:
    """KL(lhs || rhs) of categorical log-probabilities [..., latents, classes], summed over latents."""
    return (lhs.exp() * (lhs - rhs)).sum(-1).sum(-1)


class BoundedNormal:
    """The actor's distribution: Normal(tanh(mean), std) with std in [minstd, maxstd] (DreamerV3's bounded_normal)."""

    def __init__(self, out: torch.Tensor, minstd: float = 0.1, maxstd: float = 1.0) -> None:
        mean, std = out.chunk(2, -1)
        self.mean = torch.tanh(mean)
        self.std = (maxstd - minstd) * torch.sigmoid(std + 2.0) + minstd

    def sample(self, generator: torch.Generator | None) -> torch.Tensor:
        return self.rsample(generator).detach()

    def rsample(self, generator: torch.Generator | None) -> torch.Tensor:
        """A sample that carries gradients into the mean and std (reparameterized)."""
        noise = torch.randn(self.mean.shape, generator=generator, dtype=self.mean.dtype, device=self.mean.device)
        return self.mean + self.std * noise

    def log_prob(self, x: torch.Tensor) -> torch.Tensor:
        return (-((x - self.mean) ** 2) / (2 * self.std**2) - torch.log(self.std) - 0.5 * math.log(2 * math.pi)).sum(-1)

    def entropy(self) -> torch.Tensor:
        return (0.5 + 0.5 * math.log(2 * math.pi) + torch.log(self.std)).sum(-1)
