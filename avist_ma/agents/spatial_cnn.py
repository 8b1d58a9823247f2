"""A pointing actor whose cell logits come from the image itself (``agent.actor.spatial_head``).

With ``agent.actor.cells`` and the panorama (``env.images.field=sphere``, whose pixel (r, c) looks along the look
action's own (u, v) at its centre), each cell of the action box is a block of pixels. Here a small convolutional
head reads the camera image at full resolution and gives each pixel a logit, and each cell's logit is its block's
mean, added to the logit rsl-rl's ``CNNModel`` head gives the cell from the state and the CNN latent. A rule such as
"look at the unseen surface that lies near" is then a few local filters applied everywhere, where the MLP head has
to learn it anew for every cell. The panorama wraps around in azimuth, and so does the head's padding.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F
from rsl_rl.models import CNNModel
from rsl_rl.utils import unpad_trajectories
from tensordict import TensorDict

from avist_ma.agents.cell_distribution import CellDistribution


class SpatialCNNModel(CNNModel):
    """``CNNModel`` with a per-pixel head on ``spatial_group`` whose block means add to the cells' logits."""

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        spatial_channels: int = 16,
        spatial_group: str = "camera",
        **cnn_model_kwargs,
    ) -> None:
        super().__init__(obs, obs_groups, obs_set, output_dim, **cnn_model_kwargs)
        if not isinstance(self.distribution, CellDistribution) or len(self.distribution.cells) != 2:
            raise ValueError("agent.actor.spatial_head needs agent.actor.cells over the two look actions, e.g. [16, 8]")
        channels, height, width = obs[spatial_group].shape[1:]
        across, down = self.distribution.cells  # cells along u (the image's columns) and v (its rows)
        if height % down or width % across:
            raise ValueError(
                f"agent.actor.spatial_head: the {height} x {width} image must split into agent.actor.cells "
                f"{[across, down]} (columns a multiple of {across}, rows of {down})"
            )
        self.spatial_group = spatial_group
        self.block = (height // down, width // across)
        self.spatial = nn.Sequential(
            nn.Conv2d(channels, spatial_channels, 3),
            nn.ELU(),
            nn.Conv2d(spatial_channels, 1, 1),
        )
        with torch.no_grad():  # starts near uniform, as the MLP head's cells do
            self.spatial[-1].weight.mul_(self.distribution.init_scale)
            self.spatial[-1].bias.zero_()

    def spatial_logits(self, image: torch.Tensor) -> torch.Tensor:
        """Each cell's logit from the image [B, C, H, W]: per-pixel logits averaged over each cell's block, in the
        cells' order (u-major)."""
        padded = F.pad(F.pad(image, (1, 1, 0, 0), mode="circular"), (0, 0, 1, 1))  # azimuth wraps, elevation not
        blocks = F.avg_pool2d(self.spatial(padded), self.block)  # [B, 1, down, across]
        return blocks[:, 0].transpose(-1, -2).reshape(image.shape[0], -1)

    def forward(self, obs: TensorDict, masks=None, hidden_state=None, stochastic_output: bool = False) -> torch.Tensor:
        obs = unpad_trajectories(obs, masks) if masks is not None else obs
        logits = self.mlp(self.get_latent(obs)) + self.spatial_logits(obs[self.spatial_group])
        if stochastic_output:
            self.distribution.update(logits)
            return self.distribution.sample()
        return self.distribution.deterministic_output(logits)

    def as_jit(self):
        raise NotImplementedError(
            "exporting a spatial pointing actor (agent.actor.spatial_head) is not supported; "
            "load the checkpoint with avist_ma.agents.ppo.load_policy instead"
        )

    as_onnx = as_jit
