"""``avist-ma sweep``: the grid's trials, their budgets on resume, and a sweep on local Ray that resumes."""

from __future__ import annotations

import csv
import json
import shutil

import pytest

from avist_ma import sweep
from avist_ma.agents import ppo
from avist_ma.agents.learners import checkpoint_info
from avist_ma.envs import EnvConfig

TRACK = EnvConfig(task="track", n_agents=2, morphologies=("1U", "12U"), episode_seconds=5.0)
TINY_ARGS = [
    "task=track",
    "env.episode_seconds=5",
    "agent.n_envs=2",
    "agent.num_steps_per_env=8",
    "agent.save_interval=1",
    "agent.algorithm.num_learning_epochs=1",
    "agent.actor.hidden_dims=[16,16]",
    "agent.critic.hidden_dims=[16,16]",
]
"""The mixed team of 4 on 2 envs: 8 rows x 8 steps = 64 agent-steps an iteration."""


def test_the_grid_gives_every_combination_for_every_seed():
    grid = sweep.parse_grid("{agent.algorithm.learning_rate: [1.0e-4, 3.0e-4], agent.n_envs: [8]}")
    trials = sweep.grid_trials(grid, [0, 1], ["task=track"])
    assert [t.name for t in trials] == [
        "learning_rate=0.0001,n_envs=8,seed0",
        "learning_rate=0.0001,n_envs=8,seed1",
        "learning_rate=0.0003,n_envs=8,seed0",
        "learning_rate=0.0003,n_envs=8,seed1",
    ]
    assert trials[1].args == ("task=track", "agent.algorithm.learning_rate=0.0001", "agent.n_envs=8", "seed=1")
    assert trials[3].values == {"agent.algorithm.learning_rate": 3.0e-4, "agent.n_envs": 8, "seed": 1}
    assert [t.name for t in sweep.grid_trials({}, [2])] == ["seed2"]
    lists = sweep.grid_trials({"agent.actor.hidden_dims": [[32, 32]]}, [0])
    assert lists[0].args == ("agent.actor.hidden_dims=[32, 32]", "seed=0")


@pytest.mark.parametrize(
    ("grid", "seeds", "match"),
    [
        ("[1, 2]", [0], "sweep.grid must be a mapping"),
        ("{agent.n_envs: 8}", [0], r"sweep.grid.agent.n_envs must be a non-empty list"),
        ("{seed: [0, 1]}", [0], "give seeds as sweep.seeds"),
        ("{}", [], "sweep.seeds must name at least one seed"),
        ("{}", ["a"], "sweep.seeds must be a list of integers"),
    ],
)
def test_bad_grids_and_seeds_are_named(grid, seeds, match):
    with pytest.raises(ValueError, match=match):
        sweep.grid_trials(sweep.parse_grid(grid), seeds)


def test_a_stopped_trial_resumes_for_the_rest_of_its_budget(tmp_path):
    from test_training import TINY

    ckpt = ppo.train(TRACK, {**TINY, "iterations": 1}, tmp_path, progress=False)  # 2 envs x 2 agents x 8 steps
    done = checkpoint_info(ckpt)["agent_steps"]
    assert done == 32
    assert sweep.remaining_budget(["task=track", "agent_steps=100"], ckpt) == ["agent_steps=68", f"resume={ckpt}"]
    assert sweep.remaining_budget(["iterations=3"], ckpt) == ["iterations=2", f"resume={ckpt}"]
    assert sweep.remaining_budget(["agent_steps=32"], ckpt) is None  # it holds its budget: nothing to run
    wall = checkpoint_info(ckpt)["history"][-1]["wall_s"]
    assert sweep.remaining_budget(["wall_seconds=60"], ckpt) == [f"wall_seconds={60 - wall}", f"resume={ckpt}"]
    with pytest.raises(ValueError, match="needs its budget on the command line"):
        sweep.remaining_budget(["task=track"], ckpt)


def test_cli_sweep_names_a_bad_override_before_ray_starts(cli):
    res = cli("sweep", "env.bogus=1", "sweep.seeds=[0]")
    assert res.returncode == 2 and "bogus" in res.stderr
    res = cli("sweep", "agent=td3", "iterations=4", "sweep.seeds=[0]")
    assert res.returncode == 2 and "iterations= is for agent=ppo" in res.stderr


@pytest.mark.slow  # about 40 s: a local Ray and three training processes
def test_a_sweep_on_local_ray_writes_every_record_and_resumes_without_rerunning_finished_trials(tmp_path, cli):
    pytest.importorskip("ray")
    args = [
        *TINY_ARGS,
        "agent_steps=128",
        "sweep.grid={agent.algorithm.learning_rate: [1.0e-4, 3.0e-4]}",
        "sweep.seeds=[0]",
        f"run_dir={tmp_path}",
    ]
    res = cli("sweep", *args)
    assert res.returncode == 0, res.stderr
    names = ["learning_rate=0.0001,seed0", "learning_rate=0.0003,seed0"]
    for name in names:
        record = json.loads((tmp_path / name / "trial.json").read_text())
        assert (
            record["returncode"] == 0
            and record["agent_steps"] == 128 == checkpoint_info(tmp_path / name / "checkpoint.pt")["agent_steps"]
        )
    with open(tmp_path / "sweep.csv") as fh:
        table = list(csv.DictReader(fh))
    assert [row["trial"] for row in table] == names
    assert [row["agent.algorithm.learning_rate"] for row in table] == ["0.0001", "0.0003"]
    assert all(row["algo"] == "ppo" and row["agent_steps"] == "128" and row["seed"] == "0" for row in table)

    # stop the second trial after its first iteration: its record gone, its checkpoint the 64-step snapshot
    kept, stopped = (tmp_path / n for n in names)
    kept_record, kept_mtime = (kept / "trial.json").read_text(), (kept / "checkpoint.pt").stat().st_mtime_ns
    (stopped / "trial.json").unlink()
    shutil.copy(stopped / "model_1.pt", stopped / "checkpoint.pt")
    assert checkpoint_info(stopped / "checkpoint.pt")["agent_steps"] == 64
    res = cli("sweep", *args)
    assert res.returncode == 0, res.stderr
    assert "2 trials (1 finished before)" in res.stdout
    assert (kept / "trial.json").read_text() == kept_record  # not run again
    assert (kept / "checkpoint.pt").stat().st_mtime_ns == kept_mtime
    log = (stopped / "train.log").read_text()
    assert "agent_steps=64" in log and f"resume={stopped / 'checkpoint.pt'}" in log  # the rest of its budget
    assert checkpoint_info(stopped / "checkpoint.pt")["agent_steps"] == 128
    assert json.loads((stopped / "trial.json").read_text())["agent_steps"] == 128
