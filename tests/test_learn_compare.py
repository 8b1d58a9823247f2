"""benchmarks/learn_compare.py's --reuse: a finished run is evaluated, an interrupted one resumed to the budget, and one
whose run folder is gone taken from its record where the settings match."""

from __future__ import annotations

import json

import pytest
import torch


@pytest.fixture
def learn_compare(load_benchmark, monkeypatch):
    module = load_benchmark("learn_compare")
    monkeypatch.setattr(
        module, "_capsule_error", lambda *args, **kwargs: {"pos_err_m": 0.0, "ori_err_deg": 0.0}
    )  # the evaluation is not under test
    monkeypatch.setattr(module, "capsule_at_level", lambda *args, **kwargs: 0.0)
    threads = torch.get_num_threads()
    yield module
    torch.set_num_threads(threads)  # a run sets its own share of the cores


@pytest.mark.slow  # trains and resumes twice (about 5 s); CI runs it with -m slow
def test_reuse_resumes_an_interrupted_run_and_evaluates_a_finished_one(learn_compare, tmp_path):
    env_cfg, agent = learn_compare.agent_config("ppo", True, 8.0, [])
    rows = agent["n_envs"] * env_cfg.n_agents * agent["num_steps_per_env"]  # agent-steps of one PPO iteration

    def run(agent_steps: int, reuse: bool) -> dict:
        return learn_compare._run(
            ("ppo", 0, agent_steps, 8.0, [], True, None, "reference", True, str(tmp_path), 1, reuse, None, None)
        )

    first = run(rows, reuse=False)
    assert not first["reused"] and first["resumed_at"] is None and first["history"][-1]["agent_steps"] == rows
    resumed = run(2 * rows, reuse=True)  # the budget raised: the run goes on from its checkpoint
    assert not resumed["reused"] and resumed["resumed_at"] == rows
    assert [h["iteration"] for h in resumed["history"]] == [1, 2] and resumed["history"][-1]["agent_steps"] == 2 * rows
    assert learn_compare.checkpoint_info(tmp_path / "ppo_0" / "checkpoint.pt")["agent_steps"] == 2 * rows
    assert resumed["wall_s"] == resumed["history"][-1]["wall_s"] > first["history"][-1]["wall_s"]
    finished = run(2 * rows, reuse=True)
    assert finished["reused"] and finished["wall_s"] == resumed["wall_s"]
    assert [(h["agent_steps"], h["wall_s"]) for h in finished["history"]] == [
        (h["agent_steps"], h["wall_s"]) for h in resumed["history"]
    ]
    fresh = run(rows, reuse=False)  # without --reuse a run starts over
    assert [h["iteration"] for h in fresh["history"]] == [1]


@pytest.mark.slow  # 5 s: a PPO run on the track task's default batch
def test_a_wall_clock_budget_trains_that_long_and_a_finished_run_is_evaluated_not_retrained(learn_compare, tmp_path):
    def run(reuse: bool) -> dict:
        return learn_compare._run(
            ("ppo", 0, 10**6, 8.0, [], True, None, "reference", True, str(tmp_path), 1, reuse, None, 2.0)
        )

    first = run(reuse=False)
    assert not first["reused"] and first["history"][-1]["wall_s"] >= 1.0  # stopped by the clock, not the steps
    assert first["history"][-1]["agent_steps"] < 10**6
    again = run(reuse=True)
    assert again["reused"] and [(h["agent_steps"], h["wall_s"]) for h in again["history"]] == [
        (h["agent_steps"], h["wall_s"]) for h in first["history"]
    ]


@pytest.mark.slow  # 8 s
def test_a_record_stands_for_a_run_whose_folder_is_gone_under_the_same_settings_only(learn_compare, tmp_path):
    import shutil

    env_cfg, agent = learn_compare.agent_config("ppo", True, 8.0, [])
    rows = agent["n_envs"] * env_cfg.n_agents * agent["num_steps_per_env"]
    records = tmp_path / "records"

    def run(agent_steps: int, curriculum_steps=None) -> dict:
        return learn_compare._run(
            (
                "ppo",
                0,
                agent_steps,
                8.0,
                [],
                True,
                curriculum_steps,
                "reference",
                True,
                str(tmp_path / "runs"),
                1,
                True,
                str(records),
                None,
            )
        )

    trained = run(rows)
    assert not trained.get("from_record") and (records / "ppo_0.json").is_file()
    shutil.rmtree(tmp_path / "runs")
    again = run(rows)  # the checkpoint is gone: the record's figures, nothing trained
    assert again["from_record"] and again["reused"] and not (tmp_path / "runs").exists()
    assert (
        json.dumps(again["history"]) == json.dumps(trained["history"]) and again["wall_s"] == trained["wall_s"]
    )  # NaN rows too
    other = run(rows, curriculum_steps=123_456)  # other settings: the record does not stand for this run
    assert not other.get("from_record") and (tmp_path / "runs" / "ppo_0" / "checkpoint.pt").is_file()
    shutil.rmtree(tmp_path / "runs")
    longer = run(2 * rows, curriculum_steps=123_456)  # a record short of the budget does not either
    assert not longer.get("from_record") and longer["history"][-1]["agent_steps"] == 2 * rows


def test_a_record_from_before_an_env_field_existed_stands_for_that_fields_default_only(learn_compare, tmp_path):
    import copy
    from dataclasses import replace

    env_cfg, agent = learn_compare.agent_config("ppo", True, 8.0, [])
    settings = learn_compare._settings("ppo", env_cfg, agent)
    path = tmp_path / "ppo_0.json"

    def stands(written: dict, asked: dict) -> bool:
        learn_compare.write_record(path, {"agent_steps": 1000, "settings": written, "result": {}})
        return learn_compare._read_record(path, asked, 1000) is not None

    older = copy.deepcopy(settings)
    del older["env"]["inspector"]["greedy"]  # as written before env.inspector.greedy existed
    assert older != settings and stands(older, settings)
    cruise = replace(
        env_cfg, inspector=replace(env_cfg.inspector, greedy=replace(env_cfg.inspector.greedy, cruise=0.5))
    )
    assert not stands(older, learn_compare._settings("ppo", cruise, agent))  # the older run flew the default, not 0.5
    removed = copy.deepcopy(settings)
    removed["env"]["no_such_field"] = 1  # a field this version no longer has: the record cannot stand for its runs
    assert not stands(removed, settings)


@pytest.mark.parametrize("algo", ["ppo", "dreamer", "td3"])
def test_the_tracked_records_still_stand_for_the_runs_they_record(learn_compare, algo):
    """Each record in benchmarks/records/learn_compare_vel/ matches the settings the velocity-task comparison builds
    now (`paper.py a --task velocity --curriculum-steps 4000000 --spawn-attitude-curriculum off`): a change to a
    config's defaults that leaves behaviour alone must not orphan the records (the tables regenerate from them)."""
    env_cfg, agent = learn_compare.agent_config(algo, True, 8.0, [], 4_000_000, "velocity", False)
    settings = learn_compare._settings(algo, env_cfg, agent)
    for seed in (0, 1, 2):
        path = learn_compare.RECORDS / "learn_compare_vel" / f"{algo}_{seed}.json"
        assert learn_compare._read_record(path, settings, 1_000_000) is not None, path
