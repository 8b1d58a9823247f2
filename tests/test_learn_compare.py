"""benchmarks/learn_compare.py's --reuse: a finished run is evaluated, an interrupted one resumed to the budget."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
import torch

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture
def learn_compare(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    spec = importlib.util.spec_from_file_location("learn_compare_under_test", BENCHMARKS / "learn_compare.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    monkeypatch.setattr(module, "_capsule_error", lambda *args, **kwargs: 0.0)  # the evaluation is not under test
    threads = torch.get_num_threads()
    yield module
    torch.set_num_threads(threads)  # a run sets its own share of the cores
    sys.modules.pop("learn_compare_under_test", None)


def test_reuse_resumes_an_interrupted_run_and_evaluates_a_finished_one(learn_compare, tmp_path):
    env_cfg, agent = learn_compare._agent_config("ppo", True, 8.0, [])
    rows = agent["n_envs"] * env_cfg.n_agents * agent["num_steps_per_env"]  # agent-steps of one PPO iteration

    def run(agent_steps: int, reuse: bool) -> dict:
        return learn_compare._run(("ppo", 0, agent_steps, 8.0, [], True, None, "reference", True, str(tmp_path), 1, reuse))

    first = run(rows, reuse=False)
    assert not first["reused"] and first["resumed_at"] is None and first["history"][-1]["agent_steps"] == rows
    resumed = run(2 * rows, reuse=True)  # the budget raised: the run goes on from its checkpoint
    assert not resumed["reused"] and resumed["resumed_at"] == rows
    assert [h["iteration"] for h in resumed["history"]] == [1, 2] and resumed["history"][-1]["agent_steps"] == 2 * rows
    assert learn_compare.checkpoint_info(tmp_path / "ppo_0" / "checkpoint.pt")["agent_steps"] == 2 * rows
    assert resumed["wall_s"] == resumed["history"][-1]["wall_s"] > first["history"][-1]["wall_s"]
    finished = run(2 * rows, reuse=True)
    assert finished["reused"] and finished["wall_s"] == resumed["wall_s"]
    assert [(h["agent_steps"], h["wall_s"]) for h in finished["history"]] == [(h["agent_steps"], h["wall_s"]) for h in resumed["history"]]
    fresh = run(rows, reuse=False)  # without --reuse a run starts over
    assert [h["iteration"] for h in fresh["history"]] == [1]
