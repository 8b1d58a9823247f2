"""``agent=value_map`` as a learner of ``avist-ma train`` (avist_ma/agents/value_map_trainer.py): rounds of
collection and refits, a budget that ends inside a round, resuming bit for bit, its checkpoint in the registry, and
clear errors for a bad agent block or an env it cannot point in."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from avist_ma.agents import value_map_trainer as vt
from avist_ma.agents.learners import checkpoint_info, load_checkpoint_policy
from avist_ma.agents.value_map import PointingRecorder
from avist_ma.cli import compose

# two training targets of 90 s episodes (distance fields other tests build too), one env each: a round is two
# batches of 4 x 90 = 360 decisions
OVERRIDES = ["experiment=inspector_value_map", "env.episode_seconds=90", "env.target_mix=[gateway,venus_express]"]
TINY = {"name": "value_map", "n_envs": 1, "epochs": 2, "device": "cpu"}
pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def env_config():
    return compose(OVERRIDES)[1]


def weights(path) -> dict:
    return torch.load(path, weights_only=False)["net"]["weights"]


def same_weights(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_rounds_refit_and_a_resumed_run_matches_the_uninterrupted_one(tmp_path, env_config):
    """Three batches in one run against one batch, then two resumed: the budget ends inside round 0 (its samples
    are fit as they stand), and the resumed run flies round 1 with round 0's full fit, as the uninterrupted one."""
    whole = vt.train(env_config, TINY, tmp_path / "whole", seed=1, agent_steps=1080, progress=False)
    history = checkpoint_info(whole)["history"]
    assert [(r["round"], r["target"]) for r in history] == [(0, "gateway"), (0, "venus_express"), (1, "gateway")]
    assert [r["agent_steps"] for r in history] == [360, 720, 1080]  # 1 env x 4 agents x 90 decisions a batch
    # a fit at the end of round 0, and at the end of the budget inside round 1
    assert ["fit_loss" in r for r in history] == [False, True, True]
    assert history[-1]["pointings"] > history[1]["pointings"] > 0 and history[-1]["collisions"] == 0

    part = vt.train(env_config, TINY, tmp_path / "part", seed=1, agent_steps=360, progress=False)
    first = checkpoint_info(part)["history"]
    assert len(first) == 1 and "fit_loss" in first[0]  # the budget ended inside the round: fit what there is
    resumed = vt.train(env_config, TINY, tmp_path / "resumed", seed=1, resume=part, agent_steps=720, progress=False)
    again = checkpoint_info(resumed)["history"]
    drop = ("wall_s", "fly_s", "fit_s", "fit_loss", "fit_loss_first")
    assert [{k: v for k, v in r.items() if k not in drop} for r in again] == [
        {k: v for k, v in r.items() if k not in drop} for r in history
    ]
    assert again[1]["fit_loss"] == history[1]["fit_loss"]  # round 0's full fit, made afresh on all its samples
    assert same_weights(weights(resumed), weights(whole))
    state, other = (torch.load(p, weights_only=False) for p in (resumed, whole))
    assert same_weights(state["pointer_net"]["weights"], other["pointer_net"]["weights"])
    for key in ("image", "next", "actions", "areas", "seconds"):
        np.testing.assert_array_equal(state["samples"][key], other["samples"][key])
    np.testing.assert_array_equal(state["samples"]["images"], other["samples"]["images"])

    # the registry reads it, and its policy points every agent at the best pixel of its panorama
    assert checkpoint_info(whole)["algo"] == "value_map"
    policy = load_checkpoint_policy(whole, device="auto")  # the CPU here, or the GPU where torch sees one
    assert isinstance(policy, vt.ValueMapPolicy) and policy.explore == 0.0 and policy.agent_steps == 1080
    from avist_ma.envs.factory import build_core

    core = build_core(replace(env_config, target_mix=()), n_envs=1, seed=5)
    action = policy.act(core, core.reset())
    core.close()
    assert action.shape == (1, env_config.n_agents, 2) and np.all(np.abs(action) < 1.0)


def test_the_checkpoint_stores_each_image_once_and_restores_the_samples():
    """A hold's next image is the image its agent's next hold opened on: one table row serves both."""
    recorder = PointingRecorder(None)
    a, b, c = (np.full((2, 3, 3), v, np.float32) for v in (1.0, 2.0, 3.0))
    recorder.samples = [(a, np.array([0.1, 0.2]), 4.0, 10.0, b), (b, np.array([0.3, 0.4]), 1.0, 5.0, c)]
    state = recorder.state()
    assert len(state["images"]) == 3 and state["image"].tolist() == [0, 1] and state["next"].tolist() == [1, 2]
    restored = PointingRecorder(None)
    restored.load_state(state)
    for got, want in zip(restored.transitions(), recorder.transitions()):
        np.testing.assert_array_equal(got, want)


def test_bad_settings_and_envs_are_named(tmp_path, env_config):
    for bad, key in (
        ({"explore": 1.5}, "agent.explore"),
        ({"discount": 1.0}, "agent.discount"),
        ({"n_envs": 0}, "agent.n_envs"),
        ({"learning_rate": -1.0}, "agent.learning_rate"),
        ({"epochs": 2.5}, "agent.epochs"),
        ({"num_steps_per_env": 32}, "agent.num_steps_per_env"),
    ):
        with pytest.raises(ValueError, match=key):
            vt.check_agent_config({**TINY, **bad})
    thrust = compose(["task=inspect"])[1]
    with pytest.raises(ValueError, match=r"env\.inspector\.action=.*env\.images\.field="):
        vt.check_env_config(thrust)
    short = replace(env_config, episode_seconds=10.0)
    with pytest.raises(ValueError, match=r"no pointing finished its hold.*env\.episode_seconds"):
        vt.train(short, TINY, tmp_path / "short", agent_steps=1, progress=False)


def test_resume_needs_the_same_run_and_a_run_without_a_fit_is_named(tmp_path, env_config):
    part = vt.train(env_config, {**TINY, "epochs": 1}, tmp_path / "part", seed=0, agent_steps=1, progress=False)
    with pytest.raises(ValueError, match="its run has seed=0, this one 2"):
        vt.train(env_config, TINY, tmp_path / "x", seed=2, resume=part, agent_steps=1, progress=False)
    with pytest.raises(ValueError, match="its run has n_envs=1, this one 2"):
        vt.train(env_config, {**TINY, "n_envs": 2}, tmp_path / "x", seed=0, resume=part, agent_steps=1, progress=False)
    state = torch.load(part, weights_only=False)
    state["net"] = None  # as a run stopped by a signal before its first fit leaves it
    torch.save(state, tmp_path / "unfit.pt")
    with pytest.raises(ValueError, match="stopped before its first fit; resume it"):
        vt.load_policy(tmp_path / "unfit.pt")


def test_rounds_count_whole_rounds_and_a_signal_stops_after_the_batch(tmp_path, env_config):
    """``rounds=1`` from a run stopped inside round 0 finishes that round; SIGINT during a batch stops the run after
    it, with its checkpoint written. Each finished round's map is kept beside the checkpoint."""
    import os
    import signal

    from avist_ma.agents.training import TrainingStopped
    from avist_ma.agents.value_map import load_value_map

    def interrupt(row):
        os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(TrainingStopped, match="stopped by SIGINT at 360 agent-steps"):
        vt.train(env_config, TINY, tmp_path / "a", seed=0, rounds=2, on_log=interrupt, progress=False)
    stopped = tmp_path / "a" / "checkpoint.pt"
    assert checkpoint_info(stopped)["agent_steps"] == 360 and torch.load(stopped, weights_only=False)["net"] is None
    done = vt.train(env_config, TINY, tmp_path / "b", seed=0, resume=stopped, rounds=1, progress=False)
    history = checkpoint_info(done)["history"]
    assert [r["round"] for r in history] == [0, 0] and "fit_loss" in history[-1]
    net, info = load_value_map(tmp_path / "b" / "value_map_720.pt")
    assert info["round"] == 0 and info["pointings"] == history[-1]["pointings"]
    assert same_weights(net.state_dict(), weights(done))
    with pytest.raises(ValueError, match="agent_steps= or rounds=, not both"):
        vt.train(env_config, TINY, tmp_path / "c", agent_steps=1, rounds=1, progress=False)


def test_the_cli_names_an_env_the_value_map_cannot_learn_on(cli):
    res = cli("train", "agent=value_map", "task=inspect")
    assert res.returncode == 2 and "agent=value_map points over the camera panorama" in res.stderr
    assert "experiment=inspector_value_map" in res.stderr
    res = cli("train", "agent=ppo", "rounds=2")
    assert (
        res.returncode == 2 and "rounds= is for agent=value_map; ppo counts agent_steps= or iterations=" in res.stderr
    )
