"""Scenario files, runner, golden traces and the pytest plugin."""

import copy

import numpy as np
import pytest
import yaml

from avist_ma.scenarios import LIBRARY, ScenarioError, load_scenario, parse_scenario
from avist_ma.scenarios.runner import run_scenario
from avist_ma.scenarios.trace import compare_traces

pytest_plugins = ["pytester"]

SHIPPED = sorted(LIBRARY.glob("scenario_*.yaml"))
LONG = {
    "scenario_inspection_baseline_gateway",
    "scenario_inspection_baseline_iss",
    "scenario_inspection_baseline_venus_express",
    "scenario_inspection_budget_gateway",
    "scenario_mixed_team_iss",
}

# A short scenario with a custom 3U, a push, a fault and a camera switched off: every kind of event.
SMALL = {
    "name": "small",
    "seed": 3,
    "duration": 12.0,
    "policy": "controller",
    "env": {
        "task": "inspect",
        "target": "venus_express",
        "n_agents": 2,
        "morphologies": [{"name": "3Ux", "size": [0.1, 0.1, 0.34], "mass": 4.0, "max_thrust": 0.3}, "6U"],
    },
    "events": [
        {"time": 2.0, "type": "push", "agent": 0, "force": [1.0, 0, 0], "torque": [0, 0, 0.01]},
        {"time": 4.0, "type": "thruster_fault", "agent": 1, "thruster": 5, "efficiency": 0.3},
        {"time": 1.0, "type": "camera_off", "agent": 1},
    ],
    "checks": [{"type": "no_collision"}, {"type": "min_target_distance", "at_least": 0.5}],
}


def _small(**changes):
    data = copy.deepcopy(SMALL)
    data.update(changes)
    return parse_scenario(data)


@pytest.mark.parametrize(
    "path", [pytest.param(p, marks=[pytest.mark.slow] if p.stem in LONG else [], id=p.stem) for p in SHIPPED]
)
def test_shipped_scenario_passes_twice_with_identical_traces(path):
    first = run_scenario(path)
    assert first.passed, first.summary()
    second = run_scenario(path)
    assert compare_traces(first.trace, second.trace, first.trajectory.dt) == ""
    np.testing.assert_array_equal(first.trace.hashes, second.trace.hashes)


def test_library_holds_the_promised_situations():
    names = {p.stem for p in SHIPPED}
    assert {
        "scenario_station_keeping_gateway_array",
        "scenario_thruster_stuck_off",
        "scenario_crossing_paths_safety_filter",
        "scenario_inspection_baseline_gateway",
        "scenario_inspection_baseline_iss",
        "scenario_inspection_baseline_venus_express",
        "scenario_mixed_team_iss",
    } <= names
    for p in SHIPPED:
        assert load_scenario(p).description


def test_trace_is_the_same_at_batch_1_and_8_and_with_1_and_2_threads():
    base = run_scenario(_small(), batch=1, threads=1)
    for batch, threads in ((8, 1), (1, 2), (8, 2)):
        other = run_scenario(_small(), batch=batch, threads=threads)
        assert compare_traces(base.trace, other.trace, 0.1) == "", (batch, threads)
    assert base.trajectory.push_count[-1, 0, 0] == 1 and base.passed


def test_camera_off_sees_nothing_and_the_fault_bites(tmp_path):
    res = run_scenario(_small(), out_dir=tmp_path)
    assert {"scenario.json", "trace.npz", "metrics.json", "heatmap.png"} <= {p.name for p in tmp_path.iterdir()}
    on = run_scenario(_small(events=[e for e in SMALL["events"] if e["type"] != "camera_off"]))
    # camera 1 off from 1 s: the team sees less than with it on (the first update at 0 s counts for both)
    assert res.trajectory.coverage[-1, 0] < on.trajectory.coverage[-1, 0]
    u = res.trajectory.thrust_fraction[:, 0, 1, 5]
    assert u[40:].max() <= 0.3 + 1e-12  # thruster 5 of agent 1 delivers 30 % from 4 s on


def test_one_percent_more_thrust_fails_the_golden_check_naming_step_and_agent(tmp_path):
    golden = tmp_path / "golden.trace.npz"
    run_scenario(_small(), record=golden)
    assert run_scenario(_small(), golden=golden).golden == ""
    stronger = copy.deepcopy(SMALL)
    stronger["env"]["morphologies"][0]["max_thrust"] = 0.3 * 1.01
    res = run_scenario(parse_scenario(stronger), golden=golden)
    assert not res.passed
    assert "diverges from the golden trace at step " in res.golden and "first in agent 0 (3Ux)" in res.golden, (
        res.golden
    )
    step = int(res.golden.split("at step ")[1].split()[0])
    assert 1 <= step < 120  # the first step the controller fires thruster of agent 0


def test_a_check_that_cannot_hold_fails_naming_check_and_value():
    res = run_scenario(_small(checks=[{"type": "coverage", "at_least": 1.01}]))
    assert not res.passed
    assert "coverage (reachable area) by 12 s:" in res.summary() and "need >= 1.01" in res.summary()
    measured = res.checks[0].measured
    assert 0 < measured < 1 and f"{measured:.4f}" in res.summary()


@pytest.mark.parametrize(
    "change, key",
    [
        ({"durration": 5}, "durration"),
        ({"duration": "long"}, "duration"),
        ({"env": {"task": "inspect", "target": "moon_base"}}, "moon_base"),
        ({"events": [{"time": 1, "type": "push", "agent": 0, "forse": [1, 0, 0]}]}, "events[0].forse"),
        ({"events": [{"time": 1, "type": "explode"}]}, "events[0].type"),
        ({"checks": [{"type": "coverage"}]}, "checks[0].at_least"),
        ({"checks": [{"type": "delta_v", "at_most": 1, "agent": 7}]}, "checks[0].agent"),
        ({"env": {"task": "inspect", "n_agnets": 2}}, "env.n_agnets"),
    ],
)
def test_invalid_scenario_fails_at_load_naming_the_key(change, key, tmp_path):
    data = copy.deepcopy(SMALL)
    data.update(change)
    path = tmp_path / "scenario_bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError, match="scenario_bad.yaml") as info:
        load_scenario(path)
    assert key in str(info.value)


@pytest.mark.slow  # 8 s: a pytest run inside the run
def test_pytest_plugin_collects_scenario_files_as_tests(pytester):
    good = copy.deepcopy(SMALL)
    good["duration"] = 5.0
    bad = copy.deepcopy(good)
    bad["checks"] = [{"type": "coverage", "at_least": 1.01}]
    pytester.makefile(
        ".yaml",
        scenario_holds=yaml.safe_dump(good),
        scenario_cannot_hold=yaml.safe_dump(bad),
        other=yaml.safe_dump(good),
    )
    result = pytester.runpytest_subprocess("-v")  # the plugin loads through its pytest11 entry point
    result.assert_outcomes(passed=1, failed=1)
    result.stdout.fnmatch_lines(
        ["*scenario_cannot_hold*FAILED*", "*scenario_holds*PASSED*", "*coverage (reachable area)*need >= 1.01*"]
    )


def test_cli_scenario_run_record_and_compare(tmp_path, cli):
    path = tmp_path / "scenario_cli.yaml"
    data = copy.deepcopy(SMALL)
    data["duration"] = 5.0
    path.write_text(yaml.safe_dump(data))
    run = lambda *a: cli("scenario", "run", path, *a)  # noqa: E731
    rec = run("--record")
    assert rec.returncode == 0 and (tmp_path / "scenario_cli.trace.npz").is_file(), rec.stderr
    again = run()
    assert again.returncode == 0 and "golden trace: identical" in again.stdout, again.stdout
