"""Several targets in one batch (env.target_mix): each env's rows are those of its own target's core."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from avist_ma.envs import EnvConfig
from avist_ma.envs.adapters.rsl_rl_env import AvistRslRlEnv
from avist_ma.envs.factory import build_core
from avist_ma.envs.inspector import InspectorEnv
from avist_ma.envs.target_mix import TargetMix
from avist_ma.sim.world_config import env_seed_sequences

VENUS = EnvConfig(
    task="inspect", target="venus_express", goal="learned", n_agents=2, episode_seconds=4.0, auto_reset=True
)


def _run(env, actions):
    out = []
    for a in actions:
        r = env.step(a)
        out.append(
            (r.observation, r.reward, r.terminated, r.truncated, env.state(r.observation), r.info["coverage_reachable"])
        )
    return out


def test_a_mix_of_one_target_replays_one_core_of_as_many_envs_bit_for_bit():
    actions = np.random.default_rng(5).uniform(-1, 1, (6, 3, 2, 3))  # past the 4-decision episode: auto-resets too
    one = build_core(VENUS, n_envs=3, seed=11)
    mix = build_core(replace(VENUS, target_mix=("venus_express", "venus_express")), n_envs=3, seed=11)
    assert isinstance(mix, TargetMix) and mix.offsets.tolist() == [0, 2, 3]
    assert [c.n_envs for c in mix.cores] == [2, 1]
    np.testing.assert_array_equal(one.observe(), mix.observe())
    for a, b in zip(_run(one, actions), _run(mix, actions)):
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)


def test_each_targets_envs_are_its_own_core_and_resets_reach_only_the_named_envs():
    cfg = replace(VENUS, target_mix=("venus_express", "gateway"))
    mix = build_core(cfg, n_envs=3, seed=2)
    assert [c.target.name for c in mix.cores] == ["venus_express", "gateway"] and mix.offsets.tolist() == [0, 2, 3]
    alone = InspectorEnv(replace(VENUS, target="gateway"), n_envs=1, seed=env_seed_sequences(2, 3)[2:])
    actions = np.random.default_rng(0).uniform(-1, 1, (2, 3, 2, 3))
    for a in actions:
        np.testing.assert_array_equal(mix.step(a).observation[2:], alone.step(a[2:]).observation)
    before = mix.observe()
    after = mix.reset([2])  # the gateway's env only
    np.testing.assert_array_equal(after[:2], before[:2])
    np.testing.assert_array_equal(after[2:], alone.reset())


def test_the_rsl_rl_adapter_serves_a_mix_as_rows():
    env = AvistRslRlEnv(replace(VENUS, target_mix=("venus_express", "venus_express")), n_envs=2, seed=0)
    obs = env.get_observations()
    assert obs["policy"].shape == (4, env.core.observation_size)
    _, reward, done, extras = env.step(torch.zeros(4, 3))
    assert reward.shape == (4,) and done.shape == (4,) and "/coverage" in extras["log"]


def test_a_mix_needs_an_env_per_target():
    with pytest.raises(ValueError, match="3 targets but only 2 envs"):
        build_core(replace(VENUS, target_mix=("venus_express",) * 3), n_envs=2)
    with pytest.raises(ValueError, match="action has shape"):
        build_core(replace(VENUS, target_mix=("venus_express",) * 2), n_envs=2).step(np.zeros((3, 2, 3)))
