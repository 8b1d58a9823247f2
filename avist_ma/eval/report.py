"""Report folder of one evaluation: ``metrics.json``, ``trajectory.npz``, PNG plots, optional MP4.

path_<goal>.png       3D paths of env 0's agents against their goal trajectories
errors.png            position and orientation error over time, per agent (env 0)
coverage.png          team coverage over time (inspect)
fuel.png              team coverage against cumulative delta-v per craft, and each craft's spend over time (inspect)
heatmap.png           the target lit from three sides, coloured by views per face, unseen faces red (inspect)
team_paths.png        the team's flown paths around the target, from above, the side and the front (inspect)
camera_frames.png     each craft's camera (RGB, depth, seen mask) at four instants of env 0 (inspect)
coverage.ply          the same per-face counts on the coverage mesh (inspect)
video.mp4             the MuJoCo scene of env 0 (with ``video=True``)
bag/                  env 0's episode as a ROS 2 bag (``avist-ma eval ... record=true``; avist_ma/ros)
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from avist_ma.cache import atomic_write
from avist_ma.eval.metrics import compute_metrics, orientation_error_deg, position_error
from avist_ma.eval.rollout import Trajectory, rollout


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_paths(traj: Trajectory, path: Path, env: int = 0) -> Path:
    """One 3D panel per agent of env 0: the flown path over its goal path (the whole pattern where there is one)."""
    plt = _pyplot()
    k = len(traj.morphologies)
    cols = min(k, 2)
    rows = (k + cols - 1) // cols
    fig = plt.figure(figsize=(5.0 * cols, 4.4 * rows))
    for j, name in enumerate(traj.morphologies):
        ax = fig.add_subplot(rows, cols, j + 1, projection="3d")
        if traj.reference_path.size:
            ax.plot(*traj.reference_path[env, j].T, color="0.6", lw=1.0, label="reference")
        ax.plot(*traj.goal_position[:, env, j].T, color="tab:orange", lw=1.2, ls="--", label="goal")
        ax.plot(*traj.position[:, env, j].T, color="tab:blue", lw=1.2, label="flown")
        ax.scatter(*traj.position[0, env, j], color="tab:blue", s=10)
        pts = np.concatenate([traj.position[:, env, j], traj.goal_position[:, env, j]])
        mid, half = (pts.max(0) + pts.min(0)) / 2, max(np.ptp(pts, axis=0).max() / 2, 0.5)
        (
            ax.set_xlim(mid[0] - half, mid[0] + half),
            ax.set_ylim(mid[1] - half, mid[1] + half),
            ax.set_zlim(mid[2] - half, mid[2] + half),
        )
        ax.set_title(f"agent {j} ({name})", fontsize=9)
        ax.tick_params(labelsize=6)
        if j == 0:
            ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"{traj.task} / {traj.goal}: flown path against the goal (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_team_paths(traj: Trajectory, mesh, path: Path, env: int = 0) -> Path:
    """The team's flown paths around the target (env 0), seen from above, the side and the front: the target's
    faces projected in grey, each agent's path in its colour from a dot (start) to a cross (end)."""
    from matplotlib.collections import PolyCollection

    plt = _pyplot()
    tri = mesh.vertices[mesh.faces]  # [F, 3, 3]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.6))
    for ax, (a, b, name) in zip(
        axes, ((0, 1, "from above (x, y)"), (0, 2, "from the side (x, z)"), (1, 2, "from the front (y, z)"))
    ):
        ax.add_collection(PolyCollection(tri[:, :, [a, b]], facecolors="0.8", edgecolors="none"))
        for j, morph in enumerate(traj.morphologies):
            p = traj.position[:, env, j]
            (line,) = ax.plot(p[:, a], p[:, b], lw=0.9, label=f"agent {j} ({morph})")
            ax.plot(p[0, a], p[0, b], "o", ms=4, color=line.get_color())
            ax.plot(p[-1, a], p[-1, b], "x", ms=6, color=line.get_color())
        ax.set_aspect("equal"), ax.autoscale_view()
        ax.set_title(name, fontsize=9), ax.tick_params(labelsize=7)
        ax.set_xlabel("xyz"[a] + " (m)", fontsize=8), ax.set_ylabel("xyz"[b] + " (m)", fontsize=8)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{traj.target}: the team's flown paths ({traj.goal} goals, {traj.time[-1, env]:.0f} s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_errors(traj: Trajectory, path: Path, env: int = 0) -> Path:
    plt = _pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    t = traj.time[:, env]
    pos, ori = position_error(traj)[:, env], orientation_error_deg(traj)[:, env]
    for j, name in enumerate(traj.morphologies):
        axes[0].plot(t, pos[:, j], lw=1, label=f"agent {j} ({name})")
        axes[1].plot(t, ori[:, j], lw=1)
    axes[0].set_ylabel("position error (m)"), axes[0].set_yscale("log"), axes[0].legend(fontsize=8)
    axes[1].set_ylabel("orientation error (deg)"), axes[1].set_yscale("log"), axes[1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_coverage(traj: Trajectory, path: Path, baseline: Trajectory | None = None) -> Path:
    """Team coverage over time per env; with ``baseline`` (the scripted orbits, same seed) its curves in grey."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    t = traj.time[:, 0]
    if baseline is not None:
        for i in range(baseline.coverage.shape[1]):
            ax.plot(
                baseline.time[:, 0],
                baseline.coverage_reachable[:, i],
                lw=1.2,
                color="0.55",
                ls="--",
                label=f"scripted orbits ({baseline.goal}), reachable area" if i == 0 else None,
            )
    for i in range(traj.coverage.shape[1]):
        ax.plot(t, traj.coverage_reachable[:, i], lw=1.2, label=f"env {i}, reachable area" if i < 4 else None)
        ax.plot(t, traj.coverage[:, i], lw=0.8, ls=":", color=ax.lines[-1].get_color())
    ax.axhline(0.9, color="grey", lw=0.5)
    ax.set_xlabel("time (s)"), ax.set_ylabel("coverage"), ax.set_ylim(0, 1)
    ax.set_title(f"team coverage of {traj.target} (solid: reachable area, dotted: total area)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_fuel(traj: Trajectory, path: Path, baseline: Trajectory | None = None) -> Path:
    """Left: reachable coverage against the team's cumulative delta-v per craft (mean over its crafts), per env, the
    scripted orbits in grey; right: env 0's crafts' spend over time against their budget and reserve."""
    plt = _pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    if baseline is not None and baseline.fuel_spent.size:
        for i in range(baseline.coverage_reachable.shape[1]):
            left.plot(baseline.fuel_spent[:, i].mean(-1), baseline.coverage_reachable[:, i], lw=1.2, color="0.55",
                      ls="--", label=f"scripted orbits ({baseline.goal})" if i == 0 else None)  # fmt: skip
    for i in range(traj.coverage_reachable.shape[1]):
        left.plot(
            traj.fuel_spent[:, i].mean(-1), traj.coverage_reachable[:, i], lw=1.2, label=f"env {i}" if i < 4 else None
        )
    left.set_xlabel("delta-v per craft so far (m/s)"), left.set_ylabel("reachable coverage"), left.set_ylim(0, 1)
    left.legend(fontsize=8)
    for j, name in enumerate(traj.morphologies):
        right.plot(traj.time[:, 0], traj.fuel_spent[:, 0, j], lw=1.2, label=f"agent {j} ({name})")
    budget = traj.fuel_budget[0]
    if np.isfinite(budget).all():
        right.axhline(budget.max(), color="k", lw=0.8, label="budget")
        right.axhline(budget.max() - traj.fuel_reserve, color="k", lw=0.8, ls=":", label="budget - braking reserve")
    right.set_xlabel("time (s)"), right.set_ylabel("delta-v spent (m/s)"), right.legend(fontsize=8)
    fig.suptitle(f"fuel around {traj.target}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_video(env, traj: Trajectory, path: Path, fps: int = 20, width: int = 640, height: int = 480) -> Path:
    """Replay env 0's recorded poses in the render scene (MUJOCO_GL=egl) into an MP4 (imageio-ffmpeg)."""
    try:
        import imageio.v2 as imageio
    except ImportError as exc:
        raise RuntimeError("video=True needs imageio and imageio-ffmpeg: pip install 'avist_ma[video]'") from exc
    from avist_ma.sim.render import SceneRenderer, free_space_target

    free = env.target is None
    renderer = SceneRenderer(
        free_space_target() if free else env.target,
        env.world.morphologies[0],
        width=width,
        height=height,
        marker_radius=0.5 if free else 0.0,
    )
    if free:  # frame the whole flight
        p = traj.position[:, 0].reshape(-1, 3)
        renderer.camera.lookat[:] = p.mean(axis=0)
        renderer.camera.distance = 1.5 * max(5.0, float(np.ptp(p, axis=0).max()))
    every = max(1, int(round(1.0 / (fps * traj.dt))))
    with imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=8) as writer:
        for t in range(0, len(traj.position), every):
            writer.append_data(renderer.render(traj.position[t, 0], traj.quaternion[t, 0]))
    renderer.close()
    return path


def write_report(
    env,
    traj: Trajectory,
    out_dir: str | Path,
    video: bool = False,
    extra: dict | None = None,
    settle_seconds: float = 20.0,
    baseline: Trajectory | None = None,
    frames=None,
) -> dict:
    """Write the report folder (see the module doc); returns the metrics. ``baseline``: the scripted orbits'
    episode (same seed), drawn beside the coverage curve and summed up under ``metrics["baseline"]``. ``frames``:
    the episode's :class:`~avist_ma.eval.camera_frames.CameraFrames` (``camera_frames.png`` and
    ``metrics["camera_on_target"]``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    metrics = compute_metrics(traj, settle_seconds=settle_seconds)
    if env.target is not None:
        metrics["farthest_from_target_m"] = farthest_from_box(traj.position, env.target.mesh.bounds)
        metrics["farthest_beyond_box_along_an_axis_m"] = farthest_from_box(
            traj.position, env.target.mesh.bounds, along_an_axis=True
        )
    if baseline is not None:
        reference = compute_metrics(baseline, settle_seconds=settle_seconds)
        metrics["baseline"] = {
            "goal": baseline.goal,
            "coverage": reference.get("coverage"),
            "collisions": reference["collisions"]["total"],
            "delta_v_m_s": reference["delta_v_m_s"]["mean"],
            "fuel": reference.get("fuel"),
        }
    metrics.update(extra or {})
    traj.save(out / "trajectory.npz")
    files = [plot_paths(traj, out / f"path_{traj.goal}.png"), plot_errors(traj, out / "errors.png")]
    if traj.coverage.size:
        from avist_ma.coverage.export import export_ply, heatmap_png

        files.append(plot_coverage(traj, out / "coverage.png", baseline))
        files.append(plot_fuel(traj, out / "fuel.png", baseline))
        files.append(export_ply(env.coverage.mesh, traj.seen_counts[0], out / "coverage.ply"))
        files.append(heatmap_png(env.coverage.mesh, traj.seen_counts[0], out / "heatmap.png"))
        files.append(plot_team_paths(traj, env.coverage.mesh, out / "team_paths.png"))
    if frames is not None and frames.pictures:
        files.append(frames.draw(out / "camera_frames.png", traj.morphologies))
        metrics["camera_on_target"] = frames.metrics()
    if video:
        files.append(write_video(env, traj, out / "video.mp4"))
    metrics["files"] = sorted(["metrics.json", "trajectory.npz"] + [Path(f).name for f in files])
    atomic_write(out / "metrics.json", lambda fh: fh.write(json.dumps(metrics, indent=2).encode()))
    return metrics


def evaluate(
    env_config,
    policy,
    out_dir: str | Path,
    n_envs: int = 1,
    seed: int = 0,
    video: bool = False,
    extra: dict | None = None,
    settle_seconds: float = 20.0,
    compare_orbits: bool | None = None,
    fly=None,
) -> dict:
    """Build the env (auto-reset off, view counting on for the heatmap), roll ``policy`` out for one episode, write the
    report.

    ``compare_orbits`` (default: for the decision level, ``env.goal=learned``) also flies the scripted orbits
    with the classical controller on the same seed and draws them beside the coverage curve. ``fly(env, policy)``
    flies the episode and returns its trajectory (default: :func:`rollout` of the env's first episode; a recorder
    such as :func:`avist_ma.ros.record_rollout` goes here).
    """
    from dataclasses import replace

    from avist_ma.envs.factory import build_core

    # one target: a training mix (env.target_mix) evaluates on env.target
    cfg = replace(env_config, auto_reset=False, target_mix=(), coverage=replace(env_config.coverage, count_views=True))
    baseline = None
    if compare_orbits if compare_orbits is not None else cfg.resolved_goal == "learned":
        from avist_ma.pilots.controller import TrackingController

        orbit_env = build_core(
            replace(cfg, goal="orbit", coverage=replace(cfg.coverage, count_views=False)), n_envs=n_envs, seed=seed
        )
        try:
            baseline = rollout(orbit_env, TrackingController(), reset=False)
        finally:
            orbit_env.close()
    env = build_core(cfg, n_envs=n_envs, seed=seed)
    frames = None
    if env.coverage is not None:  # what each camera saw: a picture of a few instants, the frames' share of target
        from avist_ma.eval.camera_frames import CameraFrames

        frames = CameraFrames(env).attach()
    try:
        if fly is None:  # the env's first episode, as a scenario with the same seed flies it
            traj = rollout(env, policy, reset=False)
        else:
            traj = fly(env, policy)
        if frames is not None:
            frames.detach()
        return write_report(
            env,
            traj,
            out_dir,
            video=video,
            extra=extra,
            settle_seconds=settle_seconds,
            baseline=baseline,
            frames=frames,
        )
    finally:
        if frames is not None:
            frames.detach()
        env.close()


def farthest_from_box(position: np.ndarray, bounds: np.ndarray, along_an_axis: bool = False) -> float:
    """Largest distance of any ``position`` [..., 3] from the axis-aligned box ``bounds`` [[min], [max]] (0 inside), m;
    ``along_an_axis``: the largest distance beyond one of its faces instead (what the inspector's keep-in zone, the box
    grown by ``max_range`` on every side, bounds; its corners lie sqrt(3) x ``max_range`` from the box)."""
    outside = np.maximum(bounds[0] - position, 0.0) + np.maximum(position - bounds[1], 0.0)
    return float((outside.max(axis=-1) if along_an_axis else np.linalg.norm(outside, axis=-1)).max())


def plot_training_curve(history: list[dict], path: str | Path) -> Path:
    """Mean episode return and goal distance (or, without one, coverage) against agent-steps, from a checkpoint's
    history."""
    plt = _pyplot()
    steps = np.array([h["agent_steps"] for h in history])
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    axes[0].plot(steps, [h["mean_return"] for h in history], lw=1.2)
    (
        axes[0].set_xlabel("agent-steps"),
        axes[0].set_ylabel("mean episode return"),
        axes[0].set_yscale("symlog", linthresh=100.0),
    )
    distance = np.array([h.get("goal_distance", np.nan) for h in history], dtype=float)
    if np.isfinite(distance).any():
        axes[1].plot(steps, distance, lw=1.2, color="tab:orange")
        axes[1].set_ylabel("mean distance to goal (m)"), axes[1].set_yscale("log")
    else:  # a learner with no goal to track (the value map): the coverage of its batches, one line per target
        coverage = np.array([h.get("coverage", np.nan) for h in history], dtype=float)
        targets = [h.get("target") for h in history]
        for target in dict.fromkeys(targets):
            mine = np.array([t == target for t in targets])
            axes[1].plot(steps[mine], coverage[mine], "o-", lw=1.2, label=target)
        if any(targets):
            axes[1].legend(fontsize=8)
        axes[1].set_ylabel("coverage of its episodes (reachable)")
    axes[1].set_xlabel("agent-steps")
    for ax in axes:
        ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
