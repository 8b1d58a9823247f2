"""TD3 from skrl on the fixed rows (envs x agents): one actor and twin critics shared by every agent.

skrl's ``TD3`` does the learning (target smoothing, clipped double Q, delayed actor and target
updates, its ``RandomMemory`` replay, its running observation scaler); this module gives it the
rows of :class:`~avist_ma.envs.rows.AvistRows`, the networks, the loop, the logs and the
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
  writes ``checkpoint.pt`` and raises ``KeyboardInterrupt``: a stopped run resumes from where it stopped.
- ``updates_per_step`` gradient steps follow each env step (one env step is ``rows`` agent-steps),
  the replay-ratio knob of a batched collector.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

from avist_ma.agents.progress import progress_bar
from avist_ma.agents.stop_signal import stop_on_signal, stopped
from avist_ma.agents.td3_agent import ACTIVATIONS, Actor, OwnRandom, build_agent
from avist_ma.cache import atomic_write

CHECKPOINT_FORMAT = 1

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
    agent = {k: v for k, v in dict(agent).items() if k != "name"}
    unknown = sorted(set(agent) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"agent: unknown key(s) {[f'agent.{k}' for k in unknown]}; allowed: {sorted(DEFAULTS)}")
    s = {**DEFAULTS, **agent}
    for key in _POSITIVE_INTS + _NONNEGATIVE_INTS:
        low = 1 if key in _POSITIVE_INTS else 0
        if s[key] is None or isinstance(s[key], bool) or int(s[key]) != s[key] or s[key] < low:
            raise ValueError(f"agent.{key} must be an integer >= {low}, got {s[key]!r}")
        s[key] = int(s[key])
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
    if s["wall_seconds"] is not None and not float(s["wall_seconds"]) > 0:
        raise ValueError(f"agent.wall_seconds must be a positive number of seconds or null, got {s['wall_seconds']!r}")
    return s


def check_agent_config(agent: dict) -> None:
    """A ValueError naming the bad ``agent.<key>`` (the learner registry's check)."""
    settings_from(agent)


# ----------------------------------------------------------------------------- the loop
class TD3Trainer:
    def __init__(
        self, env, settings: dict, seed: int = 0, run_dir: str | Path | None = None, env_config: dict | None = None
    ) -> None:
        if settings["curriculum_steps"] > 0 and not hasattr(env, "set_curriculum"):
            raise ValueError(
                f"agent.curriculum_steps={settings['curriculum_steps']}: {type(env).__name__} has no curriculum "
                f"(avist_ma tasks only)"
            )
        self.env, self.s, self.seed = env, settings, int(seed)
        self.random = OwnRandom(seed)
        with self.random.active():
            self.agent = build_agent(env.obs_size, env.act_size, env.rows, settings)
        self.agent.enable_training_mode(True)  # skrl's flag: record_transition stores only while training
        self.agent_steps = 0
        self.env_steps = 0
        self.updates = 0
        self.history: list[dict] = []
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.env_config = env_config
        self.writer = None
        self._returns: list[float] = []
        self.stop_requested: str | None = None
        """The signal's name once SIGINT or SIGTERM asked ``train`` to stop (it then checkpoints and raises)."""

    def act(self, obs: np.ndarray, explore: bool = True) -> np.ndarray:
        """Actions [R, A] for observations [R, D]: uniform during ``random_steps``, then the actor (plus noise if
        exploring)."""
        with self.random.active(), torch.no_grad():
            if explore and self.agent_steps < self.s["random_steps"]:
                return (torch.rand(self.env.rows, self.env.act_size) * 2.0 - 1.0).numpy()
            if explore:
                action, _ = self.agent.act(
                    torch.as_tensor(obs, dtype=torch.float32), None, timestep=self.env_steps, timesteps=0
                )
            else:
                inputs = {"observations": self.agent.scale_observations(torch.as_tensor(obs, dtype=torch.float32))}
                action, _ = self.agent.policy.act(inputs, role="policy")
        return action.numpy()

    def update(self) -> None:
        """``updates_per_step`` gradient steps (skrl's update) on replay samples."""
        with self.random.active():
            self.agent.enable_models_training_mode(True)
            for _ in range(self.s["updates_per_step"]):
                self.agent.update(timestep=self.env_steps, timesteps=0)
                self.updates += 1
            self.agent.enable_models_training_mode(False)

    def train(self, agent_steps: int, wall_seconds: float | None = None, progress: bool = False, on_log=None) -> None:
        """Collect and learn until ``agent_steps`` more agent-steps (or ``wall_seconds``) have passed.

        SIGINT or SIGTERM (with a run folder) ends it after the current step: ``checkpoint.pt`` is written, then
        KeyboardInterrupt.
        """
        self.stop_requested = None
        with stop_on_signal(self._request_stop, enabled=self.run_dir is not None):
            self._train(agent_steps, wall_seconds, progress, on_log)
        if self.stop_requested:
            raise stopped(self.stop_requested, self.agent_steps, self.run_dir / "checkpoint.pt")

    def _request_stop(self, signal_name: str) -> None:
        self.stop_requested = signal_name

    def _train(self, agent_steps: int, wall_seconds: float | None, progress: bool, on_log) -> None:
        env, s = self.env, self.s
        obs = env.reset()
        running = np.zeros(env.rows)
        goal, t0 = self.agent_steps + int(agent_steps), time.perf_counter()
        wall0 = self.history[-1]["wall_s"] if self.history else 0.0  # the run's wall time counts on across resumes
        next_save = (self.agent_steps // s["save_every"] + 1) * s["save_every"]
        next_log = (self.agent_steps // s["log_every"] + 1) * s["log_every"]
        bar = progress_bar("td3", goal - self.agent_steps, "step", wall_seconds) if progress else None
        logs: list[dict] = []
        while (
            self.agent_steps < goal
            and not self.stop_requested
            and (wall_seconds is None or time.perf_counter() - t0 < wall_seconds)
        ):
            if s["curriculum_steps"] > 0:  # from the agent-steps done, so a resumed run picks up where it was
                env.set_curriculum(min(1.0, self.agent_steps / s["curriculum_steps"]))
            action = self.act(obs)
            out = env.step(action)
            logs.append(out.log)
            self.agent.record_transition(
                observations=torch.as_tensor(obs, dtype=torch.float32),
                states=None,
                actions=torch.as_tensor(action, dtype=torch.float32),
                rewards=torch.as_tensor(out.reward).view(-1, 1),
                next_observations=torch.as_tensor(out.final_obs, dtype=torch.float32),
                next_states=None,
                terminated=torch.as_tensor(out.terminal).view(-1, 1),
                truncated=torch.as_tensor(out.last & ~out.terminal).view(-1, 1),
                infos={},
                timestep=self.env_steps,
                timesteps=0,
            )
            running += out.reward / env.reward_scale
            ended = np.flatnonzero(out.last)
            self._returns.extend(running[ended].tolist())
            running[ended] = 0.0
            obs = out.obs
            self.env_steps += 1
            self.agent_steps += env.rows
            if self.agent_steps >= s["learning_starts"] and len(self.agent.memory) >= s["batch_size"]:
                self.update()
            if bar is not None:
                bar.update(env.rows if wall_seconds is None else min(time.perf_counter() - t0, wall_seconds) - bar.n)
                if self.history:
                    bar.set_postfix(ret=f"{self.history[-1]['mean_return']:.1f}", upd=self.updates)
            if self.agent_steps >= next_log:
                self._log(logs, wall0 + time.perf_counter() - t0, on_log)
                logs, next_log = [], next_log + s["log_every"]
            if self.agent_steps >= next_save and self.run_dir is not None:
                self.save(self.run_dir / "checkpoint.pt")
                self.save(self.run_dir / f"model_{self.agent_steps}.pt", replay=False)
                next_save += s["save_every"]
        if bar is not None:
            bar.close()
        if logs or not self.history:
            self._log(logs, wall0 + time.perf_counter() - t0, on_log)
        if self.run_dir is not None:
            self.save(self.run_dir / "checkpoint.pt")

    def _log(self, logs: list[dict], wall: float, on_log) -> None:
        window = max(10, self.env.rows)
        ret = (
            float(np.mean(self._returns[-window:]))
            if self._returns
            else (self.history[-1]["mean_return"] if self.history else float("nan"))
        )
        self._returns = self._returns[-window:]
        env_means = {k: float(np.mean([d[k] for d in logs if k in d])) for k in {k for d in logs for k in d}}
        reduce = lambda k: (
            np.max if k.endswith("(max)") else np.min if k.endswith("(min)") else np.mean
        )  # as skrl's own writer
        learner = {k: float(reduce(k)(v)) for k, v in self.agent.tracking_data.items() if v}
        self.agent.tracking_data.clear()
        row = {
            "updates": self.updates,
            "agent_steps": self.agent_steps,
            "wall_s": round(wall, 3),
            "mean_return": ret,
            "coverage": env_means.get("coverage", float("nan")),
            "goal_distance": env_means.get("goal_distance", float("nan")),
        }
        self.history.append(row)
        if on_log is not None:
            on_log(row)
        if self.run_dir is not None:
            if self.writer is None:
                from torch.utils.tensorboard import SummaryWriter

                self.writer = SummaryWriter(str(self.run_dir))
            scalars = {
                **{k.replace(" / ", "/"): v for k, v in learner.items()},
                **{f"env/{k}": v for k, v in env_means.items()},
                "episode/return": ret,
            }
            for key, value in scalars.items():
                if np.isfinite(value):
                    self.writer.add_scalar(key, value, self.agent_steps)
            self.writer.flush()

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: str | Path, replay: bool | None = None) -> Path:
        """Write a checkpoint atomically; ``replay`` (default: ``save_replay``) includes the replay."""
        replay = self.s["save_replay"] if replay is None else replay
        memory = self.agent.memory
        state = {
            "format": CHECKPOINT_FORMAT,
            "algo": "td3",
            "settings": self.s,
            "seed": self.seed,
            "obs_size": self.env.obs_size,
            "act_size": self.env.act_size,
            "rows": self.env.rows,
            "modules": {name: module.state_dict() for name, module in self.agent.checkpoint_modules.items()},
            "update_counter": self.agent.update_counter,
            "random": self.random.state,
            "agent_steps": self.agent_steps,
            "env_steps": self.env_steps,
            "updates": self.updates,
            "history": self.history,
            "env": self.env_config,
            "replay": {
                "tensors": {k: v.clone() for k, v in memory.tensors.items()},
                "memory_index": memory.memory_index,
                "env_index": memory.env_index,
                "filled": memory.filled,
            }
            if replay
            else None,
        }
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, lambda fh: torch.save(state, fh))
        return path

    def load(self, path: str | Path) -> None:
        state = read_checkpoint(path)
        if (state["obs_size"], state["act_size"], state["rows"]) != (
            self.env.obs_size,
            self.env.act_size,
            self.env.rows,
        ):
            raise ValueError(
                f"{path}: checkpoint is for obs {state['obs_size']}, actions {state['act_size']}, {state['rows']} "
                f"rows; "
                f"this env has {self.env.obs_size}, {self.env.act_size}, {self.env.rows}"
            )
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
                memory.tensors[name].copy_(tensor)
            memory.memory_index, memory.env_index, memory.filled = (
                saved["memory_index"],
                saved["env_index"],
                saved["filled"],
            )
        self.agent_steps, self.env_steps, self.updates = (
            int(state["agent_steps"]),
            int(state["env_steps"]),
            int(state["updates"]),
        )
        self.history = list(state["history"])

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def _load_modules(agent, modules: dict) -> None:
    for name, data in modules.items():
        agent.checkpoint_modules[name].load_state_dict(data)


# ----------------------------------------------------------------------------- the registry's functions
def wrote(state) -> bool:
    """Whether a loaded checkpoint file is a TD3 one of this package."""
    return isinstance(state, dict) and state.get("algo") == "td3" and state.get("format") == CHECKPOINT_FORMAT


def checkpoint_summary(state: dict) -> dict:
    return {"env": state["env"], "history": state["history"], "agent_steps": int(state["agent_steps"])}


def read_checkpoint(path: str | Path) -> dict:
    from avist_ma.agents.checkpoint_file import load_learner_file

    return load_learner_file(path, wrote, "td3", "TD3")


def train(
    env_config,
    agent: dict,
    run_dir: str | Path,
    seed: int = 0,
    resume: str | Path | None = None,
    agent_steps: int | None = None,
    wall_seconds: float | None = None,
    progress: bool = True,
    on_log=None,
) -> Path:
    """Train (or resume) TD3 on the batched core, rows = envs x agents; returns ``run_dir / "checkpoint.pt"``."""
    from avist_ma.envs.config_io import env_config_to_dict
    from avist_ma.envs.rows import AvistRows

    s = settings_from(agent)
    done = int(read_checkpoint(resume)["agent_steps"]) if resume is not None else 0
    # a resumed run starts fresh episodes, seeded apart from the ones already flown
    env = AvistRows(env_config, n_envs=s["n_envs"], seed=seed + done, reward_scale=float(s["reward_scale"]))
    trainer = TD3Trainer(env, s, seed=seed, run_dir=run_dir, env_config=env_config_to_dict(env_config))
    if resume is not None:
        trainer.load(resume)
    steps = int(agent_steps if agent_steps is not None else s["agent_steps"])
    try:
        trainer.train(
            steps,
            wall_seconds=wall_seconds if wall_seconds is not None else s["wall_seconds"],
            progress=progress,
            on_log=on_log,
        )
    finally:
        trainer.close()
        env.close()
    return Path(run_dir) / "checkpoint.pt"


class TD3Policy:
    """A trained TD3 actor over a :class:`~avist_ma.envs.core.BatchedEnv` (no exploration noise)."""

    def __init__(self, actor: Actor, env_config, agent_steps: int) -> None:
        self.actor, self.env_config, self.agent_steps = actor.eval(), env_config, agent_steps

    def reset(self) -> None:
        pass

    @torch.inference_mode()
    def act(self, env, obs: np.ndarray) -> np.ndarray:
        n, k, d = obs.shape
        return (
            self.actor(torch.as_tensor(obs.reshape(n * k, d), dtype=torch.float32)).double().numpy().reshape(n, k, -1)
        )

    __call__ = act


def _actor_of(path: str | Path) -> tuple[Actor, dict]:
    state = read_checkpoint(path)
    agent = build_agent(state["obs_size"], state["act_size"], state["rows"], state["settings"], with_memory=False)
    _load_modules(agent, {k: v for k, v in state["modules"].items() if k in agent.checkpoint_modules})
    return Actor(agent), state


def load_policy(path: str | Path) -> TD3Policy:
    from avist_ma.envs.config_io import env_config_from_dict

    actor, state = _actor_of(path)
    return TD3Policy(actor, env_config_from_dict(state["env"]) if state.get("env") else None, int(state["agent_steps"]))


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
