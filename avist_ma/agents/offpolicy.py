"""The training loop the off-policy row learners (DreamerV3, TD3) share: act, record, learn, log, checkpoint.

:class:`OffPolicyTrainer` runs the loop over fixed rows (:class:`~avist_ma.envs.adapters.rows.AvistRows`: envs x
agents): the curriculum, episode returns, the progress bar, TensorBoard scalars, atomic checkpoints every
``save_every`` agent-steps (``checkpoint.pt`` with the replay, ``model_<agent_steps>.pt`` without) and at the end,
exact resume, and stopping on SIGINT or SIGTERM after the current step with the checkpoint written. A learner
subclasses it with what is its own: how it acts and records a step (:meth:`~OffPolicyTrainer.collect`), when it
learns (:meth:`~OffPolicyTrainer.learn`), what its checkpoint holds beyond the loop's counters
(:meth:`~OffPolicyTrainer.learner_state`) and which scalars it logs.

The envs are not part of a checkpoint: a resumed run starts fresh episodes (seeded from the seed and the step count).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from avist_ma.agents.training import (
    CHECKPOINT_FORMAT,
    TrainingStopped,
    load_learner_file,
    progress_bar,
    stop_on_signal,
    written_by,
)
from avist_ma.cache import atomic_write


class OffPolicyTrainer:
    """The loop over ``env``'s rows; subclasses set :attr:`algo` and give the learner's own steps."""

    algo: str = ""
    """The learner's registry name, written into its checkpoints."""
    label: str = ""
    """The learner's name in messages (``TD3``, ``Dreamer``)."""
    log_every_steps: int | None = None
    """Log a history row every this many agent-steps (None: the learner logs from :meth:`learn`)."""
    save_every: int | None = None
    """Checkpoint every this many agent-steps when :meth:`train` is given none (None: at the end only)."""

    def __init__(
        self,
        env,
        seed: int = 0,
        run_dir: str | Path | None = None,
        env_config: dict | None = None,
        curriculum_steps: int = 0,
        save_replay: bool = True,
    ) -> None:
        if curriculum_steps > 0 and not hasattr(env, "set_curriculum"):
            raise ValueError(
                f"agent.curriculum_steps={curriculum_steps}: {type(env).__name__} has no curriculum (avist_ma tasks "
                f"only)"
            )
        self.env, self.seed = env, int(seed)
        self.curriculum_steps = int(curriculum_steps)
        """Agent-steps over which the env's difficulty ramps from 0 to 1 (0: off), as PPO's
        ``agent.curriculum_steps``."""
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.env_config = env_config
        self.save_replay = save_replay
        self.agent_steps = 0
        self.history: list[dict] = []
        """One row per log: updates, agent-steps, wall seconds, mean return, coverage, goal distance."""
        self.writer = None
        self.stop_requested: str | None = None
        """The signal's name once SIGINT or SIGTERM asked ``train`` to stop (it then checkpoints and raises)."""
        self._returns: list[float] = []
        self._logs: list[dict] = []
        self._on_log: Callable[[dict], None] | None = None
        self._wall0, self._t0 = 0.0, time.perf_counter()  # the run's wall time before this train call, and its start

    # ------------------------------------------------------------------ what a learner gives
    @property
    def updates(self) -> int:
        """Gradient updates made so far."""
        raise NotImplementedError

    @property
    def steps_per_call(self) -> int:
        """Agent-steps of one :meth:`collect`."""
        return self.env.rows

    def begin(self, obs: np.ndarray) -> None:
        """Start of a :meth:`train` call, with the env's first observations [R, D] (recurrent state, ...)."""

    def collect(self, obs: np.ndarray):
        """Act on ``obs`` [R, D], step the env, record the transition; return the env's step output."""
        raise NotImplementedError

    def learn(self) -> None:
        """Learn after a collected step (as many updates as are due); may call :meth:`log_now`."""
        raise NotImplementedError

    def set_log_every(self, every: int) -> None:
        """Log a history row every ``every`` agent-steps (a learner that logs by updates counts those instead)."""
        self.log_every_steps = every

    def learner_scalars(self) -> dict[str, float]:
        """The learner's TensorBoard scalars since the last log, by full tag."""
        return {}

    def learner_state(self, replay: bool) -> dict:
        """What a checkpoint holds of the learner (the replay only if ``replay``), merged into its top level."""
        raise NotImplementedError

    def load_learner_state(self, state: dict, path: Path) -> None:
        """Restore :meth:`learner_state` from a loaded checkpoint."""
        raise NotImplementedError

    # ------------------------------------------------------------------ the loop
    def train(
        self,
        agent_steps: int,
        wall_seconds: float | None = None,
        save_every: int | None = None,
        progress: bool = False,
        on_log: Callable[[dict], None] | None = None,
        log_every: int | None = None,
    ) -> None:
        """Collect and learn until ``agent_steps`` more agent-steps (or ``wall_seconds``) have passed.

        ``on_log(row)``, if given, is called with each new history row; ``log_every`` sets the learner's log cadence
        (:meth:`set_log_every`). SIGINT or SIGTERM (with a run folder) ends it after the current step:
        ``checkpoint.pt`` is written, then :class:`TrainingStopped`.
        """
        self._on_log, self.stop_requested = on_log, None
        if log_every is not None:
            self.set_log_every(int(log_every))
        save_every = save_every if save_every is not None else self.save_every
        with stop_on_signal(self._request_stop, enabled=self.run_dir is not None):
            self._loop(int(agent_steps), wall_seconds, save_every, progress)
        if self.stop_requested:
            raise TrainingStopped(self.stop_requested, self.agent_steps, self.run_dir / "checkpoint.pt")

    def _request_stop(self, signal_name: str) -> None:
        self.stop_requested = signal_name

    def _loop(self, agent_steps: int, wall_seconds: float | None, save_every: int | None, progress: bool) -> None:
        env = self.env
        obs = env.reset()
        self.begin(obs)
        running = np.zeros(env.rows)
        goal, t0 = self.agent_steps + agent_steps, time.perf_counter()
        self._wall0 = self.history[-1]["wall_s"] if self.history else 0.0  # wall time counts on across resumes
        self._t0 = t0
        next_save = (self.agent_steps // save_every + 1) * save_every if save_every else None
        every = self.log_every_steps
        next_log = (self.agent_steps // every + 1) * every if every else None
        bar = progress_bar(self.algo, goal - self.agent_steps, "step", wall_seconds) if progress else None
        self._logs = []
        while (
            self.agent_steps < goal
            and not self.stop_requested
            and (wall_seconds is None or time.perf_counter() - t0 < wall_seconds)
        ):
            if self.curriculum_steps > 0:  # from the agent-steps done, so a resumed run picks up where it was
                env.set_curriculum(min(1.0, self.agent_steps / self.curriculum_steps))
            out = self.collect(obs)
            self._logs.append(out.log)
            running += out.reward / env.reward_scale
            ended = np.flatnonzero(out.last)
            self._returns.extend(running[ended].tolist())
            running[ended] = 0.0 if out.start_reward is None else out.start_reward[ended] / env.reward_scale
            obs = out.obs
            self.agent_steps += self.steps_per_call
            self.learn()
            if bar is not None:
                elapsed = time.perf_counter() - t0
                bar.update(self.steps_per_call if wall_seconds is None else min(elapsed, wall_seconds) - bar.n)
                if self.history:
                    bar.set_postfix(ret=f"{self.history[-1]['mean_return']:.1f}", upd=self.updates)
            if next_log is not None and self.agent_steps >= next_log:
                self.log_now()
                next_log += every
            if next_save is not None and self.agent_steps >= next_save and self.run_dir is not None:
                self.save(self.run_dir / "checkpoint.pt")  # the whole state, replay included: a crash loses little
                self.save(self.run_dir / f"model_{self.agent_steps}.pt", replay=False)  # light snapshots to keep
                next_save += save_every
        if bar is not None:
            bar.close()
        if self._logs or not self.history:
            self.log_now()
        if self.run_dir is not None:
            self.save(self.run_dir / "checkpoint.pt")

    # ------------------------------------------------------------------ logs
    def log_now(self) -> None:
        """A history row (and TensorBoard scalars) from the steps since the last one."""
        logs, self._logs = self._logs, []
        window = max(10, self.env.rows)  # the latest episodes: one per row, at least 10
        if self._returns:
            ret = float(np.mean(self._returns[-window:]))
        else:
            ret = self.history[-1]["mean_return"] if self.history else float("nan")
        self._returns = self._returns[-window:]
        env_means = {k: float(np.mean([d[k] for d in logs if k in d])) for k in {k for d in logs for k in d}}
        row = {
            "updates": self.updates,
            "agent_steps": self.agent_steps,
            "wall_s": round(self._wall0 + time.perf_counter() - self._t0, 3),
            "mean_return": ret,
            "coverage": env_means.get("coverage", float("nan")),
            "goal_distance": env_means.get("goal_distance", float("nan")),
        }
        learner = self.learner_scalars()
        self.history.append(row)
        if self._on_log is not None:
            self._on_log(row)
        if self.run_dir is not None:
            if self.writer is None:
                from torch.utils.tensorboard import SummaryWriter

                self.writer = SummaryWriter(str(self.run_dir))
            scalars = {**learner, **{f"env/{k}": v for k, v in env_means.items()}, "episode/return": ret}
            for key, value in scalars.items():
                if np.isfinite(value):
                    self.writer.add_scalar(key, value, self.agent_steps)
            self.writer.flush()

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: str | Path, replay: bool | None = None) -> Path:
        """Write a checkpoint atomically; ``replay`` (default: ``save_replay``) includes the replay."""
        replay = self.save_replay if replay is None else replay
        state = {
            "format": CHECKPOINT_FORMAT,
            "algo": self.algo,
            "seed": self.seed,
            "obs_size": self.env.obs_size,
            "act_size": self.env.act_size,
            "rows": self.env.rows,
            "agent_steps": self.agent_steps,
            "history": self.history,
            "env": self.env_config,
            **self.learner_state(replay),
        }
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, lambda fh: torch.save(state, fh))
        return path

    def load(self, path: str | Path) -> None:
        """Continue from a checkpoint of this learner on rows of the same shape (a clear error otherwise)."""
        path = Path(path)
        state = load_learner_file(path, written_by(self.algo), self.algo, self.label)
        env = self.env
        if (state["obs_size"], state["act_size"], state["rows"]) != (env.obs_size, env.act_size, env.rows):
            raise ValueError(
                f"{path}: checkpoint is for obs {state['obs_size']}, actions {state['act_size']}, {state['rows']} "
                f"rows; this env has {env.obs_size}, {env.act_size}, {env.rows}"
            )
        self.load_learner_state(state, path)
        self.agent_steps, self.history = int(state["agent_steps"]), list(state["history"])

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def train_on_rows(
    make_trainer: Callable,
    read_checkpoint: Callable,
    env_config,
    run_dir: str | Path,
    settings: dict,
    seed: int = 0,
    resume: str | Path | None = None,
    agent_steps: int | None = None,
    wall_seconds: float | None = None,
    progress: bool = True,
    on_log=None,
) -> Path:
    """The registry's ``train`` for a row learner: rows = envs x agents of ``env_config``, ``make_trainer(env,
    env_config_dict)`` builds the learner, ``settings`` its agent block with defaults; returns ``run_dir /
    "checkpoint.pt"``."""
    from avist_ma.envs.adapters.rows import AvistRows
    from avist_ma.envs.config_io import env_config_to_dict

    done = int(read_checkpoint(resume)["agent_steps"]) if resume is not None else 0
    # a resumed run starts fresh episodes, seeded apart from the ones already flown
    env = AvistRows(
        env_config, n_envs=int(settings["n_envs"]), seed=seed + done, reward_scale=float(settings["reward_scale"])
    )
    trainer = make_trainer(env, env_config_to_dict(env_config))
    if resume is not None:
        trainer.load(resume)
    steps = int(agent_steps if agent_steps is not None else settings["agent_steps"])
    try:
        trainer.train(
            steps,
            wall_seconds=wall_seconds if wall_seconds is not None else settings["wall_seconds"],
            save_every=int(settings["save_every"]),
            progress=progress,
            on_log=on_log,
        )
    finally:
        trainer.close()
        env.close()
    return Path(run_dir) / "checkpoint.pt"
