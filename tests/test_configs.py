"""Hydra configs and avist_ma.make: every group builds, bad values name their key."""

import pytest

import avist_ma
from avist_ma.envs import BatchedEnv
from avist_ma.envs.pettingzoo_env import AvistParallelEnv


def test_groups_compose_into_envs():
    env = avist_ma.make(["task=inspect", "target=venus_express", "env.n_agents=3", "env.world.pushes.enabled=true"], n_envs=2)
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
