"""Hydra configs and avist_ma.make: every group builds, bad values name their key."""

import numpy as np
import pytest

import avist_ma
from avist_ma.envs import BatchedEnv
from avist_ma.envs.adapters.pettingzoo_env import AvistParallelEnv


def test_groups_compose_into_envs():
    env = avist_ma.make(
        ["task=inspect", "target=venus_express", "env.n_agents=3", "env.world.pushes.enabled=true"], n_envs=2
    )
    assert isinstance(env, BatchedEnv) and env.n_agents == 3 and env.target.name == "venus_express"
    assert env.max_steps == 6000 and env.world.config.pushes.enabled
    env.close()
    custom = avist_ma.make(["spacecraft=custom"])
    assert [m.name for m in custom.world.morphologies[0]] == ["custom_8U", "custom_8U"]
    custom.close()
    pz = avist_ma.make(["task=track"], adapter="pettingzoo")
    assert isinstance(pz, AvistParallelEnv) and len(pz.possible_agents) == 4
    pz.close()
    rows = avist_ma.make(["experiment=gateway_team"], n_envs=2)
    assert rows.num_envs == 8 and rows.core.target.name == "gateway"
    rows.close()
    kw = avist_ma.make(task="inspect", target="venus_express", n_agents=2)
    assert kw.config.task == "inspect" and kw.n_agents == 2
    kw.close()


@pytest.mark.parametrize(
    "override, message",
    [
        ("env.world.pushes.force=3", "env.world.pushes.force"),
        ("env.goal=zigzag", "goal"),
        ("env.colour=red", "env.colour"),
        ("task=dance", "task/dance"),
        ("env.world.decimation=0", "decimation"),
        ("env.coverage.camera.hfov_deg=0", "hfov_deg"),
    ],
)
def test_bad_values_name_the_key(override, message):
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        avist_ma.make([override])
    with pytest.raises(ValueError, match="adapter"):
        avist_ma.make(adapter="ray")


@pytest.mark.parametrize(
    "override, message",
    [
        ("env.goal_speed=fast", "env.goal_speed='fast' is invalid; expected a number"),
        ("env.auto_reset=yes please", "env.auto_reset='yes please' is invalid; expected true or false"),
        ("env.world.pushes.enabled=1", "env.world.pushes.enabled=1 is invalid; expected true or false"),
        ("env.world=3", "env.world=3 is invalid; expected a section"),
        ("env.n_agents=2.5", "env.n_agents=2.5 is invalid; expected an integer"),
        ("env.up=[0,1]", "env.up=[0, 1] is invalid; expected a list of 3"),
        ("env.reward.coverage=lots", "env.reward.coverage='lots' is invalid; expected a number"),
        ("env.reward.sparkle=1.0", "env.reward.sparkle is not a reward term"),
        ("env.reward_params.precision_scale=-1", "env.reward_params.precision_scale=-1.0 is invalid"),
        ("env.reward_params.wobble=1", "env.reward_params"),
        ("env.world.decimation=0", "env.world.decimation must be an integer >= 1"),
        ("env.coverage.camera.hfov_deg=0", "env.coverage.camera.hfov_deg must lie in"),
    ],
)
def test_every_bad_value_names_its_full_key(override, message):
    with pytest.raises(ValueError) as err:
        avist_ma.make([override])
    assert message in str(err.value), str(err.value)


@pytest.mark.parametrize("n_envs", [0, -3, 2.5, True, "4"])
def test_n_envs_must_be_a_positive_integer(n_envs):
    with pytest.raises(ValueError, match="n_envs"):
        avist_ma.make(n_envs=n_envs)
    with pytest.raises(ValueError, match="n_envs"):
        BatchedEnv(n_envs=n_envs)


def test_a_reward_override_merges_onto_the_tasks_weights():
    """One weight changed under task=inspect keeps the others and the task's tracking scale (1/208)."""
    env = avist_ma.make(["task=inspect", "target=venus_express", "env.n_agents=2", "env.reward.coverage=500"])
    assert env.reward_weights["coverage"] == 500.0 and env.reward_weights["collision"] == -10000.0
    assert env.reward_weights["calm"] == 128.0 and env.reward_params.tracking_scale == 1.0 / 208.0
    env.close()
    from avist_ma.envs import EnvConfig

    merged = EnvConfig(task="inspect", reward={"proximity": -2.0}, reward_params={"calm_scale": 0.3})
    assert merged.resolved_reward["coverage"] == 3000.0 and merged.resolved_reward["proximity"] == -2.0
    assert (
        merged.resolved_reward_params.tracking_scale == 1.0 / 208.0 and merged.resolved_reward_params.calm_scale == 0.3
    )
    with pytest.raises(ValueError, match="coverage of task=inspect"):
        EnvConfig(task="track", reward={"coverage": 1.0})


def test_a_new_reward_term_is_one_function_and_one_config_line(monkeypatch):
    """Register a term (a function of the step's inputs) and weight it from config: it is summed into the reward."""
    from avist_ma.envs import rewards

    monkeypatch.setitem(rewards.REWARD_TERMS, "speed", None)  # restored after the test
    del rewards.REWARD_TERMS["speed"]

    @rewards.reward_term()
    def speed(x):
        return np.linalg.norm(x.angular_velocity, axis=-1)

    plain = avist_ma.make(["task=track", "env.n_agents=2"], n_envs=2)
    weighted = avist_ma.make(["task=track", "env.n_agents=2", "++env.reward.speed=-3.0"], n_envs=2)
    action = np.zeros((2, 2, 8))
    a, b = plain.step(action), weighted.step(action)
    spin = np.linalg.norm(weighted.world.angular_velocity_body, axis=-1)
    np.testing.assert_allclose(b.info["reward_terms"]["speed"], -3.0 * spin)
    np.testing.assert_allclose(b.reward, a.reward + (-3.0 * spin).astype(np.float32), rtol=1e-6, atol=1e-6)
    plain.close(), weighted.close()
