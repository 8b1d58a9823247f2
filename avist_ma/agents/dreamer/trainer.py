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
import time
from pathlib import Path

import numpy as np
import torch

from avist_ma.agents.dreamer.agent import DreamerAgent
from avist_ma.agents.dreamer.config import DreamerConfig
from avist_ma.agents.dreamer.replay import Replay
from avist_ma.agents.progress import progress_bar
from avist_ma.agents.stop_signal import stop_on_signal, stopped
from avist_ma.cache import atomic_write
from avist_ma.envs.rows import RepeatedRows

CHECKPOINT_FORMAT = 1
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
        **trainer,
    }
    for key in ("n_envs", "agent_steps", "save_every", "log_every"):
        if int(trainer[key]) != trainer[key] or trainer[key] < 1:
            raise ValueError(f"agent.{key} must be an integer >= 1, got {trainer[key]!r}")
    steps = trainer["curriculum_steps"]
    if steps is None or int(steps) != steps or steps < 0:
        raise ValueError(f"agent.curriculum_steps must be an integer >= 0 (agent-steps; 0 = off), got {steps!r}")
    return DreamerConfig.from_dict(agent), trainer


class DreamerTrainer:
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
    ) -> None:
        if curriculum_steps > 0 and not hasattr(env, "set_curriculum"):
            raise ValueError(
                f"agent.curriculum_steps={curriculum_steps}: {type(env).__name__} has no curriculum (avist_ma tasks "
                f"only)"
            )
        if cfg.action_repeat > 1:
            env = RepeatedRows(env, cfg.action_repeat)
        self.env, self.cfg, self.seed = env, cfg, int(seed)
        self.curriculum_steps = int(curriculum_steps)
        """Agent-steps over which the env's difficulty ramps from 0 to 1 (0: off), as PPO's
        ``agent.curriculum_steps``."""
        self.agent = DreamerAgent(cfg, env.obs_size, env.act_size, seed=seed)
        self.replay = Replay(env.rows, env.obs_size, env.act_size, cfg.replay_capacity)
        self.rng = np.random.default_rng(seed)
        self.agent_steps = 0
        self.owed = 0.0
        """Updates due at the train ratio and not yet made."""
        self.history: list[dict] = []
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.save_replay = save_replay
        self.env_config, self.trainer_config = env_config, trainer_config or {}
        self.writer = None
        self._returns: list[float] = []
        self._last_metrics: dict = {}
        self._on_log = None
        self.stop_requested: str | None = None
        """The signal's name once SIGINT or SIGTERM asked ``train`` to stop (it then checkpoints and raises)."""

    # ------------------------------------------------------------------ the loop
    def train(
        self,
        agent_steps: int,
        wall_seconds: float | None = None,
        save_every: int | None = None,
        log_every: int = 50,
        progress: bool = False,
        on_log=None,
    ) -> None:
        """Collect and learn until ``agent_steps`` more agent-steps (or ``wall_seconds``) have passed.

        ``on_log(row)``, if given, is called with each new history row (every ``log_every`` updates). SIGINT or
        SIGTERM (with a run folder) ends it after the current step: ``checkpoint.pt`` is written, then
        KeyboardInterrupt.
        """
        self._on_log = on_log
        self.stop_requested = None
        with stop_on_signal(self._request_stop, enabled=self.run_dir is not None):
            self._train(agent_steps, wall_seconds, save_every, log_every, progress)
        if self.stop_requested:
            raise stopped(self.stop_requested, self.agent_steps, self.run_dir / "checkpoint.pt")

    def _request_stop(self, signal_name: str) -> None:
        self.stop_requested = signal_name

    def _train(
        self, agent_steps: int, wall_seconds: float | None, save_every: int | None, log_every: int, progress: bool
    ) -> None:
        env, cfg, agent = self.env, self.cfg, self.agent
        per_update = cfg.batch_size * cfg.batch_length
        steps_per_call = env.rows * cfg.action_repeat  # agent-steps of one env.step
        obs = env.reset()
        first = np.ones(env.rows, bool)
        reward = np.zeros(env.rows, np.float32)
        running = np.zeros(env.rows)
        state = agent.initial_state(env.rows)
        goal = self.agent_steps + int(agent_steps)
        t0 = time.perf_counter()
        wall0 = self.history[-1]["wall_s"] if self.history else 0.0  # the run's wall time counts on across resumes
        next_save = (self.agent_steps // save_every + 1) * save_every if save_every else None
        bar = progress_bar("dreamer", goal - self.agent_steps, "step", wall_seconds) if progress else None
        logs: list[dict] = []
        while (
            self.agent_steps < goal
            and not self.stop_requested
            and (wall_seconds is None or time.perf_counter() - t0 < wall_seconds)
        ):
            if self.curriculum_steps > 0:  # from the agent-steps done, so a resumed run picks up where it was
                env.set_curriculum(min(1.0, self.agent_steps / self.curriculum_steps))
            action, state = agent.act(torch.as_tensor(obs), state, torch.as_tensor(first), explore=True)
            action = action.numpy()
            self.replay.add(
                np.arange(env.rows),
                obs=obs,
                action=action,
                reward=reward,
                is_first=first,
                is_last=np.zeros(env.rows, bool),
                is_terminal=np.zeros(env.rows, bool),
            )
            out = env.step(action)
            logs.append(out.log)
            ended = np.flatnonzero(out.last)
            if len(ended):
                self.replay.add(
                    ended,
                    obs=out.final_obs[ended],
                    action=np.zeros((len(ended), env.act_size), np.float32),
                    reward=out.reward[ended],
                    is_first=np.zeros(len(ended), bool),
                    is_last=np.ones(len(ended), bool),
                    is_terminal=out.terminal[ended],
                )
            running += out.reward / env.reward_scale
            self._returns.extend(running[ended].tolist())
            running[ended] = 0.0 if out.start_reward is None else out.start_reward[ended] / env.reward_scale
            obs, first = out.obs, out.last.copy()
            reward = np.where(out.last, 0.0, out.reward).astype(np.float32)
            self.agent_steps += steps_per_call
            if self.agent_steps >= cfg.train_start and self.replay.can_sample(cfg.batch_length):
                self.owed += cfg.train_ratio * steps_per_call / per_update
                while self.owed >= 1.0:
                    self._last_metrics = self.update()
                    self.owed -= 1.0
                    if self.agent.updates % log_every == 0:
                        self._log(logs, wall0 + time.perf_counter() - t0)
                        logs = []
            if bar is not None:
                bar.update(
                    steps_per_call if wall_seconds is None else min(time.perf_counter() - t0, wall_seconds) - bar.n
                )
                if self.history:
                    bar.set_postfix(ret=f"{self.history[-1]['mean_return']:.1f}", upd=self.agent.updates)
            if next_save is not None and self.agent_steps >= next_save and self.run_dir is not None:
                self.save(self.run_dir / "checkpoint.pt")  # the whole state, replay included: a crash loses little
                self.save(self.run_dir / f"model_{self.agent_steps}.pt", replay=False)  # light snapshots to keep
                next_save += save_every
        if bar is not None:
            bar.close()
        self._log(logs, wall0 + time.perf_counter() - t0)
        if self.run_dir is not None:
            self.save(self.run_dir / "checkpoint.pt")

    def update(self) -> dict:
        batch = self.replay.sample(self.cfg.batch_size, self.cfg.batch_length, self.rng)
        return self.agent.update(batch)

    def _log(self, logs: list[dict], wall: float) -> None:
        window = max(10, self.env.rows)  # the latest episodes: one per row, at least 10
        ret = (
            float(np.mean(self._returns[-window:]))
            if self._returns
            else (self.history[-1]["mean_return"] if self.history else float("nan"))
        )
        self._returns = self._returns[-window:]
        env_means = (
            {k: float(np.mean([d[k] for d in logs if k in d])) for k in {k for d in logs for k in d}} if logs else {}
        )
        row = {
            "updates": self.agent.updates,
            "agent_steps": self.agent_steps,
            "wall_s": round(wall, 3),
            "mean_return": ret,
            "coverage": env_means.get("coverage", float("nan")),
            "goal_distance": env_means.get("goal_distance", float("nan")),
        }
        self.history.append(row)
        if self._on_log is not None:
            self._on_log(row)
        if self.run_dir is not None:
            if self.writer is None:
                from torch.utils.tensorboard import SummaryWriter

                self.writer = SummaryWriter(str(self.run_dir))
            step = self.agent_steps
            for key, value in {
                **self._last_metrics,
                **{f"env/{k}": v for k, v in env_means.items()},
                "episode/return": ret,
            }.items():
                if np.isfinite(value):
                    self.writer.add_scalar(key if "/" in key else f"train/{key}", value, step)
            self.writer.flush()

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: str | Path, replay: bool | None = None) -> Path:
        """Write a checkpoint atomically; ``replay`` (default: ``save_replay``) includes the replay."""
        replay = self.save_replay if replay is None else replay
        state = {
            "format": CHECKPOINT_FORMAT,
            "algo": "dreamer",
            "config": dataclasses.asdict(self.cfg),
            "seed": self.seed,
            "obs_size": self.env.obs_size,
            "act_size": self.env.act_size,
            "rows": self.env.rows,
            "agent": self.agent.checkpoint_state(),
            "rng": self.rng.bit_generator.state,
            "agent_steps": self.agent_steps,
            "owed": self.owed,
            "history": self.history,
            "env": self.env_config,
            "trainer": self.trainer_config,
            "replay": self.replay.state_dict() if replay else None,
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
        self.agent.load_checkpoint_state(state["agent"])
        if state["replay"] is not None:
            self.replay.load_state_dict(state["replay"])
        self.rng.bit_generator.state = state["rng"]
        self.agent_steps, self.owed, self.history = (
            int(state["agent_steps"]),
            float(state["owed"]),
            list(state["history"]),
        )

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def check_agent_config(agent: dict) -> None:
    """A ValueError naming the bad ``agent.<key>`` (the learner registry's check)."""
    split_agent_config(agent)


def wrote(state) -> bool:
    """Whether a loaded checkpoint file is a Dreamer one of this package."""
    return isinstance(state, dict) and state.get("algo") == "dreamer" and state.get("format") == CHECKPOINT_FORMAT


def checkpoint_summary(state: dict) -> dict:
    return {"env": state["env"], "history": state["history"], "agent_steps": int(state["agent_steps"])}


def read_checkpoint(path: str | Path) -> dict:
    from avist_ma.agents.checkpoint_file import load_learner_file

    return load_learner_file(path, wrote, "dreamer", "Dreamer")


# ----------------------------------------------------------------------------- avist_ma tasks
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
    """Train (or resume) Dreamer on the batched core, rows = envs x agents; returns ``run_dir / "checkpoint.pt"``."""
    from avist_ma.envs.config_io import env_config_to_dict
    from avist_ma.envs.rows import AvistRows

    cfg, settings = split_agent_config(agent)
    done = int(read_checkpoint(resume)["agent_steps"]) if resume is not None else 0
    # a resumed run starts fresh episodes, seeded apart from the ones already flown
    env = AvistRows(
        env_config, n_envs=int(settings["n_envs"]), seed=seed + done, reward_scale=float(settings["reward_scale"])
    )
    trainer = DreamerTrainer(
        env,
        cfg,
        seed=seed,
        run_dir=run_dir,
        save_replay=bool(settings["save_replay"]),
        env_config=env_config_to_dict(env_config),
        trainer_config=settings,
        curriculum_steps=int(settings["curriculum_steps"]),
    )
    if resume is not None:
        trainer.load(resume)
    steps = int(agent_steps if agent_steps is not None else settings["agent_steps"])
    wall_seconds = wall_seconds if wall_seconds is not None else settings["wall_seconds"]
    try:
        trainer.train(
            steps,
            wall_seconds=wall_seconds,
            save_every=int(settings["save_every"]),
            log_every=int(settings["log_every"]),
            progress=progress,
            on_log=on_log,
        )
    finally:
        trainer.close()
        env.close()
    return Path(run_dir) / "checkpoint.pt"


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
            is_first = torch.full((n * k,), bool(first))
            action, self.state = self.agent.act(
                torch.as_tensor(obs.reshape(n * k, d), dtype=torch.float32), state, is_first, explore=False
            )
            self.action = action.double().numpy().reshape(n, k, -1)
        self.calls += 1
        return self.action.copy()

    __call__ = act


def load_policy(path: str | Path) -> DreamerPolicy:
    from avist_ma.envs.config_io import env_config_from_dict

    state = read_checkpoint(path)
    agent = DreamerAgent(
        DreamerConfig.from_dict(state["config"]), state["obs_size"], state["act_size"], seed=int(state["seed"])
    )
    agent.load_checkpoint_state(state["agent"])
    agent.eval()
    env_config = env_config_from_dict(state["env"]) if state.get("env") else None
    return DreamerPolicy(agent, env_config, int(state["agent_steps"]))
