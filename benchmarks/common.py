"""What several benchmarks share: configs composed as the CLI does, reference returns, and run records."""

from __future__ import annotations

import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from avist_ma.envs.config import EnvConfig
from avist_ma.envs.config_io import env_config_from_dict
from avist_ma.envs.core import BatchedEnv
from avist_ma.envs.factory import load_config
from avist_ma.pilots.controller import TrackingController


def save_figure(fig, path: Path) -> Path:
    """Write a matplotlib figure (its folder made if need be) and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


RECORDS = Path(__file__).resolve().parent / "records"
"""Where ``--records`` keeps finished runs' figures (one subfolder per ``--out`` name), tracked by git: run folders are
not kept from one checkout to the next, so a table of seeds trained at different times is built from these."""


def write_record(path: Path, record: dict) -> None:
    """``record`` as JSON at ``path``, atomically (a reader never sees half a file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, indent=0))
    os.replace(tmp, path)


def read_record(path: Path, settings: dict, normalize=None) -> dict | None:
    """The record at ``path`` if it was written under ``settings`` (compared as JSON), else None. ``normalize`` (record
    -> record) brings a record written by an earlier version into the current form before the comparison."""
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    if normalize is not None:
        record = normalize(record)
    return record if record["settings"] == json.loads(json.dumps(settings, default=str)) else None


def composed(overrides: list[str]) -> tuple[EnvConfig, dict]:
    """The validated EnvConfig and the agent block of the Hydra config with these overrides."""
    cfg = load_config(overrides)
    return env_config_from_dict(cfg["env"]), cfg["agent"]


PILOT_TASK = (
    "env.observe_goal_velocity=true",
    "env.reward.angular_rate=-1.0",
    "env.reward.attitude=-4.0",
    "env.walk_speed_spread=1.0",
)
"""The shipped pilot's task: learn_track's four departures from the reference ``track`` task (its doc says why)."""

TASKS = {"reference": (), "pilot": PILOT_TASK, "velocity": ("env.observe_goal_velocity=true",)}
"""learn_compare's tasks by name: the reference random-walk tracking, the pilot's departures from it, or the
reference with the goal's velocity observed (its one departure: the observation's 3 more numbers)."""


def track_task(
    agent: str, spawn_motion: bool = True, task: str = "reference", spawn_attitude: bool = True
) -> tuple[EnvConfig, dict]:
    """learn_compare's task: random-walk tracking (``TASKS[task]``), with the curriculum's spawn-motion and
    spawn-attitude ramps on or off."""
    env_cfg, agent_cfg = composed(["task=track", f"agent={agent}", *TASKS[task]])
    env_cfg = replace(env_cfg, curriculum_spawn_motion=spawn_motion, curriculum_spawn_attitude=spawn_attitude)
    assert env_cfg.resolved_goal == "random_walk"
    return env_cfg, agent_cfg


def episode_return(env_cfg: EnvConfig, level: float, policy: str, n_envs: int, seed: int) -> float:
    """Mean return over envs and agents of one episode from a fresh reset at curriculum ``level``
    under zero thrust (``policy="zero"``) or the classical controller."""
    env = BatchedEnv(replace(env_cfg, auto_reset=False), n_envs=n_envs, seed=seed)
    env.set_curriculum(level)
    obs = env.reset()
    controller = TrackingController()
    total = np.zeros((n_envs, env.n_agents))
    for _ in range(env.max_steps):
        action = np.full((n_envs, env.n_agents, 8), -1.0) if policy == "zero" else controller.act(env, obs)
        out = env.step(action)
        obs, total = out.observation, total + out.reward
    env.close()
    return float(total.mean())
