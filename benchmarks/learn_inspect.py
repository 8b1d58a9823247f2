"""The learned inspector against the classical ones: PPO on the decision level, evaluated on three targets.

    python benchmarks/learn_inspect.py [--minutes 30] [--seeds 0 1 2] [--jobs 3] [--episodes 10] [--out
    runs/learn_inspect]
                                       [--learners ppo dreamer] [--no-baselines] [--set KEY=VALUE ...]

Trains ``experiment=inspector`` (PPO from rsl-rl-lib: one actor shared by every agent, a
centralized critic on ``state()``; the classical controller as pilot) over its target mix (the
Gateway and three procedural stations, ``env.target_mix``) with the mixed 1U/3U/6U/12U team for
``--minutes`` of wall clock per seed (``--jobs`` seeds at once, one torch thread each, as trials of
``avist-ma sweep`` on a local Ray), then flies ``--episodes`` episodes of 600 s per seed on the Gateway, the ISS
and Venus Express (the last two never seen in training) beside the scripted orbits
(``experiment=inspection_baseline``), the greedy next-best-view inspector and random goal moves
(one set of episodes each: they do not train). ``--learners dreamer`` trains DreamerV3 instead
(``experiment=inspector_dreamer``, the same decision level and rows). Prints a table of reachable coverage at 600 s
(median over seeds x episodes, and per seed), collisions and delta-v per agent; writes the coverage-over-time
plot to ``--plot`` (default ``docs/images/learn_inspect_coverage.png``). The last line is one JSON object.
``--set`` passes config overrides (``env.inspector.max_accel=0.02``) to every training and evaluation (the greedy
and random baselines fly their own actions: ``env.inspector.residual`` is off for them); ``{seed}`` in an override is
each training run's seed (``"agent.teacher.checkpoint='runs/vm{seed}/checkpoint.pt'"``, quoted for Hydra: each seed
its own value map).

``--budgets 5 10 15 30`` poses the task on a delta-v budget per craft (``env.fuel.budget``, m/s): each learner trains
one policy over budgets drawn per episode from the range (``env.fuel.budget_range``; the observation tells it what is
left) and flies its episodes at each budget; beside it the greedy planner, random actions and the scripted orbits
fly at the same budget, the orbits' speed scaled to it (by the square root of the budget's share of what they spend
unbounded, since the fuel of a circular orbit grows with its speed squared). Prints the same lines per target and
budget, draws coverage against budget per target to ``--front-plot`` and, with ``--results FILE``, writes the
table between its ``<!-- fuel-front -->`` markers.

``--agent-steps N`` gives every learner N decisions (agent-steps) instead of ``--minutes`` of wall clock: the budget
to compare learners at (PPO collects about 0.9M in 30 minutes here; DreamerV3 is several times slower per
decision). ``--reuse`` keeps the runs under ``--out`` that already hold their budget and resumes one short of it (an
interrupted run, from its ``checkpoint.pt``; a wall-clock run's checkpoint counts as finished). ``--records`` keeps
each learned run's evaluation (per target: coverage over time of every episode, collisions, delta-v) in
``benchmarks/records/<out's name>/<learner>_seed<seed>.json``, which git tracks; with ``--reuse`` a run whose folder is
gone is taken from its record where the settings (learner, budget, ``--set``, episodes) match, so seeds trained at
different times make one table. ``--sample`` flies each PPO seed's actions drawn from its Gaussian as in training
(its learned std, noise seeded by the seed) instead of its mean action, with records under ``<out's name>_sampled``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import RECORDS, composed, read_record, save_figure, write_record  # noqa: E402

from avist_ma import sweep  # noqa: E402
from avist_ma.agents import ppo  # noqa: E402
from avist_ma.agents.learners import checkpoint_info, load_checkpoint_policy  # noqa: E402
from avist_ma.envs.factory import build_core  # noqa: E402
from avist_ma.eval.policies import make_policy  # noqa: E402

TARGETS = ("gateway", "iss", "venus_express")
EXPERIMENTS = {"ppo": "experiment=inspector", "dreamer": "experiment=inspector_dreamer"}


def fly(env_cfg, policy, episodes: int, seed: int, budgets=None):
    """``episodes`` episodes as one batch: reachable coverage over time [T, E] (one sample per second),
    collisions, delta-v per agent (m/s) and the smallest clearance (m). With ``budgets`` (m/s), ``episodes`` at each
    in one batch (each env its budget, ``env.fuel``): a list of those results, one per budget."""
    groups = len(budgets) if budgets is not None else 1
    if budgets is not None:  # a finite budget in the config (the fuel observation and the rationing), then each env's
        env_cfg = replace(env_cfg, fuel=replace(env_cfg.fuel, budget=float(budgets[0]), budget_range=None))
    env = build_core(replace(env_cfg, auto_reset=False, target_mix=()), n_envs=episodes * groups, seed=seed)
    if budgets is not None:
        env.fuel_budget[:] = np.repeat(np.asarray(budgets, dtype=float), episodes)[:, None]
    obs = env.reset()
    if hasattr(policy, "reset"):
        policy.reset()
    every = max(1, int(round(1.0 / env.step_seconds)))
    curve = [env.coverage.coverage_reachable().copy()]
    collisions, clearance = np.zeros(env.n_envs, dtype=int), np.full(env.n_envs, np.inf)
    for step in range(env.max_steps):
        act = policy.act(env, obs) if hasattr(policy, "act") else policy(env, obs)
        res = env.step(np.asarray(act, dtype=np.float64))
        obs = res.observation
        collisions += res.terminated.sum(axis=1)
        clearance = np.minimum(clearance, np.minimum(env.status.target_distance, env.status.agent_distance).min(1))
        if (step + 1) % every == 0:
            curve.append(res.info["coverage_reachable"].copy())
    curve, spent = np.array(curve), env.world.fuel_delta_v.mean(axis=1)
    env.close()
    out = [
        {
            "curve": curve[:, g],
            "collisions": int(collisions[g].sum()),
            "delta_v": float(spent[g].mean()),
            "clearance": float(clearance[g].min()),
        }
        for g in (slice(i * episodes, (i + 1) * episodes) for i in range(groups))
    ]
    return out if budgets is not None else out[0]


def training_overrides(args) -> list[str]:
    """What every training run gets beyond ``--set``: with ``--budgets``, budgets drawn over their range."""
    if not args.budgets or any(o.startswith("env.fuel.") for o in args.set):
        return list(args.set)
    return [*args.set, f"env.fuel.budget_range=[{min(args.budgets):g},{max(args.budgets):g}]"]


def scaled_orbits(orbit_cfg, spent_unbounded: float, budget: float):
    """The scripted orbits' config on ``budget``: goal speed x sqrt((budget - reserve) / what they spend unbounded)
    where that is below 1 (a circular orbit's fuel grows with its speed squared)."""
    usable = budget - orbit_cfg.fuel.reserve
    scale = 1.0 if spent_unbounded <= usable else float(np.sqrt(max(usable, 0.0) / spent_unbounded))
    return replace(orbit_cfg, goal_speed=orbit_cfg.goal_speed * max(scale, 0.05))


def budget(name: str, agent_steps: int, overrides=()) -> str:
    """The ``avist-ma train`` argument that gives learner ``name`` ``agent_steps`` more decisions (PPO counts
    iterations)."""
    if name != "ppo":
        return f"agent_steps={agent_steps}"
    env_cfg, agent = composed([EXPERIMENTS[name], *overrides])
    return f"iterations={math.ceil(agent_steps / (agent['n_envs'] * env_cfg.n_agents * agent['num_steps_per_env']))}"


def train_seeds(
    runs, minutes: float, jobs: int, out: Path, reuse: bool = False, overrides=(), agent_steps: int | None = None
) -> dict[tuple[str, int], Path]:
    """One ``avist-ma train experiment=...`` per (learner, seed) of ``runs``, as trials of ``avist-ma sweep``
    (``avist_ma/sweep.py``: Ray tasks, ``jobs`` at a time, one CPU and torch thread each), each for ``minutes`` of wall
    clock or, given, ``agent_steps`` decisions. ``reuse``: keep the runs that already hold their budget (a wall-clock
    run's checkpoint counts as finished), resume the ones short of it for the rest, train the others; without it every
    run starts over."""
    done, trials = {}, []
    for key in runs:
        name, seed = key
        run_dir = out / f"{name}_seed{seed}"
        ckpt = run_dir / "checkpoint.pt"
        had = checkpoint_info(ckpt)["agent_steps"] if reuse and ckpt.is_file() else None
        if had is not None and (agent_steps is None or had >= agent_steps):
            done[key] = ckpt
            continue
        # The sweep keeps a trial with its trial.json as finished: one short of a larger budget is not, and resumes
        # from its checkpoint; a fresh start keeps neither.
        (run_dir / "trial.json").unlink(missing_ok=True)
        if not reuse:
            ckpt.unlink(missing_ok=True)
        how = f"wall_seconds={minutes * 60}" if agent_steps is None else budget(name, agent_steps, overrides)
        seeded = (o.replace("{seed}", str(seed)) for o in overrides)  # a per-seed file, e.g. its teacher's map
        args = (EXPERIMENTS[name], f"seed={seed}", how, "eval=false", *seeded)
        trials.append(sweep.Trial(run_dir.name, args, {"learner": name, "seed": seed}))
    if reuse:
        print(f"reusing {sorted(done)}; training {[t.name for t in trials]}", flush=True)
    cpus = max(1, (os.cpu_count() or 1) // max(jobs, 1))  # the cores shared out: one run alone gets them all
    sweep.run_sweep(trials, out, cpus=cpus, local_cpus=jobs * cpus)
    done.update({(t.values["learner"], t.values["seed"]): out / t.name / "checkpoint.pt" for t in trials})
    short = {
        t.name: n
        for t in trials
        if agent_steps and (n := checkpoint_info(out / t.name / "checkpoint.pt")["agent_steps"]) < agent_steps
    }
    if short:  # a figure is reported at its budget only where every run holds it
        raise SystemExit(
            f"runs under {out} stopped short of --agent-steps {agent_steps}: {short} (see their train.log)"
        )
    return done


def record_settings(name: str, args) -> dict:
    """What a learned run's record depends on: it stands for a run only where these match."""
    return {
        "learner": name,
        "experiment": EXPERIMENTS[name],
        "overrides": list(args.set),
        "episodes": args.episodes,
        "budget": {"agent_steps": args.agent_steps} if args.agent_steps else {"minutes": args.minutes},
        **({"fuel_budgets": list(args.budgets)} if getattr(args, "budgets", None) else {}),
    }


def _from_record(record: dict, target: str) -> dict:
    flown = record["targets"][target]
    return {**flown, "curve": np.array(flown["curve"])}


def _to_record(flown: dict) -> dict:
    return {
        "curve": np.round(flown["curve"], 4).tolist(),
        "collisions": int(flown["collisions"]),
        "delta_v": round(float(flown["delta_v"]), 4),
        "clearance": round(float(flown["clearance"]), 4),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=30.0, help="training budget per seed, wall-clock minutes")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--jobs", type=int, default=3, help="seeds trained at once")
    parser.add_argument("--episodes", type=int, default=10, help="evaluation episodes per seed and target")
    parser.add_argument("--out", default="runs/learn_inspect")
    parser.add_argument("--plot", default="docs/images/learn_inspect_coverage.png")
    parser.add_argument("--learners", nargs="+", default=["ppo"], choices=sorted(EXPERIMENTS))
    parser.add_argument("--no-baselines", action="store_true", help="evaluate the learned inspectors only")
    parser.add_argument(
        "--sample",
        action="store_true",
        help="PPO's seeds fly actions drawn from their Gaussian (seeded), not its mean; records: <out's name>_sampled",
    )
    parser.add_argument(
        "--agent-steps", type=int, default=None, help="decisions per learner and seed instead of --minutes"
    )
    parser.add_argument(
        "--reuse",
        action="store_true",
        help="keep finished runs under --out, resume interrupted ones (an interrupted benchmark)",
    )
    parser.add_argument(
        "--records",
        action="store_true",
        help="keep each learned run's evaluation in benchmarks/records/<out's name>/ "
        "(tracked by git), and with --reuse take a run whose folder is gone from its record",
    )
    parser.add_argument(
        "--set", nargs="+", default=[], metavar="KEY=VALUE", help="config overrides for every run, trained or evaluated"
    )
    parser.add_argument(
        "--budgets", type=float, nargs="+", default=None, help="delta-v budgets per craft to fly at, m/s (the front)"
    )
    parser.add_argument("--front-plot", default="docs/images/learn_inspect_front.png")
    parser.add_argument(
        "--results", default=None, help="a Markdown file whose <!-- fuel-front --> block gets the table"
    )
    args = parser.parse_args()
    if args.budgets is not None and not all(np.isfinite(b) and b >= 0 for b in args.budgets):
        parser.error(f"--budgets must be finite delta-v budgets >= 0 (m/s), got {args.budgets}")
    if args.agent_steps is not None and args.agent_steps < 1:
        parser.error(f"--agent-steps must be a positive number of decisions, got {args.agent_steps}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.sample and args.learners != ["ppo"]:
        parser.error("--sample draws PPO's actions; give --learners ppo")
    records = RECORDS / (out.name + ("_sampled" if args.sample else "")) if args.records else None
    keys = [(name, s) for name in args.learners for s in args.seeds]
    recorded = {}  # runs whose folder is gone, taken from their records
    if args.reuse and records is not None:
        for name, s in keys:
            if not (out / f"{name}_seed{s}" / "checkpoint.pt").is_file():
                record = read_record(records / f"{name}_seed{s}.json", record_settings(name, args))
                if record is not None:
                    recorded[name, s] = record
        if recorded:
            print(f"from their records: {sorted(recorded)}", flush=True)

    t0 = time.perf_counter()
    checkpoints = train_seeds(
        [k for k in keys if k not in recorded],
        args.minutes,
        args.jobs,
        out,
        args.reuse,
        training_overrides(args),
        args.agent_steps,
    )
    train_wall = time.perf_counter() - t0
    results: dict[str, dict[str, list]] = {}
    for target in TARGETS:
        for key, runs in _fly_all(args, target, recorded, checkpoints).items():
            results[key] = runs
            print_runs(key, runs)
    trained = {
        key: recorded[key]["agent_steps"]
        if key in recorded
        else checkpoint_info(checkpoints[key])["history"][-1]["agent_steps"]
        for key in keys
    }
    if records is not None:
        for name, s in checkpoints:
            flown = {key: _to_record(runs[name][args.seeds.index(s)]) for key, runs in results.items()}
            write_record(
                records / f"{name}_seed{s}.json",
                {"settings": record_settings(name, args), "agent_steps": trained[name, s], "targets": flown},
            )
    shown = f"@{(10.0 if 10.0 in args.budgets else args.budgets[0]):g}" if args.budgets else ""
    _plot({key.split("@")[0]: runs for key, runs in results.items() if key.endswith(shown)}, Path(args.plot))
    if args.budgets:
        table = front_table(results, args.budgets)
        print(table)
        _plot_front(results, args.budgets, Path(args.front_plot))
        if args.results:
            write_block(Path(args.results), "fuel-front", table)
    summary = {
        "minutes": None if args.agent_steps else args.minutes,
        "seeds": args.seeds,
        "overrides": args.set,
        "episodes": args.episodes,
        "train_wall_s": round(train_wall, 1),
        "budget_agent_steps": args.agent_steps,
        "agent_steps": {f"{name}_seed{s}": n for (name, s), n in trained.items()},
    }
    for target, runs in results.items():
        for name, rs in runs.items():
            summary[f"{target}_{name}_coverage"] = round(
                float(np.median(np.concatenate([r["curve"][-1] for r in rs]))), 4
            )
            if len(rs) > 1:
                summary[f"{target}_{name}_coverage_per_seed"] = [round(float(np.median(r["curve"][-1])), 4) for r in rs]
            summary[f"{target}_{name}_collisions"] = sum(r["collisions"] for r in rs)
            summary[f"{target}_{name}_delta_v"] = round(float(np.mean([r["delta_v"] for r in rs])), 2)
    print(json.dumps(summary))


def _fly_all(args, target, recorded, checkpoints):
    """Every flyer on ``target``, at each ``--budgets`` budget (or the config's own): the learned seeds (or their
    records) and, unless ``--no-baselines``, the orbits (scaled to each budget), greedy and random. Returns
    {key: {flyer: [one result per seed]}}, the key ``target`` or ``target@budget``."""
    budgets = args.budgets
    keys = [target] if budgets is None else [f"{target}@{b:g}" for b in budgets]
    results = {key: {} for key in keys}

    def add(name, flown):  # one result, or one per budget
        for key, one in zip(keys, flown if budgets is not None else [flown]):
            results[key].setdefault(name, []).append(one)

    inspector_cfg, _ = composed(["experiment=inspector", f"target={target}", *args.set])
    for name in args.learners:
        for s in args.seeds:
            if (name, s) in recorded:
                add(name, [_from_record(recorded[name, s], key) for key in keys] if budgets else
                    _from_record(recorded[name, s], target))  # fmt: skip
            else:
                policy = (
                    ppo.load_policy(checkpoints[name, s], sample_seed=1000 + s)
                    if args.sample
                    else load_checkpoint_policy(checkpoints[name, s])
                )
                add(name, fly(inspector_cfg, policy, args.episodes, 1000 + s, budgets))
    if args.no_baselines:
        return results
    env_set = [o for o in args.set if not o.lstrip("+~").startswith("agent.")]  # the controller has its own agent
    orbit_cfg, orbit_agent = composed(["experiment=inspection_baseline", f"target={target}", *env_set])
    orbits = make_policy("controller", controller=orbit_agent)
    if budgets is None:
        add("orbits", fly(orbit_cfg, orbits, args.episodes, 1000))
    else:
        free = replace(orbit_cfg, fuel=replace(orbit_cfg.fuel, budget=float("inf"), budget_range=None))
        unbounded = fly(free, orbits, args.episodes, 1000)["delta_v"]
        add(
            "orbits",
            [fly(scaled_orbits(orbit_cfg, unbounded, b), orbits, args.episodes, 1000, [b])[0] for b in budgets],
        )
    whole = replace(inspector_cfg, inspector=replace(inspector_cfg.inspector, residual="none"))  # their own actions
    add("greedy", fly(greedy_config(whole), make_policy("greedy"), args.episodes, 1000, budgets))
    add("random", fly(whole, make_policy("random"), args.episodes, 1000, budgets))
    return results


def greedy_config(inspector_cfg):
    """The config the greedy baseline flies: it plans goal moves, so where the learner chooses viewpoints or points
    (``viewpoint``, ``look``) it flies goal-velocity changes instead, without what only those actions have (route
    speeds to choose, the critic's view of the chosen viewpoint); random flies the learner's own actions."""
    icfg = inspector_cfg.inspector
    if icfg.action not in ("viewpoint", "look"):
        return inspector_cfg
    moves = replace(icfg, action="velocity_change", route_speeds=(), critic_choice=False)
    return replace(inspector_cfg, inspector=moves)


def print_runs(key: str, runs: dict) -> None:
    """One line per flyer: reachable coverage at 600 s (median, min, per seed), collisions, delta-v, clearance."""
    for name, rs in runs.items():
        final = np.concatenate([r["curve"][-1] for r in rs])
        seed_medians = ", ".join(f"{np.median(r['curve'][-1]):.3f}" for r in rs)
        per_seed = f" (seeds: {seed_medians})" if len(rs) > 1 else ""
        print(
            f"{key:>16} {name:>8}: reachable coverage at 600 s median {np.median(final):.3f} (min {final.min():.3f})"
            f"{per_seed}, collisions {sum(r['collisions'] for r in rs)}, delta-v "
            f"{np.mean([r['delta_v'] for r in rs]):.1f} m/s per agent, min clearance "
            f"{min(r['clearance'] for r in rs):.2f} m",
            flush=True,
        )


def front_table(results: dict, budgets) -> str:
    """Markdown: per target and flyer, the median (min) reachable coverage at 600 s at each budget, the mean
    delta-v per craft and the collisions."""
    lines = [
        "| target | inspector | " + " | ".join(f"{b:g} m/s" for b in budgets) + " | collisions |",
        "|---|---|" + "---|" * len(budgets) + "---|",
    ]
    for target in TARGETS:
        names = results.get(f"{target}@{budgets[0]:g}", {})
        for name in names:
            cells, collisions = [], 0
            for b in budgets:
                rs = results[f"{target}@{b:g}"][name]
                final = np.concatenate([r["curve"][-1] for r in rs])
                collisions += sum(r["collisions"] for r in rs)
                spent = np.mean([r["delta_v"] for r in rs])
                cells.append(f"{np.median(final):.3f} ({final.min():.3f}), {spent:.1f} m/s")
            lines.append(f"| {target} | {name} | " + " | ".join(cells) + f" | {collisions} |")
    return "\n".join(lines)


def write_block(path: Path, name: str, text: str) -> None:
    """Replace what lies between ``<!-- name -->`` and ``<!-- /name -->`` in ``path`` by ``text``."""
    start, end = f"<!-- {name} -->", f"<!-- /{name} -->"
    doc = path.read_text()
    if start not in doc or end not in doc:
        raise ValueError(f"{path} has no {start} ... {end} block to write the table into")
    head, rest = doc.split(start, 1)
    path.write_text(f"{head}{start}\n{text}\n{end}{rest.split(end, 1)[1]}")


def _plot_front(results: dict, budgets, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(TARGETS), figsize=(4.2 * len(TARGETS), 3.6), sharey=True)
    for ax, target in zip(np.atleast_1d(axes), TARGETS):
        for name in results.get(f"{target}@{budgets[0]:g}", {}):
            finals = [np.concatenate([r["curve"][-1] for r in results[f"{target}@{b:g}"][name]]) for b in budgets]
            ax.plot(budgets, [np.median(f) for f in finals], "o-", lw=1.5, label=name)
            ax.fill_between(budgets, [f.min() for f in finals], [f.max() for f in finals], alpha=0.15)
        ax.set_title(target), ax.set_xlabel("delta-v budget per craft (m/s)")
    np.atleast_1d(axes)[0].set_ylabel("reachable coverage at 600 s")
    np.atleast_1d(axes)[0].legend(loc="lower right")
    save_figure(fig, path)


def _plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(4.2 * len(results), 3.6), sharey=True)
    for ax, (target, runs) in zip(np.atleast_1d(axes), results.items()):
        for name, rs in runs.items():
            curves = np.concatenate([r["curve"] for r in rs], axis=1)  # [T, episodes]
            t = np.arange(len(curves))
            ax.plot(t, curves.mean(axis=1), lw=1.5, label=name)
            ax.fill_between(t, curves.min(axis=1), curves.max(axis=1), alpha=0.15)
        ax.set_title(target), ax.set_xlabel("time (s)")
    np.atleast_1d(axes)[0].set_ylabel("reachable coverage")
    np.atleast_1d(axes)[0].legend(loc="lower right")
    save_figure(fig, path)


if __name__ == "__main__":
    main()
