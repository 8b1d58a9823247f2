"""Dreamer, PPO and TD3 on ``track`` with random velocity goals, at a fixed budget of agent-steps, over seeds.

    python benchmarks/learn_compare.py [--agent-steps 1000000] [--seeds 0 1 2] [--learners ppo dreamer td3]
                                       [--train-ratio 8] [--jobs 1] [--reuse] [--spawn-motion-curriculum on|off]
                                       [--spawn-attitude-curriculum on|off] [--curriculum-steps N] [--task
                                       reference|pilot|velocity]
                                       [--threads N] [--out runs/learn_compare] [--records] [--replot]

TD3 (skrl's, ``configs/agent/td3.yaml``) runs its config as it is under the same curriculum.
``--curriculum-steps N`` puts every learner under an N-step curriculum instead of PPO's (the runs then
end at level min(1, budget / N)). ``--task pilot`` flies the shipped pilot's task instead of the reference's
(``common.PILOT_TASK``: goal velocity observed, costs on body rate and attitude at any distance, spread walk
speeds; ``benchmarks/learn_track.py`` says why each); ``--task velocity`` the reference with the goal's velocity
observed, its one departure. ``--reuse`` evaluates a run whose checkpoint already holds the budget instead of training
it again,
and resumes one whose checkpoint is short of it (an interrupted run) to the budget. ``--records`` keeps each finished
run's figures (settings, history, capsule errors) in ``benchmarks/records/<out's name>/<learner>_<seed>.json``, which
git tracks (run folders it does not): with ``--reuse`` a run whose checkpoint is gone but whose record holds the budget
under the same settings is taken from its record, so a table of runs trained at different times regenerates.

PPO uses its config as it is (``configs/agent/ppo.yaml``, curriculum included) on the default
``track`` task (the mixed 1U/3U/6U/12U team, 60 s episodes), its curriculum also ramping the
spawn speed and spin (``curriculum_spawn_motion``; ``--spawn-motion-curriculum off``: spawns fly
at 0.2 m/s and 10 deg/s from the start, which sends both learners' agents out of the position
term's 2.8 m reach within about 14 s and holds both on the zero-thrust plateau for 1M
agent-steps). Dreamer (``configs/agent/dreamer.yaml``)
flies the same task under the same curriculum (PPO's ``curriculum_steps``: without it both settle
on zero thrust), with settings for a budget of a few thousand updates on 2 cores: train ratio 8
(7.7k updates; the method's 32 would take about 5 hours a seed), imagination from the last 16 steps of each
sequence (half the cost), 100 warm-up updates (the method's 1000 are a quarter of the run), the
world model at lr 1e-3 and the actor and critic at 1e-4 (the method: 4e-5 for all; a faster model
fits the replay in fewer updates, and a slower actor does not lock onto its early errors), and an
action std in [0.05, 0.2] (the method: [0.1, 1]; PPO starts at 0.2: wider noise tumbles the
CubeSats, whose rotation authority dwarfs their translation, and fills the replay with spin),
the actor's gradient through the world model (``actor_grad=backprop``, the 2023 method's choice for
continuous actions) and each action held for 4 control steps (``action_repeat=4``, the method's
repeat on continuous control: the 15-step imagination then reaches 6 s, far enough to see a burn
pay off in position; with either change alone Dreamer ends near the zero-thrust floor).
``--train-ratio`` and ``--set key=value`` change Dreamer's settings. Returns are the mean
training-episode return (unscaled reward) over the last episodes before the budget ran out;
errors are the settled capsule-trajectory errors (L = 10 m, r = 2 m, 0.25 m/s, 4 envs, after the 20 s spawn
transient) of each final policy. Writes ``curves.png`` (return against agent-steps, every seed,
with what zero thrust scores at each point's curriculum level: the floor a learner must leave,
which falls as the curriculum ramps) and each run's folder under ``--out``; ``--replot`` only
redraws ``curves.png`` from the runs already there. ``--jobs N`` runs N seeds side by side, as Ray tasks on a local Ray
(``avist_ma.sweep.ray_map``, the path ``avist-ma sweep`` runs its trials on), each on cores / N torch threads (wall
times then count a shared machine; ``--threads`` sets that count: one DreamerV3
run alone on two threads collects about 213 agent-steps/s here, two side by side on one thread each about 160/s each,
1.5x the work; more threads than cores slows every run several times over). The last line is one JSON
object (means over seeds; ``zero_thrust_return``: zero thrust at the final curriculum level, one
episode of 8 envs).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from avist_ma import sweep
from avist_ma.agents.learners import checkpoint_info, load_checkpoint_policy
from avist_ma.envs.config import EnvConfig
from avist_ma.envs.config_io import env_config_from_dict, env_config_to_dict
from avist_ma.eval import evaluate

sys.path.insert(0, str(Path(__file__).parent))
from common import RECORDS, TASKS, episode_return, read_record, save_figure, track_task, write_record  # noqa: E402

DREAMER_BUDGET = {
    "lr": 1.0e-3,
    "ac_lr": 1.0e-4,
    "warmup": 100,
    "imag_last": 16,
    "minstd": 0.05,
    "maxstd": 0.2,
    "actor_grad": "backprop",
    "action_repeat": 4,
}
"""Dreamer's departures from the method for a budget of a few thousand updates (see the module doc)."""


def _capsule_error(ckpt: Path, env_cfg: EnvConfig, out: Path, seed: int) -> dict:
    """Settled position (m) and orientation (deg) errors of a checkpoint's policy on the capsule, a seeded 4-env
    batch."""
    m = evaluate(
        replace(env_cfg, goal="capsule", goal_speed=0.25), load_checkpoint_policy(ckpt), out, n_envs=4, seed=1000 + seed
    )
    return {
        "pos_err_m": float(m["position_error_settled_mean_m"]["mean"]),
        "ori_err_deg": float(m["orientation_error_settled_mean_deg"]["mean"]),
    }


def capsule_at_level(ckpt: str | Path, level: float, seed: int, speed: float = 0.25) -> float:
    """Settled capsule error of a checkpoint's policy with the env's difficulty at ``level`` (spawn attitude spread and
    motion; the capsule's own speed stays ``speed`` m/s): a seeded 4-env batch."""
    from avist_ma.envs.factory import build_core
    from avist_ma.eval.metrics import compute_metrics
    from avist_ma.eval.rollout import rollout

    cfg = replace(
        env_config_from_dict(checkpoint_info(ckpt)["env"]), goal="capsule", goal_speed=speed, auto_reset=False
    )
    env = build_core(cfg, n_envs=4, seed=1000 + seed)
    try:
        env.set_curriculum(level, goal_speeds=False)
        return float(
            compute_metrics(rollout(env, load_checkpoint_policy(ckpt)))["position_error_settled_mean_m"]["mean"]
        )
    finally:
        env.close()


def _settings(algo: str, env_cfg: EnvConfig, agent: dict) -> dict:
    """What a run's figures depend on, as JSON: a record is reused only where these match."""
    return json.loads(json.dumps({"algo": algo, "env": env_config_to_dict(env_cfg), "agent": agent}, default=str))


def _in_current_form(record: dict) -> dict:
    """``record`` with its env settings rebuilt by this version's EnvConfig: a field added to the env since the record
    was written takes its default (a field is added with the earlier behaviour as its default), so the record still
    stands for a run under that default (and for no other). A field since removed: the record is left as it was, and
    no longer matches."""
    try:
        env = env_config_to_dict(env_config_from_dict(record["settings"]["env"]))
    except (ValueError, TypeError):
        return record
    algo = record["settings"].get("algo")
    agent = {**AGENT_KEYS_ADDED.get(algo, {}), **record["settings"]["agent"]}
    if algo in ACTOR_KEYS_ADDED and isinstance(agent.get("actor"), dict):
        agent["actor"] = {**ACTOR_KEYS_ADDED[algo], **agent["actor"]}
    settings = {**record["settings"], "env": json.loads(json.dumps(env, default=str)), "agent": agent}
    return {**record, "settings": settings}


AGENT_KEYS_ADDED = {
    "ppo": {"agent_steps": None, "device": "auto", "distributed": False},
    "dreamer": {"device": "auto"},
    "td3": {"device": "auto"},
}
"""Agent keys added to ``configs/agent/*.yaml`` since records were first kept, with the values the earlier runs had:
their budget on the command line, one process, and the CPU (what ``auto`` is on a machine without a GPU)."""
ACTOR_KEYS_ADDED = {
    "ppo": {"rnn_type": None, "rnn_hidden_dim": 128, "rnn_num_layers": 1, "cells": None, "spatial_head": False}
}
"""``agent.actor`` keys added since: no recurrent core (``rnn_type: null``, the other two then unused) and the
Gaussian (``cells: null``, no ``spatial_head``)."""


def _read_record(path: Path, settings: dict, agent_steps: int) -> dict | None:
    """The record at ``path`` if it holds ``agent_steps`` under ``settings``, else None."""
    record = read_record(path, settings, normalize=_in_current_form)
    return record if record is not None and record["agent_steps"] >= agent_steps else None


LEARNERS = ("ppo", "dreamer", "td3")


def agent_config(
    algo: str,
    spawn_motion: bool,
    train_ratio: float,
    overrides: list[str],
    curriculum_steps: int | None = None,
    task: str = "reference",
    spawn_attitude: bool = True,
) -> tuple[EnvConfig, dict]:
    """The task and the agent block of ``algo`` as this benchmark runs it (every learner under one curriculum:
    PPO's, or ``curriculum_steps`` agent-steps)."""
    curriculum = (
        track_task("ppo", spawn_motion)[1]["curriculum_steps"] if curriculum_steps is None else curriculum_steps
    )
    env_cfg, agent = track_task(algo, spawn_motion, task, spawn_attitude)
    if algo == "dreamer":
        agent = {
            **agent,
            **DREAMER_BUDGET,
            "train_ratio": train_ratio,
            **{k: yaml.safe_load(v) for k, _, v in (s.partition("=") for s in overrides)},
        }
    return env_cfg, {**agent, "curriculum_steps": curriculum}


def _run(run: tuple) -> dict:
    """One learner on one seed: wall time, history and capsule errors of its final policy."""
    (
        algo,
        seed,
        agent_steps,
        train_ratio,
        overrides,
        spawn_motion,
        curriculum_steps,
        task,
        spawn_attitude,
        out,
        threads,
        reuse,
        records,
        wall_seconds,
    ) = run
    import torch

    from avist_ma.agents.learners import get_learner

    torch.set_num_threads(threads)
    run_dir = Path(out) / f"{algo}_{seed}"
    ckpt = run_dir / "checkpoint.pt"
    env_cfg, agent = agent_config(algo, spawn_motion, train_ratio, overrides, curriculum_steps, task, spawn_attitude)
    record_path = Path(records) / f"{algo}_{seed}.json" if records else None
    settings = _settings(algo, env_cfg, agent)
    if wall_seconds is not None:  # a wall-clock budget: the agent-steps are whatever the learner reaches in it
        settings["wall_seconds"] = wall_seconds
    done = (
        checkpoint_info(ckpt)["agent_steps"] if reuse and ckpt.is_file() else 0
    )  # the checkpoint's own count, not its last log row's
    if wall_seconds is not None:
        spent = checkpoint_info(ckpt)["history"][-1]["wall_s"] if done else 0.0
        # the last row is logged just before the loop ends, so it may fall a little short of the budget
        finished = spent >= min(0.99 * wall_seconds, wall_seconds - 1.0)
        agent_steps = done if finished else 10**12
    if done < agent_steps and reuse and record_path is not None:
        record = _read_record(record_path, settings, 0 if wall_seconds is not None else agent_steps)
        if record is not None:  # trained before, its checkpoint not kept: its figures as recorded
            return {**record["result"], "reused": True, "resumed_at": None, "from_record": True}
    t0 = time.perf_counter()
    if done >= agent_steps:
        history = checkpoint_info(ckpt)["history"]
        wall, reused, resumed_at = history[-1]["wall_s"], True, None
    else:
        budget = {"agent_steps": agent_steps - done}  # PPO rounds it up to whole iterations
        if wall_seconds is not None:
            budget["wall_seconds"] = wall_seconds - spent
        # an interrupted run (its checkpoint short of the budget) goes on from its checkpoint, replay and optimizer
        # included
        ckpt = (
            get_learner(algo)
            .api()
            .train(env_cfg, agent, run_dir, seed=seed, progress=False, resume=ckpt if done else None, **budget)
        )
        history = checkpoint_info(ckpt)["history"]
        wall = (
            history[-1]["wall_s"] if done else time.perf_counter() - t0
        )  # a resumed run's history counts its earlier legs
        reused, resumed_at = False, done or None
    curriculum = agent["curriculum_steps"]
    reached = checkpoint_info(ckpt)["agent_steps"] if wall_seconds is not None else agent_steps
    level = min(1.0, reached / curriculum) if curriculum else 1.0
    result = {
        "algo": algo,
        "seed": seed,
        "wall_s": wall,
        "history": history,
        "reused": reused,
        "resumed_at": resumed_at,
        **_capsule_error(ckpt, env_cfg, run_dir / "capsule", seed),
        "pos_err_trained_level_m": capsule_at_level(ckpt, level, seed),
    }
    if record_path is not None:
        kept = ("algo", "seed", "wall_s", "history", "pos_err_m", "ori_err_deg", "pos_err_trained_level_m")
        keep = {k: result[k] for k in kept}
        write_record(
            record_path, {"agent_steps": checkpoint_info(ckpt)["agent_steps"], "settings": settings, "result": keep}
        )
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent-steps", type=int, default=1_000_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--learners", nargs="+", choices=LEARNERS, default=list(LEARNERS))
    parser.add_argument("--train-ratio", type=float, default=8.0, help="Dreamer's train ratio")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="Dreamer config overrides")
    parser.add_argument(
        "--spawn-motion-curriculum",
        choices=("on", "off"),
        default="on",
        help="the curriculum also ramps the spawn speed and spin (env.curriculum_spawn_motion)",
    )
    parser.add_argument(
        "--spawn-attitude-curriculum",
        choices=("on", "off"),
        default="on",
        help="off: spawn attitudes uniformly random from the first episode (env.curriculum_spawn_attitude)",
    )
    parser.add_argument(
        "--curriculum-steps",
        type=int,
        default=None,
        help="agent-steps over which every learner's curriculum ramps to the task's full level (default: PPO's)",
    )
    parser.add_argument(
        "--task",
        choices=tuple(TASKS),
        default="reference",
        help="reference: the paper's track reward; pilot: with the shipped pilot's departures (common.PILOT_TASK)",
    )
    parser.add_argument(
        "--wall-minutes",
        type=float,
        default=None,
        help="every run trains this many minutes of wall clock instead of --agent-steps (equal wall clock)",
    )
    parser.add_argument("--out", default="runs/learn_compare")
    parser.add_argument("--jobs", type=int, default=1, help="runs side by side, each on cores / jobs torch threads")
    parser.add_argument("--threads", type=int, default=None, help="torch threads per run (default: cores / jobs)")
    parser.add_argument(
        "--reuse",
        action="store_true",
        help="a run whose checkpoint already holds the budget is evaluated, not retrained; "
        "one short of it (an interrupted run) is resumed to the budget",
    )
    parser.add_argument(
        "--records",
        action="store_true",
        help="keep each finished run's figures in benchmarks/records/<out's name>/ "
        "(tracked by git), and with --reuse take a run whose checkpoint is gone from its record",
    )
    parser.add_argument(
        "--replot", action="store_true", help="only redraw curves.png from the runs already under --out"
    )
    args = parser.parse_args()
    results = compare(
        args.learners,
        args.seeds,
        args.agent_steps,
        out=Path(args.out),
        jobs=args.jobs,
        reuse=args.reuse,
        train_ratio=args.train_ratio,
        overrides=args.set,
        spawn_motion=args.spawn_motion_curriculum == "on",
        curriculum_steps=args.curriculum_steps,
        task=args.task,
        replot=args.replot,
        threads=args.threads,
        spawn_attitude=args.spawn_attitude_curriculum == "on",
        records=RECORDS / Path(args.out).name if args.records else None,
        wall_seconds=args.wall_minutes * 60 if args.wall_minutes else None,
    )
    if results is not None:
        print(json.dumps(summary(results, args)))


def compare(
    learners,
    seeds,
    agent_steps: int,
    out: Path,
    jobs: int = 1,
    reuse: bool = False,
    train_ratio: float = 8.0,
    overrides=(),
    spawn_motion: bool = True,
    curriculum_steps: int | None = None,
    task: str = "reference",
    replot: bool = False,
    spawn_attitude: bool = True,
    records: Path | None = None,
    threads: int | None = None,
    wall_seconds: float | None = None,
) -> dict | None:
    """Train (or reuse) every learner on every seed; {algo: [result per seed]} and ``out/curves.png`` (``records``: the
    folder of ``--records``, or None; ``threads``: torch threads per run, default cores / jobs; ``wall_seconds``: every
    run trains that long instead of ``agent_steps``, which then only sizes the zero-thrust curve)."""
    zero = _zero_thrust_curve(spawn_motion, agent_steps, curriculum_steps, task, spawn_attitude=spawn_attitude)
    if replot:

        def history(algo, seed):  # from the checkpoint, or the run's record where its folder is gone
            ckpt = out / f"{algo}_{seed}" / "checkpoint.pt"
            if ckpt.is_file() or records is None:
                return checkpoint_info(ckpt)["history"]
            return json.loads((Path(records) / f"{algo}_{seed}.json").read_text())["result"]["history"]

        results = {algo: [{"history": history(algo, seed)} for seed in seeds] for algo in learners}
        _plot(results, zero, out / "curves.png")
        return None
    jobs = max(1, min(jobs, len(seeds) * len(learners)))
    if threads is not None and threads < 1:
        raise ValueError(f"threads must be a positive number of torch threads, got {threads}")
    runs = [
        (
            algo,
            seed,
            agent_steps,
            train_ratio,
            list(overrides),
            spawn_motion,
            curriculum_steps,
            task,
            spawn_attitude,
            str(out),
            threads or max(1, (os.cpu_count() or 1) // jobs),
            reuse,
            str(records) if records else None,
            wall_seconds,
        )
        for algo in learners
        for seed in seeds
    ]
    results = {algo: [] for algo in learners}

    def report(_, r: dict) -> None:
        results[r["algo"]].append(r)
        print(
            f"seed {r['seed']} {r['algo']:>7}: {r['history'][-1]['agent_steps']:,} agent-steps in {r['wall_s']:.0f} s"
            f"{' (from its record)' if r.get('from_record') else ' (reused)' if r['reused'] else ''}{_resumed(r)}, "
            f"final return {r['history'][-1]['mean_return']:.1f}, "
            f"capsule position error {r['pos_err_m']:.3f} m",
            flush=True,
        )

    if jobs == 1:
        for i, run in enumerate(runs):
            report(i, _run(run))
    else:  # runs side by side, each on its share of the cores: Ray tasks, as avist-ma sweep runs its trials
        sweep.ray_map(_run, runs, cpus=1.0, local_cpus=jobs, on_done=report)
    for algo in results:
        results[algo].sort(key=lambda r: r["seed"])
    _plot(results, zero, out / "curves.png")
    results["zero_thrust_return"] = zero[1][-1]
    return results


def _resumed(result: dict) -> str:
    return f" (resumed at {result['resumed_at']:,})" if result.get("resumed_at") else ""


def summary(results: dict, args) -> dict:
    """The benchmark's last line: means over seeds per learner."""
    line = {
        "agent_steps": args.agent_steps,
        "seeds": args.seeds,
        "spawn_motion_curriculum": args.spawn_motion_curriculum,
        "spawn_attitude_curriculum": args.spawn_attitude_curriculum,
        "task": args.task,
        "curriculum_steps": agent_config("ppo", True, 8.0, [], args.curriculum_steps)[1]["curriculum_steps"],
    }
    for algo in args.learners:
        runs = results[algo]
        line[f"{algo}_return"] = round(float(np.mean([r["history"][-1]["mean_return"] for r in runs])), 1)
        line[f"{algo}_pos_err_m"] = round(float(np.mean([r["pos_err_m"] for r in runs])), 4)
        line[f"{algo}_wall_s"] = round(float(np.mean([r["wall_s"] for r in runs])), 1)
    line["zero_thrust_return"] = round(results["zero_thrust_return"], 1)
    return line


def _zero_thrust_curve(
    spawn_motion: bool,
    agent_steps: int,
    curriculum_steps: int | None = None,
    task: str = "reference",
    points: int = 17,
    spawn_attitude: bool = True,
) -> tuple[np.ndarray, list[float]]:
    """What zero thrust scores (one episode, 8 envs) at the curriculum level of agent-steps 0 .. ``agent_steps``."""
    env_cfg, agent = agent_config("ppo", spawn_motion, 8.0, [], curriculum_steps, task, spawn_attitude)
    xs = np.linspace(0, agent_steps, points)
    return xs, [
        episode_return(
            env_cfg, min(1.0, x / agent["curriculum_steps"]) if agent["curriculum_steps"] else 1.0, "zero", 8, 3
        )
        for x in xs
    ]


def _plot(results: dict, zero_thrust: tuple, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for algo, color in (("ppo", "tab:blue"), ("dreamer", "tab:red"), ("td3", "tab:green")):
        for i, r in enumerate(results.get(algo, [])):
            h = r["history"]
            ax.plot(
                [x["agent_steps"] for x in h],
                [x["mean_return"] for x in h],
                color=color,
                lw=1.0,
                alpha=0.8,
                label=algo if i == 0 else None,
            )
    ax.plot(*zero_thrust, color="k", ls="--", lw=1.0, label="zero thrust (same curriculum level)")
    (
        ax.set_xlabel("agent-steps"),
        ax.set_ylabel("mean training-episode return"),
        ax.set_yscale("symlog", linthresh=100.0),
    )
    ax.legend()
    save_figure(fig, path)


if __name__ == "__main__":
    main()
