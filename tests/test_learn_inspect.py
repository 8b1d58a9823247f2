"""benchmarks/learn_inspect.py's budgets and records: a decision budget per learner, interrupted runs resumed to it,
and a run whose folder is gone taken from its record where the settings match."""

from __future__ import annotations

import json
import os
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest


@pytest.fixture
def learn_inspect(load_benchmark):
    return load_benchmark("learn_inspect")


def test_a_decision_budget_is_dreamers_agent_steps_and_ppos_whole_iterations(learn_inspect):
    # experiment=inspector: 64 envs x 4 agents x 32 decisions = 8192 decisions an iteration
    assert learn_inspect.budget("ppo", 8192) == "iterations=1"
    assert learn_inspect.budget("ppo", 900_000) == "iterations=110"  # 109.9 rounded up: never short of the budget
    assert learn_inspect.budget("ppo", 8192, ["agent.n_envs=32"]) == "iterations=2"
    assert learn_inspect.budget("dreamer", 900_000) == "agent_steps=900000"


def test_reuse_keeps_a_finished_run_resumes_a_short_one_and_trains_a_missing_one(learn_inspect, monkeypatch, tmp_path):
    """The runs go to ``avist-ma sweep``'s trials; a trial with a checkpoint short of its budget resumes from it for
    the rest (``sweep.remaining_budget``, tested in test_sweep.py)."""
    done_at = {"dreamer_seed0": 1000, "dreamer_seed1": 300}
    for name in done_at:
        (tmp_path / name).mkdir()
        (tmp_path / name / "checkpoint.pt").write_bytes(b"")
        (tmp_path / name / "trial.json").write_text("{}")  # the sweep's mark of a finished trial, at a smaller budget
    monkeypatch.setattr(learn_inspect, "checkpoint_info", lambda path: {"agent_steps": done_at[Path(path).parent.name]})
    swept = []

    def sweep_to_budget(trials, out, **kw):  # each trial trained to the budget it was given
        swept.append((trials, out, kw))
        done_at.update({t.name: 1000 for t in trials})

    monkeypatch.setattr(learn_inspect.sweep, "run_sweep", sweep_to_budget)
    runs = [("dreamer", 0), ("dreamer", 1), ("dreamer", 2)]
    teacher = "agent.teacher.checkpoint='runs/vm{seed}/checkpoint.pt'"  # each seed its own file
    got = learn_inspect.train_seeds(runs, 30.0, 3, tmp_path, reuse=True, overrides=[teacher], agent_steps=1000)
    assert sorted(got) == runs and all(
        p == tmp_path / f"dreamer_seed{s}" / "checkpoint.pt" for (_, s), p in got.items()
    )
    [(trials, out, kw)] = swept
    cores = max(1, (os.cpu_count() or 1) // 3)
    assert out == tmp_path and kw == {"cpus": cores, "local_cpus": 3 * cores}
    assert [t.name for t in trials] == ["dreamer_seed1", "dreamer_seed2"]  # seed 0 holds its budget: not trained again
    for t in trials:
        assert "agent_steps=1000" in t.args and "eval=false" in t.args
        assert f"agent.teacher.checkpoint='runs/vm{t.values['seed']}/checkpoint.pt'" in t.args
        assert not any(a.startswith(("wall_seconds=", "resume=")) for a in t.args)
    assert (tmp_path / "dreamer_seed1" / "checkpoint.pt").is_file()  # kept: the trial resumes from it
    assert not (tmp_path / "dreamer_seed1" / "trial.json").exists()  # else the sweep would keep it as finished
    assert (tmp_path / "dreamer_seed0" / "trial.json").is_file()
    learn_inspect.train_seeds(runs[1:2], 30.0, 3, tmp_path, reuse=False, agent_steps=1000)
    assert not (tmp_path / "dreamer_seed1" / "checkpoint.pt").exists()  # without --reuse a run starts over


def test_a_run_that_stops_short_of_its_budget_is_an_error_naming_it(learn_inspect, monkeypatch, tmp_path):
    monkeypatch.setattr(learn_inspect, "checkpoint_info", lambda path: {"agent_steps": 400})
    monkeypatch.setattr(learn_inspect.sweep, "run_sweep", lambda trials, out, **kw: None)
    with pytest.raises(SystemExit, match=r"short of --agent-steps 1000: \{'dreamer_seed3': 400\}"):
        learn_inspect.train_seeds([("dreamer", 3)], 30.0, 3, tmp_path, agent_steps=1000)


def _run_main(learn_inspect, monkeypatch, capsys, tmp_path, *extra):
    monkeypatch.setattr(
        sys,
        "argv",
        [
            "learn_inspect.py",
            "--learners",
            "ppo",
            "--seeds",
            "0",
            "--episodes",
            "2",
            "--no-baselines",
            "--reuse",
            "--records",
            "--out",
            str(tmp_path / "li"),
            "--plot",
            str(tmp_path / "plot.png"),
            *extra,
        ],
    )
    learn_inspect.main()
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_a_record_stands_for_a_run_whose_folder_is_gone_under_the_same_settings_only(
    learn_inspect, monkeypatch, capsys, tmp_path
):
    monkeypatch.setattr(learn_inspect, "RECORDS", tmp_path / "records")
    args = learn_inspect.argparse.Namespace(set=[], episodes=2, agent_steps=None, minutes=30.0)
    curve = np.linspace(0.0, 1.0, 601)[:, None] * np.array(
        [[0.5, 0.9]]
    )  # two episodes ending at 0.5 and 0.9 of the area
    flown = learn_inspect._to_record({"curve": curve, "collisions": 0, "delta_v": 12.5, "clearance": 2.0})
    learn_inspect.write_record(
        tmp_path / "records" / "li" / "ppo_seed0.json",
        {
            "settings": learn_inspect.record_settings("ppo", args),
            "agent_steps": 123,
            "targets": {t: flown for t in learn_inspect.TARGETS},
        },
    )

    def no_training(runs, *a, **k):
        assert not runs, f"trained {runs} although their record stands for them"
        return {}

    monkeypatch.setattr(learn_inspect, "train_seeds", no_training)
    line = _run_main(learn_inspect, monkeypatch, capsys, tmp_path)
    assert (
        line["gateway_ppo_coverage"] == pytest.approx(0.7) and line["iss_ppo_delta_v"] == 12.5
    )  # median of 0.5 and 0.9
    assert line["agent_steps"] == {"ppo_seed0": 123} and (tmp_path / "plot.png").is_file()

    asked = []
    monkeypatch.setattr(
        learn_inspect, "train_seeds", lambda runs, *a, **k: asked.extend(runs) or (_ for _ in ()).throw(SystemExit)
    )
    with pytest.raises(SystemExit):  # other settings: the record does not stand for the run, which is trained
        _run_main(learn_inspect, monkeypatch, capsys, tmp_path, "--set", "env.inspector.max_accel=0.01")
    assert asked == [("ppo", 0)]


def test_the_dreamer_inspector_flies_the_ppo_inspectors_env_with_settings_its_learner_accepts(learn_inspect):
    from avist_ma.agents.learners import get_learner

    ppo_env, _ = learn_inspect.composed([learn_inspect.EXPERIMENTS["ppo"]])
    dreamer_env, dreamer_agent = learn_inspect.composed([learn_inspect.EXPERIMENTS["dreamer"]])
    assert dreamer_env == ppo_env  # one decision level, team and target mix: the learners compare on one task
    get_learner("dreamer").api().check_agent_config(dreamer_agent)  # raises on a bad setting


def test_the_budget_front_trains_over_the_range_scales_the_orbits_and_writes_its_table(
    learn_inspect, monkeypatch, capsys, tmp_path
):
    args = learn_inspect.argparse.Namespace(set=[], episodes=2, agent_steps=None, minutes=30.0, budgets=[5.0, 10.0])
    assert learn_inspect.training_overrides(args) == ["env.fuel.budget_range=[5,10]"]  # one policy for every budget
    orbit_cfg, _ = learn_inspect.composed(["experiment=inspection_baseline"])
    # orbits that spend 32 m/s unbounded, on 10 m/s (8 above the 2 m/s reserve): sqrt(8 / 32) = half their speed
    assert learn_inspect.scaled_orbits(orbit_cfg, 32.0, 10.0).goal_speed == pytest.approx(orbit_cfg.goal_speed / 2)
    assert learn_inspect.scaled_orbits(orbit_cfg, 5.0, 10.0).goal_speed == orbit_cfg.goal_speed  # within it already

    monkeypatch.setattr(learn_inspect, "RECORDS", tmp_path / "records")
    curve = lambda end: np.linspace(0.0, 1.0, 601)[:, None] * np.array([[end, end]])  # noqa: E731
    flown = {
        f"{t}@{b:g}": learn_inspect._to_record({"curve": curve(b / 20), "collisions": 0, "delta_v": b, "clearance": 2})
        for t in learn_inspect.TARGETS
        for b in (5.0, 10.0)
    }
    learn_inspect.write_record(
        tmp_path / "records" / "li" / "ppo_seed0.json",
        {"settings": learn_inspect.record_settings("ppo", args), "agent_steps": 123, "targets": flown},
    )
    monkeypatch.setattr(learn_inspect, "train_seeds", lambda runs, *a, **k: {})
    results = tmp_path / "results.md"
    results.write_text("before\n<!-- fuel-front -->\nold table\n<!-- /fuel-front -->\nafter\n")
    line = _run_main(
        learn_inspect,
        monkeypatch,
        capsys,
        tmp_path,
        "--budgets",
        "5",
        "10",
        "--results",
        str(results),
        "--front-plot",
        str(tmp_path / "front.png"),
    )
    assert line["gateway@10_ppo_coverage"] == pytest.approx(0.5) and line["iss@5_ppo_delta_v"] == 5.0
    text = results.read_text()
    assert text.startswith("before\n<!-- fuel-front -->\n| target |") and text.endswith("<!-- /fuel-front -->\nafter\n")
    assert "| gateway | ppo | 0.250 (0.250), 5.0 m/s | 0.500 (0.500), 10.0 m/s | 0 |" in text
    assert (tmp_path / "front.png").is_file() and "old table" not in text


def test_one_batch_flies_every_budget_each_env_on_its_own(learn_inspect):
    """Random actions on 1 m/s and on 30 m/s in one batch: the first group stops at its budget, the second spends
    more (random goal-velocity changes cost far more than 1 m/s in 20 s)."""
    from avist_ma.envs import EnvConfig
    from avist_ma.eval.policies import make_policy

    cfg = EnvConfig(task="inspect", target="venus_express", goal="learned", n_agents=2, episode_seconds=20.0)
    cfg = replace(cfg, fuel=replace(cfg.fuel, reserve=0.5))
    low, high = learn_inspect.fly(cfg, make_policy("random"), 2, 0, budgets=[1.0, 30.0])
    assert low["curve"].shape == high["curve"].shape == (21, 2)
    assert low["delta_v"] <= 1.0 + 1e-9 < high["delta_v"]


def test_fly_checkpoints_names_a_missing_file_and_a_seed_count_that_does_not_match(load_benchmark, monkeypatch, capsys):
    fly_checkpoints = load_benchmark("fly_checkpoints")
    missing = "runs/nowhere/ppo_seed0/model_60.pt"
    for argv, message in (
        ([missing], f"no checkpoint file at ['{missing}']"),
        ([missing, "--seeds", "0", "1"], "--seeds gives 2 seeds for 1 checkpoints"),
    ):
        monkeypatch.setattr(sys, "argv", ["fly_checkpoints.py", *argv])
        with pytest.raises(SystemExit):
            fly_checkpoints.main()
        assert message in capsys.readouterr().err


def test_fly_checkpoints_records_each_checkpoints_episodes(load_benchmark, monkeypatch, tmp_path):
    fly_checkpoints = load_benchmark("fly_checkpoints")
    paths = [tmp_path / f"ppo_seed{s}" / "model_20.pt" for s in (3, 4)]
    for path in paths:
        path.parent.mkdir()
        path.write_bytes(b"")
    finals = {1003: [0.5, 0.25], 1004: [0.75, 1.0]}  # each run's flight, told apart by learn_inspect's seed

    def flown(cfg, policy, episodes, seed):
        assert episodes == 2 and policy == "policy"
        return {"curve": np.array([[0.0, 0.0], finals[seed]]), "delta_v": seed / 1000, "collisions": seed - 1003}

    monkeypatch.setattr(fly_checkpoints, "fly", flown)
    monkeypatch.setattr(fly_checkpoints, "checkpoint_info", lambda path: {"agent_steps": 163840})
    monkeypatch.setattr(fly_checkpoints, "load_checkpoint_policy", lambda path: "policy")
    record = tmp_path / "records" / "flown.json"
    argv = [*map(str, paths), "--seeds", "3", "4", "--episodes", "2", "--record", str(record)]
    monkeypatch.setattr(sys, "argv", ["fly_checkpoints.py", *argv, "--set", "env.images.sight=50"])
    fly_checkpoints.main()
    got = json.loads(record.read_text())
    assert got["settings"] == {"target": "gateway", "episodes": 2, "overrides": ["env.images.sight=50"]}
    assert [c["checkpoint"] for c in got["checkpoints"]] == list(map(str, paths))
    assert [c["coverage"] for c in got["checkpoints"]] == [finals[1003], finals[1004]]
    assert [(c["seed"], c["agent_steps"], c["delta_v"], c["collisions"]) for c in got["checkpoints"]] == [
        (3, 163840, 1.003, 0),
        (4, 163840, 1.004, 1),
    ]


def test_greedy_flies_goal_moves_in_the_camera_inspectors_config(learn_inspect):
    """Greedy plans goal moves: in experiment=inspector_camera (action=look, the critic seeing the chosen viewpoint)
    it flies goal-velocity changes, without the settings only a chooser has, and the rest of the config as it was."""
    cfg, _ = learn_inspect.composed(["experiment=inspector_camera", "target=venus_express"])
    assert cfg.inspector.action == "look" and cfg.inspector.critic_choice
    moves = learn_inspect.greedy_config(cfg)
    assert moves.inspector.action == "velocity_change" and not moves.inspector.critic_choice
    assert replace(moves.inspector, action="look", critic_choice=True) == cfg.inspector
    assert replace(moves, inspector=cfg.inspector) == cfg
    plain, _ = learn_inspect.composed(["experiment=inspector", "target=venus_express"])
    assert learn_inspect.greedy_config(plain) is plain
