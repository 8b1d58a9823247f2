"""The ``avist-ma`` command. Config values are Hydra overrides (``key=value``, ``group=option``).

    avist-ma train [agent=ppo|dreamer|td3|value_map (avist_ma/agents/learners.py)] [task=inspect target=gateway ...]
    [run_dir=DIR] [resume=CKPT] [eval=false]
    avist-ma sweep [train overrides] sweep.grid='{KEY: [V1, V2]}' sweep.seeds=[0,1,2] [sweep.address=...]
    [sweep.cpus=1] [sweep.gpus=0] [sweep.eval=false] [run_dir=DIR]         (avist_ma/sweep.py: trials on Ray)
    avist-ma eval  [policy=controller|random|zero|greedy | checkpoint=CKPT] [pattern=capsule] [out=DIR] [envs=N]
    [video=true] [record=true] [overrides]
    avist-ma view  [policy=... | checkpoint=CKPT] [port=8765] [speed=1] [overrides]   (live, Foxglove WebSocket)
    avist-ma bag BAG [--out FILE.png] [--time S]                  (a recorded ROS 2 bag: topics, and its scene)
    avist-ma render --target gateway|iss|venus_express|MESH_FILE --out FILE.png
    avist-ma scenario run FILE... [--record] [--out DIR] [--batch N] [--threads N]
    avist-ma scenario list
    avist-ma bench NAME [ARGS...]       (runs benchmarks/NAME.py)
    avist-ma rollout [--envs 4] [--seconds 60] [--seed 0] [--team 1U 3U 6U 12U]

A bad override fails at once, naming the key. ``avist-ma COMMAND --help`` says more.
"""

from __future__ import annotations

import argparse
import json
import runpy
import sys
import time
from pathlib import Path

from avist_ma.agents.learners import LEARNERS
from avist_ma.assets.spacecraft import MORPHOLOGIES

AGENTS = (*LEARNERS, "controller")
BENCH_DIR = Path(__file__).resolve().parents[1] / "benchmarks"
"""The source checkout's benchmarks (they are scripts beside the package, not part of a wheel)."""


class UsageError(ValueError):
    """A bad command line: printed without a traceback, exit status 2."""


# ----------------------------------------------------------------------------- config
def split_args(args: list[str], special: dict[str, type]) -> tuple[dict, list[str]]:
    """Pull ``key=value`` pairs of the command's own keys out of the Hydra overrides."""
    own, overrides = {}, []
    for arg in args:
        key, eq, value = arg.partition("=")
        if not eq:
            raise UsageError(f"expected key=value, got {arg!r}")
        if key in special:
            kind = special[key]
            if kind is bool:
                if value.lower() not in ("true", "false", "1", "0"):
                    raise UsageError(f"{key} must be true or false, got {value!r}")
                own[key] = value.lower() in ("true", "1")
            else:
                try:
                    own[key] = kind(value)
                except ValueError:
                    raise UsageError(f"{key} must be {kind.__name__}, got {value!r}") from None
        else:
            overrides.append(arg)
    return own, overrides


def compose(overrides: list[str]) -> tuple[dict, object]:
    """The composed config dict and its validated EnvConfig."""
    from avist_ma.envs.config_io import env_config_from_dict
    from avist_ma.envs.factory import load_config

    try:
        cfg = load_config(overrides)
        env_cfg = env_config_from_dict(cfg.get("env") or {})
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    agent = cfg.get("agent") or {}
    if agent.get("name") not in AGENTS:
        raise UsageError(f"agent={agent.get('name')!r} is not available; allowed: {AGENTS}")
    return cfg, env_cfg


# ----------------------------------------------------------------------------- commands
BUDGETS = {key for learner in LEARNERS.values() for key in learner.budgets}
"""Every learner's budget keys of ``avist-ma train`` (``agent_steps``, ``iterations``)."""
TRAIN_KEYS = {
    "run_dir": str,
    "resume": str,
    "eval": bool,
    "wall_seconds": float,
    "eval_envs": int,
    **{key: int for key in BUDGETS},
}


def cmd_train(args: list[str]) -> int:
    budgets = BUDGETS
    own, overrides = split_args(args, TRAIN_KEYS)
    from avist_ma.agents.learners import checkpoint_info
    from avist_ma.agents.training import TrainingStopped

    cfg, env_cfg = compose(overrides)
    learner, agent = _learner_for(cfg["agent"], own, budgets, env_cfg)
    run_dir = Path(
        own.get("run_dir")
        or f"runs/{learner.name}_{env_cfg.task}_{env_cfg.resolved_target or 'free'}_{time.strftime('%Y%m%d_%H%M%S')}"
    )
    where = " + ".join(env_cfg.target_mix) or env_cfg.resolved_target or "free space"
    print(
        f"avist-ma train: {learner.name} on {env_cfg.task} ({where}), "
        f"{env_cfg.n_agents} agents x {agent['n_envs']} envs -> {run_dir}",
        flush=True,
    )
    t0 = time.perf_counter()
    seed = int(cfg.get("seed", 0))
    try:
        checkpoint = learner.api().train(
            env_cfg,
            agent,
            run_dir,
            seed=seed,
            resume=own.get("resume"),
            wall_seconds=own.get("wall_seconds"),
            **{key: own[key] for key in learner.budgets if key in own},
        )
    except TrainingStopped as stop:  # Ctrl-C or SIGTERM: the checkpoint is written, say where and stop
        print(f"avist-ma train: {stop}", flush=True)
        return 130
    from avist_ma.eval.report import plot_training_curve

    history = checkpoint_info(checkpoint)["history"]
    plot_training_curve(history, run_dir / "training_curve.png")
    last = history[-1]
    if "round" in last:  # the value map: an iteration is one batch of episodes
        count = f"{last['round'] + 1} rounds ({last['iteration']} batches of episodes)"
    elif "iteration" in last:
        count = f"{last['iteration']} iterations"
    else:
        count = f"{last['updates']} updates"
    print(
        f"trained {count}, {last['agent_steps']:,} agent-steps in {time.perf_counter() - t0:.0f} s; "
        f"checkpoint {checkpoint}",
        flush=True,
    )
    if own.get("eval", True):
        return _evaluate(checkpoint, env_cfg, run_dir / "report", n_envs=own.get("eval_envs", 1), seed=seed)
    return 0


def _learner_for(agent: dict, own: dict, budgets: set[str], env_cfg=None):
    """The learner ``agent.name`` names, with its agent block (and the env config, where the learner checks one)
    checked and the budget and resume keys fitting it."""
    if agent["name"] not in LEARNERS:
        raise UsageError(
            f"agent={agent['name']} does not train (learners: {sorted(LEARNERS)}); use `avist-ma eval "
            f"policy={agent['name']}`"
        )
    learner = LEARNERS[agent["name"]]
    for key in sorted(budgets - set(learner.budgets)):
        if key in own:
            users = sorted(name for name, other in LEARNERS.items() if key in other.budgets)
            counts = "= or ".join(learner.budgets)
            raise UsageError(f"{key}= is for agent={'|'.join(users)}; {learner.name} counts {counts}=")
    from avist_ma.agents.learners import checkpoint_info

    try:
        learner.api().check_agent_config(agent)
        if env_cfg is not None and hasattr(learner.api(), "check_env_config"):
            learner.api().check_env_config(env_cfg)
        found = checkpoint_info(own["resume"])["algo"] if own.get("resume") else learner.name
    except (ValueError, FileNotFoundError) as exc:
        raise UsageError(str(exc)) from None
    if found != learner.name:
        raise UsageError(f"resume={own['resume']} is a {found} checkpoint, but agent={learner.name}")
    return learner, agent


SWEEP_KEYS = {
    "run_dir": str,
    "sweep.grid": str,
    "sweep.seeds": str,
    "sweep.address": str,
    "sweep.cpus": float,
    "sweep.gpus": float,
    "sweep.eval": bool,
}


def cmd_sweep(args: list[str]) -> int:
    """Every trial of the grid checked here first (a bad override fails before Ray starts), then run on Ray."""
    import yaml

    from avist_ma import sweep

    own, overrides = split_args(args, SWEEP_KEYS)
    try:
        grid = sweep.parse_grid(own.get("sweep.grid"))
        trials = sweep.grid_trials(grid, yaml.safe_load(own.get("sweep.seeds", "[0]")), overrides)
    except (ValueError, yaml.YAMLError) as exc:
        raise UsageError(str(exc)) from None
    for trial in trials:  # each trial's config, checked as `avist-ma train` checks it
        train_own, rest = split_args(list(trial.args), TRAIN_KEYS)
        trial_cfg, trial_env = compose(rest)
        _learner_for(trial_cfg["agent"], train_own, BUDGETS, trial_env)
    sweep_dir = Path(own.get("run_dir") or f"runs/sweep_{time.strftime('%Y%m%d_%H%M%S')}")
    trial_args = [f"eval={str(own.get('sweep.eval', False)).lower()}"]
    trials = [sweep.Trial(t.name, (*t.args, *trial_args), t.values) for t in trials]
    kept = sum(sweep.finished(sweep_dir / t.name) is not None for t in trials)
    print(f"avist-ma sweep: {len(trials)} trials ({kept} finished before) -> {sweep_dir}", flush=True)

    def done(trial, row):
        print(f"  {trial.name}: {row.get('agent_steps', 0):,} agent-steps in {row['seconds']:.0f} s", flush=True)

    try:
        table = sweep.run_sweep(
            trials,
            sweep_dir,
            address=own.get("sweep.address"),
            cpus=own.get("sweep.cpus", 1.0),
            gpus=own.get("sweep.gpus", 0.0),
            on_done=done,
        )
    except (ValueError, RuntimeError) as exc:
        raise UsageError(str(exc)) from None
    except KeyboardInterrupt:
        print(f"avist-ma sweep: stopped; run the same command again to resume {sweep_dir}", flush=True)
        return 130
    print(f"table of {len(table)} trials: {sweep_dir / 'sweep.md'}", flush=True)
    return 0


POLICY_KEYS = {"policy": str, "checkpoint": str, "pattern": str, "seconds": float}
RECORD_KEYS = {"record.rate": float, "record.coverage_period": float}


def _policy_and_config(own: dict, overrides: list[str]) -> tuple[str, dict, object]:
    """The policy spec and the composed config of eval and view: a checkpoint brings its own env config."""
    if "checkpoint" in own and "policy" in own:
        raise UsageError("give policy= or checkpoint=, not both")
    spec = own.get("checkpoint") or own.get("policy", "controller")
    if "pattern" in own:
        overrides.append(f"env.goal={own['pattern']}")
    if "seconds" in own:
        overrides.append(f"env.episode_seconds={own['seconds']}")
    if "checkpoint" in own:  # the checkpoint's own task, morphologies and rewards, then the overrides
        from avist_ma.agents.learners import checkpoint_info

        try:
            saved = checkpoint_info(own["checkpoint"])["env"]
        except (FileNotFoundError, ValueError) as exc:
            raise UsageError(str(exc)) from None
        overrides = [_as_override(k, v) for k, v in _flatten(saved, "env")] + overrides
    cfg, env_cfg = compose(overrides)
    return spec, cfg, env_cfg


def _record_options(own: dict) -> dict:
    return {key.removeprefix("record."): own[key] for key in RECORD_KEYS if key in own}


def cmd_eval(args: list[str]) -> int:
    own, overrides = split_args(
        args, {**POLICY_KEYS, "out": str, "envs": int, "video": bool, "record": str, **RECORD_KEYS}
    )
    spec, cfg, env_cfg = _policy_and_config(own, overrides)
    out = Path(
        own.get("out")
        or f"reports/{Path(spec).stem}_{env_cfg.task}_{env_cfg.resolved_goal}_{time.strftime('%Y%m%d_%H%M%S')}"
    )
    record = own.get("record", "false")
    record = {"false": None, "0": None, "true": out / "bag", "1": out / "bag"}.get(record.lower(), record)
    if record is None and _record_options(own):
        raise UsageError("record.rate and record.coverage_period need record=true (or record=BAG_DIR)")
    return _evaluate(
        spec,
        env_cfg,
        out,
        n_envs=own.get("envs", 1),
        seed=int(cfg.get("seed", 0)),
        video=own.get("video", False),
        controller=cfg["agent"] if cfg["agent"].get("name") == "controller" else None,
        record=record,
        record_options=_record_options(own),
    )


def cmd_view(args: list[str]) -> int:
    own, overrides = split_args(
        args,
        {**POLICY_KEYS, "host": str, "port": int, "speed": float, "episodes": int, "ros": bool, **RECORD_KEYS},
    )
    spec, cfg, env_cfg = _policy_and_config(own, overrides)
    from dataclasses import replace

    from avist_ma.envs.factory import build_core
    from avist_ma.eval import make_policy
    from avist_ma.ros.live import serve

    seed = int(cfg.get("seed", 0))
    try:
        policy = make_policy(
            str(spec), seed=seed, controller=cfg["agent"] if cfg["agent"].get("name") == "controller" else None
        )
    except (FileNotFoundError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    coverage = replace(env_cfg.coverage, count_views=True)
    env = build_core(replace(env_cfg, auto_reset=False, target_mix=(), coverage=coverage), n_envs=1, seed=seed)
    host = own.get("host", "127.0.0.1")

    def ready(port: int) -> None:
        print(
            f"avist-ma view: {spec} on {env_cfg.task} ({env_cfg.resolved_target or 'free space'}); Foxglove: open "
            f"connection, Foxglove WebSocket, ws://{host}:{port} (Ctrl-C stops)",
            flush=True,
        )

    try:
        flown = serve(
            env,
            policy,
            host=host,
            port=own.get("port", 8765),
            speed=own.get("speed", 1.0),
            episodes=own.get("episodes", 0),
            ros=own.get("ros", False),
            on_ready=ready,
            **_record_options(own),
        )
    except (RuntimeError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    except KeyboardInterrupt:
        return 130
    finally:
        env.close()
    print(f"avist-ma view: {flown} episode(s) served", flush=True)
    return 0


def _flatten(d: dict, prefix: str):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _flatten(v, f"{prefix}.{k}")
        else:
            yield f"{prefix}.{k}", v


def _as_override(key: str, value) -> str:
    return f"{key}={json.dumps(value)}" if value is not None else f"{key}=null"


def _evaluate(
    spec,
    env_cfg,
    out: Path,
    n_envs: int = 1,
    seed: int = 0,
    video: bool = False,
    controller: dict | None = None,
    record: Path | str | None = None,
    record_options: dict | None = None,
) -> int:
    from avist_ma.eval import evaluate, make_policy
    from avist_ma.eval.metrics import summary_line

    try:
        policy = make_policy(str(spec), seed=seed, controller=controller)
    except (FileNotFoundError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    fly, extra = None, {"policy": str(spec)}
    if record is not None:  # a bad or existing bag path fails before anything flies
        from avist_ma.ros import check_bag_path, record_rollout

        try:
            check_bag_path(record)
        except (FileExistsError, PermissionError) as exc:
            raise UsageError(str(exc)) from None
        fly = lambda env, policy: record_rollout(env, policy, record, reset=False, **(record_options or {}))
        extra["bag"] = str(record)
    t0 = time.perf_counter()
    m = evaluate(env_cfg, policy, out, n_envs=n_envs, seed=seed, video=video, extra=extra, fly=fly)
    took = f" [{time.perf_counter() - t0:.0f} s]\nreport: {out} ({', '.join(m['files'])})"
    print(summary_line(spec, m) + took, flush=True)
    return 0


def cmd_bag(args) -> int:
    from avist_ma.ros.bag_view import draw_bag, read_bag

    try:
        contents = read_bag(args.path)
    except (FileNotFoundError, ValueError, RuntimeError) as exc:
        raise UsageError(str(exc)) from None
    print(contents.summary())
    if args.out:
        print(f"scene at {contents.nearest_time(args.time):.1f} s -> {draw_bag(contents, args.out, args.time)}")
    return 0


def cmd_bench(args: list[str]) -> int:
    names = sorted(p.stem for p in BENCH_DIR.glob("*.py") if p.stem != "common") if BENCH_DIR.is_dir() else []
    if not names:
        raise UsageError(
            f"no benchmarks at {BENCH_DIR}: they are scripts in the source checkout (install it with pip install -e .)"
        )
    if not args or args[0] in ("-h", "--help"):
        print(f"usage: avist-ma bench NAME [ARGS...]; NAME one of {names}")
        return 0 if args else 2
    if args[0] not in names:
        raise UsageError(f"unknown benchmark {args[0]!r}; available: {names}")
    sys.argv = [str(BENCH_DIR / f"{args[0]}.py"), *args[1:]]
    runpy.run_path(sys.argv[0], run_name="__main__")
    return 0


def cmd_scenario(args) -> int:
    from avist_ma.scenarios import LIBRARY, ScenarioError
    from avist_ma.scenarios.pytest_plugin import golden_path
    from avist_ma.scenarios.runner import run_scenario

    if args.action == "list":
        for path in sorted(LIBRARY.glob("scenario_*.yaml")):
            from avist_ma.scenarios import load_scenario

            print(f"{path}\n    {load_scenario(path).description}")
        return 0
    if not args.files:
        raise UsageError("scenario run needs at least one FILE (avist-ma scenario list shows the shipped ones)")
    failed = 0
    for name in args.files:
        path = Path(name)
        golden = golden_path(path)
        out = Path(args.out) / path.stem if args.out else None
        try:
            result = run_scenario(
                path,
                batch=args.batch,
                threads=args.threads,
                out_dir=out,
                record=golden if args.record else None,
                golden=golden if golden.is_file() and not args.record else None,
            )
        except (ScenarioError, FileNotFoundError) as exc:
            print(f"avist-ma scenario: error: {exc}", file=sys.stderr)
            return 2
        print(
            result.summary()
            + (f"\n  trace recorded: {golden}" if args.record else "")
            + (f"\n  report: {out}" if out else ""),
            flush=True,
        )
        failed += not result.passed
    return 1 if failed else 0


HELP = {
    "sweep": "Run many training runs on Ray: a grid of overrides x seeds (avist_ma/sweep.py). Own keys: "
    "sweep.grid='{KEY: [V1, V2], ...}', sweep.seeds=[0,1,2], sweep.address=auto|ray://HOST:PORT (default: a local "
    "Ray), sweep.cpus=N and sweep.gpus=F per trial, sweep.eval=true|false, run_dir=DIR (the sweep's folder). Every "
    "other key is the trials' `avist-ma train` argument (budget, overrides). Run it again to resume.",
    "train": "Train a shared policy (PPO from rsl-rl-lib, DreamerV3, TD3 from skrl, or the value-map camera "
    "pointer) on a task, then evaluate it. Own keys: "
    "run_dir=DIR, "
    "resume=CKPT (continues the counters and optimizer; Dreamer: the replay too), agent_steps=N "
    "(every learner; PPO rounds up to whole iterations), iterations=N (PPO), rounds=N (value_map), wall_seconds=S, "
    "eval=true|false, eval_envs=N. "
    "Everything else is a Hydra override: agent=ppo|dreamer|td3|value_map, task=track|inspect, "
    "target=gateway|iss|venus_express|none, "
    "spacecraft=mixed|single_3u|custom, experiment=NAME, seed=N, env.<field>=..., agent.<field>=....",
    "eval": "Roll out a policy for one episode and write a report folder (metrics.json, trajectory.npz, plots; "
    "heatmap for "
    "inspect). Own keys: policy=controller|random|zero|greedy|module:function (greedy: the next-best-view inspector "
    "of env.goal=learned), checkpoint=CKPT, pattern=circle|rectangle|"
    "capsule|lemniscate|lissajous|spiral, seconds=S, envs=N, out=DIR, video=true, record=true|BAG_DIR (env 0's "
    "episode as a ROS 2 bag, OUT/bag by default; record.rate=HZ, record.coverage_period=S). Other keys are Hydra "
    "overrides.",
    "view": "Fly a policy and serve it live over the Foxglove WebSocket protocol (the bag's topics; needs the ros "
    "extra). Own keys: policy=, checkpoint=, pattern=, seconds= as for eval, host=127.0.0.1, port=8765, speed=1 "
    "(times real time; inf: as fast as it computes), episodes=0 (0: until Ctrl-C), ros=true (also publish through "
    "rclpy where a sourced ROS 2 has it), record.rate=HZ, record.coverage_period=S. Other keys are Hydra overrides.",
}


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog="avist-ma",
        description="avist_ma: multi-agent CubeSat inspection environments.",
        epilog="train and eval take Hydra overrides (key=value); see `avist-ma train --help`.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for name in ("train", "sweep", "eval", "view"):
        p = sub.add_parser(name, help=HELP[name].split(". ")[0], description=HELP[name])
        p.add_argument("overrides", nargs="*", help="key=value pairs")
    sc = sub.add_parser(
        "scenario",
        help="run scenario files: pass or fail per check, golden traces",
        description="Run scenario files (YAML; see avist_ma/scenarios/spec.py). A recorded golden trace beside a "
        "file (FILE.trace.npz) is compared; --record writes it. Exit status 1 when a scenario fails.",
    )
    sc.add_argument("action", choices=("run", "list"))
    sc.add_argument("files", nargs="*", help="scenario YAML files")
    sc.add_argument("--record", action="store_true", help="record each file's golden trace beside it")
    sc.add_argument("--out", default=None, help="write each scenario's report folder under this directory")
    sc.add_argument("--batch", type=int, default=1, help="run the scenario as env 0 of a batch of this many envs")
    sc.add_argument("--threads", type=int, default=None, help="physics threads")
    b = sub.add_parser(
        "bench", help="run a benchmark script from benchmarks/", description="avist-ma bench NAME [ARGS...]"
    )
    b.add_argument("name", nargs="?")
    b.add_argument("rest", nargs=argparse.REMAINDER)
    r = sub.add_parser("render", help="write an offscreen MuJoCo render of a target to a PNG file (MUJOCO_GL=egl)")
    r.add_argument("--target", required=True, help="built-in target name or a mesh file (OBJ, STL, PLY, GLB)")
    r.add_argument("--out", required=True, help="PNG file to write")
    r.add_argument("--width", type=int, default=960)
    r.add_argument("--height", type=int, default=720)
    bag = sub.add_parser(
        "bag",
        help="summarise a recorded ROS 2 bag, and draw its scene from the bag's own data",
        description="Print a ROS 2 bag's topics, types and message counts (as `ros2 bag info` does); with --out, "
        "draw the target's mesh marker, each craft's path and its camera frame at --time from the bag.",
    )
    bag.add_argument("path", help="the bag's folder (with metadata.yaml)")
    bag.add_argument("--out", default=None, help="PNG file to draw the scene into")
    bag.add_argument("--time", type=float, default=None, help="seconds into the bag (default: its end)")
    p = sub.add_parser("rollout", help="fly a seeded batch of CubeSat teams under random thrust and print a summary")
    p.add_argument("--envs", type=int, default=4, help="envs in the batch (default 4)")
    p.add_argument(
        "--team",
        nargs="+",
        default=["1U", "3U", "6U", "12U"],
        choices=sorted(MORPHOLOGIES),
        help="morphology of each agent",
    )
    p.add_argument("--seconds", type=float, default=60.0, help="simulated time (default 60 s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=0, help="physics threads (0 = all cores)")

    if argv and argv[0] == "bench":  # everything after the name belongs to the benchmark
        try:
            return cmd_bench(argv[1:])
        except UsageError as exc:
            parser.error(str(exc))
    args = parser.parse_args(argv)
    try:
        if args.command == "train":
            return cmd_train(args.overrides)
        if args.command == "sweep":
            return cmd_sweep(args.overrides)
        if args.command == "eval":
            return cmd_eval(args.overrides)
        if args.command == "view":
            return cmd_view(args.overrides)
        if args.command == "bag":
            return cmd_bag(args)
        if args.command == "scenario":
            return cmd_scenario(args)
    except UsageError as exc:
        print(f"avist-ma {args.command}: error: {exc}", file=sys.stderr)
        return 2
    if args.command == "render":
        from avist_ma.assets.targets import get_target
        from avist_ma.sim.render import render_target_png

        try:
            target = get_target(args.target)
        except ValueError as exc:
            parser.error(str(exc))
        path = render_target_png(target, args.out, width=args.width, height=args.height)
        print(
            f"{target.name}: {len(target.mesh.faces)} faces, bounding radius {target.bounding_radius:.1f} m -> {path}"
        )
    elif args.command == "rollout":
        if args.envs < 1 or args.seconds <= 0:
            parser.error("--envs must be >= 1 and --seconds > 0")
        from avist_ma.sim.random_rollout import run_rollout

        print(run_rollout(args.envs, args.team, args.seconds, args.seed, args.threads))
    return 0


if __name__ == "__main__":
    sys.exit(main())
