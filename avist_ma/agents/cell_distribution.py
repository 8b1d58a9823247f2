"""A pointing distribution for rsl-rl's PPO: a categorical over a grid of cells of the action box [-1, 1]^A, uniform
within each cell.

An inspector that points (``env.inspector.action=look``) chooses among places to look, and several places can be
as good: a Gaussian has one mode, so its mean lands between them and its learned spread shrinks around one. Here
the actor's head gives one logit per cell (for the look action over the sphere, ``cells: [16, 8]`` makes cells of
22.5 x 22.5 deg in azimuth and elevation), so a policy can hold several places at once, and one that starts from
small logits points uniformly, as random pointing does. The density is exact (the cell's probability over its
volume), so PPO's ratios and the entropy bonus are those of the distribution sampled. The deterministic action is
the centre of the most probable cell. Select it with ``agent.actor.distribution_cfg.class_name`` set to
``avist_ma.agents.cell_distribution:CellDistribution``.
"""

from __future__ import annotations

import math

import torch
import torch.nn as nn
from rsl_rl.modules.distribution import Distribution


class CellDistribution(Distribution):
    """Categorical over ``cells`` (one count per action dimension) of [-1, 1]^A, uniform within a cell."""

    def __init__(self, output_dim: int, cells: list[int] | tuple[int, ...] = (16, 8), init_scale: float = 0.01):
        super().__init__(output_dim)
        cells = tuple(cells)
        if len(cells) != output_dim or any(isinstance(c, bool) or int(c) != c or c < 1 for c in cells):
            raise ValueError(
                f"agent.actor.cells must give one integer >= 1 per action dimension ({output_dim} here), "
                f"got {list(cells)!r}"
            )
        if not (math.isfinite(init_scale) and init_scale >= 0):
            raise ValueError(f"agent.actor.distribution_cfg.init_scale must be >= 0, got {init_scale!r}")
        self.cells = tuple(int(c) for c in cells)
        self.init_scale = float(init_scale)
        self.log_cell_volume = float(sum(math.log(2.0 / c) for c in self.cells))
        strides = [math.prod(self.cells[d + 1 :]) for d in range(output_dim)]  # row-major: the last dimension fastest
        self.register_buffer("strides", torch.tensor(strides, dtype=torch.long), persistent=False)
        self.register_buffer("counts", torch.tensor(self.cells, dtype=torch.long), persistent=False)
        self.register_buffer("centres", cell_centres(self.cells), persistent=False)  # [C, A]
        self.log_probs: torch.Tensor | None = None
        """Each cell's log-probability [B, C], as of the last :meth:`update`."""
        self.generator: torch.Generator | None = None
        """Where set, :meth:`sample` draws from it (seeded evaluation), else from torch's global generator."""

    def update(self, mlp_output: torch.Tensor) -> None:
        self.log_probs = torch.log_softmax(mlp_output, dim=-1)

    def sample(self) -> torch.Tensor:
        probs = self.log_probs.exp()
        cell = torch.multinomial(probs.reshape(-1, probs.shape[-1]), 1, generator=self.generator)
        cell = cell.reshape(probs.shape[:-1])
        within = torch.rand(cell.shape + (self.output_dim,), generator=self.generator, device=probs.device)
        half = 1.0 / self.counts.to(probs.dtype)  # half a cell's width: cells span 2 / count
        return self.centres[cell] + (2.0 * within - 1.0) * half

    def deterministic_output(self, mlp_output: torch.Tensor) -> torch.Tensor:
        return self.centres[mlp_output.argmax(dim=-1)]

    def as_deterministic_output_module(self) -> nn.Module:
        return _CentreOfBest(self.centres)

    @property
    def input_dim(self) -> int:
        return math.prod(self.cells)

    @property
    def mean(self) -> torch.Tensor:
        return self.log_probs.exp() @ self.centres

    @property
    def std(self) -> torch.Tensor:
        """The spread of the action along each dimension: the cells' spread plus the uniform within a cell."""
        probs = self.log_probs.exp()
        second = probs @ self.centres.square() + (1.0 / self.counts.to(probs.dtype)).square() / 3.0
        return (second - self.mean.square()).clamp_min(0.0).sqrt()

    @property
    def entropy(self) -> torch.Tensor:
        """Differential entropy: the categorical's plus the log of a cell's volume."""
        return -(self.log_probs.exp() * self.log_probs).sum(dim=-1) + self.log_cell_volume

    @property
    def params(self) -> tuple[torch.Tensor, ...]:
        return (self.log_probs,)

    def cell_of(self, outputs: torch.Tensor) -> torch.Tensor:
        """The flat index of the cell each action [..., A] lies in (an action on the box's edge: its edge cell)."""
        index = torch.floor((outputs + 1.0) * 0.5 * self.counts).long()
        index = torch.minimum(index.clamp_min(0), self.counts - 1)
        return (index * self.strides).sum(dim=-1)

    def log_prob(self, outputs: torch.Tensor) -> torch.Tensor:
        cell = self.cell_of(outputs)
        return self.log_probs.gather(-1, cell.unsqueeze(-1)).squeeze(-1) - self.log_cell_volume

    def kl_divergence(self, old_params: tuple[torch.Tensor, ...], new_params: tuple[torch.Tensor, ...]) -> torch.Tensor:
        (old,), (new,) = old_params, new_params
        return (old.exp() * (old - new)).sum(dim=-1)

    def init_mlp_weights(self, mlp: nn.Module) -> None:
        """The head's last layer starts small (``init_scale`` of its default weights, zero bias): a near-uniform
        draw over the cells."""
        last = [m for m in mlp.modules() if isinstance(m, nn.Linear)][-1]
        with torch.no_grad():
            last.weight.mul_(self.init_scale)
            last.bias.zero_()


def cell_centres(cells: tuple[int, ...]) -> torch.Tensor:
    """The centre of every cell [C, A] in row-major order over [-1, 1]^A (the last dimension fastest)."""
    axes = [(torch.arange(c, dtype=torch.float32) + 0.5) * (2.0 / c) - 1.0 for c in cells]
    return torch.stack(torch.meshgrid(*axes, indexing="ij"), dim=-1).reshape(-1, len(cells))


class _CentreOfBest(nn.Module):
    """The exported deterministic action: the centre of the cell with the largest logit."""

    def __init__(self, centres: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("centres", centres.clone())

    def forward(self, mlp_output: torch.Tensor) -> torch.Tensor:
        return self.centres[mlp_output.argmax(dim=-1)]
