"""TD3 from skrl on the fixed rows (envs x agents): one actor and twin critics shared by every agent.

skrl's ``TD3`` does the learning (target smoothing, clipped double Q, delayed actor and target
updates, its ``RandomMemory`` replay, its running observation scaler); this module gives it the
rows of :class:`~avist_ma.envs.adapters.rows.AvistRows`, the networks, the loop, the logs and the
checkpoints. Around the library:

- Every torch random draw of the learner (network init, exploration noise, target smoothing,
  replay sampling) comes from its own generator state, swapped in for each call, so a run repeats
  bit for bit whatever else in the process draws from torch.
- The first ``random_steps`` agent-steps fly uniform random actions (drawn here: skrl's own
  random actions come from gymnasium's space sampler, outside any seed).
- Checkpoints (``checkpoint.pt``, written atomically every ``save_every`` agent-steps and at the
  end; ``model_<agent_steps>.pt`` snapshots without the replay) hold skrl's modules and
  optimizers, the replay, the generator state and the counters: a resumed run makes the same next
  action and update as the uninterrupted one. The envs start fresh episodes on resume, as Dreamer's.
  SIGINT (Ctrl-C) or SIGTERM during ``train`` with a run folder ends the loop after the current step,
  writes ``checkpoint.pt`` and raises ``TrainingStopped``: a stopped run resumes from where it stopped
  (the loop is :mod:`avist_ma.agents.offpolicy`, shared with DreamerV3).
- ``updates_per_step`` gradient steps follow each env step (one env step is ``rows`` agent-steps),
  the replay-ratio knob of a batched collector.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from avist_ma.agents.offpolicy import OffPolicyTrainer, train_on_rows
from avist_ma.agents.td3.agent import ACTIVATIONS, Actor, OwnRandom, build_agent
from avist_ma.agents.training import (
    HostToDevice,
    agent_settings,
    checkpoint_summary,
    integer_setting,
    load_learner_file,
    resolve_device,
    written_by,
)

__all__ = ["TD3Trainer", "check_agent_config", "checkpoint_summary", "export_policy", "load_policy", "train", "wrote"]

DEFAULTS = {
    "n_envs": 16,
    "agent_steps": 1_000_000,
    "wall_seconds": None,
    "save_every": 100_000,
    "log_every": 20_000,
    "reward_scale": 0.01,
    "curriculum_steps": 0,
    "save_replay": True,
    "replay_capacity": 1_000_000,
    "random_steps": 0,
    "learning_starts": 10_000,
    "updates_per_step": 8,
    "batch_size": 512,
    "discount": 0.99,
    "polyak": 0.005,
    "actor_lr": 3.0e-4,
    "critic_lr": 3.0e-4,
    "policy_delay": 2,
    "exploration_std": 0.1,
    "smoothing_std": 0.2,
    "smoothing_clip": 0.5,
    "grad_norm_clip": 0.0,
    "hidden_dims": [256, 256],
    "activation": "relu",
    "obs_normalization": True,
    "device": "auto",
}
"""Every ``agent.<key>`` of ``configs/agent/td3.yaml`` with its default."""

_POSITIVE_INTS = (
    "n_envs",
    "agent_steps",
    "save_every",
    "log_every",
    "replay_capacity",
    "updates_per_step",
    "batch_size",
    "policy_delay",
)
_NONNEGATIVE_INTS = ("curriculum_steps", "random_steps", "learning_starts")


def settings_from(agent: dict) -> dict:
    """The ``agent`` block with defaults filled in; a ValueError naming the first bad ``agent.<key>``."""
    s = agent_settings(agent, DEFAULTS)
    for key in _POSITIVE_INTS + _NONNEGATIVE_INTS:
        s[key] = integer_setting(s, key, 1 if key in _POSITIVE_INTS else 0)
    for key in ("discount", "polyak"):
        if not 0.0 < float(s[key]) <= 1.0:
            raise ValueError(f"agent.{key} must be in (0, 1], got {s[key]!r}")
    for key in ("actor_lr", "critic_lr", "reward_scale"):
        if not (np.isfinite(float(s[key])) and float(s[key]) > 0):
            raise ValueError(f"agent.{key} must be a positive number, got {s[key]!r}")
    for key in ("exploration_std", "smoothing_std", "smoothing_clip", "grad_norm_clip"):
        if not (np.isfinite(float(s[key])) and float(s[key]) >= 0):
            raise ValueError(f"agent.{key} must be a number >= 0, got {s[key]!r}")
    if s["activation"] not in ACTIVATIONS:
        raise ValueError(f"agent.activation must be one of {sorted(ACTIVATIONS)}, got {s['activation']!r}")
    dims = s["hidden_dims"]
    if not (isinstance(dims, (list, tuple)) and dims and all(isinstance(d, int) and d >= 1 for d in dims)):
        raise ValueError(f"agent.hidden_dims must be a non-empty list of positive integers, got {dims!r}")
    s["hidden_dims"] = list(dims)
    resolve_device(s["device"])  # a clear error now, naming agent.device
    if s["wall_seconds"] is not None and not float(s["wall_seconds"]) > 0:
        raise ValueError(f"agent.wall_seconds must be a positive number of seconds or null, got {s['wall_seconds']!r}")
    return s


def check_agent_config(agent: dict) -> None:
    """A ValueError naming the bad ``agent.<key>`` (the learner registry's check)."""
    settings_from(agent)


# ----------------------------------------------------------------------------- the learner on the shared loop
class TD3Trainer(OffPolicyTrainer):
    """skrl's TD3 on the shared loop: ``updates_per_step`` gradient steps after each env step once learning starts."""

    algo, label = "td3", "TD3"

    def __init__(
        self, env, settings: dict, seed: int = 0, run_dir: str | Path | None = None, env_config: dict | None = None
    ) -> None:
        super().__init__(env, seed, run_dir, env_config, settings["curriculum_steps"], settings["save_replay"])
        self.s = settings
        self.log_every_steps, self.save_every = settings["log_every"], settings["save_every"]
        self.random = OwnRandom(seed)
        self.device = resolve_device(settings["device"])
        self.to_device = HostToDevice(self.device)
        if self.device.type == "cuda":  # skrl's noise and replay sampling draw on the GPU's generator
            torch.cuda.manual_seed(seed)
        with self.random.active():
            self.agent = build_agent(env.obs_size, env.act_size, env.rows, settings, device=self.device)
        self.agent.enable_training_mode(True)  # skrl's flag: record_transition stores only while training
        self.env_steps = 0
        self._updates = 0

    @property
    def updates(self) -> int:
        return self._updates

    def act(self, obs: np.ndarray, explore: bool = True) -> np.ndarray:
        """Actions [R, A] for observations [R, D]: uniform during ``random_steps``, then the actor (plus noise if
        exploring)."""
        with self.random.active(), torch.no_grad():
            if explore and self.agent_steps < self.s["random_steps"]:
                return (torch.rand(self.env.rows, self.env.act_size) * 2.0 - 1.0).numpy()
            rows = self.to_device("obs", obs)
            if explore:
                action, _ = self.agent.act(rows, None, timestep=self.env_steps, timesteps=0)
            else:
                inputs = {"observations": self.agent.scale_observations(rows)}
                action, _ = self.agent.policy.act(inputs, role="policy")
        return action.cpu().numpy()

    def collect(self, obs: np.ndarray):
        action = self.act(obs)
        out = self.env.step(action)
        device = self.device  # the replay lives there: one copy of each array per step
        self.agent.record_transition(
            observations=torch.as_tensor(obs, dtype=torch.float32).to(device),
            states=None,
            actions=torch.as_tensor(action, dtype=torch.float32).to(device),
            rewards=torch.as_tensor(out.reward).view(-1, 1).to(device),
            next_observations=torch.as_tensor(out.final_obs, dtype=torch.float32).to(device),
            next_states=None,
            terminated=torch.as_tensor(out.terminal).view(-1, 1).to(device),
            truncated=torch.as_tensor(out.last & ~out.terminal).view(-1, 1).to(device),
            infos={},
            timestep=self.env_steps,
            timesteps=0,
        )
        self.env_steps += 1
        return out

    def learn(self) -> None:
        if self.agent_steps >= self.s["learning_starts"] and len(self.agent.memory) >= self.s["batch_size"]:
            self.update()

    def update(self) -> None:
        """``updates_per_step`` gradient steps (skrl's update) on replay samples."""
        with self.random.active():
            self.agent.enable_models_training_mode(True)
            for _ in range(self.s["updates_per_step"]):
                self.agent.update(timestep=self.env_steps, timesteps=0)
                self._updates += 1
            self.agent.enable_models_training_mode(False)

    def learner_scalars(self) -> dict[str, float]:
        def reduce(k):  # as skrl's own writer
            return np.max if k.endswith("(max)") else np.min if k.endswith("(min)") else np.mean

        scalars = {k.replace(" / ", "/"): float(reduce(k)(v)) for k, v in self.agent.tracking_data.items() if v}
        self.agent.tracking_data.clear()
        return scalars

    def learner_state(self, replay: bool) -> dict:
        memory = self.agent.memory
        saved = {
            "tensors": {k: v.clone() for k, v in memory.tensors.items()},
            "memory_index": memory.memory_index,
            "env_index": memory.env_index,
            "filled": memory.filled,
        }
        return {
            "settings": self.s,
            "modules": {name: module.state_dict() for name, module in self.agent.checkpoint_modules.items()},
            "update_counter": self.agent.update_counter,
            "random": self.random.state,
            "env_steps": self.env_steps,
            "updates": self._updates,
            "replay": saved if replay else None,
        }

    def load_learner_state(self, state: dict, path: Path) -> None:
        _load_modules(self.agent, state["modules"])
        self.agent.update_counter = state["update_counter"]
        self.random.state = state["random"]
        if state["replay"] is not None:
            memory, saved = self.agent.memory, state["replay"]
            if {k: v.shape for k, v in saved["tensors"].items()} != {k: v.shape for k, v in memory.tensors.items()}:
                raise ValueError(
                    f"{path}: its replay's shape differs from agent.replay_capacity={self.s['replay_capacity']} here"
                )
            for name, tensor in saved["tensors"].items():
                memory.tensors[name].copy_(tensor)  # onto the replay's device, whichever one wrote it
            memory.memory_index, memory.env_index = saved["memory_index"], saved["env_index"]
            memory.filled = saved["filled"]
        self.env_steps, self._updates = int(state["env_steps"]), int(state["updates"])


def _load_modules(agent, modules: dict) -> None:
    for name, data in modules.items():
        agent.checkpoint_modules[name].load_state_dict(data)


# ----------------------------------------------------------------------------- the registry's functions
wrote = written_by("td3")


def read_checkpoint(path: str | Path) -> dict:
    return load_learner_file(path, wrote, "td3", "TD3")


def train(env_config, agent: dict, run_dir: str | Path, seed: int = 0, **budget) -> Path:
    """Train (or resume: ``resume=CKPT``) TD3 on the batched core, rows = envs x agents; ``budget``: ``agent_steps``,
    ``wall_seconds``, ``progress``, ``on_log``, ``resume``. Returns ``run_dir / "checkpoint.pt"``."""
    s = settings_from(agent)

    def make(env, env_dict):
        return TD3Trainer(env, s, seed=seed, run_dir=run_dir, env_config=env_dict)

    return train_on_rows(make, read_checkpoint, env_config, run_dir, s, seed=seed, **budget)


class TD3Policy:
    """A trained TD3 actor over a :class:`~avist_ma.envs.core.BatchedEnv` (no exploration noise)."""

    def __init__(self, actor: Actor, env_config, agent_steps: int, device: str | torch.device = "cpu") -> None:
        self.device = torch.device(device)
        self.actor, self.env_config, self.agent_steps = actor.eval().to(self.device), env_config, agent_steps

    def reset(self) -> None:
        pass

    @torch.inference_mode()
    def act(self, env, obs: np.ndarray) -> np.ndarray:
        n, k, d = obs.shape
        rows = torch.as_tensor(obs.reshape(n * k, d), dtype=torch.float32).to(self.device)
        return self.actor(rows).double().cpu().numpy().reshape(n, k, -1)

    __call__ = act


def _actor_of(path: str | Path) -> tuple[Actor, dict]:
    state = read_checkpoint(path)
    settings = {**DEFAULTS, **state["settings"]}  # a checkpoint from before agent.device
    agent = build_agent(state["obs_size"], state["act_size"], state["rows"], settings, with_memory=False)
    _load_modules(agent, {k: v for k, v in state["modules"].items() if k in agent.checkpoint_modules})
    return Actor(agent), state


def load_policy(path: str | Path, device: str = "cpu") -> TD3Policy:
    """The checkpoint's deterministic actor on ``device`` (any device, whichever one it was trained on)."""
    from avist_ma.envs.config_io import env_config_from_dict

    actor, state = _actor_of(path)
    env_config = env_config_from_dict(state["env"]) if state.get("env") else None
    return TD3Policy(actor, env_config, int(state["agent_steps"]), resolve_device(device))


def export_policy(path: str | Path, out_dir: str | Path, fmt: str = "jit") -> Path:
    """Write the checkpoint's actor (with its observation scaler) as TorchScript (``jit``) or ``onnx``: obs [B, D] ->
    action [B, A]."""
    if fmt not in ("jit", "onnx"):
        raise ValueError(f"export format must be 'jit' or 'onnx', got {fmt!r}")
    actor, state = _actor_of(path)
    actor.eval()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    example = torch.zeros(1, state["obs_size"])
    if fmt == "jit":
        out = out_dir / "policy.pt"
        torch.jit.trace(actor, example).save(str(out))
    else:
        out = out_dir / "policy.onnx"
        torch.onnx.export(
            actor, example, str(out), input_names=["obs"], output_names=["actions"], dynamic_axes={"obs": {0: "batch"}}
        )
    return out
