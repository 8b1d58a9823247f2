"""``agent.device`` and the one budget of every learner: names, errors, training and resuming on ``cpu`` and ``auto``,
checkpoints loading on the CPU whichever device wrote them."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_training import TINY as PPO_TINY

from avist_ma.agents import ppo
from avist_ma.agents.dreamer import trainer as dreamer
from avist_ma.agents.learners import LEARNERS, checkpoint_info, load_checkpoint_policy
from avist_ma.agents.td3 import trainer as td3
from avist_ma.agents.training import HostToDevice, resolve_device
from avist_ma.envs import EnvConfig
from avist_ma.envs.factory import build_core

TRACK = EnvConfig(task="track", n_agents=2, morphologies=("1U", "12U"), episode_seconds=5.0)
DREAMER_TINY = {
    "n_envs": 2,
    "deter": 32,
    "hidden": 16,
    "classes": 4,
    "units": 16,
    "stoch": 4,
    "blocks": 4,
    "batch_size": 4,
    "batch_length": 8,
    "bins": 31,
    "train_start": 16,
    "save_every": 10_000,
}
TD3_TINY = {"n_envs": 2, "hidden_dims": [16, 16], "batch_size": 16, "learning_starts": 16, "save_every": 10_000}
TINY = {"ppo": PPO_TINY, "dreamer": DREAMER_TINY, "td3": TD3_TINY, "value_map": {"n_envs": 1, "epochs": 1}}
API = {"ppo": ppo, "dreamer": dreamer, "td3": td3}
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_device_names_resolve_and_a_missing_gpu_is_named():
    assert resolve_device("cpu") == torch.device("cpu")
    want = torch.device("cuda", 0) if torch.cuda.is_available() else torch.device("cpu")
    assert resolve_device("auto") == want and resolve_device(None) == want
    with pytest.raises(ValueError, match=r"agent\.device must be one of auto, cpu, cuda or cuda:N, got 'gpu'"):
        resolve_device("gpu")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match=r"agent\.device=cuda: torch sees no CUDA device here.*agent\.device=cpu"):
            resolve_device("cuda")
    with pytest.raises(ValueError, match=r"agent\.device=cuda:99"):
        resolve_device("cuda:99")


@pytest.mark.parametrize("name", sorted(LEARNERS))
def test_each_learner_checks_agent_device_by_name(name):
    check = LEARNERS[name].api().check_agent_config
    check({**TINY[name], "name": name, "device": "cpu"})
    with pytest.raises(ValueError, match=r"agent\.device"):
        check({**TINY[name], "name": name, "device": "tpu"})
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match=r"agent\.device=cuda:1"):
            check({**TINY[name], "name": name, "device": "cuda:1"})


def test_host_to_device_on_the_cpu_is_the_array_itself():
    move = HostToDevice(torch.device("cpu"))
    obs = np.arange(6, dtype=np.float32).reshape(2, 3)
    tensor = move("obs", obs)
    assert tensor.device.type == "cpu" and tensor.data_ptr() == torch.from_numpy(obs).data_ptr()  # no copy


@pytest.mark.parametrize(
    "name", ["ppo", pytest.param("dreamer", marks=pytest.mark.slow), pytest.param("td3", marks=pytest.mark.slow)]
)
@pytest.mark.parametrize("device", ["cpu", pytest.param("auto", marks=pytest.mark.slow)])  # auto: the CPU here too
def test_every_learner_trains_on_agent_steps_and_resumes_on_the_device(tmp_path, name, device):
    """``agent_steps=`` means rows x env steps for every learner (PPO: rounded up to whole iterations)."""
    agent = {**TINY[name], "name": name, "device": device}
    api = API[name]
    first = api.train(TRACK, agent, tmp_path / "a", seed=0, agent_steps=40, progress=False)
    done = checkpoint_info(first)["agent_steps"]
    rows = 2 * TRACK.n_agents
    per_call = PPO_TINY["num_steps_per_env"] * rows if name == "ppo" else rows
    assert 40 <= done < 40 + per_call and done % per_call == 0
    second = api.train(TRACK, agent, tmp_path / "b", seed=0, resume=first, agent_steps=16, progress=False)
    assert checkpoint_info(second)["agent_steps"] >= done + 16
    policy = load_checkpoint_policy(second, device="cpu")
    core = build_core(TRACK, n_envs=1, seed=3)
    action = policy.act(core, core.observe())
    assert action.shape == (1, TRACK.n_agents, 8) and np.isfinite(action).all()
    core.close()


def test_ppo_takes_agent_steps_or_iterations_not_both(tmp_path):
    with pytest.raises(ValueError, match="agent_steps= or iterations=, not both"):
        ppo.train(TRACK, PPO_TINY, tmp_path, agent_steps=10, iterations=1, progress=False)
    with pytest.raises(ValueError, match=r"agent\.agent_steps must be an integer >= 1"):
        ppo.train_cfg_from({**PPO_TINY, "agent_steps": 0})


def test_ppo_distributed_without_torchrun_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.delenv("LOCAL_RANK", raising=False)
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    with pytest.raises(ValueError, match=r"agent\.distributed=true: start the run with torchrun"):
        ppo.train(TRACK, {**PPO_TINY, "distributed": True}, tmp_path, progress=False)
    if not torch.cuda.is_available():
        monkeypatch.setenv("LOCAL_RANK", "0")
        monkeypatch.setenv("WORLD_SIZE", "2")
        with pytest.raises(ValueError, match=r"agent\.distributed=true: rsl-rl's multi-GPU training needs CUDA"):
            ppo.train(TRACK, {**PPO_TINY, "distributed": True}, tmp_path, progress=False)


@pytest.mark.slow  # 4 s: three short Dreamer runs
def test_a_dreamer_checkpoint_from_another_device_type_resumes_on_the_cpu(tmp_path):
    """A CUDA generator's state does not fit a CPU generator: the resumed run reseeds it, the same way every time."""
    agent = {**DREAMER_TINY, "name": "dreamer", "device": "cpu"}
    first = dreamer.train(TRACK, agent, tmp_path / "a", seed=0, agent_steps=24, progress=False)
    state = torch.load(first, weights_only=False)
    state["agent"]["generator_device"] = "cuda"
    state["agent"]["generator"] = torch.zeros(16, dtype=torch.uint8)  # a CUDA generator's state: seed and offset
    torch.save(state, tmp_path / "from_cuda.pt")
    runs = [
        dreamer.train(
            TRACK, agent, tmp_path / f"r{i}", resume=tmp_path / "from_cuda.pt", agent_steps=24, progress=False
        )
        for i in range(2)
    ]
    a, b = (torch.load(r, weights_only=False)["agent"]["modules"] for r in runs)
    assert all(torch.equal(a[k], b[k]) for k in a)  # two resumes of it agree bit for bit
