"""Fixed-row environments for the off-policy learners (Dreamer): a fixed batch of rows, each one agent's stream,
auto-reset.

``step(actions [R, A] in [-1, 1])`` returns a :class:`RowStep`: ``obs`` (the next observation, the
first of a new episode where a row ended), ``final_obs`` (what the row saw before any reset: the
last frame of an ended episode), ``reward`` [R], ``last`` [R] (the row's episode ended this step)
and ``terminal`` [R] (ended without a future: a collision, or a gymnasium termination).

- :class:`AvistRows`: the batched core, rows = envs x agents (row = env * K + agent). A
  collided agent ends its stream (terminal) and respawns (or its env resets, per config).
- :class:`GymRows`: n copies of a gymnasium env with a Box action space (e.g. Pendulum-v1),
  actions mapped from [-1, 1] onto the space's bounds.
- :class:`RepeatedRows`: any of these with each action held for ``repeat`` control steps
  (Dreamer's action repeat), rewards summed.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from avist_ma.envs.rewards import component_means


@dataclass
class RowStep:
    obs: np.ndarray
    final_obs: np.ndarray
    reward: np.ndarray
    last: np.ndarray
    terminal: np.ndarray
    log: dict = field(default_factory=dict)
    """Per-step means for the logs (reward components, coverage, goal distance)."""
    start_reward: np.ndarray | None = None
    """[R], with action repeat only: the reward a row's new episode earned within the step in
    which its last one ended (it belongs to no stored transition, but to the new episode's return)."""


class AvistRows:
    def __init__(self, config, n_envs: int = 16, seed: int = 0, reward_scale: float = 1.0) -> None:
        from avist_ma.envs.factory import build_core

        if not (np.isfinite(reward_scale) and reward_scale > 0):
            raise ValueError(f"reward_scale must be a positive number, got {reward_scale}")
        if config.collision == "freeze":
            config = replace(config, collision="respawn")  # fixed rows: a frozen row would waste the batch
        self.cfg = config
        self.core = build_core(replace(config, auto_reset=True), n_envs=n_envs, seed=seed)
        self.core.stagger_episodes(np.random.default_rng(seed))
        self.n_envs, self.n_agents = n_envs, config.n_agents
        self.rows = n_envs * config.n_agents
        self.obs_size, self.act_size = self.core.observation_size, self.core.action_size
        self.reward_scale = float(reward_scale)

    def reset(self) -> np.ndarray:
        return self.core.observe().reshape(self.rows, -1)

    @property
    def image_shapes(self) -> dict[str, tuple[int, int, int]]:
        """Each camera image group as a CNN reads it, (C, H, W) ({} with ``env.images`` off)."""
        return {name: tuple(v.shape[1:]) for name, v in self.images().items()}

    def images(self) -> dict[str, np.ndarray]:
        """The latest camera images of every row, {group: [R, C, H, W] float32 in [0, 1]} ({} with ``env.images``
        off): after a step, of the observation ``obs`` (a new episode's first where a row ended)."""
        if self.core.images is None:
            return {}
        return {name: v.reshape(self.rows, *v.shape[2:]) for name, v in self.core.images.cnn_inputs().items()}

    def set_curriculum(self, scale: float) -> None:
        """The task's difficulty in [0, 1]: :meth:`~avist_ma.envs.core.BatchedEnv.set_curriculum`."""
        if scale != self.core.curriculum:
            self.core.set_curriculum(scale)

    def step(self, actions: np.ndarray) -> RowStep:
        n, k = self.n_envs, self.n_agents
        res = self.core.step(np.asarray(actions, np.float64).reshape(n, k, self.act_size))
        env_ended = res.info["reset_envs"]
        if self.cfg.collision == "reset_env":
            env_ended = env_ended | res.terminated.any(axis=1)
        last = res.terminated | res.truncated | env_ended[:, None]
        log = {f"reward/{name}": m for name, m in component_means(res.info["reward_terms"]).items()}
        log["collisions"] = float(res.terminated.mean())
        log["goal_distance"] = float(res.info["goal_distance"].mean())
        if "coverage_reachable" in res.info:
            log["coverage"] = float(res.info["coverage_reachable"].mean())
        return RowStep(
            obs=res.observation.reshape(self.rows, -1),
            final_obs=res.info["final_observation"].reshape(self.rows, -1),
            reward=(res.reward * self.reward_scale).reshape(-1).astype(np.float32),
            last=last.reshape(-1),
            terminal=res.terminated.reshape(-1),
            log=log,
        )

    def close(self) -> None:
        self.core.close()


class GymRows:
    image_shapes: dict = {}
    """No camera images."""

    def __init__(self, env_id: str, n_envs: int = 1, seed: int = 0, **kwargs) -> None:
        import gymnasium as gym

        self.envs = [gym.make(env_id, **kwargs) for _ in range(n_envs)]
        space = self.envs[0].action_space
        if not isinstance(space, gym.spaces.Box):
            raise ValueError(f"{env_id}: GymRows needs a Box action space, got {space}")
        self.low, self.high = space.low.astype(np.float64), space.high.astype(np.float64)
        self.rows = n_envs
        self.obs_size = int(np.prod(self.envs[0].observation_space.shape))
        self.act_size = int(np.prod(space.shape))
        self.seed = seed
        self.reward_scale = 1.0

    def reset(self) -> np.ndarray:
        return np.stack([env.reset(seed=self.seed + i)[0].reshape(-1) for i, env in enumerate(self.envs)]).astype(
            np.float32
        )

    def step(self, actions: np.ndarray) -> RowStep:
        actions = np.asarray(actions, np.float64).reshape(self.rows, self.act_size)
        scaled = self.low + (np.clip(actions, -1.0, 1.0) + 1.0) * 0.5 * (self.high - self.low)
        obs, final, reward, last, terminal = [], [], [], [], []
        for env, a in zip(self.envs, scaled):
            o, r, term, trunc, _ = env.step(a.astype(env.action_space.dtype))
            final.append(np.asarray(o, np.float32).reshape(-1))
            reward.append(r)
            last.append(term or trunc)
            terminal.append(term)
            obs.append(np.asarray(env.reset()[0], np.float32).reshape(-1) if term or trunc else final[-1])
        return RowStep(
            np.stack(obs), np.stack(final), np.asarray(reward, np.float32), np.asarray(last), np.asarray(terminal)
        )

    def images(self) -> dict:
        return {}

    def close(self) -> None:
        for env in self.envs:
            env.close()


class RepeatedRows:
    """Rows whose every action is held for ``repeat`` control steps of ``env`` (Dreamer's action repeat).

    The reward of one step is the sum over its control steps. A row whose episode ends within a
    step reports that episode's end (``final_obs``, ``last``, ``terminal``, its reward so far) and
    goes on flying the same action in its new episode until the step is done; what that new
    episode earned meanwhile is ``start_reward``, and ``obs`` is where it then is (marked first).
    Episodes must outlast a step: a second end within the same step is not reported.
    """

    def __init__(self, env, repeat: int) -> None:
        if not (isinstance(repeat, int) and repeat >= 1):
            raise ValueError(f"action repeat must be an integer >= 1, got {repeat!r}")
        self.env, self.repeat = env, repeat
        self.rows, self.obs_size, self.act_size, self.reward_scale = (
            env.rows,
            env.obs_size,
            env.act_size,
            env.reward_scale,
        )

    def __getattr__(self, name):  # set_curriculum, core, ...: the wrapped env's
        if name == "env":  # not yet set (unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.env, name)

    def reset(self) -> np.ndarray:
        return self.env.reset()

    @property
    def image_shapes(self) -> dict:
        return self.env.image_shapes

    def images(self) -> dict[str, np.ndarray]:
        return self.env.images()

    def step(self, actions: np.ndarray) -> RowStep:
        reward, start_reward = np.zeros(self.rows, np.float32), np.zeros(self.rows, np.float32)
        last, terminal = np.zeros(self.rows, bool), np.zeros(self.rows, bool)
        final_obs, logs = None, []
        for _ in range(self.repeat):
            out = self.env.step(actions)
            logs.append(out.log)
            # rows still in the episode they began this step with earn for it; the others for their next one
            reward += np.where(last, 0.0, out.reward).astype(np.float32)
            start_reward += np.where(last, out.reward, 0.0).astype(np.float32)
            ended = out.last & ~last
            final_obs = (
                out.final_obs.copy() if final_obs is None else np.where(ended[:, None], out.final_obs, final_obs)
            )
            terminal |= out.terminal & ended
            last |= out.last
        log = {k: float(np.mean([d[k] for d in logs])) for k in logs[0]}
        final_obs = np.where(last[:, None], final_obs, out.obs)  # a row that went on: what it sees now
        return RowStep(
            obs=out.obs,
            final_obs=final_obs,
            reward=reward,
            last=last,
            terminal=terminal,
            log=log,
            start_reward=start_reward,
        )

    def close(self) -> None:
        self.env.close()
