"""Many training runs on Ray: a grid of overrides x seeds, each trial one ``avist-ma train`` in its own folder.

    avist-ma sweep [overrides] sweep.grid='{agent.algorithm.learning_rate: [1e-4, 3e-4]}' sweep.seeds=[0,1,2]
        [agent_steps=N | iterations=N | wall_seconds=S] [run_dir=DIR] [sweep.address=auto|ray://HOST:10001]
        [sweep.cpus=1] [sweep.gpus=0] [sweep.eval=false]

Each trial runs ``python -m avist_ma.cli train <overrides> <its grid values> seed=S run_dir=DIR/<trial>`` as a Ray
task, in a process of its own, with the resources it asks for (``sweep.cpus``, ``sweep.gpus``: a fraction shares a
GPU; Ray sets ``CUDA_VISIBLE_DEVICES``). Its folder holds what the run writes (checkpoints, TensorBoard, the report
with ``sweep.eval=true``), its console log ``train.log``, and ``trial.json`` once it has finished. Ray runs as many
trials at once as the resources allow, on this machine (a local Ray started for the sweep) or on a cluster
(``sweep.address``).

Resuming: run the same command again. A trial with its ``trial.json`` is kept as it is; one stopped part way goes on
from its ``checkpoint.pt`` for the rest of its budget (the agent-steps, iterations or wall seconds it still lacks);
the others start. Ctrl-C stops every running trial through SIGTERM, so each writes its checkpoint first.

The sweep writes one table of its trials, ``sweep.csv`` and ``sweep.md`` in its ``run_dir``: each trial's grid values
and seed, agent-steps, wall seconds, last mean return and coverage, and where evaluated the report's coverage and
delta-v. Why Ray's core tasks and not Ray Tune: a trial here is a whole training run that already checkpoints,
resumes and records itself in its folder, so the sweep needs Ray's scheduling and resources, not Tune's trainable
protocol, storage layout or experiment state; a stopped sweep resumes from the run folders themselves.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

BUDGET_KEYS = ("agent_steps", "iterations", "wall_seconds")
"""The ``avist-ma train`` keys a trial's budget is given in."""


@dataclass(frozen=True)
class Trial:
    """One training run of a sweep: its folder name, its ``avist-ma train`` arguments, its grid values."""

    name: str
    args: tuple[str, ...]
    values: dict = field(default_factory=dict)
    """The grid's values and the seed, by key: the table's columns."""


def parse_grid(text: str | dict | None) -> dict[str, list]:
    """``sweep.grid`` (a YAML mapping of override key to a list of values) as a dict; a clear error otherwise."""
    if text is None or text == "":
        return {}
    grid = yaml.safe_load(text) if isinstance(text, str) else text
    if not isinstance(grid, dict):
        raise ValueError(f"sweep.grid must be a mapping of override key to a list of values, got {text!r}")
    for key, values in grid.items():
        if not isinstance(key, str) or not key or "=" in key:
            raise ValueError(f"sweep.grid: {key!r} is not an override key (e.g. agent.algorithm.learning_rate)")
        if not isinstance(values, list) or not values:
            raise ValueError(f"sweep.grid.{key} must be a non-empty list of values, got {values!r}")
        if key in ("seed", "run_dir", "resume"):
            raise ValueError(f"sweep.grid.{key}: give seeds as sweep.seeds=[...]; run_dir and resume are the sweep's")
    return grid


def _override_value(value) -> str:
    """A value as a Hydra override writes it (lists and mappings in flow style)."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, dict)):
        return yaml.safe_dump(value, default_flow_style=True).strip()
    return str(value)


def _slug(value) -> str:
    return "".join(c if c.isalnum() or c in ".-" else "_" for c in _override_value(value)).strip("_")


def grid_trials(grid: dict[str, list], seeds: list[int], base: list[str] = ()) -> list[Trial]:
    """Every combination of the grid's values, for every seed: trial ``<key>=<value>,...,seed<S>`` (the last part
    of each key names it), with ``base`` before its own overrides."""
    if not seeds:
        raise ValueError("sweep.seeds must name at least one seed, e.g. sweep.seeds=[0,1,2]")
    if any(isinstance(s, bool) or not isinstance(s, int) for s in seeds):
        raise ValueError(f"sweep.seeds must be a list of integers, got {seeds!r}")
    keys = list(grid)
    trials = []
    for combo in itertools.product(*(grid[k] for k in keys)):
        for seed in seeds:
            own = [f"{k}={_override_value(v)}" for k, v in zip(keys, combo)]
            label = [f"{k.rsplit('.', 1)[-1]}={_slug(v)}" for k, v in zip(keys, combo)]
            values = {**dict(zip(keys, combo)), "seed": seed}
            trials.append(Trial(",".join([*label, f"seed{seed}"]), (*base, *own, f"seed={seed}"), values))
    names = [t.name for t in trials]
    if len(set(names)) != len(names):
        raise ValueError(f"sweep.grid: two trials would share a folder name ({names}); give distinct values")
    return trials


def remaining_budget(args: list[str], checkpoint: Path) -> list[str] | None:
    """The arguments that resume a stopped trial for the rest of its budget; None where it already holds it."""
    from avist_ma.agents.learners import checkpoint_info

    info = checkpoint_info(checkpoint)
    last = info["history"][-1] if info["history"] else {}
    budget = {k: float(v) for k, _, v in (a.partition("=") for a in args) if k in BUDGET_KEYS}
    if not budget:
        raise ValueError(
            "a sweep that resumes needs its budget on the command line (agent_steps=, iterations= or wall_seconds=)"
        )
    left = []
    if "agent_steps" in budget:
        left.append(("agent_steps", math.ceil(budget["agent_steps"] - info["agent_steps"])))
    if "iterations" in budget:
        left.append(("iterations", math.ceil(budget["iterations"] - last.get("iteration", 0))))
    if "wall_seconds" in budget:
        left.append(("wall_seconds", budget["wall_seconds"] - last.get("wall_s", 0.0)))
    if any(v <= 0 for _, v in left):
        return None
    return [f"{k}={v}" for k, v in left] + [f"resume={checkpoint}"]


def _without_budget(args) -> list[str]:
    return [a for a in args if a.partition("=")[0] not in BUDGET_KEYS]


def run_trial(args: list[str], run_dir: str, env: dict | None = None) -> dict:
    """One trial: ``avist-ma train`` in a child process (resumed where a checkpoint of it is there), then its
    ``trial.json``. SIGTERM or KeyboardInterrupt here stops the child with SIGTERM, so it writes its checkpoint."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    checkpoint = run_dir / "checkpoint.pt"
    resume = remaining_budget(args, checkpoint) if checkpoint.is_file() else []
    train_args = list(args) if not resume else [*_without_budget(args), *resume]
    cmd = [sys.executable, "-m", "avist_ma.cli", "train", *train_args, f"run_dir={run_dir}"]
    t0 = time.perf_counter()
    returncode = 0
    if resume is not None:  # None: the checkpoint already holds its whole budget
        with open(run_dir / "train.log", "a") as log:
            log.write(f"$ {' '.join(cmd)}\n")
            log.flush()
            proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env={**os.environ, **(env or {})})
            previous = signal.signal(signal.SIGTERM, lambda *_: proc.terminate())  # Ray's cancel, or a kill
            try:
                returncode = proc.wait()
            except KeyboardInterrupt:
                proc.terminate()
                proc.wait()
                raise
            finally:
                signal.signal(signal.SIGTERM, previous)
    result = {"args": list(args), "returncode": returncode, "seconds": round(time.perf_counter() - t0, 1)}
    if returncode == 0:
        result.update(trial_figures(run_dir))
        (run_dir / "trial.json").write_text(json.dumps(result, indent=1))
    return result


def trial_figures(run_dir: Path) -> dict:
    """What the table shows of a finished trial: from its checkpoint's history and, if evaluated, its report."""
    from avist_ma.agents.learners import checkpoint_info

    info = checkpoint_info(run_dir / "checkpoint.pt")
    last = info["history"][-1] if info["history"] else {}
    figures = {
        "algo": info["algo"],
        "agent_steps": info["agent_steps"],
        "wall_s": last.get("wall_s"),
        "mean_return": last.get("mean_return"),
        "coverage": last.get("coverage"),
    }
    metrics = run_dir / "report" / "metrics.json"
    if metrics.is_file():
        m = json.loads(metrics.read_text())
        figures["eval_position_error_m"] = m["position_error_mean_m"]["mean"]
        if "coverage" in m:
            figures["eval_coverage"] = m["coverage"]["reachable_final"]
    return figures


def finished(run_dir: Path) -> dict | None:
    """A trial's ``trial.json``, or None while it has not finished."""
    path = Path(run_dir) / "trial.json"
    return json.loads(path.read_text()) if path.is_file() else None


def ray_map(fn, items: list, cpus: float = 1.0, gpus: float = 0.0, address=None, local_cpus=None, on_done=None):
    """``[fn(item) for item in items]``, each call a Ray task with ``cpus`` CPUs and ``gpus`` GPUs, as many at once as
    the resources allow: on a local Ray (of ``local_cpus`` logical CPUs, default the machine's) or the cluster at
    ``address``. ``on_done(index, result)`` is called as each finishes. Interrupted, it cancels the running tasks
    (each gets a KeyboardInterrupt) before it re-raises. The driver's ``sys.path`` travels to the workers, so a
    function of a script beside the package (``benchmarks/``) runs there too."""
    import ray

    if cpus <= 0 or gpus < 0:
        raise ValueError(f"sweep.cpus must be > 0 and sweep.gpus >= 0, got {cpus} and {gpus}")
    if not items:
        return []
    started = not ray.is_initialized()
    if started:
        ray.init(  # "local": a Ray of its own, never another process's that happens to run here
            address=address or "local",
            num_cpus=local_cpus if address is None else None,
            include_dashboard=False,
            log_to_driver=False,
            configure_logging=False,
            runtime_env={"env_vars": {"PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}},
        )
    task = ray.remote(fn).options(num_cpus=cpus, num_gpus=gpus, max_retries=0)
    pending = {task.remote(item): i for i, item in enumerate(items)}
    results = [None] * len(items)
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            index = pending.pop(ready[0])
            results[index] = ray.get(ready[0])
            if on_done is not None:
                on_done(index, results[index])
    except BaseException:
        for ref in pending:
            ray.cancel(ref)
        raise
    finally:
        if started:
            ray.shutdown()
    return results


def _trial_task(job: tuple) -> dict:
    return run_trial(*job)


def run_sweep(
    trials: list[Trial],
    sweep_dir: str | Path,
    address: str | None = None,
    cpus: float = 1.0,
    gpus: float = 0.0,
    local_cpus: int | None = None,
    on_done=None,
) -> list[dict]:
    """Run every trial not yet finished on Ray (:func:`ray_map`), then write the table; one row per trial, in the
    order given. ``on_done(trial, row)`` is called as each one finishes; a failed trial raises, naming its log."""
    sweep_dir = Path(sweep_dir).resolve()
    rows = {t.name: finished(sweep_dir / t.name) for t in trials}
    todo = [t for t in trials if rows[t.name] is None]
    env = {"OMP_NUM_THREADS": str(max(1, int(cpus))), "MKL_NUM_THREADS": str(max(1, int(cpus)))}

    def done(index: int, result: dict) -> None:
        trial = todo[index]
        if result["returncode"] != 0:
            raise RuntimeError(f"trial {trial.name} failed; see {sweep_dir / trial.name / 'train.log'}")
        rows[trial.name] = result
        if on_done is not None:
            on_done(trial, result)

    jobs = [(list(t.args), str(sweep_dir / t.name), env) for t in todo]
    ray_map(_trial_task, jobs, cpus, gpus, address, local_cpus, done)
    table = [{"trial": t.name, **t.values, **_table_figures(rows[t.name])} for t in trials]
    write_table(table, sweep_dir)
    return table


def _table_figures(row: dict) -> dict:
    keys = ("algo", "agent_steps", "wall_s", "mean_return", "coverage", "eval_coverage", "eval_position_error_m")
    return {k: row.get(k) for k in keys if k in row}


def write_table(table: list[dict], sweep_dir: Path) -> None:
    """``sweep.csv`` and ``sweep.md``: one row per trial."""
    columns = list(dict.fromkeys(k for row in table for k in row))
    with open(sweep_dir / "sweep.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, columns)
        writer.writeheader()
        writer.writerows(table)

    def cell(v):
        return "" if v is None else f"{v:.4g}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(cell(row.get(c)) for c in columns) + " |" for row in table]
    (sweep_dir / "sweep.md").write_text("\n".join(lines) + "\n")
