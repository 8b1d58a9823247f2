"""An image actor with memory for rsl-rl's PPO: rsl-rl's ``CNNModel`` (a CNN per image group beside the
normalized state vector) with rsl-rl's own ``RNN`` (GRU or LSTM) between that latent and the MLP head.

rsl-rl-lib ships ``CNNModel`` and ``RNNModel`` but no model with both; this one is the two composed, and rsl-rl's
recurrent PPO (truncated BPTT over each rollout, hidden states kept in its storage) trains it unchanged. An
inspector that reads only its current view cannot know where its team has not looked; a recurrent core can carry
that from one decision to the next. Select it with ``agent.actor.rnn_type=gru`` (or ``lstm``) where
``env.images`` is on.
"""

from __future__ import annotations

import torch
from rsl_rl.models import CNNModel
from rsl_rl.modules import RNN, HiddenState
from tensordict import TensorDict


class RecurrentCNNModel(CNNModel):
    """``CNNModel``'s latent (state vector and CNN features) through a GRU or LSTM, then the MLP head."""

    is_recurrent: bool = True

    def __init__(
        self,
        obs: TensorDict,
        obs_groups: dict[str, list[str]],
        obs_set: str,
        output_dim: int,
        rnn_type: str = "gru",
        rnn_hidden_dim: int = 128,
        rnn_num_layers: int = 1,
        **cnn_model_kwargs,
    ) -> None:
        self.rnn_hidden_dim = int(rnn_hidden_dim)  # the MLP head's input, read while CNNModel builds it
        super().__init__(obs, obs_groups, obs_set, output_dim, **cnn_model_kwargs)
        self.rnn = RNN(self.obs_dim + self.cnn_latent_dim, self.rnn_hidden_dim, rnn_num_layers, rnn_type)

    def get_latent(
        self, obs: TensorDict, masks: torch.Tensor | None = None, hidden_state: HiddenState = None
    ) -> torch.Tensor:
        if masks is None:  # a rollout step: [B, ...], the RNN carries its own hidden state
            return self.rnn(super().get_latent(obs)).squeeze(0)
        # a PPO update: padded trajectories [T, B, ...]; the CNNs take one flat batch of images
        time, batch = masks.shape[:2]
        flat = obs.reshape(time * batch)
        latent = super().get_latent(flat).reshape(time, batch, -1)
        return self.rnn(latent, masks, hidden_state)

    def reset(self, dones: torch.Tensor | None = None, hidden_state: HiddenState = None) -> None:
        self.rnn.reset(dones, hidden_state)

    def get_hidden_state(self) -> HiddenState:
        return self.rnn.hidden_state

    def detach_hidden_state(self, dones: torch.Tensor | None = None) -> None:
        self.rnn.detach_hidden_state(dones)

    def as_jit(self):
        raise NotImplementedError(
            "exporting a recurrent image actor (agent.actor.rnn_type with env.images) is not supported; "
            "load the checkpoint with avist_ma.agents.ppo.load_policy instead"
        )

    as_onnx = as_jit

    def _get_latent_dim(self) -> int:
        return self.rnn_hidden_dim
