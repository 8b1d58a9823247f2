"""Dreamer training loop over row envs: act, record every row's stream, update at the train ratio, log, checkpoint.

Checkpoints (``checkpoint.pt``, rewritten atomically every ``save_every`` agent-steps and at
the end) hold the models, the optimizer, the whole replay (unless ``save_replay=False``), the
agent's torch generator, the replay sampler's numpy state, the step and update counters and
the history; the ``model_<agent_steps>.pt`` snapshots beside it leave the replay out. Resuming one continues the learner
exactly: the next update equals the one the uninterrupted run makes. The envs are not part of
a checkpoint: a resumed run starts fresh episodes (seeded from the seed and the step count),
and without the replay it refills the replay from scratch (not exact).

Stopping: SIGINT (Ctrl-C) or SIGTERM during ``train`` with a run folder ends the loop after the current step, writes
``checkpoint.pt`` and raises ``KeyboardInterrupt``, so a run stopped at any step resumes from where it stopped, not
from its last ``save_every`` checkpoint.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch

from avist_ma.agents.dreamer.agent import DreamerAgent
from avist_ma.agents.dreamer.config import DreamerConfig
from avist_ma.agents.dreamer.images import from_uint8, to_uint8
from avist_ma.agents.dreamer.replay import Replay
from avist_ma.agents.offpolicy import OffPolicyTrainer, train_on_rows
from avist_ma.agents.training import HostToDevice, checkpoint_summary, load_learner_file, resolve_device, written_by
from avist_ma.envs.adapters.rows import RepeatedRows

__all__ = ["DreamerTrainer", "check_agent_config", "checkpoint_summary", "load_policy", "train", "wrote"]
TRAINER_KEYS = {
    "name",
    "n_envs",
    "agent_steps",
    "wall_seconds",
    "save_every",
    "log_every",
    "reward_scale",
    "save_replay",
    "curriculum_steps",
    "device",
}


def split_agent_config(agent: dict) -> tuple[DreamerConfig, dict]:
    """The ``agent`` block of the Hydra config as (DreamerConfig, trainer settings)."""
    agent = dict(agent)
    trainer = {k: agent.pop(k) for k in list(agent) if k in TRAINER_KEYS}
    trainer.pop("name", None)
    trainer = {
        "n_envs": 16,
        "agent_steps": 1_000_000,
        "wall_seconds": None,
        "save_every": 100_000,
        "log_every": 50,
        "reward_scale": 1.0,
        "save_replay": True,
        "curriculum_steps": 0,
        "device": "auto",
        **trainer,
    }
    for key in ("n_envs", "agent_steps", "save_every", "log_every"):
        if int(trainer[key]) != trainer[key] or trainer[key] < 1:
            raise ValueError(f"agent.{key} must be an integer >= 1, got {trainer[key]!r}")
    steps = trainer["curriculum_steps"]
    if steps is None or int(steps) != steps or steps < 0:
        raise ValueError(f"agent.curriculum_steps must be an integer >= 0 (agent-steps; 0 = off), got {steps!r}")
    resolve_device(trainer["device"])  # a clear error now, naming agent.device
    return DreamerConfig.from_dict(agent), trainer


class DreamerTrainer(OffPolicyTrainer):
    """DreamerV3 on the shared loop: every row's stream recorded into replay, updates at the train ratio."""

    algo, label = "dreamer", "Dreamer"

    def __init__(
        self,
        env,
        cfg: DreamerConfig,
        seed: int = 0,
        run_dir: str | Path | None = None,
        save_replay: bool = True,
        env_config: dict | None = None,
        trainer_config: dict | None = None,
        curriculum_steps: int = 0,
        log_every: int = 50,
        device: str = "cpu",
    ) -> None:
        if cfg.action_repeat > 1:
            env = RepeatedRows(env, cfg.action_repeat)
        super().__init__(env, seed, run_dir, env_config, curriculum_steps, save_replay)
        self.cfg = cfg
        self.image_shapes = dict(getattr(env, "image_shapes", {}))
        """The env's camera image groups (``env.images``), which the world model encodes and reconstructs."""
        self.agent = DreamerAgent(
            cfg, env.obs_size, env.act_size, seed=seed, device=resolve_device(device), image_shapes=self.image_shapes
        )
        self.to_device = HostToDevice(self.agent.device)
        self.replay = Replay(env.rows, env.obs_size, env.act_size, cfg.replay_capacity, self.image_shapes)
        self.rng = np.random.default_rng(seed)
        self.owed = 0.0
        """Updates due at the train ratio and not yet made."""
        self.log_every = int(log_every)
        """A history row every this many updates."""
        self.trainer_config = trainer_config or {}
        self._last_metrics: dict = {}

    @property
    def updates(self) -> int:
        return self.agent.updates

    @property
    def steps_per_call(self) -> int:
        return self.env.rows * self.cfg.action_repeat

    def begin(self, obs: np.ndarray) -> None:
        rows = self.env.rows
        self._first, self._reward = np.ones(rows, bool), np.zeros(rows, np.float32)
        self._state = self.agent.initial_state(rows)
        self._images = self._stored_images()

    def _stored_images(self) -> dict[str, np.ndarray]:
        """The env's latest images as the replay keeps them (uint8), {} without images."""
        return {f"image_{name}": to_uint8(v) for name, v in self.env.images().items()} if self.image_shapes else {}

    def _image_inputs(self) -> dict[str, torch.Tensor] | None:
        """The stored images as the model reads them: what training replays, to the 256th."""
        if not self.image_shapes:
            return None
        return {
            key[len("image_") :]: from_uint8(self.to_device(key, v, torch.uint8)) for key, v in self._images.items()
        }

    def collect(self, obs: np.ndarray):
        env = self.env
        first = self.to_device("first", self._first, torch.bool)
        images = self._image_inputs()
        action, self._state = self.agent.act(self.to_device("obs", obs), self._state, first, True, images)
        action = action.cpu().numpy()
        with_images = {**self._images, "image_valid": np.ones(env.rows, bool)} if self.image_shapes else {}
        self.replay.add(
            np.arange(env.rows),
            obs=obs,
            action=action,
            reward=self._reward,
            is_first=self._first,
            is_last=np.zeros(env.rows, bool),
            is_terminal=np.zeros(env.rows, bool),
            **with_images,
        )
        out = env.step(action)
        ended = np.flatnonzero(out.last)
        if len(ended):  # an ended episode's last frame: its image is gone (the env has reset), so none is learned
            blank = {k: np.zeros((len(ended), *v.shape[1:]), np.uint8) for k, v in self._images.items()}
            self.replay.add(
                ended,
                obs=out.final_obs[ended],
                action=np.zeros((len(ended), env.act_size), np.float32),
                reward=out.reward[ended],
                is_first=np.zeros(len(ended), bool),
                is_last=np.ones(len(ended), bool),
                is_terminal=out.terminal[ended],
                **({**blank, "image_valid": np.zeros(len(ended), bool)} if self.image_shapes else {}),
            )
        self._images = self._stored_images()
        self._first = out.last.copy()
        self._reward = np.where(out.last, 0.0, out.reward).astype(np.float32)
        return out

    def learn(self) -> None:
        cfg = self.cfg
        if self.agent_steps >= cfg.train_start and self.replay.can_sample(cfg.batch_length):
            self.owed += cfg.train_ratio * self.steps_per_call / (cfg.batch_size * cfg.batch_length)
            while self.owed >= 1.0:
                self._last_metrics = self.update()
                self.owed -= 1.0
                if self.agent.updates % self.log_every == 0:
                    self.log_now()

    def update(self) -> dict:
        batch = self.replay.sample(self.cfg.batch_size, self.cfg.batch_length, self.rng)
        return self.agent.update(batch)

    def set_log_every(self, every: int) -> None:
        self.log_every = every

    def learner_scalars(self) -> dict[str, float]:
        return {key if "/" in key else f"train/{key}": value for key, value in self._last_metrics.items()}

    def learner_state(self, replay: bool) -> dict:
        return {
            "config": dataclasses.asdict(self.cfg),
            "agent": self.agent.checkpoint_state(),
            "rng": self.rng.bit_generator.state,
            "owed": self.owed,
            "trainer": self.trainer_config,
            "image_shapes": self.image_shapes,
            "replay": self.replay.state_dict() if replay else None,
        }

    def load_learner_state(self, state: dict, path: Path) -> None:
        self.agent.load_checkpoint_state(state["agent"])
        if state["replay"] is not None:
            self.replay.load_state_dict(state["replay"])
        self.rng.bit_generator.state = state["rng"]
        self.owed = float(state["owed"])


def check_agent_config(agent: dict) -> None:
    """A ValueError naming the bad ``agent.<key>`` (the learner registry's check)."""
    split_agent_config(agent)


wrote = written_by("dreamer")


def read_checkpoint(path: str | Path) -> dict:
    return load_learner_file(path, wrote, "dreamer", "Dreamer")


def train(env_config, agent: dict, run_dir: str | Path, seed: int = 0, **budget) -> Path:
    """Train (or resume: ``resume=CKPT``) Dreamer on the batched core, rows = envs x agents; ``budget``:
    ``agent_steps``, ``wall_seconds``, ``progress``, ``on_log``, ``resume``. Returns ``run_dir / "checkpoint.pt"``."""
    cfg, settings = split_agent_config(agent)

    def make(env, env_dict):
        return DreamerTrainer(
            env,
            cfg,
            seed=seed,
            run_dir=run_dir,
            save_replay=bool(settings["save_replay"]),
            env_config=env_dict,
            trainer_config=settings,
            curriculum_steps=int(settings["curriculum_steps"]),
            log_every=int(settings["log_every"]),
            device=settings["device"],
        )

    return train_on_rows(make, read_checkpoint, env_config, run_dir, settings, seed=seed, **budget)


class DreamerPolicy:
    """A trained Dreamer actor over a :class:`~avist_ma.envs.core.BatchedEnv`: the mean action of each row's
    posterior state, the recurrent state carried between calls and cleared by ``reset()``. With action
    repeat k it decides on every k-th call (from the first) and holds that action in between, as in training."""

    def __init__(self, agent: DreamerAgent, env_config, agent_steps: int) -> None:
        self.agent, self.env_config, self.agent_steps = agent, env_config, agent_steps
        self.repeat = agent.cfg.action_repeat
        self.state, self.action, self.calls = None, None, 0

    def reset(self) -> None:
        self.state, self.action, self.calls = None, None, 0

    def act(self, env, obs: np.ndarray) -> np.ndarray:
        n, k, d = obs.shape
        first = self.state is None or self.state["deter"].shape[0] != n * k
        if first:
            self.calls = 0
        if self.calls % self.repeat == 0:
            state = self.agent.initial_state(n * k) if first else self.state
            device = self.agent.device
            is_first = torch.full((n * k,), bool(first), device=device)
            rows = torch.as_tensor(obs.reshape(n * k, d), dtype=torch.float32).to(device)
            images = self._images(env, n * k) if self.agent.image_shapes else None
            action, self.state = self.agent.act(rows, state, is_first, explore=False, images=images)
            self.action = action.double().cpu().numpy().reshape(n, k, -1)
        self.calls += 1
        return self.action.copy()

    __call__ = act

    def _images(self, env, rows: int) -> dict[str, torch.Tensor]:
        """The env's camera images as the model was trained on them (uint8 in replay)."""
        if getattr(env, "images", None) is None:
            raise ValueError("this Dreamer checkpoint reads camera images: fly it on an env with env.images on")
        return {
            name: from_uint8(torch.as_tensor(to_uint8(v.reshape(rows, *v.shape[2:])))).to(self.agent.device)
            for name, v in env.images.cnn_inputs().items()
        }


def load_policy(path: str | Path, device: str = "cpu") -> DreamerPolicy:
    """The checkpoint's deterministic policy on ``device`` (any device, whichever one it was trained on)."""
    from avist_ma.envs.config_io import env_config_from_dict

    state = read_checkpoint(path)
    config = DreamerConfig.from_dict(state["config"])
    agent = DreamerAgent(
        config,
        state["obs_size"],
        state["act_size"],
        seed=int(state["seed"]),
        device=resolve_device(device),
        image_shapes=state.get("image_shapes"),
    )
    agent.load_checkpoint_state(state["agent"])
    agent.eval()
    env_config = env_config_from_dict(state["env"]) if state.get("env") else None
    return DreamerPolicy(agent, env_config, int(state["agent_steps"]))
