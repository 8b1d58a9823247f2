"""skrl's TD3 as the row learner builds it: the networks, the agent with its replay, its own random stream.

:class:`RowsTD3` is skrl's ``TD3`` plus the two things a resumable row learner reads from inside
it: the policy-delay counter (not in skrl's checkpoint modules) and the observation scaler.
"""

from __future__ import annotations

import contextlib

import gymnasium
import numpy as np
import torch
from skrl.agents.torch.td3 import TD3
from torch import nn

ACTIVATIONS = {"relu": nn.ReLU, "elu": nn.ELU, "tanh": nn.Tanh, "silu": nn.SiLU}


class RowsTD3(TD3):
    """skrl's TD3, with its delayed-update counter and observation scaling reachable from outside."""

    @property
    def update_counter(self) -> int:
        """Critic updates so far: every ``policy_delay``-th also updates the actor and the targets."""
        return self._update_counter

    @update_counter.setter
    def update_counter(self, value: int) -> None:
        self._update_counter = int(value)

    def scale_observations(self, obs: torch.Tensor) -> torch.Tensor:
        """The observations as the actor sees them (the running scaler, or as they are)."""
        return self._observation_preprocessor(obs)


def _mlp(inputs: int, dims: list[int], outputs: int, activation: str) -> nn.Sequential:
    layers, width = [], inputs
    for dim in dims:
        layers += [nn.Linear(width, dim), ACTIVATIONS[activation]()]
        width = dim
    return nn.Sequential(*layers, nn.Linear(width, outputs))


def _models(obs_space, act_space, s: dict, device) -> dict:
    from skrl.models.torch import DeterministicMixin, Model

    class Actor(DeterministicMixin, Model):
        """Observation -> action in [-1, 1] (tanh)."""

        def __init__(self):
            Model.__init__(self, observation_space=obs_space, action_space=act_space, device=device)
            DeterministicMixin.__init__(self)
            self.net = _mlp(self.num_observations, s["hidden_dims"], self.num_actions, s["activation"])

        def compute(self, inputs, role=""):
            return torch.tanh(self.net(inputs["observations"])), {}

    class Critic(DeterministicMixin, Model):
        """(observation, action) -> Q."""

        def __init__(self):
            Model.__init__(self, observation_space=obs_space, action_space=act_space, device=device)
            DeterministicMixin.__init__(self)
            self.net = _mlp(self.num_observations + self.num_actions, s["hidden_dims"], 1, s["activation"])

        def compute(self, inputs, role=""):
            return self.net(torch.cat([inputs["observations"], inputs["taken_actions"]], dim=-1)), {}

    return {
        "policy": Actor(),
        "target_policy": Actor(),
        "critic_1": Critic(),
        "critic_2": Critic(),
        "target_critic_1": Critic(),
        "target_critic_2": Critic(),
    }


def build_agent(obs_size: int, act_size: int, rows: int, s: dict, with_memory: bool = True, device="cpu"):
    """skrl's TD3 with this module's networks and a RandomMemory of ``replay_capacity`` transitions over ``rows``
    streams, all on ``device`` (the networks' initial weights are drawn on the CPU: the same on every device)."""
    device = torch.device(device)
    from skrl.memories.torch import RandomMemory
    from skrl.resources.noises.torch import GaussianNoise
    from skrl.resources.preprocessors.torch import RunningStandardScaler

    obs_space = gymnasium.spaces.Box(-np.inf, np.inf, (obs_size,), np.float32)
    act_space = gymnasium.spaces.Box(-1.0, 1.0, (act_size,), np.float32)
    memory = (
        RandomMemory(memory_size=max(1, s["replay_capacity"] // rows), num_envs=rows, device=device, replacement=True)
        if with_memory
        else None
    )
    cfg = {
        "gradient_steps": 1,
        "batch_size": s["batch_size"],
        "discount_factor": float(s["discount"]),
        "polyak": float(s["polyak"]),
        "learning_rate": (float(s["actor_lr"]), float(s["critic_lr"])),
        "policy_delay": s["policy_delay"],
        "random_timesteps": 0,
        "learning_starts": 0,
        "grad_norm_clip": float(s["grad_norm_clip"]),
        "exploration_noise": GaussianNoise if s["exploration_std"] > 0 else None,
        "exploration_noise_kwargs": {"mean": 0.0, "std": float(s["exploration_std"]), "device": device},
        "smooth_regularization_noise": GaussianNoise if s["smoothing_std"] > 0 else None,
        "smooth_regularization_noise_kwargs": {"mean": 0.0, "std": float(s["smoothing_std"]), "device": device},
        "smooth_regularization_clip": float(s["smoothing_clip"]),
        "observation_preprocessor": RunningStandardScaler if s["obs_normalization"] else None,
        "observation_preprocessor_kwargs": {"size": obs_space, "device": device},
        "experiment": {"write_interval": 0, "checkpoint_interval": 0},  # logs and checkpoints are this module's
    }
    with _quiet_skrl():
        agent = RowsTD3(
            models=_models(obs_space, act_space, s, device),
            memory=memory,
            observation_space=obs_space,
            action_space=act_space,
            device=device,
            cfg=cfg,
        )
        agent.init()
    return agent


@contextlib.contextmanager
def _quiet_skrl():
    """skrl warns that no state space is given (the critics see observations alone, by design)."""
    import logging

    log = logging.getLogger("skrl")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(level)


class OwnRandom:
    """A torch CPU generator state of one learner, swapped into torch's default generator around each use."""

    def __init__(self, seed: int) -> None:
        saved = torch.get_rng_state()
        torch.manual_seed(seed)
        self.state = torch.get_rng_state()
        torch.set_rng_state(saved)

    @contextlib.contextmanager
    def active(self):
        saved = torch.get_rng_state()
        torch.set_rng_state(self.state)
        try:
            yield
        finally:
            self.state = torch.get_rng_state()
            torch.set_rng_state(saved)


class Actor(nn.Module):
    """The trained actor alone: observation scaler (if any), MLP, tanh. What eval runs and export writes."""

    def __init__(self, agent) -> None:
        super().__init__()
        self.scaler = agent.checkpoint_modules.get("observation_preprocessor", nn.Identity())
        self.net = agent.policy.net

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(self.scaler(obs)))
