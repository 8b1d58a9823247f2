"""Run a scenario: build its env, set it up, fire its events on time, fly the policy, judge the checks.

The scenario is env 0 of a batch (``batch`` > 1 adds seeded variants beside it, which must
not change it); its report folder is the one ``avist-ma eval`` writes, plus ``scenario.json``
(each check: pass or fail with the measured value) and ``trace.npz``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from avist_ma.cache import atomic_write
from avist_ma.eval.metrics import delta_v, position_error
from avist_ma.eval.rollout import Trajectory, rollout
from avist_ma.scenarios.spec import Scenario, load_scenario
from avist_ma.scenarios.trace import Trace, compare_traces, trace_of


@dataclass
class CheckResult:
    check: dict
    passed: bool
    measured: float | None
    message: str


@dataclass
class ScenarioResult:
    scenario: Scenario
    checks: list[CheckResult]
    trace: Trace
    trajectory: Trajectory
    golden: str | None = None
    """None: no golden trace compared; else the comparison's message ('' when identical)."""

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks) and not self.golden

    def summary(self) -> str:
        lines = [f"scenario {self.scenario.name}: {'PASS' if self.passed else 'FAIL'}"]
        lines += [f"  {'pass' if c.passed else 'FAIL'}  {c.message}" for c in self.checks]
        if self.golden is not None:
            lines.append(f"  {'FAIL' if self.golden else 'pass'}  golden trace: {self.golden or 'identical'}")
        return "\n".join(lines)


def _setup(env, scenario: Scenario) -> None:
    """Explicit initial states and held goals, in every env of the batch."""
    for i in range(env.n_envs):
        for s in scenario.initial:
            q = np.asarray(s["quaternion"], dtype=float)
            env.world.set_agent_state(
                i, s["agent"], s["position"], q / np.linalg.norm(q), s["velocity"], s["angular_velocity"]
            )
        for g in scenario.goals:
            rotation = None
            if "rotation" in g:
                rotation = np.asarray(g["rotation"], dtype=float)
            elif "look_at" in g:
                from avist_ma.envs.paths import look_rotation

                rotation = look_rotation(
                    np.asarray(g["look_at"], float) - np.asarray(g["position"], float), env.goals.up
                )
            env.set_goal(i, g["agent"], g["position"], rotation)
    env.sync()


def _event_schedule(env, scenario: Scenario):
    by_step: dict[int, list[dict]] = {}
    for e in scenario.events:
        by_step.setdefault(int(round(e["time"] / env.world.control_dt)), []).append(e)

    def before_step(env, step) -> bool:
        events = by_step.get(step, ())
        for e in events:
            for i in range(env.n_envs):
                if e["type"] == "push":
                    env.world.push(i, e["agent"], e["force"], e["torque"], e["duration"])
                elif e["type"] == "thruster_fault":
                    env.world.set_thruster_fault(i, e["agent"], e["thruster"], e["efficiency"])
                else:
                    env.camera_on[i, e["agent"]] = e["type"] == "camera_on"
        return bool(events)

    return before_step


def _judge(check: dict, traj: Trajectory, scenario: Scenario) -> CheckResult:
    """One check on env 0 (the scenario itself)."""
    kind, dt = check["type"], traj.dt
    agents = [check["agent"]] if "agent" in check else list(range(traj.position.shape[2]))
    if kind == "no_collision":
        n = int(traj.collided[:, 0].sum())
        return CheckResult(check, n == 0, float(n), f"no_collision: {n} collision(s)")
    if kind in ("min_target_distance", "min_agent_distance"):
        arr = traj.target_clearance if kind == "min_target_distance" else traj.agent_clearance
        v = float(arr[:, 0, agents].min())
        return CheckResult(check, v >= check["at_least"], v, f"{kind}: {v:.3f} m (need >= {check['at_least']})")
    if kind == "coverage":
        step = min(int(round(check["by"] / dt)), len(traj.coverage) - 1)
        series = traj.coverage_reachable if check["area"] == "reachable" else traj.coverage
        v = float(series[step, 0])
        return CheckResult(
            check,
            v >= check["at_least"],
            v,
            f"coverage ({check['area']} area) by {check['by']:g} s: {v:.4f} (need >= {check['at_least']})",
        )
    err = position_error(traj)[:, 0]
    if kind == "position_error":
        start = min(int(round(check["after"] / dt)), len(err) - 1)
        v = float(err[start:, agents].max())
        return CheckResult(
            check,
            v <= check["at_most"],
            v,
            f"position_error after {check['after']:g} s: max {v:.4f} m (need <= {check['at_most']})",
        )
    if kind == "recovers_after_push":
        within = int(round(check["within"] / dt))
        worst, pushes = 0.0, 0
        for j in agents:
            starts = (
                np.flatnonzero(np.diff(traj.push_count[:, 0, j]) > 0) + 1
            )  # state index after the push's first step
            starts = starts - 1  # the step during which it began
            ends = list(starts[1:]) + [len(err)]
            for s0, nxt in zip(starts, ends):
                if nxt - s0 <= within:
                    continue
                pushes += 1
                worst = max(worst, float(err[s0 + within : nxt, j].max()))
        ok = pushes > 0 and worst <= check["at_most"]
        return CheckResult(
            check,
            ok,
            worst,
            f"recovers_after_push: worst error {check['within']:g} s after {pushes} push(es): "
            f"{worst:.4f} m (need <= {check['at_most']}{'' if pushes else '; no push to judge'})",
        )
    if kind == "delta_v":
        dv = delta_v(traj)[0]  # the world's count (env 0)
        v = float(dv[agents].max())
        return CheckResult(
            check, v <= check["at_most"], v, f"delta_v: max {v:.3f} m/s per agent (need <= {check['at_most']})"
        )
    raise AssertionError(kind)


def run_scenario(
    scenario: Scenario | str | Path,
    batch: int = 1,
    threads: int | None = None,
    out_dir: str | Path | None = None,
    record: str | Path | None = None,
    golden: str | Path | None = None,
) -> ScenarioResult:
    """Run one scenario. ``record`` writes its trace there; ``golden`` compares with a recorded trace."""
    from avist_ma.envs.core import BatchedEnv
    from avist_ma.eval.policies import make_policy

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    cfg = scenario.env_config
    if threads is not None:
        cfg = replace(cfg, world=replace(cfg.world, n_threads=int(threads)))
    if out_dir is not None and cfg.task == "inspect":
        cfg = replace(cfg, coverage=replace(cfg.coverage, count_views=True))  # per-face counts for the heatmap
    env = BatchedEnv(cfg, n_envs=int(batch), seed=scenario.seed)
    try:
        policy = make_policy(scenario.policy, seed=scenario.seed, controller=scenario.controller)
        _setup(env, scenario)
        steps = int(round(scenario.duration / env.world.control_dt))
        traj = rollout(env, policy, steps=steps, before_step=_event_schedule(env, scenario), reset=False)
        results = [_judge(c, traj, scenario) for c in scenario.checks]
        trace = trace_of(traj, {r.check["type"] + (f"_{i}"): r.measured for i, r in enumerate(results)})
        result = ScenarioResult(scenario, results, trace, traj)
        if golden is not None:
            result.golden = compare_traces(Trace.load(golden), trace, traj.dt, [str(m) for m in traj.morphologies])
        if record is not None:
            trace.save(record)
        if out_dir is not None:
            from avist_ma.eval.report import write_report

            write_report(env, traj, out_dir, extra={"policy": scenario.policy, "scenario": scenario.name})
            trace.save(Path(out_dir) / "trace.npz")
            report = {
                "scenario": scenario.name,
                "passed": result.passed,
                "golden": result.golden,
                "checks": [
                    {"check": r.check, "passed": r.passed, "measured": r.measured, "message": r.message}
                    for r in results
                ],
            }
            atomic_write(Path(out_dir) / "scenario.json", lambda fh: fh.write(json.dumps(report, indent=2).encode()))
        return result
    finally:
        env.close()
