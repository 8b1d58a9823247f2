"""The value-map camera pointer as a learner of ``avist-ma train`` (``agent=value_map``;
``experiment=inspector_value_map`` is the recipe of docs/results.md).

Training is rounds of collection and regression (:mod:`avist_ma.agents.value_map` says why a regression):

1. a round flies ``n_envs`` episodes on each training target (``env.target_mix``, else ``env.target``), one batch
   of envs per target, and records every pointing (:class:`~avist_ma.agents.value_map.PointingRecorder`). The first
   round points uniformly at random; each later one flies the last fit, with probability ``explore`` a uniform
   pointing instead;
2. after each round a fresh value map is fit on every sample so far (``epochs``; ``discount`` above 0 fits returns).

The budget is ``agent_steps`` decisions (a batch flies n_envs x n_agents x decisions per episode), ``rounds`` (the
learner's own count) or ``wall_seconds``, checked after each batch; where it ends inside a round, that round's
samples are fit as they stand. ``checkpoint.pt`` is written atomically after every batch with every sample (each
camera image once: about 16 KB a pointing), the random pointer's generator and the fits, so a resumed run flies and
fits as the uninterrupted one did, bit for bit. SIGINT or SIGTERM stops after the batch in flight. Each round's map
is also kept as ``value_map_<agent_steps>.pt`` (:func:`~avist_ma.agents.value_map.load_value_map` reads it, and
``benchmarks/look_choices.py --value-maps``).

The seeds, on run seed s: batch i of round r flies envs seeded 2000 + 100 s + 10 r + i, the random pointer draws
from s, round r's pointer from s + 1000 r and every fit from s. ``benchmarks/learn_value_map.py`` trains each of its
seeds with this learner.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from avist_ma.agents.training import (
    CHECKPOINT_FORMAT,
    TrainingStopped,
    agent_settings,
    checkpoint_summary,
    integer_setting,
    load_learner_file,
    one_torch_thread,
    progress_bar,
    resolve_device,
    stop_on_signal,
    written_by,
)
from avist_ma.agents.value_map import (
    PointingRecorder,
    RandomPointer,
    ValueMap,
    ValueMapPointer,
    fit_value_map,
    fit_value_map_returns,
    save_value_map,
)
from avist_ma.cache import atomic_write

__all__ = ["ValueMapPolicy", "check_agent_config", "checkpoint_summary", "load_policy", "train", "wrote"]

DEFAULTS = {
    "n_envs": 12,
    "agent_steps": 230_400,
    "wall_seconds": None,
    "explore": 0.2,
    "eval_explore": 0.0,
    "epochs": 30,
    "hold_offset": 5.0,
    "discount": 0.0,
    "sweeps": 3,
    "sweep_epochs": 10,
    "width": 32,
    "learning_rate": 1.0e-3,
    "batch_size": 128,
    "device": "auto",
}
"""Every ``agent.<key>`` of ``configs/agent/value_map.yaml`` with its default."""


def settings_from(agent: dict) -> dict:
    """The ``agent`` block with defaults filled in; a ValueError naming the first bad ``agent.<key>``."""
    s = agent_settings(agent, DEFAULTS)
    for key in ("n_envs", "agent_steps", "epochs", "sweeps", "sweep_epochs", "width", "batch_size"):
        s[key] = integer_setting(s, key, 0 if key == "sweeps" else 1)
    for key in ("explore", "eval_explore"):
        if isinstance(s[key], bool) or not 0.0 <= float(s[key]) <= 1.0:
            raise ValueError(f"agent.{key} is a probability in [0, 1], got {s[key]!r}")
    if not 0.0 <= float(s["discount"]) < 1.0:
        raise ValueError(f"agent.discount must be in [0, 1) (0: fit each pointing's rate), got {s['discount']!r}")
    for key, low in (("hold_offset", 0.0), ("learning_rate", None)):
        value = float(s[key])
        if not np.isfinite(value) or (value < low if low is not None else value <= 0):
            bound = f">= {low}" if low is not None else "> 0"
            raise ValueError(f"agent.{key} must be a finite number {bound}, got {s[key]!r}")
    if s["wall_seconds"] is not None and not float(s["wall_seconds"]) > 0:
        raise ValueError(f"agent.wall_seconds must be a positive number of seconds or null, got {s['wall_seconds']!r}")
    resolve_device(s["device"])  # a clear error now, naming agent.device
    return s


def check_agent_config(agent: dict) -> None:
    """A ValueError naming the bad ``agent.<key>`` (the learner registry's check)."""
    settings_from(agent)


def check_env_config(env_config) -> None:
    """A ValueError naming the env keys the value map needs: it points over the panorama of the look inspector."""
    want = {
        "env.task": (env_config.task, "inspect"),
        "env.goal": (env_config.goal, "learned"),
        "env.inspector.action": (env_config.inspector.action, "look"),
        "env.inspector.look_field": (env_config.inspector.look_field, "sphere"),
        "env.images.field": (env_config.images.field, "sphere"),
    }
    wrong = [f"{key}={got!r}" for key, (got, need) in want.items() if got != need]
    if wrong or not {"depth", "seen", "segmentation"} & set(env_config.images.channels):
        raise ValueError(
            f"agent=value_map points over the camera panorama: it needs env.task=inspect, env.goal=learned, "
            f"env.inspector.action=look, env.inspector.look_field=sphere, env.images.field=sphere and ray channels in "
            f"env.images.channels (experiment=inspector_value_map sets them); got {', '.join(wrong) or 'no channels'}"
        )


def training_targets(env_config) -> tuple[str, ...]:
    return tuple(env_config.target_mix) or (env_config.target,)


# ----------------------------------------------------------------------------- one batch of episodes
def fly_batch(env_config, pointer, n_envs: int, seed: int) -> dict:
    """``n_envs`` episodes of ``env_config`` (one target, no auto reset) flown by ``pointer``: the mean episode
    return per agent, the median final reachable coverage, the mean delta-v per craft and the collisions."""
    from avist_ma.envs.factory import build_core

    env = build_core(replace(env_config, auto_reset=False, target_mix=()), n_envs=n_envs, seed=seed)
    try:
        obs = env.reset()
        pointer.reset()
        returns, collisions = np.zeros((env.n_envs, env.n_agents)), 0
        for _ in range(env.max_steps):
            res = env.step(np.asarray(pointer.act(env, obs), dtype=np.float64))
            obs, returns = res.observation, returns + res.reward
            collisions += int(res.terminated.sum())
        return {
            "mean_return": float(returns.mean()),
            "coverage": float(np.median(env.coverage.coverage_reachable())),
            "delta_v": float(env.world.fuel_delta_v.mean()),
            "collisions": collisions,
            "decisions": env.n_envs * env.n_agents * env.max_steps,
        }
    finally:
        env.close()


def fit(recorder: PointingRecorder, s: dict, seed: int, device) -> tuple[ValueMap, list[float]]:
    """A fresh value map of every sample so far (the rate, or with ``discount`` the return)."""
    if not recorder.samples:
        raise ValueError(
            "agent=value_map: no pointing finished its hold in the episodes flown so far; a craft points again only "
            "once it reaches its viewpoint, so fly longer episodes (env.episode_seconds) or more (agent.n_envs)"
        )
    common = dict(seed=seed, width=s["width"], learning_rate=s["learning_rate"], batch=s["batch_size"], device=device)
    if s["discount"] == 0:
        images, actions, rates = recorder.arrays(s["hold_offset"])
        return fit_value_map(images, actions, rates, epochs=s["epochs"], **common)
    images, actions, areas, seconds, after = recorder.transitions()
    return fit_value_map_returns(
        images, actions, areas, seconds, after, s["discount"], s["sweeps"], s["epochs"], s["sweep_epochs"], **common
    )


# ----------------------------------------------------------------------------- the registry's functions
wrote = written_by("value_map")


def read_checkpoint(path: str | Path) -> dict:
    return load_learner_file(path, wrote, "value_map", "value-map")


def _weights(net: ValueMap | None):
    return None if net is None else {"channels": net.channels, "width": net.width, "weights": net.state_dict()}


def _net(saved) -> ValueMap | None:
    if saved is None:
        return None
    net = ValueMap(saved["channels"], saved["width"])
    net.load_state_dict(saved["weights"])
    return net.eval()


class ValueMapRun:
    """One training run's state, all that ``checkpoint.pt`` holds: every sample, the random pointer's generator, the
    last fit (``net``), the fit the round in progress flies (``pointer_net``) and the counters."""

    def __init__(self, env_config, settings: dict, seed: int, run_dir: str | Path) -> None:
        self.env_config, self.s, self.seed = env_config, settings, int(seed)
        self.device = resolve_device(settings["device"])
        self.targets, self.path = training_targets(env_config), Path(run_dir) / "checkpoint.pt"
        self.random, self.recorder = RandomPointer(seed), PointingRecorder(None)
        self.agent_steps, self.batches, self.fitted, self.history = 0, 0, 0, []
        self.net: ValueMap | None = None
        self.pointer_net: ValueMap | None = None

    def load(self, path: str | Path) -> None:
        """Continue the run of checkpoint ``path``: a clear error unless it has this run's envs, targets and seed."""
        state = read_checkpoint(path)
        for key, now in (("n_envs", self.s["n_envs"]), ("targets", list(self.targets)), ("seed", self.seed)):
            if state[key] != now:
                raise ValueError(f"{path}: its run has {key}={state[key]!r}, this one {now!r}; resume with the same")
        self.recorder.load_state(state["samples"])
        self.random.state = state["random"]
        self.agent_steps, self.batches = int(state["agent_steps"]), int(state["batches"])
        self.history, self.fitted = list(state["history"]), int(state["fitted"])
        self.net, self.pointer_net = _net(state["net"]), _net(state["pointer_net"])

    def save(self) -> None:
        from avist_ma.envs.config_io import env_config_to_dict

        state = {
            "format": CHECKPOINT_FORMAT,
            "algo": "value_map",
            "seed": self.seed,
            "settings": self.s,
            "n_envs": self.s["n_envs"],
            "targets": list(self.targets),
            "env": env_config_to_dict(self.env_config),
            "agent_steps": self.agent_steps,
            "batches": self.batches,
            "history": self.history,
            "samples": self.recorder.state(),
            "random": self.random.state,
            "net": _weights(self.net),
            "pointer_net": _weights(self.pointer_net),
            "fitted": self.fitted,
        }
        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(self.path, lambda fh: torch.save(state, fh))

    def batch(self, budget_spent) -> dict:
        """Flies the next batch and fits where its round ends, or where ``budget_spent()`` says so after it and the
        samples have no fit yet; returns its history row."""
        round_, i = divmod(self.batches, len(self.targets))
        self.recorder.pointer = self.random
        if self.pointer_net is not None:
            self.recorder.pointer = ValueMapPointer(self.pointer_net, self.s["explore"], self.seed + 1000 * round_)
        began = time.perf_counter()
        with one_torch_thread():  # acting: the env's rollout keeps the cores
            config = replace(self.env_config, target=self.targets[i], target_mix=())
            flown = fly_batch(config, self.recorder, self.s["n_envs"], 2000 + 100 * self.seed + 10 * round_ + i)
        self.agent_steps, self.batches = self.agent_steps + flown.pop("decisions"), self.batches + 1
        row = {"iteration": self.batches, "round": round_, "target": self.targets[i], "agent_steps": self.agent_steps}
        row.update(flown, fly_s=round(time.perf_counter() - began, 3))
        unfit = self.net is None or self.fitted < len(self.recorder.samples)
        if i == len(self.targets) - 1 or (unfit and budget_spent()):
            began = time.perf_counter()
            self.net, losses = fit(self.recorder, self.s, self.seed, self.device)
            self.fitted = len(self.recorder.samples)
            row.update(fit_loss=losses[-1], fit_loss_first=losses[0], fit_s=round(time.perf_counter() - began, 3))
            if i == len(self.targets) - 1:
                self.pointer_net = self.net  # the next round flies it; each round's map is kept
                info = {"seed": self.seed, "round": round_, "agent_steps": self.agent_steps, "pointings": self.fitted}
                info["settings"] = self.s
                save_value_map(self.path.parent / f"value_map_{self.agent_steps}.pt", self.net, info)
        row["pointings"] = len(self.recorder.samples)
        return row


def train(
    env_config,
    agent: dict,
    run_dir: str | Path,
    seed: int = 0,
    resume: str | Path | None = None,
    agent_steps: int | None = None,
    rounds: int | None = None,
    wall_seconds: float | None = None,
    progress: bool = True,
    on_log=None,
) -> Path:
    """Collect and fit (or resume: ``resume=CKPT``) until ``agent_steps`` more decisions, or until ``rounds`` more
    rounds have ended (a round in progress counts as the first), or ``wall_seconds``; returns ``run_dir /
    "checkpoint.pt"``. ``on_log(row)`` is called with each history row (one per batch)."""
    if agent_steps is not None and rounds is not None:
        raise ValueError("give agent_steps= or rounds=, not both")
    if rounds is not None and (isinstance(rounds, bool) or int(rounds) != rounds or rounds < 1):
        raise ValueError(f"rounds= must be an integer >= 1, got {rounds!r}")
    s = settings_from(agent)
    check_env_config(env_config)
    run = ValueMapRun(env_config, s, seed, run_dir)
    if resume is not None:
        run.load(resume)
    goal = run.agent_steps + int(agent_steps if agent_steps is not None else s["agent_steps"])
    n = len(run.targets)
    last_batch = None if rounds is None else (run.batches // n + int(rounds)) * n
    wall_seconds = wall_seconds if wall_seconds is not None else s["wall_seconds"]
    wall0, t0, stopped = (run.history[-1]["wall_s"] if run.history else 0.0), time.perf_counter(), []

    def spent() -> bool:
        counted = run.agent_steps >= goal if last_batch is None else run.batches >= last_batch
        return counted or (wall_seconds is not None and time.perf_counter() - t0 >= wall_seconds)

    total = goal - run.agent_steps if last_batch is None else last_batch - run.batches
    unit = "step" if last_batch is None else "batch"
    bar = progress_bar("value_map", total, unit, wall_seconds) if progress else None
    with stop_on_signal(stopped.append, enabled=True):
        while not spent() and not stopped:
            before = run.agent_steps
            row = run.batch(spent)
            row["wall_s"] = round(wall0 + time.perf_counter() - t0, 3)
            run.history.append(row)
            if on_log is not None:
                on_log(row)
            run.save()
            if bar is not None:
                step = run.agent_steps - before if last_batch is None else 1
                bar.update(step if wall_seconds is None else min(time.perf_counter() - t0, wall_seconds) - bar.n)
                bar.set_postfix(cov=f"{row['coverage']:.3f}", pts=row["pointings"])
    if bar is not None:
        bar.close()
    if not run.history:
        run.save()
    if stopped:
        raise TrainingStopped(stopped[0], run.agent_steps, run.path)
    return run.path


class ValueMapPolicy(ValueMapPointer):
    """A trained value map over a :class:`~avist_ma.envs.core.BatchedEnv`: each agent points at its best pixel (or,
    with ``agent.eval_explore``, at a seeded uniform draw that often)."""

    def __init__(self, net: ValueMap, env_config, agent_steps: int, explore: float, seed: int, device) -> None:
        super().__init__(net, explore, seed, device)
        self.env_config, self.agent_steps = env_config, int(agent_steps)

    __call__ = ValueMapPointer.act


def load_policy(path: str | Path, device: str = "cpu") -> ValueMapPolicy:
    """The checkpoint's last fit on ``device`` (``auto``, ``cpu``, ``cuda`` or ``cuda:N``); a clear error for a run
    stopped before its first fit."""
    from avist_ma.envs.config_io import env_config_from_dict

    state = read_checkpoint(path)
    if state["net"] is None:
        raise ValueError(f"{path}: the run stopped before its first fit; resume it (avist-ma train resume={path})")
    explore = state["settings"]["eval_explore"]
    env_config = env_config_from_dict(state["env"]) if state.get("env") else None
    net, device = _net(state["net"]), resolve_device(device, key="device")
    return ValueMapPolicy(net, env_config, state["agent_steps"], explore, state["seed"], device)
