"""rsl-rl ``VecEnv`` over the batched core: envs x agents flattened into rows, one shared policy."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from avist_ma.envs.config import EnvConfig
from avist_ma.envs.factory import build_core
from avist_ma.envs.rewards import component_means


class AvistRslRlEnv(VecEnv):
    """Rows are (env, agent) pairs: row = env * n_agents + agent. Collided agents respawn."""

    def __init__(
        self,
        config: EnvConfig = EnvConfig(),
        n_envs: int = 64,
        seed: int | None = 0,
        device: str = "cpu",
        cache_dir=None,
        reward_scale: float = 1.0,
    ) -> None:
        if not (np.isfinite(reward_scale) and reward_scale > 0):
            raise ValueError(f"reward_scale must be a positive number, got {reward_scale}")
        self.reward_scale = float(reward_scale)  # the learner's view only; logged reward terms stay unscaled
        if config.collision == "freeze":
            config = replace(config, collision="respawn")  # rows are fixed: a frozen row would waste the policy's batch
        self.core = build_core(replace(config, auto_reset=True), n_envs=n_envs, seed=seed, cache_dir=cache_dir)
        self.cfg = config
        self.device = device
        self.num_envs = n_envs * config.n_agents
        self.num_actions = self.core.action_size
        self.max_episode_length = self.core.max_steps
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long, device=device)
        self._obs = self.core.observe()

    def stagger_episodes(self, seed: int = 0) -> None:
        """Spread the envs' resets over an episode (rsl-rl's ``init_at_random_ep_len``, done in the core)."""
        self.core.stagger_episodes(np.random.default_rng(seed))

    def _tensors(self, obs: np.ndarray) -> TensorDict:
        k = self.core.n_agents
        policy = torch.as_tensor(obs.reshape(self.num_envs, -1), device=self.device)
        state = torch.as_tensor(np.repeat(self.core.state(obs), k, axis=0), device=self.device)
        groups = {"policy": policy, "critic": torch.cat([policy, state], dim=1)}
        if self.core.images is not None:  # the actor's CNN groups: camera [rows, C, H, W], rgb [rows, 3, H', W']
            for name, image in self.core.images.cnn_inputs().items():
                groups[name] = torch.as_tensor(image.reshape(self.num_envs, *image.shape[2:]), device=self.device)
        return TensorDict(groups, batch_size=[self.num_envs], device=self.device)

    def get_observations(self) -> TensorDict:
        return self._tensors(self._obs)

    def step(self, actions: torch.Tensor):
        n, k = self.core.n_envs, self.core.n_agents
        a = actions.detach().to("cpu", torch.float64).numpy().reshape(n, k, self.num_actions)
        res = self.core.step(a)
        self._obs = res.observation
        self.episode_length_buf += 1
        reset_rows = np.repeat(res.info["reset_envs"], k)
        done = res.terminated.reshape(-1) | res.truncated.reshape(-1) | reset_rows
        self.episode_length_buf[torch.as_tensor(done, device=self.device)] = 0
        log = {f"/reward/{name}": m for name, m in component_means(res.info["reward_terms"]).items()}
        log["/collisions"] = float(res.terminated.mean())
        log["/goal_distance"] = float(res.info["goal_distance"].mean())
        if "coverage" in res.info:
            log["/coverage"] = float(res.info["coverage_reachable"].mean())
        extras = {"time_outs": torch.as_tensor(res.truncated.reshape(-1), device=self.device), "log": log}
        rewards = torch.as_tensor(res.reward.reshape(-1) * self.reward_scale, device=self.device)
        return self._tensors(self._obs), rewards, torch.as_tensor(done, device=self.device), extras

    def close(self) -> None:
        self.core.close()
