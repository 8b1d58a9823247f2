"""TD3 (skrl's) on the fixed rows: it learns from what the rows report, repeats under a seed, resumes exactly."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from avist_ma.agents import td3
from avist_ma.envs.adapters.rows import GymRows

TINY = {
    "hidden_dims": [32, 32],
    "batch_size": 32,
    "learning_starts": 64,
    "updates_per_step": 2,
    "replay_capacity": 4096,
    "log_every": 64,
    "save_every": 10_000,
}


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _trainer(seed=0, run_dir=None, **over):
    return td3.TD3Trainer(
        GymRows("Pendulum-v1", n_envs=2, seed=seed), td3.settings_from({**TINY, **over}), seed=seed, run_dir=run_dir
    )


def _params(trainer):
    return torch.cat([p.detach().flatten() for m in trainer.agent.models.values() for p in m.parameters()])


def test_training_updates_the_networks_and_acts_in_bounds():
    t = _trainer()
    before = _params(t).clone()
    t.train(160)
    assert t.agent_steps == 160 and t.env_steps == 80
    assert t.updates == 2 * (80 - 31)  # from the step where 64 agent-steps are in the replay
    assert not torch.equal(before, _params(t))
    assert len(t.agent.memory) == 160
    action = t.act(np.zeros((2, 3), np.float32), explore=False)
    assert action.shape == (2, 1) and np.all(np.abs(action) <= 1.0)
    assert [row["agent_steps"] for row in t.history] == [64, 128, 160]  # every log_every agent-steps, and at the end


def test_seeded_training_repeats_exactly_whatever_else_draws_from_torch():
    a, b = _trainer(), _trainer()
    a.train(128)
    torch.rand(1000)  # someone else's draw between the runs: the learner's own generator is unaffected
    b.train(128)
    assert a.updates > 10 and torch.equal(_params(a), _params(b))
    c = _trainer(seed=1)
    c.train(128)
    assert not torch.equal(_params(a), _params(c))


def test_resume_makes_the_same_next_action_and_update(tmp_path):
    a = _trainer()
    a.train(128)
    ckpt = a.save(tmp_path / "mid.pt")
    obs = np.random.default_rng(0).normal(size=(2, 3)).astype(np.float32)
    b = _trainer(seed=0)
    b.load(ckpt)
    assert (b.agent_steps, b.env_steps, b.updates) == (a.agent_steps, a.env_steps, a.updates)
    np.testing.assert_array_equal(a.act(obs), b.act(obs))  # exploration noise included
    a.update()
    b.update()
    assert torch.equal(_params(a), _params(b))
    # and on from there: the next stretch of training matches too (fresh episodes on both sides)
    a2, b2 = _trainer(), _trainer()
    a2.load(ckpt), b2.load(ckpt)
    a2.train(32), b2.train(32)
    assert torch.equal(_params(a2), _params(b2))
    assert (
        a2.history[-1]["wall_s"] > td3.read_checkpoint(ckpt)["history"][-1]["wall_s"]
    )  # wall time counts on across resumes
    a.save_replay = False
    light = a.save(tmp_path / "light.pt")
    assert td3.read_checkpoint(light)["replay"] is None
    c = _trainer()
    c.load(light)
    assert len(c.agent.memory) == 0 and c.updates == a.updates


def test_the_replay_stores_the_last_frame_of_an_ended_episode_not_the_next_ones_first():
    from avist_ma.envs.adapters.rows import AvistRows
    from avist_ma.envs.config import EnvConfig

    env = AvistRows(EnvConfig(task="track", n_agents=2, episode_seconds=1.0), n_envs=1, seed=0)  # 10-step episodes
    t = td3.TD3Trainer(env, td3.settings_from({**TINY, "learning_starts": 10_000}), seed=0)
    seen = []
    step = env.step
    env.step = lambda action: seen.append(step(action)) or seen[-1]
    t.train(2 * 25)
    memory = t.agent.memory
    n = memory.memory_index
    nxt, obs = memory.tensors["next_observations"][:n], memory.tensors["observations"][:n]
    truncated = np.array([s.last & ~s.terminal for s in seen])  # [steps, rows]
    assert truncated.any() and not memory.tensors["terminated"][:n].any()  # time limits do not cut the bootstrap
    for i, s in enumerate(seen):
        np.testing.assert_array_equal(nxt[i].numpy(), s.final_obs.astype(np.float32))
        if i + 1 < n:  # a row's next stored observation is what it then saw: after an end, its new episode's first
            np.testing.assert_array_equal(obs[i + 1].numpy(), s.obs.astype(np.float32))
    ended = np.flatnonzero(truncated.any(axis=1))[0]
    assert not np.array_equal(seen[ended].final_obs, seen[ended].obs)
    env.close()


def test_config_errors_name_the_key():
    for over, key in (
        ({"batch_size": 0}, "agent.batch_size"),
        ({"discount": 1.5}, "agent.discount"),
        ({"hidden_dims": []}, "agent.hidden_dims"),
        ({"activation": "gelu6"}, "agent.activation"),
        ({"actor_lr": float("nan")}, "agent.actor_lr"),
        ({"updates_per_step": 1.5}, "agent.updates_per_step"),
        ({"exploration_std": -0.1}, "agent.exploration_std"),
        ({"gamma": 0.9}, "agent.gamma"),
    ):
        with pytest.raises(ValueError, match=key.replace(".", r"\.")):
            td3.settings_from(over)


def test_checkpoint_loads_as_a_policy_and_exports(tmp_path):
    from avist_ma.agents.learners import checkpoint_info, load_checkpoint_policy
    from avist_ma.envs.config import EnvConfig
    from avist_ma.envs.core import BatchedEnv

    cfg = EnvConfig(task="track", n_agents=2)
    path = td3.train(cfg, {**TINY, "n_envs": 2}, tmp_path / "run", seed=0, agent_steps=96, progress=False)
    info = checkpoint_info(path)
    assert info["algo"] == "td3" and info["history"][-1]["agent_steps"] == 96
    assert any(p.name.startswith("events.out.tfevents") for p in (tmp_path / "run").iterdir())  # TensorBoard
    policy = load_checkpoint_policy(path)
    env = BatchedEnv(cfg, n_envs=3, seed=1)
    obs = env.reset()
    action = policy.act(env, obs)
    assert action.shape == (3, 2, 8) and np.all(np.abs(action) <= 1.0)
    jit = torch.jit.load(str(td3.export_policy(path, tmp_path / "export")))
    torch.testing.assert_close(
        jit(torch.as_tensor(obs.reshape(6, -1), dtype=torch.float32)).double(), torch.as_tensor(action.reshape(6, 8))
    )
    env.close()
    with pytest.raises(ValueError, match="not an avist_ma TD3 checkpoint"):
        td3.read_checkpoint(_ppo_like(tmp_path))


def _ppo_like(tmp_path):
    torch.save({"actor_state_dict": {}}, tmp_path / "other.pt")
    return tmp_path / "other.pt"


def test_a_signal_stops_training_after_a_step_with_a_checkpoint_that_resumes_exactly(tmp_path):
    import os
    import signal

    a = _trainer(run_dir=tmp_path)
    handler = signal.getsignal(signal.SIGTERM)
    with pytest.raises(
        KeyboardInterrupt, match="SIGTERM at 128 agent-steps"
    ):  # without the handler: mid-step, no checkpoint
        a.train(100_000, on_log=lambda row: row["agent_steps"] >= 128 and os.kill(os.getpid(), signal.SIGTERM))
    assert signal.getsignal(signal.SIGTERM) is handler  # the caller's handler is back
    assert td3.read_checkpoint(tmp_path / "checkpoint.pt")["agent_steps"] == a.agent_steps == 128
    b = _trainer(run_dir=tmp_path / "b")
    b.load(tmp_path / "checkpoint.pt")
    assert b.updates == a.updates and torch.equal(_params(a), _params(b))
    a.update()
    b.update()
    assert torch.equal(_params(a), _params(b))  # the next update is the one the stopped run would have made
