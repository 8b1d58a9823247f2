"""PPO from rsl-rl-lib on the rsl-rl adapter: one policy shared by every agent (rows = envs x agents).

:class:`AvistRunner` is rsl-rl's ``OnPolicyRunner`` with three changes: checkpoints are
written atomically (temp file, then rename) and carry the env config, so a checkpoint alone
rebuilds its policy; the stored iteration count is the number of iterations done, so a
resumed run continues the count; and the learning loop can stop on a wall-clock budget or on
SIGINT / SIGTERM (after the current iteration, with ``checkpoint.pt`` written) and reports
progress on one line instead of rsl-rl's console block. The loop is rsl-rl's own, kept
line for line where it matters: its NaN/inf check on every env step, its abort of the log on
any error, its multi-GPU parameter broadcast. TensorBoard logs (losses,
reward components, collisions, coverage) are rsl-rl's.
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from rsl_rl.runners import OnPolicyRunner
from rsl_rl.utils import check_nan
from tensordict import TensorDict

from avist_ma.agents.cell_distribution import CellDistribution
from avist_ma.agents.choice_advantages import choice_advantages, choosing_column
from avist_ma.agents.pointer_cloning import clone_into, teacher_settings
from avist_ma.agents.ppo_config import ppo_device, train_cfg_from, with_images
from avist_ma.agents.training import (
    CHECKPOINT_FORMAT,
    HostToDevice,
    TrainingStopped,
    load_learner_file,
    one_torch_thread,
    progress_bar,
    resolve_device,
    stop_on_signal,
)
from avist_ma.cache import atomic_write
from avist_ma.envs.config import EnvConfig
from avist_ma.envs.config_io import env_config_from_dict, env_config_to_dict


class AvistRunner(OnPolicyRunner):
    """``OnPolicyRunner`` with atomic checkpoints, exact iteration counts and a wall-clock budget."""

    def __init__(
        self,
        env,
        train_cfg: dict,
        log_dir: str | None = None,
        device: str = "cpu",
        progress: bool = True,
        curriculum_steps: int = 0,
        choices_only: bool = False,
    ) -> None:
        with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl prints both networks
            super().__init__(env, copy.deepcopy(train_cfg), log_dir=log_dir, device=str(device))
        self.train_cfg = copy.deepcopy(train_cfg)
        self.to_device = HostToDevice(torch.device(self.device))
        """The env's observations, rewards and dones onto the learner's device (pinned buffers on CUDA)."""
        self.progress = progress
        self.history: list[dict] = []
        """One row per iteration: iteration, agent_steps, wall_s, mean_return, coverage."""
        self.agent_steps = 0
        self.stop_requested: str | None = None
        """The signal's name once SIGINT or SIGTERM asked ``learn`` to stop (it then checkpoints and raises)."""
        self.curriculum_steps = int(curriculum_steps)
        """The task's difficulty (``BatchedEnv.set_curriculum``) ramps from 0 to 1 over this many agent-steps (0:
        off)."""
        self.actor_held_until = 0
        """Iterations before this one update the critic alone (``agent.teacher.critic_iterations``)."""
        self.teacher: dict | None = None
        """With ``agent.teacher``, how the actor was cloned from a value map (kept in every checkpoint)."""
        self.choice_column = choosing_column(env.core) if choices_only else None
        """With ``agent.choices_only``, the observation's ``choosing`` column: the actor's loss counts those rows."""

    # ------------------------------------------------------------------ checkpoints
    def save(self, path: str, infos: dict | None = None) -> None:
        state = self.alg.save()
        state["iter"] = self.current_learning_iteration  # iterations done (see learn)
        state["infos"] = {
            "format": CHECKPOINT_FORMAT,
            "env": env_config_to_dict(self.env.cfg),
            "train_cfg": self.train_cfg,
            "agent_steps": self.agent_steps,
            "history": self.history,
            "teacher": self.teacher,
            **(infos or {}),
        }
        atomic_write(Path(path), lambda fh: torch.save(state, fh))
        self.logger.save_model(path, self.current_learning_iteration)

    def load(
        self, path: str, load_cfg: dict | None = None, strict: bool = True, map_location: str | None = None
    ) -> dict:
        infos = super().load(path, load_cfg, strict, map_location or self.device)  # any device's checkpoint
        self.agent_steps = int(infos.get("agent_steps", 0))
        self.history = list(infos.get("history", []))
        self.teacher = infos.get("teacher")
        self.actor_held_until = int((self.teacher or {}).get("critic_iterations", 0))
        return infos

    # ------------------------------------------------------------------ learning
    def learn(
        self, num_learning_iterations: int, init_at_random_ep_len: bool = False, wall_seconds: float | None = None
    ) -> None:
        """rsl-rl's loop (rollout, returns, update, log, save), stopping early once ``wall_seconds`` have passed.

        ``current_learning_iteration`` counts iterations done, so after a resume the next
        iteration is numbered one past the last saved one. SIGINT or SIGTERM (with a log folder) ends it
        after the current iteration: ``checkpoint.pt`` is written, then KeyboardInterrupt.
        """
        obs = self.env.get_observations().to(self.device)
        self.alg.train_mode()
        if self.is_distributed:  # rsl-rl's multi-GPU path: every rank starts from the same parameters
            self.alg.broadcast_parameters()
        with contextlib.redirect_stdout(io.StringIO()):  # rsl-rl announces its git-diff snapshot
            self.logger.init_logging_writer()
        start_it = self.current_learning_iteration
        total_it = start_it + num_learning_iterations
        t_start = time.perf_counter()
        wall0 = self.history[-1]["wall_s"] if self.history else 0.0  # the run's wall time counts on across resumes
        bar = progress_bar("ppo", num_learning_iterations, "it", wall_seconds) if self.progress else None
        rows = self.cfg["num_steps_per_env"] * self.env.num_envs * self.gpu_world_size  # every rank's rows
        scale = getattr(self.env, "reward_scale", 1.0)
        running = torch.zeros(self.env.num_envs)
        self._returns: list[float] = []
        self._goal_distance: list[float] = []
        self.stop_requested = None
        with stop_on_signal(self._request_stop, enabled=self.logger.writer is not None):
            self._learn(obs, start_it, total_it, t_start, wall0, bar, rows, scale, running, wall_seconds)
        if self.stop_requested:
            checkpoint = os.path.join(self.logger.log_dir, "checkpoint.pt")
            raise TrainingStopped(self.stop_requested, self.agent_steps, checkpoint)

    def _request_stop(self, signal_name: str) -> None:
        self.stop_requested = signal_name

    def _learn(
        self,
        obs,
        start_it: int,
        total_it: int,
        t_start: float,
        wall0: float,
        bar,
        rows: int,
        scale: float,
        running,
        wall_seconds: float | None,
    ) -> None:
        try:
            for it in range(start_it, total_it):
                self._apply_curriculum()
                start = time.time()
                obs = self._collect(obs, running, scale)
                collect_time = time.time() - start
                start = time.time()
                with one_torch_thread(), torch.inference_mode():
                    self.alg.compute_returns(obs)
                    if self.choice_column is not None:
                        st = self.alg.storage
                        choosing = st.observations["policy"][..., self.choice_column] > 0.5
                        st.advantages = choice_advantages(st.advantages, choosing)
                loss_dict = self._update(held=it < self.actor_held_until)
                bad = [k for k, v in loss_dict.items() if not np.isfinite(v)]
                if bad:
                    raise FloatingPointError(
                        f"PPO update {it + 1}: non-finite loss {bad} ({loss_dict}); "
                        "lower agent.algorithm.learning_rate or check the rewards' scale"
                    )
                learn_time = time.time() - start
                self.agent_steps += rows
                self.current_learning_iteration = it + 1
                row = self._history_row(it, wall0 + time.perf_counter() - t_start, rows / (collect_time + learn_time))
                self._log_iteration(it, start_it, total_it, collect_time, learn_time, loss_dict)
                if bar is not None:
                    bar.update(1 if wall_seconds is None else min(time.perf_counter() - t_start, wall_seconds) - bar.n)
                    bar.set_postfix(
                        ret=f"{row['mean_return']:.1f}", cov=f"{row['coverage']:.3f}", sps=f"{row['steps_per_s']:.0f}"
                    )
                if self.logger.writer is not None and (it + 1) % self.cfg["save_interval"] == 0:
                    self.save(os.path.join(self.logger.log_dir, f"model_{it + 1}.pt"))
                if self.stop_requested or (wall_seconds is not None and time.perf_counter() - t_start >= wall_seconds):
                    break
        except (
            BaseException
        ):  # as rsl-rl's loop: close the run as aborted (KeyboardInterrupt, a NaN, ...), then re-raise
            if bar is not None:
                bar.close()
            self.logger.abort_logging_writer()
            raise
        if bar is not None:
            bar.close()
        if self.logger.writer is not None:
            self.save(os.path.join(self.logger.log_dir, "checkpoint.pt"))
            self.logger.stop_logging_writer()

    def _update(self, held: bool) -> dict:
        """rsl-rl's PPO update; ``held``: of the critic alone (the actor's parameters take no gradient, so Adam leaves
        them as they are)."""
        if not held:
            return self.alg.update()
        flags = [(param, param.requires_grad) for param in self.alg.actor.parameters()]
        for param, _ in flags:
            param.requires_grad_(False)
        try:
            return self.alg.update()
        finally:
            for param, flag in flags:
                param.requires_grad_(flag)

    def _log_iteration(self, it, start_it, total_it, collect_time, learn_time, loss_dict) -> None:
        """rsl-rl's TensorBoard scalars of the iteration, without its console block."""
        with contextlib.redirect_stdout(io.StringIO()):
            self.logger.log(
                it=it,
                start_it=start_it,
                total_it=total_it,
                collect_time=collect_time,
                learn_time=learn_time,
                loss_dict=loss_dict,
                learning_rate=self.alg.learning_rate,
                action_std=self.alg.get_policy().output_std,
                rnd_weight=None,
            )

    def _collect(self, obs, running, scale: float):
        """One iteration's rollout (``num_steps_per_env`` env steps) into rsl-rl's storage; the last observations."""
        with one_torch_thread(), torch.inference_mode():  # idle OpenMP workers would slow the physics
            for _ in range(self.cfg["num_steps_per_env"]):
                actions = self.alg.act(obs)
                obs, rewards, dones, extras = self.env.step(actions.to(self.env.device))
                if self.cfg.get("check_for_nan", True):  # rsl-rl's own check: a NaN or inf stops training, named
                    check_nan(obs, rewards, dones)
                obs, rewards, dones = self._to_device(obs, rewards, dones)
                self.alg.process_env_step(obs, rewards, dones, extras)
                self.logger.process_env_step(rewards, dones, extras, None)
                running += rewards.cpu() / scale
                ended = dones.cpu() > 0
                self._returns.extend(running[ended].tolist())
                running[ended] = 0.0
                self._goal_distance.append(extras["log"].get("/goal_distance", float("nan")))
        return obs

    def _to_device(self, obs: TensorDict, rewards: torch.Tensor, dones: torch.Tensor):
        """The env's step output on the learner's device: each group through its own pinned buffer on CUDA."""
        if self.to_device.device.type == "cpu":
            return obs, rewards, dones
        groups = {name: self.to_device(name, value, value.dtype) for name, value in obs.items()}
        moved = TensorDict(groups, batch_size=obs.batch_size, device=self.device)
        return moved, self.to_device("rewards", rewards, rewards.dtype), self.to_device("dones", dones, dones.dtype)

    def _apply_curriculum(self) -> None:
        """Set the env's difficulty from the agent-steps done (so a resumed run picks up where it was)."""
        if self.curriculum_steps > 0:
            self.env.core.set_curriculum(min(1.0, self.agent_steps / self.curriculum_steps))

    def _history_row(self, it: int, wall: float, steps_per_s: float) -> dict:
        """Mean return (unscaled reward) of the episodes that ended in this iteration, and its goal distance."""
        ret = (
            float(np.mean(self._returns[-200:]))
            if self._returns
            else (self.history[-1]["mean_return"] if self.history else float("nan"))
        )
        self._returns = self._returns[-200:]
        cov = [e["/coverage"] for e in self.logger.ep_extras if "/coverage" in e]
        row = {
            "iteration": it + 1,
            "agent_steps": self.agent_steps,
            "wall_s": round(wall, 3),
            "mean_return": ret,
            "goal_distance": float(np.mean(self._goal_distance)),
            "coverage": float(np.mean(cov)) if cov else float("nan"),
            "steps_per_s": float(steps_per_s),
            "curriculum": self.env.core.curriculum,
        }
        self._goal_distance = []
        self.history.append(row)
        return row


# ----------------------------------------------------------------------------- inference
class PPOPolicy:
    """A trained actor as a policy over a :class:`~avist_ma.envs.core.BatchedEnv`: its mean actions [N, K, A] (with
    ``agent.actor.cells``, the most probable cell's centre), or with ``sample_seed`` actions drawn from its
    distribution as in training (seeded: the same seed, the same draws; a cell actor draws on the CPU)."""

    def __init__(
        self,
        actor,
        env_config: EnvConfig,
        iteration: int,
        agent_steps: int,
        obs_size: int | None = None,
        sample_seed: int | None = None,
    ) -> None:
        self.actor, self.env_config, self.iteration, self.agent_steps = actor, env_config, iteration, agent_steps
        self.obs_size = obs_size
        """Observation size the actor was trained on (None: not checked)."""
        self.sample_seed = sample_seed
        """None: the mean action; else the seed of the action noise (drawn afresh from it at each reset)."""
        self._noise = torch.Generator().manual_seed(sample_seed) if sample_seed is not None else None

    def reset(self) -> None:
        """A new episode: a recurrent actor (``agent.actor.rnn_type``) forgets its memory; sampled noise restarts."""
        self.actor.reset()
        if self._noise is not None:
            self._noise.manual_seed(self.sample_seed)

    def std(self) -> torch.Tensor:
        """The actor's action noise (rsl-rl's GaussianDistribution: one learned std per action), clamped as it is."""
        dist = self.actor.distribution
        if dist.std_type == "log":
            return torch.exp(dist.log_std_param.detach().clamp(*dist.log_std_range))
        return dist.std_param.detach().clamp(*dist.std_range)

    @torch.inference_mode()
    def act(self, env, obs: np.ndarray) -> np.ndarray:
        n, k, d = obs.shape
        if self.obs_size is not None and d != self.obs_size:
            raise ValueError(
                f"this PPO checkpoint's actor reads observations of size {self.obs_size}, the env gives {d}: "
                f"evaluate it on the env settings it was trained with (for an inspector, env.inspector.action, "
                f"observation, patches and viewpoints)"
            )
        rows = torch.as_tensor(obs.reshape(n * k, d), dtype=torch.float32)
        groups = {"policy": rows}
        if getattr(env, "images", None) is not None:  # an image actor also reads its CNN groups
            groups.update(
                {g: torch.as_tensor(v.reshape(n * k, *v.shape[2:])) for g, v in env.images.cnn_inputs().items()}
            )
        device = next(self.actor.parameters()).device
        td = TensorDict(groups, batch_size=[n * k]).to(device)
        dist = self.actor.distribution
        if self._noise is not None and isinstance(dist, CellDistribution):  # draws a cell, then a point in it
            dist.generator = self._noise
            action = self.actor(td, stochastic_output=True).cpu()
        else:
            action = self.actor(td).cpu()
            if self._noise is not None:
                action = action + self.std().cpu() * torch.randn(action.shape, generator=self._noise)
        return action.double().numpy().reshape(n, k, -1)

    __call__ = act


def check_agent_config(agent: dict) -> None:
    """A ValueError naming the bad ``agent.<key>`` (the learner registry's check)."""
    train_cfg_from(agent)
    teacher_settings(agent)


def wrote(state) -> bool:
    """Whether a loaded checkpoint file is a PPO one of this package."""
    infos = state.get("infos") if isinstance(state, dict) else None
    return isinstance(infos, dict) and infos.get("format") == CHECKPOINT_FORMAT and "actor_state_dict" in state


def checkpoint_summary(state: dict) -> dict:
    return {
        "env": state["infos"]["env"],
        "history": state["infos"]["history"],
        "agent_steps": int(state["infos"]["agent_steps"]),
    }


def read_checkpoint(path: str | Path) -> dict:
    return load_learner_file(path, wrote, "ppo")


def runner_for_checkpoint(
    path: str | Path,
    n_envs: int = 1,
    log_dir: str | None = None,
    env_config: EnvConfig | None = None,
    device: str = "cpu",
) -> AvistRunner:
    """A runner on a fresh rsl-rl env, with the checkpoint's models and optimizer loaded onto ``device``."""
    from avist_ma.envs.adapters.rsl_rl_env import AvistRslRlEnv

    state = read_checkpoint(path)
    cfg = env_config or env_config_from_dict(state["infos"]["env"])
    if (
        len(cfg.target_mix) > n_envs
    ):  # a runner that reads or exports the models needs the spaces, which a mix's targets share
        cfg = replace(cfg, target_mix=())
    env = AvistRslRlEnv(cfg, n_envs=n_envs, seed=0)
    trained = next((t.shape[1] for t in state.get("actor_state_dict", {}).values() if getattr(t, "ndim", 0) == 2), None)
    size = env.get_observations()["policy"].shape[1]
    if trained is not None and trained != size:
        env.close()
        raise ValueError(
            f"{path}: its actor takes {trained} observation values, the env it was trained on gives {size} "
            f"now (the task's observation layout changed since; train it again)"
        )
    runner = AvistRunner(
        env, state["infos"]["train_cfg"], log_dir=log_dir, device=resolve_device(device), progress=False
    )
    runner.load(str(path))
    return runner


def load_policy(path: str | Path, device: str = "cpu", sample_seed: int | None = None) -> PPOPolicy:
    """The checkpoint's actor on ``device`` (any device, whichever one it was trained on): deterministic, or with
    ``sample_seed`` drawing its actions (:class:`PPOPolicy`)."""
    state = read_checkpoint(path)
    runner = runner_for_checkpoint(path, device=device)
    actor = runner.get_inference_policy()
    obs_size = int(runner.env.get_observations()["policy"].shape[-1])
    runner.env.close()
    return PPOPolicy(
        actor,
        env_config_from_dict(state["infos"]["env"]),
        int(state["iter"]),
        int(state["infos"].get("agent_steps", 0)),
        obs_size,
        sample_seed,
    )


def export_policy(path: str | Path, out_dir: str | Path, fmt: str = "jit") -> Path:
    """Write the checkpoint's actor (with its observation normalizer) as TorchScript (``jit``) or ``onnx``."""
    if fmt not in ("jit", "onnx"):
        raise ValueError(f"export format must be 'jit' or 'onnx', got {fmt!r}")
    runner = runner_for_checkpoint(path)
    out_dir = Path(out_dir)
    if fmt == "jit":
        runner.export_policy_to_jit(str(out_dir), "policy.pt")
        out = out_dir / "policy.pt"
    else:
        runner.export_policy_to_onnx(str(out_dir), "policy.onnx")
        out = out_dir / "policy.onnx"
    runner.env.close()
    return out


# ----------------------------------------------------------------------------- training
def start_from_teacher(runner: AvistRunner, teacher: dict, seed: int, run_dir: Path, verbose: bool) -> None:
    """The actor as the value map's clone (agents/pointer_cloning.py), kept as ``model_0.pt``."""
    runner.teacher = clone_into(runner, teacher, seed)
    runner.actor_held_until = teacher["critic_iterations"]
    runner.save(str(run_dir / "model_0.pt"))
    if verbose:
        t = runner.teacher
        print(
            f"ppo: actor cloned from {t['checkpoint']}: {t['pointings']} pointings in {t['decisions']:,} "
            f"decisions, error {t['loss_before']:.3f} -> {t['loss']:.3f}",
            flush=True,
        )


def train(
    env_config: EnvConfig,
    agent: dict,
    run_dir: str | Path,
    seed: int = 0,
    resume: str | Path | None = None,
    iterations: int | None = None,
    wall_seconds: float | None = None,
    progress: bool = True,
    agent_steps: int | None = None,
) -> Path:
    """Train (or resume) PPO on the rsl-rl adapter; returns the path of the final ``checkpoint.pt`` in ``run_dir``.

    The budget: ``agent_steps`` (rounded up to whole iterations of ``num_steps_per_env`` x rows; all ranks' rows
    together where distributed) or else ``iterations``, and ``wall_seconds``; arguments before the agent block's.
    """
    from avist_ma.envs.adapters.rsl_rl_env import AvistRslRlEnv

    train_cfg = with_images(train_cfg_from(agent), env_config)
    teacher = teacher_settings(agent)
    device, rank, world = ppo_device(agent)
    wall_seconds = wall_seconds if wall_seconds is not None else agent.get("wall_seconds")
    torch.manual_seed(seed + rank)
    env = AvistRslRlEnv(
        env_config,
        n_envs=int(agent.get("n_envs", 64)),
        seed=seed + 1000 * rank,  # each rank its own episodes
        reward_scale=float(agent.get("reward_scale", 1.0)),
    )
    if agent_steps is not None and iterations is not None:
        env.close()
        raise ValueError("give PPO agent_steps= or iterations=, not both")
    steps = agent_steps if agent_steps is not None else agent.get("agent_steps")
    if steps is not None and iterations is None:
        iterations = math.ceil(int(steps) / (train_cfg["num_steps_per_env"] * env.num_envs * world))
    iterations = int(iterations if iterations is not None else agent.get("iterations", 1000))
    if iterations < 1:
        env.close()
        raise ValueError(f"agent.iterations must be >= 1, got {iterations}")
    env.stagger_episodes(seed + rank)
    run_dir = Path(run_dir)
    runner = AvistRunner(
        env,
        train_cfg,
        log_dir=str(run_dir),
        device=device,
        progress=progress and rank == 0,
        curriculum_steps=int(agent.get("curriculum_steps", 0)),
        choices_only=bool(agent.get("choices_only", False)),
    )
    if resume is not None:
        read_checkpoint(resume)  # a clear error before rsl-rl's
        runner.load(str(resume))
    elif teacher["checkpoint"] is not None:
        start_from_teacher(runner, teacher, seed, run_dir, verbose=progress and rank == 0)
    runner.learn(iterations, wall_seconds=wall_seconds)
    env.close()
    return run_dir / "checkpoint.pt"
