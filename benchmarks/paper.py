"""The RL-AVIST paper's experiments on a CPU, one part at a time, each writing its section of ``docs/results.md``.

    python benchmarks/paper.py a [--agent-steps 1000000] [--seeds 0 1 2] [--learners ppo dreamer td3] [--jobs 3]
    [--reuse]
                                 [--curriculum-steps N] [--task reference|pilot|velocity] [--spawn-attitude-curriculum
                                 on|off]   # as learn_compare's
    python benchmarks/paper.py b        # six patterns: each learner's best generalist and the controller
    python benchmarks/paper.py c [--agent-steps 200000]   # specialist: the best generalist fine-tuned on the capsule
    python benchmarks/paper.py d [--agent-steps 1000000] [--seeds 0 1 2] [--learner ppo]   # 3U alone against the mixed
    set
    python benchmarks/paper.py e        # robustness: pushes and thruster faults on
    python benchmarks/paper.py f        # the specialist around the Gateway, the ISS and Venus Express, and its camera
    python benchmarks/paper.py tables   # every part's tables again, from benchmarks/records/paper/

- a. Generalist: ``learn_compare.py``'s comparison (random-walk goals, the mixed 1U/3U/6U/12U team,
  every learner under PPO's curriculum or ``--curriculum-steps``; ``--task pilot``: the shipped pilot's
  departures from the reference reward) at the same agent-step budget: curves mean +- std across
  seeds, final return, capsule error. Runs live in ``runs/learn_compare`` (``--reuse`` evaluates
  finished ones instead of training them again, and resumes interrupted ones to the budget), and each
  finished run's figures in ``benchmarks/records/<--compare's name>/`` (tracked by git, learn_compare's
  ``--records``): with ``--reuse`` a run whose folder is gone is taken from its record, so a table whose
  runs were trained at different times regenerates (parts b-f need a's checkpoints themselves).
- b. Patterns: the best seed of each learner from a (lowest capsule orientation error) and the classical
  controller on the six patterns at 0.25 m/s (4 envs x the team, 60 s, errors after the 20 s
  spawn transient): position and orientation error, jerk, action smoothness, delta-v; 3D paths.
- c. Specialist: the best generalist of all (by orientation error) resumed by its own learner on ``env.goal=capsule``
  for ``--agent-steps`` more (curriculum at its end level), against the generalist on the six patterns.
- d. Morphologies: ``--learner`` trained on a team of 3U alone against the same learner on the
  mixed set (a's runs), each flown on the capsule by every trained morphology and by two it never
  saw: ``configs/spacecraft/unseen.yaml`` (a 2U and an asymmetric 8 kg box with its centre of mass off-centre).
- e. Robustness: the part-b policies (and the specialist) on the capsule with random pushes
  (``env.world.pushes``) and with thruster faults (``env.world.faults``), against nominal.
- f. Around the assets: the specialist on ``env.goal=orbit`` around the Gateway, the ISS and
  Venus Express: a render of the team with its flown paths and frames of one craft's camera.

Every part keeps its result as JSON (``runs/paper/<part>/result.json`` and its record
``benchmarks/records/paper/<part>.json``, tracked by git, with the command, date and commit) and replaces its own
section of ``docs/results.md`` (between ``<!-- paper.py <part> -->`` markers) with tables made from that JSON alone;
what each part measures is said in prose by docs/results.md itself. Figures go to ``docs/images/paper_<part>_*.png``.
The last line is the part's result as one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import learn_compare  # noqa: E402
from common import save_figure  # noqa: E402

from avist_ma.agents.learners import checkpoint_info, load_checkpoint_policy  # noqa: E402
from avist_ma.envs.config import EnvConfig  # noqa: E402
from avist_ma.envs.config_io import env_config_from_dict  # noqa: E402
from avist_ma.envs.paths import PATTERNS  # noqa: E402
from avist_ma.eval import evaluate, make_policy  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results.md"
IMAGES = ROOT / "docs" / "images"
RUNS = Path("runs/paper")
RECORDS = ROOT / "benchmarks" / "records" / "paper"
COMPARE = Path("runs/learn_compare")
HEADING = "## The paper's experiments (`benchmarks/paper.py`)"
ORDER = ("capsule", "circle", "rectangle", "lemniscate", "lissajous", "spiral")
assert set(ORDER) == set(PATTERNS)
NAMES = {"ppo": "PPO", "dreamer": "DreamerV3", "td3": "TD3", "controller": "controller", "specialist": "specialist"}


# ----------------------------------------------------------------------------- shared
def measure(env_cfg: EnvConfig, policy, out: Path, seed: int = 1000, n_envs: int = 4) -> dict:
    """One seeded evaluation episode: the errors after the spawn transient, smoothness, delta-v."""
    m = evaluate(env_cfg, policy, out, n_envs=n_envs, seed=seed)
    return {
        "pos_err_m": m["position_error_settled_mean_m"]["mean"],
        "ori_err_deg": m["orientation_error_settled_mean_deg"]["mean"],
        "jerk_m_s3": m["jerk_mean_m_s3"]["mean"],
        "smoothness": m["action_smoothness"]["mean"],
        "delta_v_m_s": m["delta_v_m_s"]["mean"],
        "collisions": m["collisions"]["total"],
        "return": m["return"]["mean"],
    }


def pattern_config(base: EnvConfig, pattern: str, **changes) -> EnvConfig:
    return replace(base, goal=pattern, goal_speed=0.25, **changes)


SHIPPED = "shipped pilot"
"""Part b's spec of the PPO pilot shipped in ``avist_ma/pilots/`` (23.8M agent-steps of ``learn_track.py``)."""


def load(spec: str | Path):
    if str(spec) == SHIPPED:
        from avist_ma.pilots.torchscript import SHIPPED_PILOT, TorchScriptPilot

        return TorchScriptPilot(SHIPPED_PILOT)
    return make_policy("controller") if str(spec) == "controller" else load_checkpoint_policy(spec)


def policy_env(spec: str | Path) -> EnvConfig:
    """The track task a policy spec flies: its checkpoint's, the pilot task for the shipped pilot, the reference's
    for the controller."""
    if str(spec) in ("controller", SHIPPED):
        return learn_compare.track_task("ppo", task="pilot" if str(spec) == SHIPPED else "reference")[0]
    return env_config_from_dict(checkpoint_info(spec)["env"])


def write_section(part: str, text: str) -> None:
    """Replace part's section of docs/results.md (or add it under the heading, in part order)."""
    begin, end = f"<!-- paper.py {part} -->", f"<!-- /paper.py {part} -->"
    block = f"{begin}\n{text.strip()}\n{end}"
    doc = RESULTS.read_text() if RESULTS.exists() else "# Results\n"
    if begin in doc:
        doc = re.sub(re.escape(begin) + r".*?" + re.escape(end), lambda _: block, doc, flags=re.S)
    else:
        if HEADING not in doc:
            doc = (
                doc.rstrip()
                + f"\n\n{HEADING}\n\nEach part below is generated by its command; figures and numbers come from that "
                f"run.\n"
            )
        later = [
            m.start() for p in "abcdef" if p > part for m in [re.search(re.escape(f"<!-- paper.py {p} -->"), doc)] if m
        ]
        at = min(later) if later else len(doc)
        doc = doc[:at].rstrip() + "\n\n" + block + "\n\n" + doc[at:].lstrip()
    RESULTS.write_text(doc.rstrip() + "\n")


def publish(part: str, result: dict) -> None:
    """Keep a part's result (``runs/paper/<part>/result.json`` and its record in ``benchmarks/records/paper/``, with
    the command, date and commit that made it), then write its tables into docs/results.md."""
    result = {
        **result,
        "command": " ".join(["python benchmarks/paper.py", *sys.argv[1:]]),
        "date": time.strftime("%Y-%m-%d"),
        "commit": _commit(),
    }
    text = json.dumps(result, indent=1)
    for path in (RUNS / part / "result.json", RECORDS / f"{part}.json"):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    write_section(part, RENDER[part](result))
    print(json.dumps(result))


def _commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
        return out.stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def made_by(result: dict) -> str:
    """The line under a part's heading: the command that made its tables, its wall time, date and commit."""
    return f"`{result['command']}` ({result['wall_s']} s, {result['date']}, commit {result['commit']})"


def table(header: list[str], rows: list[list]) -> str:
    fmt = lambda v: (
        f"{v:.3g}" if isinstance(v, float) and abs(v) < 100 else (f"{v:.0f}" if isinstance(v, float) else str(v))
    )
    return "\n".join(
        ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        + ["| " + " | ".join(fmt(v) for v in r) + " |" for r in rows]
    )


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# ----------------------------------------------------------------------------- a. generalist
def part_a(args) -> dict:
    """Equal agent-steps, or with ``--wall-minutes`` equal wall clock (part ``a_wall_<task>``: its own runs and
    records, one per task)."""
    t0 = time.perf_counter()
    wall = args.wall_minutes * 60 if args.wall_minutes else None
    out = COMPARE if wall is None else COMPARE.with_name(COMPARE.name + "_wall")
    # every run's figures also go to benchmarks/records/ (tracked): the table regenerates after its checkpoints are gone
    results = learn_compare.compare(
        args.learners,
        args.seeds,
        args.agent_steps,
        out=out,
        jobs=args.jobs,
        reuse=args.reuse,
        curriculum_steps=args.curriculum_steps,
        task=args.task,
        spawn_attitude=args.spawn_attitude_curriculum == "on",
        records=learn_compare.RECORDS / out.name,
        wall_seconds=wall,
    )
    zero = results.pop("zero_thrust_return")
    reused = sum(r["reused"] for runs in results.values() for r in runs)
    curriculum = learn_compare.agent_config("ppo", True, 8.0, [], args.curriculum_steps)[1]["curriculum_steps"]
    level = min(1.0, args.agent_steps / curriculum) if curriculum else 1.0
    per = {}
    for algo, runs in results.items():
        runs = sorted(runs, key=lambda r: r["seed"])
        checkpoints = [str(out / f"{algo}_{r['seed']}" / "checkpoint.pt") for r in runs]
        per[algo] = {
            "seeds": [r["seed"] for r in runs],
            "return": [r["history"][-1]["mean_return"] for r in runs],
            "pos_err_m": [r["pos_err_m"] for r in runs],
            "ori_err_deg": [r.get("ori_err_deg") for r in runs],
            "agent_steps_done": [r["history"][-1]["agent_steps"] for r in runs],
            "wall_s": [r["wall_s"] for r in runs],
            "checkpoints": checkpoints,
            "pos_err_trained_level_m": [r["pos_err_trained_level_m"] for r in runs],
        }
    part = "a" if wall is None else wall_part(args.task)
    _plot_mean_std(results, IMAGES / f"paper_{part}_curves.png")
    result = {
        "agent_steps": args.agent_steps if wall is None else None,
        "wall_minutes": args.wall_minutes,
        "seeds": args.seeds,
        "learners": per,
        "zero_thrust_return": zero,
        "wall_s": round(time.perf_counter() - t0),
    }
    result.update(
        trained_level=level,
        curriculum_steps=curriculum,
        task=args.task,
        spawn_attitude_curriculum=args.spawn_attitude_curriculum,
        reused=reused,
    )
    publish(part, result)
    return result


def _plot_mean_std(results: dict, path: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for algo, color in (("ppo", "tab:blue"), ("dreamer", "tab:red"), ("td3", "tab:green")):
        runs = results.get(algo)
        if not runs:
            continue
        grid = np.linspace(0, min(r["history"][-1]["agent_steps"] for r in runs), 60)
        curves = np.array(
            [
                np.interp(grid, [h["agent_steps"] for h in r["history"]], [h["mean_return"] for h in r["history"]])
                for r in runs
            ]
        )
        mean, std = curves.mean(axis=0), curves.std(axis=0)
        ax.plot(grid, mean, color=color, label=f"{NAMES[algo]} ({len(runs)} seeds)")
        ax.fill_between(grid, mean - std, mean + std, color=color, alpha=0.2)
    (
        ax.set_xlabel("agent-steps"),
        ax.set_ylabel("mean training-episode return"),
        ax.set_yscale("symlog", linthresh=100.0),
    )
    ax.legend()
    save_figure(fig, path)


def wall_part(task: str) -> str:
    """Part a at equal wall clock keeps one result per task: ``a_wall_velocity``, ``a_wall_pilot``, ..."""
    return f"a_wall_{task}"


def _part_result(part: str) -> dict | None:
    """A part's result from its run folder, or from its record where the run folder is gone; None if neither."""
    for path in (RUNS / part / "result.json", RECORDS / f"{part}.json"):
        if path.is_file():
            return json.loads(path.read_text())
    return None


def _generalist_runs() -> dict:
    """{learner: [((orientation error, position error), checkpoint), ...] sorted} over part a and every
    a_wall_<task>; a record without orientation errors sorts after every run that has them."""
    runs: dict = {}
    for part in ("a", *(wall_part(t) for t in learn_compare.TASKS)):
        result = _part_result(part)
        for a, p in (result or {}).get("learners", {}).items():
            errors = p.get("ori_err_deg") or [None] * len(p["checkpoints"])
            for ckpt, ori, pos in zip(p["checkpoints"], errors, p["pos_err_m"]):
                runs.setdefault(a, []).append(((ori if ori is not None else np.inf, pos), ckpt))
    return {a: sorted(found) for a, found in runs.items()}


def best_generalists(errors: bool = False) -> dict:
    """{learner: checkpoint of its seed with the lowest capsule orientation error} over every run of part a and of
    each a_wall_<task> (so that the camera faces what the craft inspects) whose checkpoint is still here; by
    position error where a record has no orientation error. A better run whose checkpoint is gone is named.
    ``errors``: {learner: ((orientation, position), checkpoint)} instead."""
    best = {}
    for a, found in _generalist_runs().items():
        here = [(key, c) for key, c in found if Path(c).is_file()]
        gone = [c for key, c in found if here and key < here[0][0] and not Path(c).is_file()]
        if gone:  # records keep figures, not policies: say which better run cannot be flown
            print(f"{a}: {', '.join(gone)} held its attitude better but its checkpoint is gone; flying {here[0][1]}")
        if here:
            best[a] = here[0] if errors else here[0][1]
        else:
            print(f"{a}: no checkpoint of part a's runs is here; left out")
    if not best:
        raise SystemExit(
            "part a's generalists have no checkpoint here: their tables came from benchmarks/records/, which keep "
            "figures, not policies. Train them again with part a (the command in docs/results.md)."
        )
    return best


def best_of_all() -> tuple[str, str]:
    """(learner, checkpoint) of the generalist that holds its attitude best of every learner's best."""
    algo, (_, ckpt) = min(best_generalists(errors=True).items(), key=lambda item: item[1][0])
    return algo, ckpt


# ----------------------------------------------------------------------------- b. patterns
def fly_patterns(policies: dict, out: Path) -> dict:
    """{name: {pattern: metrics}} for each policy spec on the six patterns (its checkpoint's env, or the track task)."""
    table_ = {}
    for name, spec in policies.items():
        cfg, policy = policy_env(spec), load(spec)
        table_[name] = {p: measure(pattern_config(cfg, p), policy, out / name / p) for p in ORDER}
        print(f"{name}: " + ", ".join(f"{p} {table_[name][p]['pos_err_m']:.2f} m" for p in ORDER), flush=True)
    return table_


def _metric_rows(measured: dict) -> list[list]:
    rows = []
    for name, per in measured.items():
        m = {k: float(np.mean([per[p][k] for p in ORDER])) for k in per[ORDER[0]]}
        rows.append(
            [
                NAMES.get(name, name),
                *[per[p]["pos_err_m"] for p in ORDER],
                m["pos_err_m"],
                m["ori_err_deg"],
                m["jerk_m_s3"],
                m["smoothness"],
                m["delta_v_m_s"],
            ]
        )
    return rows


PATTERN_HEADER = [
    "policy",
    *ORDER,
    "mean position error (m)",
    "orientation error (deg)",
    "jerk (m/s^3)",
    "action smoothness",
    "delta-v (m/s)",
]


def _plot_paths(out: Path, names: list[str], path: Path) -> None:
    from avist_ma.eval.rollout import Trajectory

    plt = _pyplot()
    fig = plt.figure(figsize=(13, 8))
    colors = dict(zip(names, ("tab:blue", "tab:red", "tab:green", "tab:purple", "k")))
    for i, p in enumerate(ORDER):
        ax = fig.add_subplot(2, 3, i + 1, projection="3d")
        for j, name in enumerate(names):
            traj = Trajectory.load(out / name / p / "trajectory.npz")
            if j == 0 and traj.reference_path.size:
                ref = traj.reference_path[0, 0]
                ax.plot(*ref.T, color="0.6", ls="--", lw=1.0, label="goal path")
            x = traj.position[:, 0, 0]
            ax.plot(*x.T, color=colors[name], lw=1.0, label=NAMES.get(name, name))
        ax.set_title(p)
        if i == 0:
            ax.legend(fontsize=7)
    save_figure(fig, path)


def part_b(args) -> dict:
    t0 = time.perf_counter()
    policies = {**best_generalists(), SHIPPED: SHIPPED, "controller": "controller"}
    measured = fly_patterns(policies, RUNS / "b")
    _plot_paths(RUNS / "b", list(policies), IMAGES / "paper_b_paths.png")
    result = {"policies": policies, "patterns": measured, "wall_s": round(time.perf_counter() - t0)}
    publish("b", result)
    return result


# ----------------------------------------------------------------------------- c. specialist
def part_c(args) -> dict:
    from avist_ma.agents.learners import get_learner

    t0 = time.perf_counter()
    algo, generalist = best_of_all()
    info = checkpoint_info(generalist)
    env_cfg = replace(env_config_from_dict(info["env"]), goal="capsule", goal_speed=0.25)
    agent = learn_compare.agent_config(algo, True, 8.0, [])[1]
    done = info["history"][-1]["agent_steps"]
    agent["curriculum_steps"] = 0  # the capsule at its own speed; spawn spread and speeds at the task's full level
    if algo == "ppo":
        rows = agent["n_envs"] * env_cfg.n_agents * agent["num_steps_per_env"]
        budget = {"iterations": max(1, args.agent_steps // rows)}
    else:
        budget = {"agent_steps": args.agent_steps}
    specialist = (
        get_learner(algo)
        .api()
        .train(env_cfg, agent, RUNS / "c" / f"{algo}_capsule", seed=0, resume=generalist, progress=False, **budget)
    )
    trained = checkpoint_info(specialist)["history"][-1]["agent_steps"] - done
    measured = fly_patterns({f"generalist ({NAMES[algo]})": generalist, "specialist": str(specialist)}, RUNS / "c")
    result = {
        "learner": algo,
        "generalist": generalist,
        "specialist": str(specialist),
        "agent_steps": trained,
        "patterns": measured,
        "wall_s": round(time.perf_counter() - t0),
    }
    publish("c", result)
    return result


# ----------------------------------------------------------------------------- d. morphologies
UNSEEN = ROOT / "avist_ma" / "configs" / "spacecraft" / "unseen.yaml"


def _unseen_morphologies() -> list:
    import yaml

    return list(yaml.safe_load(UNSEEN.read_text())["env"]["morphologies"])


def _capsule_by_morphology(ckpt: str, morphologies: list, out: Path) -> dict:
    """Capsule error of each morphology flying alone in a team of 4 of its kind."""
    base = env_config_from_dict(checkpoint_info(ckpt)["env"])
    policy = load(ckpt)
    errors = {}
    for m in morphologies:
        name = m if isinstance(m, str) else m["name"]
        cfg = pattern_config(base, "capsule", morphologies=(m,), n_agents=4)
        errors[name] = measure(cfg, policy, out / name)["pos_err_m"]
    return errors


def part_d(args) -> dict:
    from avist_ma.agents.learners import get_learner

    t0 = time.perf_counter()
    algo = args.learner
    trained = ["1U", "3U", "6U", "12U"]
    unseen = _unseen_morphologies()
    everyone = trained + unseen
    mixed = [str(COMPARE / f"{algo}_{s}" / "checkpoint.pt") for s in args.seeds]
    for path in mixed:
        if not Path(path).is_file():
            raise SystemExit(f"{path} is missing: run part a with --learners {algo} first")
    only_3u = []
    for seed in args.seeds:
        env_cfg, agent = learn_compare.agent_config(
            algo, True, 8.0, [], args.curriculum_steps, args.task, args.spawn_attitude_curriculum == "on"
        )  # as a's runs
        env_cfg = replace(env_cfg, morphologies=("3U",))
        run_dir = RUNS / "d" / f"{algo}_3u_{seed}"
        ckpt = run_dir / "checkpoint.pt"
        if not (args.reuse and ckpt.is_file()):
            if algo == "ppo":
                rows = agent["n_envs"] * env_cfg.n_agents * agent["num_steps_per_env"]
                budget = {"iterations": -(-args.agent_steps // rows)}
            else:
                budget = {"agent_steps": args.agent_steps}
            get_learner(algo).api().train(env_cfg, agent, run_dir, seed=seed, progress=False, **budget)
        only_3u.append(str(ckpt))
    errors = {
        "mixed": [_capsule_by_morphology(c, everyone, RUNS / "d" / f"mixed_{i}") for i, c in enumerate(mixed)],
        "3U alone": [_capsule_by_morphology(c, everyone, RUNS / "d" / f"3u_{i}") for i, c in enumerate(only_3u)],
    }
    names = [m if isinstance(m, str) else m["name"] for m in everyone]
    mean = {k: {n: float(np.mean([e[n] for e in v])) for n in names} for k, v in errors.items()}
    seen_mean = float(np.mean([mean["mixed"][n] for n in trained]))
    unseen_names = names[len(trained) :]
    ratio = {n: mean["mixed"][n] / seen_mean for n in unseen_names}
    result = {
        "learner": algo,
        "agent_steps": args.agent_steps,
        "seeds": args.seeds,
        "errors": errors,
        "mean": mean,
        "mixed_trained_mean_m": seen_mean,
        "unseen_over_trained": ratio,
        "wall_s": round(time.perf_counter() - t0),
    }
    result["morphologies"] = names
    publish("d", result)
    return result


# ----------------------------------------------------------------------------- e. robustness
CONDITIONS = {
    "nominal": {},
    "pushes": {"pushes": {"enabled": True}},
    "faults": {"faults": {"probability": 0.125, "onset": [0.0, 30.0]}},
}
"""Pushes: the world's defaults (up to 2 N and 0.087 N m held 0.1 s, every 5-20 s); faults: each thruster
fails with probability 1/8 (half stuck off, half at 20-80 % thrust) at a time drawn in the first 30 s."""


def _with_condition(cfg: EnvConfig, condition: dict) -> EnvConfig:
    from avist_ma.sim.disturbances import FaultConfig, PushConfig

    world = cfg.world
    if "pushes" in condition:
        world = replace(world, pushes=PushConfig(**condition["pushes"]))
    if "faults" in condition:
        world = replace(world, faults=FaultConfig(**condition["faults"]))
    return replace(cfg, world=world)


def part_e(args) -> dict:
    t0 = time.perf_counter()
    policies = {**best_generalists(), "controller": "controller"}
    c = RUNS / "c" / "result.json"
    if c.is_file():
        policies["specialist"] = json.loads(c.read_text())["specialist"]
    base = learn_compare.track_task("ppo")[0]
    measured = {}
    for name, spec in policies.items():
        cfg = base if spec == "controller" else env_config_from_dict(checkpoint_info(spec)["env"])
        policy = load(spec)
        measured[name] = {
            k: measure(_with_condition(pattern_config(cfg, "capsule"), cond), policy, RUNS / "e" / name / k)
            for k, cond in CONDITIONS.items()
        }
        print(f"{name}: " + ", ".join(f"{k} {v['pos_err_m']:.2f} m" for k, v in measured[name].items()), flush=True)
    result = {
        "policies": policies,
        "conditions": CONDITIONS,
        "capsule": measured,
        "wall_s": round(time.perf_counter() - t0),
    }
    publish("e", result)
    return result


# ----------------------------------------------------------------------------- f. around the assets
ASSETS = ("gateway", "iss", "venus_express")


def part_f(args) -> dict:
    t0 = time.perf_counter()
    c = RUNS / "c" / "result.json"
    spec = json.loads(c.read_text())["specialist"] if c.is_file() else best_of_all()[1]
    base = env_config_from_dict(checkpoint_info(spec)["env"])
    measured = {
        name: {asset: _fly_asset(base, asset, policy, args.seconds, name == "policy") for asset in ASSETS}
        for name, policy in (("policy", load(spec)), ("controller", make_policy("controller")))
    }
    result = {
        "policy": spec,
        "seconds": args.seconds,
        "assets": measured["policy"],
        "controller": measured["controller"],
        "wall_s": round(time.perf_counter() - t0),
    }
    publish("f", result)
    return result


def _fly_asset(base: EnvConfig, asset: str, policy, seconds: float, draw: bool) -> dict:
    """One env of ``policy`` on ``asset``'s scripted orbits: errors, collisions, closest approach and the camera
    frames' share on the target; ``draw``: its figures too."""
    from avist_ma.eval.rollout import Trajectory

    # goal attitudes that point the camera at the surface, as the inspect task's: the craft inspects what it orbits
    cfg = replace(base, target=asset, goal="orbit", episode_seconds=seconds, look_at_target=True)
    out = RUNS / "f" / ("" if draw else "controller") / asset
    m = evaluate(cfg, policy, out, n_envs=1, seed=1000)
    traj = Trajectory.load(out / "trajectory.npz")
    shares = on_target_shares(cfg, traj)
    measured = {
        "pos_err_m": m["position_error_settled_mean_m"]["mean"],
        "ori_err_deg": m["orientation_error_settled_mean_deg"]["mean"],
        "collisions": m["collisions"]["total"],
        "min_target_distance_m": m["min_target_distance_m"]["min"],
        "camera_on_target": float(np.median(shares)),
        "camera_on_target_samples": int(shares.size),
    }
    if draw:
        _render_asset(cfg, traj, IMAGES / f"paper_f_{asset}.png")
    print(f"{asset}{'' if draw else ' (controller)'}: {measured}", flush=True)
    return measured


def on_target_shares(cfg: EnvConfig, traj, every_seconds: float = 10.0, size: int = 64) -> np.ndarray:
    """[S, K] share of each craft's camera frame (env 0) on the target every ``every_seconds`` of the flown
    trajectory: the ray images of the main job's report (``avist_ma/eval/camera_frames.py``), among the teammates."""
    from types import SimpleNamespace

    from avist_ma.assets.spacecraft import get_morphology
    from avist_ma.assets.targets import coverage_mesh, get_target
    from avist_ma.coverage.images import TARGET_PART_0, RayImager
    from avist_ma.envs.camera_images import ray_images

    rays = RayImager(coverage_mesh(get_target(cfg.resolved_target), cfg.coverage.max_edge), cfg.coverage.camera, size)
    team = [[get_morphology(cfg.morphologies[k % len(cfg.morphologies)]) for k in range(cfg.n_agents)]]
    every = max(1, int(round(every_seconds / float(traj.time[1, 0] - traj.time[0, 0]))))
    shares = []
    for t in range(every, len(traj.position), every):
        world = SimpleNamespace(position=traj.position[t, :1], quaternion=traj.quaternion[t, :1], morphologies=team)
        shares.append((ray_images(rays, world, None)["segmentation"][0] >= TARGET_PART_0).mean(axis=(1, 2)))
    return np.array(shares)


def _render_asset(cfg: EnvConfig, traj, path: Path) -> Path:
    """The scene at the end (overview camera) above 4 frames of craft 0's inspection camera; the team's flown
    paths over the target's projected faces beside it (``<path stem>_paths.png``)."""
    from avist_ma.assets.spacecraft import get_morphology
    from avist_ma.assets.targets import get_target
    from avist_ma.eval.report import plot_team_paths
    from avist_ma.sim.render import SceneRenderer

    plt = _pyplot()
    target = get_target(cfg.resolved_target)
    plot_team_paths(traj, target.mesh, path.with_name(path.stem + "_paths.png"))
    morphs = [get_morphology(cfg.morphologies[k % len(cfg.morphologies)]) for k in range(cfg.n_agents)]
    renderer = SceneRenderer(target, morphs, width=800, height=450)
    camera = cfg.coverage.camera
    try:
        overview = renderer.render(traj.position[-1, 0], traj.quaternion[-1, 0])
        steps = np.linspace(0, len(traj.position) - 1, 4).astype(int)
        frames = []
        for t in steps:
            pos, rot = camera.world_pose(traj.position[t, 0, 0], traj.quaternion[t, 0, 0])
            frames.append(
                renderer.camera_view(
                    pos,
                    rot,
                    camera.hfov_deg,
                    camera.vfov_deg,
                    height=180,
                    positions=traj.position[t, 0],
                    quaternions=traj.quaternion[t, 0],
                )
            )
    finally:
        renderer.close()
    fig = plt.figure(figsize=(12, 6.5))
    grid = fig.add_gridspec(2, 4, height_ratios=[2.2, 1])
    ax = fig.add_subplot(grid[0, :])
    ax.imshow(overview)
    ax.set_title(f"{cfg.resolved_target}: the team at {float(traj.time[-1, 0]):.0f} s"), ax.axis("off")
    for i, (t, frame) in enumerate(zip(steps, frames)):
        a = fig.add_subplot(grid[1, i])
        a.imshow(frame), a.axis("off"), a.set_title(f"craft 0 camera, {float(traj.time[t, 0]):.0f} s", fontsize=8)
    return save_figure(fig, path)


# ----------------------------------------------------------------------------- tables from records
def _orientation(p: dict) -> str:
    errors = [e for e in p.get("ori_err_deg") or [] if e is not None]
    return ", ".join(f"{e:.0f}" for e in errors) if errors else "not recorded"


def render_a(r: dict) -> str:
    """Part a (equal agent-steps) or a_wall_<task> (equal wall clock: ``wall_minutes`` set, each learner's
    agent-steps shown)."""
    per, level, wall = r["learners"], r["trained_level"], r.get("wall_minutes")
    rows = [
        [
            NAMES[a],
            f"{np.mean(p['return']):.0f} +- {np.std(p['return']):.0f}",
            f"{np.mean(p['pos_err_m']):.2f}",
            ", ".join(f"{e:.2f}" for e in p["pos_err_m"]),
            sum(e <= 0.5 for e in p["pos_err_m"]),
            _orientation(p),
            ", ".join(f"{e:.2f}" for e in p["pos_err_trained_level_m"]),
            sum(e <= 0.5 for e in p["pos_err_trained_level_m"]),
            f"{np.mean(p['wall_s']):.0f}",
            *([f"{np.mean(p['agent_steps_done']):,.0f}"] if wall else []),
        ]
        for a, p in per.items()
    ]
    header = [
        "learner",
        "final return (mean +- std over seeds)",
        "capsule error (m, mean)",
        "per seed",
        "seeds <= 0.5 m",
        "orientation error per seed (deg)",
        "per seed, spawns at the level each run reached" if wall else f"per seed, spawns at level {level:.3f}",
        "seeds <= 0.5 m there",
        "wall per run (s)",
        *(["agent-steps per run (mean)"] if wall else []),
    ]
    order = sorted(per, key=lambda a: -np.mean(per[a]["return"]))
    budget = ["wall clock per run", f"{wall:g} min"] if wall else ["agent-steps per run", f"{r['agent_steps']:,}"]
    facts = [
        budget,
        ["curriculum (agent-steps)", f"{r['curriculum_steps']:,}"],
        ["curriculum level at the end", "each run's agent-steps / curriculum" if wall else f"{level:.3f}"],
        ["task", r["task"]],
        ["spawn attitude curriculum", r["spawn_attitude_curriculum"]],
        [f"zero-thrust return at level {level:.3f}", f"{r['zero_thrust_return']:.0f}"],
        ["runs reused", r.get("reused", "")],
        ["ordering by final return", " > ".join(NAMES[a] for a in order)],
    ]
    return "\n\n".join(
        [
            made_by(r),
            table(header, rows),
            table(["", ""], facts),
            "![return against agent-steps, mean +- std over seeds]"
            f"(images/paper_{wall_part(r['task']) if wall else 'a'}_curves.png)",
        ]
    )


def render_b(r: dict) -> str:
    return "\n\n".join(
        [
            made_by(r),
            table(PATTERN_HEADER, _metric_rows(r["patterns"])),
            "![agent 0 of env 0 on each pattern](images/paper_b_paths.png)",
        ]
    )


def render_c(r: dict) -> str:
    facts = [
        ["generalist", f"{NAMES[r['learner']]}, run `{Path(r['generalist']).parent}`"],
        ["agent-steps of fine-tuning", f"{r['agent_steps']:,}"],
    ]
    return "\n\n".join([made_by(r), table(["", ""], facts), table(PATTERN_HEADER, _metric_rows(r["patterns"]))])


def render_d(r: dict) -> str:
    names, mean = r["morphologies"], r["mean"]
    ratios = [[n, f"{x:.2f}x"] for n, x in r["unseen_over_trained"].items()]
    return "\n\n".join(
        [
            made_by(r),
            table(["trained on", *names], [[k, *[mean[k][n] for n in names]] for k in mean]),
            table(
                [f"unseen craft, mixed-trained (its trained mean {r['mixed_trained_mean_m']:.2f} m)", "ratio"], ratios
            ),
        ]
    )


def render_e(r: dict) -> str:
    conditions = list(r["conditions"])
    rows = [
        [NAMES.get(n, n), *[m[k]["pos_err_m"] for k in conditions], *[m[k]["ori_err_deg"] for k in conditions]]
        for n, m in r["capsule"].items()
    ]
    header = ["policy", *[f"{k} (m)" for k in conditions], *[f"{k} (deg)" for k in conditions]]
    return "\n\n".join([made_by(r), table(header, rows)])


def render_f(r: dict) -> str:
    header = [
        "asset",
        "settled position error (m)",
        "orientation error (deg)",
        "collisions",
        "closest approach (m)",
        "camera frame on the target (median)",
    ]
    rows = [
        [
            a,
            m["pos_err_m"],
            m["ori_err_deg"],
            m["collisions"],
            m["min_target_distance_m"],
            m.get("camera_on_target"),
        ]
        for a, m in [*r["assets"].items(), *((f"{a} (controller)", m) for a, m in r.get("controller", {}).items())]
    ]
    pictures = [
        f"![{a}: the team and craft 0's camera](images/paper_f_{a}.png)\n\n"
        f"![{a}: the flown paths](images/paper_f_{a}_paths.png)"
        for a in r["assets"]
    ]
    return "\n\n".join([made_by(r), f"policy: run `{Path(r['policy']).parent.name}`", table(header, rows), *pictures])


RENDER = {
    "a": render_a,
    **{wall_part(t): render_a for t in learn_compare.TASKS},
    **{"b": render_b, "c": render_c, "d": render_d, "e": render_e, "f": render_f},
}
"""Each part's markdown from its record: the command line, tables and figures (the prose is docs/results.md's)."""


def tables(args) -> None:
    """Every part's section of docs/results.md again from its record in benchmarks/records/paper/."""
    for part, render in RENDER.items():
        path = RECORDS / f"{part}.json"
        if path.is_file():
            write_section(part, render(json.loads(path.read_text())))
            print(f"part {part}: from {path}")
        else:
            print(f"part {part}: no record yet ({path}); its section is left as it is")


# ----------------------------------------------------------------------------- entry
PARTS = {"a": part_a, "b": part_b, "c": part_c, "d": part_d, "e": part_e, "f": part_f, "tables": tables}


def main() -> None:
    global RUNS, COMPARE, RESULTS, IMAGES
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("part", choices=sorted(PARTS))
    parser.add_argument(
        "--agent-steps", type=int, default=None, help="a, d: 1,000,000 per run; c: 200,000 of fine-tuning"
    )
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument(
        "--learners", nargs="+", choices=learn_compare.LEARNERS, default=list(learn_compare.LEARNERS), help="a"
    )
    parser.add_argument("--learner", choices=learn_compare.LEARNERS, default="ppo", help="d")
    parser.add_argument("--jobs", type=int, default=max(1, os.cpu_count() or 1), help="a: runs side by side")
    parser.add_argument(
        "--reuse",
        action="store_true",
        help="a: evaluate finished runs and resume interrupted ones; d: evaluate finished runs",
    )
    parser.add_argument(
        "--curriculum-steps", type=int, default=None, help="a, d: every learner's curriculum length (default: PPO's)"
    )
    parser.add_argument(
        "--spawn-attitude-curriculum",
        choices=("on", "off"),
        default="on",
        help="a, d: off: spawn attitudes uniformly random from the first episode (env.curriculum_spawn_attitude)",
    )
    parser.add_argument(
        "--task",
        choices=tuple(learn_compare.TASKS),
        default="reference",
        help="a, d: the paper's track reward, or the shipped pilot's departures from it (learn_compare --task)",
    )
    parser.add_argument(
        "--wall-minutes",
        type=float,
        default=None,
        help="a: every run trains this long instead of --agent-steps (equal wall clock; part a_wall_<task>)",
    )
    parser.add_argument("--seconds", type=float, default=120.0, help="f: episode length")
    parser.add_argument("--runs", type=Path, default=RUNS, help="where the parts keep their runs and result.json")
    parser.add_argument("--compare", type=Path, default=COMPARE, help="a's training runs (learn_compare's)")
    parser.add_argument("--results", type=Path, default=RESULTS, help="the markdown file the parts write into")
    parser.add_argument(
        "--images", type=Path, default=IMAGES, help="where the figures go (linked relative to --results)"
    )
    args = parser.parse_args()
    RUNS, COMPARE, RESULTS, IMAGES = args.runs, args.compare, args.results, args.images
    if args.agent_steps is None:
        args.agent_steps = 200_000 if args.part == "c" else 1_000_000
    os.environ.setdefault("MUJOCO_GL", "egl")
    PARTS[args.part](args)


if __name__ == "__main__":
    main()
