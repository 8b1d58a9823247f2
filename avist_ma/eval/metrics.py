"""Episode metrics from a :class:`~avist_ma.eval.rollout.Trajectory`: pure functions over its arrays.

Per agent index (averaged over envs) and their mean:

- position error |goal - p| (m): mean, max, final, and the mean after ``settle_seconds``
  (the spawn transient: random attitude, velocity and spin);
- orientation error, the angle of R^T R_goal (deg): mean, max, final, mean after settling;
- jerk: mean |d^3 p / dt^3| of the flown path (m/s^3, finite differences of the velocity);
- action smoothness: mean over steps and thrusters of (u_t - u_{t-1})^2 (applied thrust fraction);
- delta-v: thrust impulse / mass, sum over thrusters (m/s), the world's count (from the recorded thrusts where a
  trajectory has no count);
- fuel (a delta-v budget, ``env.fuel``): each craft's budget, spend and reserve, which crafts ran dry and when, and
  the team's reachable coverage against its cumulative delta-v per craft;
- collisions: count; minimum distance to the target (m);
- team (per env, then mean): final coverage of the total and of the reachable area, and the
  time at which reachable coverage first reached 90% (null if never).
"""

from __future__ import annotations

import numpy as np

from avist_ma.sim.rotations import quat_to_matrix


def position_error(traj) -> np.ndarray:
    """[T + 1, N, K] m."""
    return np.linalg.norm(traj.goal_position - traj.position, axis=-1)


def orientation_error_deg(traj) -> np.ndarray:
    """[T + 1, N, K] deg: rotation angle from the body attitude to the goal attitude."""
    rel = np.einsum("...ji,...jl->...il", quat_to_matrix(traj.quaternion), traj.goal_rotation)
    cos = (np.trace(rel, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def jerk(traj) -> np.ndarray:
    """[T - 1, N, K] m/s^3."""
    accel = np.diff(traj.velocity, axis=0) / traj.dt
    return np.linalg.norm(np.diff(accel, axis=0), axis=-1) / traj.dt


def action_rate(traj) -> np.ndarray:
    """[T, N, K]: mean over thrusters of the squared change of applied thrust fraction (from zero before step 1)."""
    u = np.concatenate([np.zeros_like(traj.thrust_fraction[:1]), traj.thrust_fraction], axis=0)
    return np.mean(np.diff(u, axis=0) ** 2, axis=-1)


def delta_v(traj) -> np.ndarray:
    """[N, K] m/s used: the world's count where recorded, else the sum of thrust x dt / mass over the recorded steps
    and thrusters."""
    if traj.fuel_spent.size:
        return traj.fuel_spent[-1] - traj.fuel_spent[0]
    return (traj.thrust_fraction * traj.max_thrust[None, ..., None]).sum(axis=(0, -1)) * traj.dt / traj.mass


def time_to(fraction: float, time: np.ndarray, coverage: np.ndarray) -> list[float | None]:
    """Per env: first time coverage >= fraction, or None."""
    out = []
    for c in coverage.T:
        hit = np.flatnonzero(c >= fraction - 1e-12)
        out.append(float(time[hit[0], 0] if time.ndim == 2 else time[hit[0]]) if len(hit) else None)
    return out


def fuel_summary(traj, samples: int = 61) -> dict:
    """Budget, spend and reserve per agent (m/s, mean over envs), per env and agent the time each craft ran dry (its
    spend reached budget - reserve; None if never), and the team's reachable coverage against its cumulative delta-v
    per craft (mean over agents and envs) at ``samples`` instants."""
    spent, budget = traj.fuel_spent, traj.fuel_budget
    dry = spent >= budget[None] - traj.fuel_reserve - 1e-9  # [T + 1, N, K]
    first = np.where(dry.any(axis=0), dry.argmax(axis=0), -1)
    at = np.linspace(0, len(spent) - 1, samples).round().astype(int)
    curve = {"delta_v_m_s": [round(float(spent[t].mean()), 4) for t in at]}
    if traj.coverage_reachable.size:
        curve["coverage_reachable"] = [round(float(traj.coverage_reachable[t].mean()), 4) for t in at]
    finite = bool(np.isfinite(budget).all())
    return {
        "budget_m_s": _summary(budget) if finite else None,
        "reserve_m_s": traj.fuel_reserve if finite else None,
        "spent_m_s": _summary(spent[-1]),
        "dry_at_s": [[float(traj.time[f, i]) if f >= 0 else None for f in row] for i, row in enumerate(first)],
        "dry_crafts": int((first >= 0).sum()),
        "over_budget_crafts": int((spent[-1] > budget + 1e-9).sum()),
        "coverage_over_delta_v": curve,
    }


def _summary(values: np.ndarray) -> dict:
    """Per-agent values [N, K] -> mean over envs per agent, and the mean over agents."""
    per_agent = values.mean(axis=0)
    return {"per_agent": [float(v) for v in per_agent], "mean": float(per_agent.mean())}


def compute_metrics(traj, settle_seconds: float = 20.0) -> dict:
    pos, ori = position_error(traj), orientation_error_deg(traj)
    settle = min(int(round(settle_seconds / traj.dt)), len(pos) - 1)
    clearance = traj.target_clearance.min(axis=0)
    per_agent = {
        "position_error_mean_m": pos.mean(axis=0),
        "position_error_max_m": pos.max(axis=0),
        "position_error_final_m": pos[-1],
        "position_error_settled_mean_m": pos[settle:].mean(axis=0),
        "orientation_error_mean_deg": ori.mean(axis=0),
        "orientation_error_max_deg": ori.max(axis=0),
        "orientation_error_final_deg": ori[-1],
        "orientation_error_settled_mean_deg": ori[settle:].mean(axis=0),
        "jerk_mean_m_s3": jerk(traj).mean(axis=0),
        "action_smoothness": action_rate(traj).mean(axis=0),
        "delta_v_m_s": delta_v(traj),
        "collisions": traj.collided.sum(axis=0).astype(float),
        "return": traj.reward.sum(axis=0),
    }
    out = {
        "task": traj.task,
        "goal": traj.goal,
        "target": traj.target or None,
        "envs": int(pos.shape[1]),
        "agents": int(pos.shape[2]),
        "morphologies": [str(m) for m in traj.morphologies],
        "steps": int(len(traj.action)),
        "seconds": float(len(traj.action) * traj.dt),
        "settle_seconds": float(settle * traj.dt),
        **{key: _summary(v) for key, v in per_agent.items()},
    }
    out["collisions"]["total"] = int(traj.collided.sum())
    finite = np.isfinite(clearance)
    out["min_target_distance_m"] = {
        "per_agent": [float(v) if np.isfinite(v) else None for v in clearance.min(axis=0)],
        "min": float(clearance[finite].min()) if finite.any() else None,
    }
    if traj.fuel_spent.size:
        out["fuel"] = fuel_summary(traj)
    if traj.coverage.size:
        t90 = time_to(0.9, traj.time, traj.coverage_reachable)
        reached = [t for t in t90 if t is not None]
        out["coverage"] = {
            "total_final": float(traj.coverage[-1].mean()),
            "reachable_final": float(traj.coverage_reachable[-1].mean()),
            "reachable_final_per_env": [float(c) for c in traj.coverage_reachable[-1]],
            "time_to_90_reachable_s": t90,
            "time_to_90_reachable_mean_s": float(np.mean(reached)) if len(reached) == len(t90) else None,
        }
    return out


def summary_line(spec, m: dict) -> str:
    """The one line ``avist-ma eval`` prints of a report's metrics ``m`` (:func:`compute_metrics` and what the
    report adds), for policy ``spec``."""
    line = (
        f"eval {spec} on {m['task']}/{m['goal']} ({m['target'] or 'free space'}), {m['seconds']:.0f} s: "
        f"position error {m['position_error_mean_m']['mean']:.3f} m (settled "
        f"{m['position_error_settled_mean_m']['mean']:.3f}), "
        f"orientation error {m['orientation_error_mean_deg']['mean']:.1f} deg, collisions {m['collisions']['total']}"
    )
    if "coverage" in m:
        line += (
            f", coverage {m['coverage']['reachable_final']:.3f} of the reachable area "
            f"({m['coverage']['total_final']:.3f} of all)"
        )
    if "fuel" in m:
        spent, budget = m["fuel"]["spent_m_s"], m["fuel"]["budget_m_s"]
        per_craft = "/".join(f"{v:.1f}" for v in spent["per_agent"])
        line += f", delta-v {per_craft} m/s per craft" + (
            f" of {budget['mean']:g} m/s ({m['fuel']['dry_crafts']} ran dry)" if budget else " (no budget)"
        )
    if "farthest_from_target_m" in m:
        line += (
            f", farthest {m['farthest_from_target_m']:.1f} m from the target's box "
            f"({m['farthest_beyond_box_along_an_axis_m']:.1f} m beyond a face)"
        )
    if m.get("camera_on_target"):
        line += f", camera frames {m['camera_on_target']['median']:.2f} on the target (median)"
    if m.get("baseline", {}).get("coverage"):
        line += (
            f"; scripted orbits: coverage {m['baseline']['coverage']['reachable_final']:.3f}, collisions "
            f"{m['baseline']['collisions']}, delta-v {m['baseline']['delta_v_m_s']:.1f} m/s per craft"
        )
    if "bag" in m:
        line += f"; ROS 2 bag: {m['bag']} (ros2 bag play, or open its .mcap in Foxglove)"
    return line
