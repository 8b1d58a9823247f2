"""Roll a policy out on a :class:`~avist_ma.envs.core.BatchedEnv` for one episode and record everything."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from avist_ma.eval.policies import policy_actions


@dataclass
class Trajectory:
    """One episode of N envs x K agents. States [T + 1, N, K, ...] (index 0 = after reset), per-step values [T, N, K,
    ...]."""

    dt: float
    time: np.ndarray
    position: np.ndarray
    quaternion: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    """[T + 1, N, K, 3] rad/s, body frame."""
    goal_position: np.ndarray
    goal_rotation: np.ndarray
    target_clearance: np.ndarray
    """[T + 1, N, K] m: exact inside the safety margin, a lower bound beyond it (inf without a target)."""
    agent_clearance: np.ndarray
    """[T + 1, N, K] m to the nearest teammate's box (same rule; inf when alone)."""
    push_count: np.ndarray
    """[T + 1, N, K] pushes started since reset."""
    action: np.ndarray
    thrust_fraction: np.ndarray
    reward: np.ndarray
    collided: np.ndarray
    max_thrust: np.ndarray
    """[N, K] N per thruster."""
    mass: np.ndarray
    fuel_delta_v: np.ndarray
    """[N, K] m/s, the world's own bookkeeping at the end."""
    fuel_spent: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0)))
    """[T + 1, N, K] m/s, the world's bookkeeping at every recorded step (at the decision level, every decision)."""
    fuel_budget: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    """[N, K] m/s, each craft's delta-v budget (``env.fuel``; inf: unlimited)."""
    fuel_reserve: float = 0.0
    """m/s of each budget kept for the safety filter's brakes."""
    coverage: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    """[T + 1, N] seen / total area (inspect; empty otherwise)."""
    coverage_reachable: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    seen_counts: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    """[N, F] views per coverage face at the end (inspect)."""
    reference_path: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 0, 3)))
    """[N, K, M, 3] the whole goal path of fixed trajectories and orbits (empty for random-walk goals)."""
    morphologies: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype="U8"))
    """[K] names (env 0)."""
    goal: str = ""
    task: str = ""
    target: str = ""

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        np.savez_compressed(path, **{f.name: np.asarray(getattr(self, f.name)) for f in fields(self)})
        return path

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        with np.load(path) as data:
            values = {f.name: data[f.name] for f in fields(cls) if f.name in data}  # older files lack the newer
        for key in ("dt", "fuel_reserve"):
            values[key] = float(values[key])
        for key in ("goal", "task", "target"):
            values[key] = str(values[key])
        return cls(**values)


SNAPSHOT_KEYS = (
    "time",
    "position",
    "quaternion",
    "velocity",
    "angular_velocity",
    "goal_position",
    "goal_rotation",
    "target_clearance",
    "agent_clearance",
    "push_count",
    "fuel_spent",
    "coverage",
    "coverage_reachable",
)
"""What a trajectory records of the env at every step (coverage only where the task has it)."""


def _snapshot(env) -> dict[str, np.ndarray]:
    """The env's state as the trajectory records it, copies of [N, K, ...] arrays (coverage [N])."""
    w = env.world
    out = {
        "time": w.step_count * w.control_dt,
        "position": w.position.copy(),
        "quaternion": w.quaternion.copy(),
        "velocity": w.linear_velocity.copy(),
        "angular_velocity": w.angular_velocity_body.copy(),
        "agent_clearance": env.status.agent_distance.copy(),
        "push_count": w.push_count.copy(),
        "fuel_spent": w.fuel_delta_v.copy(),
        "goal_position": env.goal_position.copy(),
        "goal_rotation": env.goal_rotation.copy(),
        "target_clearance": env.status.target_distance.copy(),
    }
    if env.coverage is not None:
        out["coverage"] = env.coverage.coverage()
        out["coverage_reachable"] = env.coverage.coverage_reachable()
    return out


def rollout(env, policy, steps: int | None = None, before_step=None, reset: bool = True) -> Trajectory:
    """Reset ``env`` (auto-reset must be off) and step ``policy`` for ``steps`` (default: one whole episode).

    ``before_step(env, step)``, if given, runs before each step (scenario events) and returns
    whether it changed anything an agent observes; with
    ``reset=False`` the episode starts from the env's current state (set up by the caller).
    """
    if env.config.auto_reset:
        raise ValueError("rollout needs an env built with auto_reset=False (one episode per env)")
    steps = env.max_steps if steps is None else int(steps)
    obs = env.reset() if reset else env.observe()
    if hasattr(policy, "reset"):
        policy.reset()
    w = env.world
    rec = {key: [] for key in SNAPSHOT_KEYS}
    per_step = {key: [] for key in ("action", "thrust_fraction", "reward", "collided")}

    def snapshot():
        for key, value in _snapshot(env).items():
            rec[key].append(value)

    snapshot()
    for step in range(steps):
        if before_step is not None and before_step(env, step):  # it changed the env: observe afresh
            obs = env.observe()
        action = policy_actions(policy, env, obs)
        res = env.step(action)
        obs = res.observation
        per_step["action"].append(action)
        per_step["thrust_fraction"].append(w.thrust_fraction.copy())
        per_step["reward"].append(res.reward)
        per_step["collided"].append(res.terminated)
        snapshot()
    out = {k: np.array(v) for k, v in {**rec, **per_step}.items() if v}
    extra = {}
    if env.coverage is not None:
        extra["seen_counts"] = env.coverage.view_count.copy()
    paths = env.goals.paths
    if paths is not None:
        extra["reference_path"] = paths.points[:, :, :: max(1, paths.points.shape[2] // 512)].copy()
    return Trajectory(
        dt=env.step_seconds,
        max_thrust=np.array([[m.max_thrust for m in team] for team in w.morphologies]),
        mass=w.mass.copy(),
        fuel_delta_v=w.fuel_delta_v.copy(),
        fuel_budget=env.fuel_budget.copy(),
        fuel_reserve=float(env.config.fuel.reserve),
        morphologies=np.array([m.name for m in w.morphologies[0]]),
        goal=env.goals.kind,
        task=env.config.task,
        target=env.target.name if env.target is not None else "",
        **out,
        **extra,
    )
