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
    checkpoint_summary,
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
    agent = {k: v for k, v in dict(agent).items() if k != "name"}
    unknown = sorted(set(agent) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"agent: unknown key(s) {[f'agent.{k}' for k in unknown]}; allowed: {sorted(DEFAULTS)}")
    s = {**DEFAULTS, **agent}
    for key, low in (("n_envs", 1), ("agent_steps", 1), ("epochs", 1), ("sweeps", 0), ("sweep_epochs", 1)):
        if s[key] is None or isinstance(s[key], bool) or int(s[key]) != s[key] or s[key] < low:
            raise ValueError(f"agent.{key} must be an integer >= {low}, got {s[key]!r}")
        s[key] = int(s[key])
    for key in ("width", "batch_size"):
        if isinstance(s[key], bool) or not isinstance(s[key], int) or s[key] < 1:
            raise ValueError(f"agent.{key} must be an integer >= 1, got {s[key]!r}")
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
    from avist_ma.envs.config_io import env_config_to_dict

    if agent_steps is not None and rounds is not None:
        raise ValueError("give agent_steps= or rounds=, not both")
    if rounds is not None and (isinstance(rounds, bool) or int(rounds) != rounds or rounds < 1):
        raise ValueError(f"rounds= must be an integer >= 1, got {rounds!r}")
    s = settings_from(agent)
    check_env_config(env_config)
    device = resolve_device(s["device"])
    targets, path = training_targets(env_config), Path(run_dir) / "checkpoint.pt"
    random_pointer, recorder = RandomPointer(seed), PointingRecorder(None)
    done, batches, history, net, pointer_net, fitted = 0, 0, [], None, None, 0
    if resume is not None:
        state = read_checkpoint(resume)
        for key, now in (("n_envs", s["n_envs"]), ("targets", list(targets)), ("seed", seed)):
            if state[key] != now:
                raise ValueError(f"{resume}: its run has {key}={state[key]!r}, this one {now!r}; resume with the same")
        recorder.load_state(state["samples"])
        random_pointer.state = state["random"]
        done, batches, history = int(state["agent_steps"]), int(state["batches"]), list(state["history"])
        net, pointer_net, fitted = _net(state["net"]), _net(state["pointer_net"]), int(state["fitted"])
    goal = done + int(agent_steps if agent_steps is not None else s["agent_steps"])
    last_batch = None if rounds is None else (batches // len(targets) + int(rounds)) * len(targets)

    def finished() -> bool:
        return done >= goal if last_batch is None else batches >= last_batch

    wall_seconds = wall_seconds if wall_seconds is not None else s["wall_seconds"]
    wall0, t0 = (history[-1]["wall_s"] if history else 0.0), time.perf_counter()
    stopped: list[str] = []

    def save() -> None:
        state = {
            "format": CHECKPOINT_FORMAT,
            "algo": "value_map",
            "seed": seed,
            "settings": s,
            "n_envs": s["n_envs"],
            "targets": list(targets),
            "env": env_config_to_dict(env_config),
            "agent_steps": done,
            "batches": batches,
            "history": history,
            "samples": recorder.state(),
            "random": random_pointer.state,
            "net": _weights(net),
            "pointer_net": _weights(pointer_net),
            "fitted": fitted,
        }
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, lambda fh: torch.save(state, fh))

    total = goal - done if last_batch is None else last_batch - batches
    unit = "step" if last_batch is None else "batch"
    bar = progress_bar("value_map", total, unit, wall_seconds) if progress else None
    with stop_on_signal(stopped.append, enabled=True):
        while not finished() and not stopped and (wall_seconds is None or time.perf_counter() - t0 < wall_seconds):
            round_, i = divmod(batches, len(targets))
            recorder.pointer = random_pointer
            if pointer_net is not None:
                recorder.pointer = ValueMapPointer(pointer_net, s["explore"], seed + 1000 * round_)
            began = time.perf_counter()
            with one_torch_thread():  # acting: the env's rollout keeps the cores
                flown = fly_batch(
                    replace(env_config, target=targets[i], target_mix=()),
                    recorder,
                    s["n_envs"],
                    2000 + 100 * seed + 10 * round_ + i,
                )
            decisions = flown.pop("decisions")
            done, batches = done + decisions, batches + 1
            row = {"iteration": batches, "round": round_, "target": targets[i], "agent_steps": done, **flown}
            row["fly_s"], began = round(time.perf_counter() - began, 3), time.perf_counter()
            ends = finished() or (wall_seconds is not None and time.perf_counter() - t0 >= wall_seconds)
            if i == len(targets) - 1 or (ends and (net is None or fitted < len(recorder.samples))):
                net, losses = fit(recorder, s, seed, device)
                fitted = len(recorder.samples)
                row.update(fit_loss=losses[-1], fit_loss_first=losses[0], fit_s=round(time.perf_counter() - began, 3))
                if i == len(targets) - 1:
                    pointer_net = net  # the next round flies it; each round's map is kept
                    info = {"seed": seed, "round": round_, "agent_steps": done, "pointings": fitted, "settings": s}
                    save_value_map(Path(run_dir) / f"value_map_{done}.pt", net, info)
            row.update(pointings=len(recorder.samples), wall_s=round(wall0 + time.perf_counter() - t0, 3))
            history.append(row)
            if on_log is not None:
                on_log(row)
            save()
            if bar is not None:
                elapsed = time.perf_counter() - t0
                step = decisions if last_batch is None else 1
                bar.update(step if wall_seconds is None else min(elapsed, wall_seconds) - bar.n)
                bar.set_postfix(cov=f"{row['coverage']:.3f}", pts=row["pointings"])
    if bar is not None:
        bar.close()
    if not history:
        save()
    if stopped:
        raise TrainingStopped(stopped[0], done, path)
    return path


class ValueMapPolicy(ValueMapPointer):
    """A trained value map over a :class:`~avist_ma.envs.core.BatchedEnv`: each agent points at its best pixel (or,
    with ``agent.eval_explore``, at a seeded uniform draw that often)."""

    def __init__(self, net: ValueMap, env_config, agent_steps: int, explore: float, seed: int, device) -> None:
        super().__init__(net, explore, seed, device)
        self.env_config, self.agent_steps = env_config, int(agent_steps)

    __call__ = ValueMapPointer.act


def load_policy(path: str | Path, device: str = "cpu") -> ValueMapPolicy:
    """The checkpoint's last fit on ``device``; a clear error for a run stopped before its first fit."""
    from avist_ma.envs.config_io import env_config_from_dict

    state = read_checkpoint(path)
    if state["net"] is None:
        raise ValueError(f"{path}: the run stopped before its first fit; resume it (avist-ma train resume={path})")
    explore = state["settings"]["eval_explore"]
    env_config = env_config_from_dict(state["env"]) if state.get("env") else None
    return ValueMapPolicy(_net(state["net"]), env_config, state["agent_steps"], explore, state["seed"], device)
