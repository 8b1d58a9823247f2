"""One-agent gymnasium ``Env`` over the batched core; ids registered on import."""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from avist_ma.envs.adapters.spaces import agent_observation, observation_space
from avist_ma.envs.config import EnvConfig
from avist_ma.envs.factory import build_core


class AvistGymEnv(gym.Env):
    """A single CubeSat on the track or inspect task."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self, config: EnvConfig = EnvConfig(n_agents=1), render_mode: str | None = None, cache_dir=None, **overrides
    ) -> None:
        config = replace(config, n_agents=1, auto_reset=False, **overrides)
        self.core = build_core(config, n_envs=1, seed=None, cache_dir=cache_dir)
        self.observation_space = observation_space(self.core)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.core.action_size,), dtype=np.float32)
        self.render_mode = render_mode
        self._pz = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.core.reseed(seed)
        return agent_observation(self.core, self.core.reset()[0], 0), {}

    def step(self, action):
        arr = np.asarray(action)
        size = self.core.action_size
        if arr.shape != (size,):
            raise ValueError(f"action must have shape ({size},), got {arr.shape}")
        res = self.core.step(arr.reshape(1, 1, size))  # the core checks dtype and finiteness
        info = {"reward_terms": {k: float(v[0, 0]) for k, v in res.info["reward_terms"].items()}}
        if self.core.config.fuel.limited:
            info.update(fuel_remaining=float(res.info["fuel_remaining"][0, 0]), dry=bool(res.info["dry"][0, 0]))
        return (
            agent_observation(self.core, res.observation[0], 0),
            float(res.reward[0, 0]),
            bool(res.terminated[0, 0]),
            bool(res.truncated[0, 0]),
            info,
        )

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from avist_ma.sim.render import SceneRenderer

        if self._pz is None:
            target = self.core.target
            if target is None:
                import trimesh

                from avist_ma.assets.targets import Target

                target = Target("origin_marker", {"marker": trimesh.creation.icosphere(1, radius=0.05)}, standoff=1.0)
            self._pz = SceneRenderer(target, self.core.world.morphologies[0], width=320, height=240)
            self._pz.camera.distance = 10.0 if self.core.target is None else self._pz.camera.distance
        if self.core.target is None:
            self._pz.camera.lookat[:] = self.core.world.position[0, 0]
        return self._pz.render(self.core.world.position[0], self.core.world.quaternion[0])

    def close(self) -> None:
        if self._pz is not None:
            self._pz.close()
        self.core.close()


def register_envs() -> None:
    """Register ``avist_ma/Track-v0`` and ``avist_ma/Inspect-v0`` (idempotent)."""
    for env_id, task in (("avist_ma/Track-v0", "track"), ("avist_ma/Inspect-v0", "inspect")):
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="avist_ma.envs.adapters.gym_env:AvistGymEnv",
                kwargs={"config": EnvConfig(task=task, n_agents=1)},
            )
