"""PettingZoo ``ParallelEnv`` over one env of the batched core (agents leave on collision)."""

from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from avist_ma.envs.adapters.spaces import agent_observation, observation_space
from avist_ma.envs.config import EnvConfig
from avist_ma.envs.factory import build_core
from avist_ma.sim.thrusters import check_array


class AvistParallelEnv(ParallelEnv):
    """Dict-per-agent view of the batched core with ``n_envs=1``, ``collision="freeze"``."""

    metadata = {"name": "avist_ma_v0", "render_modes": ["rgb_array"], "render_fps": 10, "is_parallelizable": True}

    def __init__(
        self, config: EnvConfig = EnvConfig(), render_mode: str | None = None, seed: int | None = None, cache_dir=None
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.core = build_core(
            replace(config, collision="freeze", auto_reset=False), n_envs=1, seed=seed, cache_dir=cache_dir
        )
        self.render_mode = render_mode
        self.possible_agents = [f"cubesat_{k}" for k in range(config.n_agents)]
        self.agents: list[str] = []
        self._index = {a: k for k, a in enumerate(self.possible_agents)}
        self._renderer = None

    @functools.cache
    def observation_space(self, agent: str) -> spaces.Box | spaces.Dict:
        """A ``Box`` of the state vector, or with ``env.images`` on a ``Dict``: ``state`` and one ``Box`` a channel."""
        return observation_space(self.core)

    @functools.cache
    def action_space(self, agent: str) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, shape=(self.core.action_size,), dtype=np.float32)

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.core.reseed(seed)
        obs = self.core.reset()[0]
        self.agents = list(self.possible_agents)
        return {a: agent_observation(self.core, obs, k) for a, k in self._index.items()}, {a: {} for a in self.agents}

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step() called after every agent is done; call reset()")
        unknown = set(actions) - set(self.possible_agents)
        if unknown:
            raise ValueError(f"actions for unknown agent(s) {sorted(unknown)}; agents are {self.possible_agents}")
        missing = set(self.agents) - set(actions)
        if missing:
            raise ValueError(f"no action for live agent(s) {sorted(missing)}")
        gone = set(actions) - set(self.agents)
        if gone:
            raise ValueError(f"actions for agent(s) that are done: {sorted(gone)}")
        size = self.core.action_size
        batch = np.zeros((1, len(self.possible_agents), size))
        for a, act in actions.items():
            arr = np.asarray(act)
            if arr.shape != (size,) or arr.dtype.kind not in "fiu":
                check_array(f"action of {a}", arr, (size,))  # raises, naming what is wrong
            batch[0, self._index[a]] = arr
        if not np.isfinite(batch).all():  # one check for the team; then find the agent to name
            for a, act in actions.items():
                check_array(f"action of {a}", np.asarray(act), (size,))
        res = self.core.step(batch)
        live = list(self.agents)
        cols = [self._index[a] for a in live]
        obs = {a: agent_observation(self.core, res.observation[0], k) for a, k in zip(live, cols)}
        rew = dict(zip(live, res.reward[0, cols].tolist()))
        term = dict(zip(live, res.terminated[0, cols].tolist()))
        trunc = dict(zip(live, res.truncated[0, cols].tolist()))
        names = list(res.info["reward_terms"])
        table = np.stack([v[0] for v in res.info["reward_terms"].values()], axis=1)[
            cols
        ].tolist()  # [agent][term], one read
        infos = {a: {"reward_terms": dict(zip(names, row))} for a, row in zip(live, table)}
        if self.core.config.fuel.limited:  # each craft's delta-v left (m/s) and whether it is down to its reserve
            left, dry = res.info["fuel_remaining"][0, cols].tolist(), res.info["dry"][0, cols].tolist()
            for a, fuel, empty in zip(live, left, dry):
                infos[a].update(fuel_remaining=fuel, dry=empty)
        self.agents = [a for a in live if not (term[a] or trunc[a])]
        return obs, rew, term, trunc, infos

    def state(self) -> np.ndarray:
        return self.core.state()[0]

    def render(self):
        """Overview of the scene above a strip of each agent's camera view, H x W x 3 uint8."""
        if self.render_mode is None:
            return None
        from avist_ma.sim.render import SceneRenderer, free_space_target

        world = self.core.world
        if self._renderer is None:
            target = self.core.target
            if target is None:  # free space: an empty scene around the team
                target = free_space_target()
            marker = 0.5 if self.core.target is None else 0.0  # craft are specks in a wide free-space view
            self._renderer = SceneRenderer(target, world.morphologies[0], width=640, height=480, marker_radius=marker)
        if self.core.target is None:
            self._renderer.camera.lookat[:] = world.position[0].mean(axis=0)
            self._renderer.camera.distance = 1.5 * max(5.0, float(np.ptp(world.position[0], axis=0).max()))
        overview = self._renderer.render(world.position[0], world.quaternion[0])
        cam_pos, cam_rot = self.core.config.coverage.camera.world_pose(world.position[0], world.quaternion[0])
        cam = self.core.config.coverage.camera
        k = len(self.possible_agents)
        tile_w = 640 // max(k, 1)
        height = max(1, int(tile_w * np.tan(np.deg2rad(cam.vfov_deg) / 2) / np.tan(np.deg2rad(cam.hfov_deg) / 2)))
        tiles = [
            self._renderer.camera_view(cam_pos[j], cam_rot[j], cam.hfov_deg, cam.vfov_deg, height=height)[:, :tile_w]
            for j in range(k)
        ]
        strip = np.concatenate(tiles, axis=1)
        strip = np.pad(strip, ((0, 0), (0, 640 - strip.shape[1]), (0, 0)))
        return np.concatenate([overview, strip], axis=0)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self.core.close()
