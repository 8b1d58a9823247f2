"""PPO's actor started from a value map (``agent.teacher``, avist_ma/agents/pointer_cloning.py): the look action's
wrapped azimuth error, the labels the map gives at the pointing rows, a fit that imitates them, a clone that is the
same bit for bit from the same seed, its decisions in the run's budget, and clear errors."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from test_training import TINY

from avist_ma.agents import ppo
from avist_ma.agents.learners import checkpoint_info
from avist_ma.agents.pointer_cloning import circular_error, clone_into, teacher_settings
from avist_ma.agents.ppo_config import train_cfg_from, with_images
from avist_ma.agents.value_map import ValueMap, ValueMapPointer, pixel_actions
from avist_ma.cli import compose
from avist_ma.envs.adapters.rsl_rl_env import AvistRslRlEnv

pytestmark = pytest.mark.usefixtures("one_torch_thread")
PANORAMA = [
    "experiment=inspector_camera",
    "env.target=venus_express",
    "env.target_mix=[]",
    "env.n_agents=2",
    "env.episode_seconds=20",
]
SETTINGS = {**teacher_settings({}), "decisions": 160, "epochs": 40, "learning_rate": 3e-3, "batch_size": 16}


@pytest.fixture(scope="module")
def env_config():
    return compose(PANORAMA)[1]


def runner_on(env_config, seed: int = 0) -> ppo.AvistRunner:
    torch.manual_seed(seed)
    env = AvistRslRlEnv(env_config, n_envs=2, seed=seed)
    cfg = with_images(train_cfg_from({**TINY, "choices_only": True}), env_config)
    return ppo.AvistRunner(env, cfg, progress=False, choices_only=True)


def teacher(seed: int = 3) -> ValueMapPointer:
    torch.manual_seed(seed)
    return ValueMapPointer(ValueMap(4, width=8))


def test_circular_error_wraps_the_azimuth_and_clips_as_the_env_does():
    mean = torch.tensor([[0.9, 0.0], [1.4, 0.5], [-0.2, 1.7], [0.0, -0.3]])
    target = torch.tensor([[-0.9, 0.0], [-1.0, 0.5], [0.2, 0.8], [1.0, -0.3]])
    # 0.9 and -0.9 lie 0.2 apart across the back; 1.4 flies as 1.0, which is -1.0; 1.7 flies as 1.0 (no wrap in v)
    expected = [0.2**2, 0.0, 0.4**2 + 0.2**2, 1.0]
    np.testing.assert_allclose(circular_error(mean, target).numpy(), expected, atol=1e-6)


def test_the_labels_are_the_maps_best_pixels_and_the_actor_learns_them(env_config):
    runner, pointer = runner_on(env_config), teacher()
    rows = runner.env.num_envs
    count = int(runner.alg.actor.obs_normalizer.count)
    seen = []
    best = pointer.best

    def watched(core, rows):  # the map's best pixel at each decision, for the pointing rows and for all
        seen.append((best(core, rows), best(core), rows))
        return seen[-1][0]

    pointer.best = watched
    summary = clone_into(runner, SETTINGS, seed=0, teacher=pointer)
    assert summary["decisions"] == 160 == runner.agent_steps  # 40 steps of 4 rows (2 envs x 2 agents), in the budget
    assert int(runner.alg.actor.obs_normalizer.count) == count + 160  # every observation, as PPO's rollouts
    assert len(seen) == 40 and 0 < summary["pointings"] < 160
    pointed = np.concatenate([r.reshape(rows) for _, _, r in seen])
    assert int(pointed.sum()) == summary["pointings"]
    # the map runs on the pointing rows alone, and gives them the pixel it gives them among all the rows
    labels = np.concatenate([b.reshape(rows, 2) for b, _, _ in seen])[pointed]
    np.testing.assert_array_equal(labels, np.concatenate([a.reshape(rows, 2) for _, a, _ in seen])[pointed])
    # each label is a pixel centre of the 32 x 32 panorama: (u + 1) / 2 x 32 lies halfway between integers
    np.testing.assert_allclose(np.mod((labels + 1) / 2 * 32, 1.0), 0.5, atol=1e-9)
    np.testing.assert_allclose(pixel_actions(np.array([0]), 32, 32)[0], [-1 + 1 / 32, -1 + 1 / 32])
    assert summary["loss"] < 0.5 * summary["loss_before"]  # the fit imitates the map at its pointing rows
    runner.env.close()


def test_the_same_seed_clones_the_same_actor_bit_for_bit(env_config):
    actors = []
    for _ in range(2):
        runner = runner_on(env_config)
        clone_into(runner, {**SETTINGS, "decisions": 40, "epochs": 3}, seed=0, teacher=teacher())
        actors.append(copy.deepcopy(runner.alg.actor.state_dict()))
        runner.env.close()
    assert actors[0].keys() == actors[1].keys()
    assert all(torch.equal(actors[0][k], actors[1][k]) for k in actors[0])


@pytest.mark.slow
def test_train_clones_a_value_map_checkpoint_and_keeps_the_summary(tmp_path, env_config):
    from avist_ma.agents import value_map_trainer as vt

    vm_cfg = compose(["experiment=inspector_value_map", *PANORAMA[1:-1], "env.episode_seconds=90"])[1]
    tiny = {"name": "value_map", "n_envs": 1, "epochs": 2, "device": "cpu"}
    vm = vt.train(vm_cfg, tiny, tmp_path / "vm", seed=1, agent_steps=180, progress=False)  # 1 env x 2 agents x 90
    teacher_block = {"checkpoint": str(vm), "decisions": 80, "critic_iterations": 1}
    agent = {**TINY, "choices_only": True, "iterations": 2, "teacher": teacher_block}
    out = ppo.train(env_config, agent, tmp_path / "ppo", seed=0, progress=False)
    first = torch.load(tmp_path / "ppo" / "model_0.pt", weights_only=False)
    assert first["infos"]["teacher"]["checkpoint"] == str(vm) and first["infos"]["agent_steps"] == 80
    assert first["infos"]["teacher"]["teacher_agent_steps"] == 180
    info = checkpoint_info(out)
    assert info["agent_steps"] == 80 + 2 * 8 * 4  # the clone's decisions, then two iterations of 8 steps x 4 rows
    assert torch.load(out, weights_only=False)["infos"]["teacher"] == first["infos"]["teacher"]
    # the first iteration updates the critic alone: the actor (its std too) is the clone's; the second moves it
    held, last = (torch.load(tmp_path / "ppo" / f"model_{i}.pt", weights_only=False) for i in (1, 2))
    actor = {k: v for k, v in first["actor_state_dict"].items() if "normalizer" not in k}  # statistics go on
    assert all(torch.equal(held["actor_state_dict"][k], v) for k, v in actor.items())
    assert not all(torch.equal(held["critic_state_dict"][k], v) for k, v in first["critic_state_dict"].items())
    assert not all(torch.equal(last["actor_state_dict"][k], v) for k, v in actor.items())


def test_teacher_errors_name_the_key(env_config):
    with pytest.raises(ValueError, match=r"agent.teacher: unknown key\(s\) \['steps'\]"):
        teacher_settings({"teacher": {"steps": 3}})
    with pytest.raises(ValueError, match="agent.teacher.decisions must be an integer >= 1"):
        teacher_settings({"teacher": {"decisions": 0}})
    with pytest.raises(ValueError, match=r"agent.teacher.explore must be a number in \[0.0, 1.0\]"):
        teacher_settings({"teacher": {"explore": 2}})
    with pytest.raises(ValueError, match="agent.teacher.checkpoint must be a path or null"):
        teacher_settings({"teacher": {"checkpoint": 5}})
    with pytest.raises(ValueError, match="agent.teacher.epochs"):
        ppo.check_agent_config({**TINY, "teacher": {"epochs": -1}})
    plain = compose([*PANORAMA, "env.images.field=view", "env.inspector.look_field=view"])[1]
    runner = runner_on(plain)
    with pytest.raises(ValueError, match="agent.teacher: a value map points over the panorama"):
        clone_into(runner, SETTINGS, seed=0, teacher=teacher())
    runner.env.close()
