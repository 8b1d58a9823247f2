"""DreamerV3: its math against independent values, learning on a fixed batch, exact seeding and resume."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from avist_ma.agents.dreamer import DreamerAgent, DreamerConfig, Replay
from avist_ma.agents.dreamer.behavior import PercentileNormalizer, lambda_return
from avist_ma.agents.dreamer.networks import TwoHot, categorical_kl, symexp, symlog, unimix_logits
from avist_ma.agents.dreamer.optim import LaProp
from avist_ma.agents.dreamer.trainer import DreamerPolicy, DreamerTrainer, read_checkpoint, split_agent_config
from avist_ma.envs.adapters.rows import GymRows, RepeatedRows, RowStep

pytestmark = pytest.mark.usefixtures("one_torch_thread")


TINY = dict(deter=32, hidden=16, classes=4, units=16, stoch=4, blocks=4, batch_size=4, batch_length=8, bins=31)


@given(st.floats(-1e6, 1e6, allow_nan=False))
def test_symlog_inverts_symexp(x):
    t = torch.tensor([x], dtype=torch.float64)
    assert torch.allclose(symlog(symexp(symlog(t))), symlog(t), rtol=1e-12, atol=1e-12)
    assert torch.allclose(symexp(symlog(t)), t, rtol=1e-9, atol=1e-9)


def test_symlog_values():
    assert float(symlog(torch.tensor(math.e - 1))) == pytest.approx(1.0)
    assert float(symlog(torch.tensor(-(math.e**2 - 1)))) == pytest.approx(-2.0)


def test_twohot_bins_are_symmetric_symexp_spaced():
    bins = TwoHot(255).bins.double()
    assert len(bins) == 255 and bins[127] == 0.0
    np.testing.assert_allclose(bins.numpy(), -bins.flip(0).numpy())
    np.testing.assert_allclose(symlog(bins[:128]).numpy(), np.linspace(-20, 0, 128), rtol=1e-5, atol=1e-5)


@settings(max_examples=200, deadline=None)
@given(st.floats(-1e5, 1e5, allow_nan=False))
def test_twohot_encode_decode_roundtrip(x):
    th = TwoHot(255)
    enc = th.encode(torch.tensor([x], dtype=torch.float32))
    assert float(enc.sum()) == pytest.approx(1.0, abs=1e-6)
    assert (enc > 0).sum() <= 2
    assert float(th.decode(enc)[0]) == pytest.approx(x, rel=1e-5, abs=1e-5)


def test_twohot_on_a_bin_edge_is_one_hot():
    th = TwoHot(255)
    for i in (0, 3, 100, 127, 200, 254):
        enc = th.encode(th.bins[i : i + 1])
        assert enc[0, i] == 1.0 and enc.sum() == 1.0


def test_twohot_loss_is_the_cross_entropy_to_the_dense_target():
    th = TwoHot(31)
    g = torch.Generator().manual_seed(0)
    logits = torch.randn(6, 5, 31, generator=g, requires_grad=True)
    target = torch.cat(
        [torch.randn(6, 4, generator=g) * 50, th.bins[[0, 15, 30, 7, 22, 30]][:, None] * 1.5], 1
    )  # on bins, beyond the ends
    dense = -(th.encode(target) * torch.log_softmax(logits, -1)).sum(-1)
    loss = th.loss(logits, target)
    assert torch.allclose(loss, dense, rtol=1e-6, atol=1e-6)
    (g1,) = torch.autograd.grad(loss.sum(), logits)
    (g2,) = torch.autograd.grad(dense.sum(), logits)
    assert torch.allclose(g1, g2, atol=1e-6)
    assert torch.isnan(th.loss(logits[:1, 0], torch.tensor([float("nan")]))).all()  # a NaN target is not hidden


def test_twohot_uniform_logits_predict_exactly_zero():
    th = TwoHot(255)
    assert float(th.pred(torch.zeros(7, 255)).abs().max()) == 0.0


def test_free_bits_hold_the_kl_loss_at_the_floor():
    from avist_ma.agents.dreamer.world_model import RSSM

    cfg = DreamerConfig(**TINY, free_nats=1.0)
    rssm = RSSM(cfg, token_size=8, act_size=2)
    deter = torch.randn(5, cfg.deter)
    prior = rssm.prior_logits(deter).detach()
    post = (prior + 0.01 * torch.randn_like(prior)).log_softmax(-1).requires_grad_(True)
    true_kl = categorical_kl(post, prior)
    assert float(true_kl.detach().max()) < 1.0  # below the floor
    losses = rssm.kl_losses(deter, post)
    assert torch.all(losses["dyn"] == 1.0) and torch.all(losses["rep"] == 1.0)
    (losses["dyn"].sum() + losses["rep"].sum()).backward()
    assert float(post.grad.abs().max()) == 0.0  # constant: no gradient below the floor
    # above the floor the loss is the KL itself
    far = torch.zeros_like(prior)
    far[..., 0] = 10.0
    far = unimix_logits(far, 0.01)
    kl = categorical_kl(far, prior)
    assert float(kl.min()) > 1.0
    torch.testing.assert_close(rssm.kl_losses(deter, far)["rep"], kl)


def test_categorical_kl_matches_a_hand_computation():
    p = torch.tensor([[[0.5, 0.5]]]).log()
    q = torch.tensor([[[0.9, 0.1]]]).log()
    expected = 0.5 * math.log(0.5 / 0.9) + 0.5 * math.log(0.5 / 0.1)
    assert float(categorical_kl(p, q)) == pytest.approx(expected)


def test_percentile_scale_after_warmup():
    rng = np.random.default_rng(0)
    returns = torch.tensor(rng.normal(0.0, 20.0, size=(64, 15)), dtype=torch.float32)
    norm = PercentileNormalizer(rate=0.01, limit=1.0)
    for _ in range(300):
        norm.update(returns)
    offset, scale = norm.stats()
    lo, hi = np.percentile(returns.numpy(), [5, 95])
    assert float(scale) == pytest.approx(max(1.0, hi - lo), rel=1e-4)
    assert float(offset) == pytest.approx(lo, rel=1e-4)
    small = PercentileNormalizer()
    small.update(torch.linspace(0.0, 0.5, 100))
    assert float(small.stats()[1]) == 1.0  # a narrow return range never scales advantages up


def test_lambda_return_matches_hand_recursion():
    rew = torch.tensor([[0.0, 1.0, 2.0, 3.0]])
    boot = torch.tensor([[10.0, 20.0, 30.0, 40.0]])
    zeros = torch.zeros_like(rew)
    g, lam = 0.9, 0.5
    r3 = 40.0
    r2 = 3.0 + g * ((1 - lam) * 40.0 + lam * r3)
    r1 = 2.0 + g * ((1 - lam) * 30.0 + lam * r2)
    r0 = 1.0 + g * ((1 - lam) * 20.0 + lam * r1)
    np.testing.assert_allclose(lambda_return(zeros, zeros, rew, boot, g, lam).numpy()[0], [r0, r1, r2], rtol=1e-6)
    term = torch.tensor([[0.0, 0.0, 1.0, 0.0]])  # step 2 is terminal: no value beyond it
    out = lambda_return(zeros, term, rew, boot, g, lam).numpy()[0]
    assert out[1] == pytest.approx(2.0)
    assert out[0] == pytest.approx(1.0 + g * ((1 - lam) * 20.0 + lam * 2.0))
    lam1 = lambda_return(zeros, zeros, rew, boot, 1.0, 1.0).numpy()[
        0
    ]  # lambda = gamma = 1: plain reward sums + last value
    np.testing.assert_allclose(lam1, [1 + 2 + 3 + 40, 2 + 3 + 40, 3 + 40])


def test_laprop_step_matches_hand_computation():
    p = torch.nn.Parameter(torch.tensor([3.0, -4.0]))  # |p| = 5
    opt = LaProp([p], lr=0.1, agc=0.3, eps=0.0, beta1=0.9, beta2=0.999, warmup=10)
    p.grad = torch.tensor([30.0, 40.0])  # |g| = 50 > 0.3 * 5: clipped to norm 1.5
    opt.step()
    g = np.array([30.0, 40.0]) * 1.5 / 50.0
    nu = 0.001 * g**2 / (1 - 0.999)
    u = g / np.sqrt(nu)  # = sign(g)
    step = 0.1 * (1 / 10) * (0.1 * u) / (1 - 0.9)
    np.testing.assert_allclose(p.detach().numpy(), np.array([3.0, -4.0]) - step, rtol=1e-6)


def test_replay_windows_and_ring():
    rep = Replay(streams=2, obs_size=1, act_size=1, capacity=20)  # 10 entries per stream
    rng = np.random.default_rng(0)
    for t in range(14):
        rows = np.array([0, 1]) if t < 4 else np.array([0])
        rep.add(
            rows,
            obs=np.full((len(rows), 1), t),
            action=np.zeros((len(rows), 1)),
            reward=np.full(len(rows), t),
            is_first=np.full(len(rows), t == 0),
            is_last=np.zeros(len(rows), bool),
            is_terminal=np.zeros(len(rows), bool),
        )
    assert rep.windows(3).tolist() == [8, 2]  # stream 0 kept its last 10 entries (4..13), stream 1 has 4
    batch = rep.sample(500, 3, rng)
    seq = batch["obs"][..., 0]
    assert np.all(np.diff(seq, axis=1) == 1)  # consecutive entries of one stream
    assert seq.min() >= 0 and seq.max() <= 13
    assert set(seq[:, 0].tolist()) == set(range(4, 12)) | {0, 1}
    assert batch["is_first"][:, 0].all()
    with pytest.raises(ValueError, match="no sequence"):
        Replay(1, 1, 1, 10).sample(1, 3, rng)
    copy = Replay(streams=2, obs_size=1, act_size=1, capacity=20)
    copy.load_state_dict(rep.state_dict())
    a, b = rep.sample(50, 3, np.random.default_rng(1)), copy.sample(50, 3, np.random.default_rng(1))
    assert all(np.array_equal(a[k], b[k]) for k in a)
    partial = Replay(streams=3, obs_size=2, act_size=1, capacity=3000)
    partial.add(
        np.arange(3),
        obs=np.ones((3, 2)),
        action=np.zeros((3, 1)),
        reward=np.zeros(3),
        is_first=np.ones(3, bool),
        is_last=np.zeros(3, bool),
        is_terminal=np.zeros(3, bool),
    )
    assert partial.state_dict()["obs"].shape == (3, 1, 2)  # only what it holds is saved
    with pytest.raises(ValueError, match="does not fit"):
        Replay(streams=2, obs_size=2, act_size=1, capacity=3000).load_state_dict(partial.state_dict())


def _structured_batch(b=4, t=8, obs=3, act=2, seed=0):
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, (b, 1))
    time = np.arange(t)[None] * 0.4 + phase
    o = np.stack([np.sin(time), np.cos(time), np.sin(2 * time)], -1).astype(np.float32)
    return {
        "obs": o,
        "action": rng.uniform(-1, 1, (b, t, act)).astype(np.float32),
        "reward": o[..., 0].copy(),
        "is_first": np.eye(1, t, dtype=bool).repeat(b, 0),
        "is_last": np.zeros((b, t), bool),
        "is_terminal": np.zeros((b, t), bool),
    }


@pytest.mark.slow  # 14 s: the default run keeps the dreamer smoke tests
def test_world_model_learns_a_fixed_batch():
    cfg = DreamerConfig(**TINY)
    agent = DreamerAgent(cfg, obs_size=3, act_size=2, seed=0)
    batch = {k: torch.as_tensor(v) for k, v in _structured_batch().items()}
    opt = LaProp(agent.wm.parameters(), lr=1.0e-3, warmup=0)

    def wm_loss():
        losses, _, _ = agent.wm.loss(batch, agent.generator)
        return sum(cfg.loss_scales[k] * v.mean() for k, v in losses.items())

    before = float(wm_loss().detach())
    for _ in range(300):
        opt.zero_grad()
        wm_loss().backward()
        opt.step()
    after = float(wm_loss().detach())
    assert after <= 0.5 * before, (before, after)


def test_imagination_shapes():
    cfg = DreamerConfig(**TINY, imag_horizon=5)
    agent = DreamerAgent(cfg, obs_size=3, act_size=2)
    start = agent.wm.rssm.initial(6)
    feat, action = agent.imagine(start, cfg.imag_horizon)
    assert feat.shape == (6, 6, cfg.feat_size) and action.shape == (6, 6, 2)
    losses, metrics = agent.losses({k: torch.as_tensor(v) for k, v in _structured_batch().items()})
    assert set(losses) == set(cfg.loss_scales)
    assert all(v.ndim == 0 and torch.isfinite(v) for v in losses.values())


def test_both_actor_gradients_imagine_the_same_trajectory():
    """backprop keeps the graph but draws the same random numbers: the same start gives the same rollout
    (up to the rounding of the straight-through latents, one-hot + p - p)."""
    runs = []
    for grad in ("reinforce", "backprop"):
        agent = DreamerAgent(DreamerConfig(**TINY, actor_grad=grad), obs_size=3, act_size=2, seed=3)
        start = {k: v.normal_(generator=torch.Generator().manual_seed(1)) for k, v in agent.wm.rssm.initial(5).items()}
        runs.append(agent.imagine(start, 4, grad=grad == "backprop"))
    (f0, a0), (f1, a1) = runs
    assert not f0.requires_grad and f1.requires_grad and a1.requires_grad
    assert torch.allclose(f0, f1.detach(), atol=1e-6) and torch.allclose(a0, a1.detach(), atol=1e-6)


@pytest.mark.parametrize("grad", ["reinforce", "backprop"])
def test_policy_loss_trains_the_actor_alone(grad):
    """Backprop differentiates the return through the world model and critic: into the actor's weights, not theirs."""
    agent = DreamerAgent(DreamerConfig(**TINY, actor_grad=grad), obs_size=3, act_size=2, seed=0)
    with torch.no_grad():  # a non-zero reward head and critic, so the imagined return depends on the actions
        for head in (agent.wm.reward_head.out, agent.critic.net.out):
            head.weight.normal_(generator=torch.Generator().manual_seed(2))
    losses, _ = agent.losses({k: torch.as_tensor(v) for k, v in _structured_batch().items()})
    mine, others = list(agent.actor.parameters()), [*agent.wm.parameters(), *agent.critic.net.parameters()]
    grads = torch.autograd.grad(losses["policy"], mine + others, allow_unused=True)
    actor, rest = grads[: len(mine)], grads[len(mine) :]
    assert all(g is None for g in rest)
    assert sum(float(g.abs().sum()) for g in actor if g is not None) > 0
    assert all(p.requires_grad for p in others)  # unfrozen again after the imagination


def test_ac_lr_steps_the_actor_and_critic_at_their_own_rate():
    """LaProp's first step (no warm-up) moves every parameter with a gradient by exactly its group's rate:
    g / sqrt(g^2) = sign(g), whatever the clipping. So the world model moves by lr, actor and critic by ac_lr
    (to float32 rounding: parameters are at most ~1.5, so within 0.5 % of these rates)."""
    agent = DreamerAgent(DreamerConfig(**TINY, lr=1e-2, ac_lr=1e-4, warmup=0), obs_size=3, act_size=2, seed=0)
    groups = {"wm": list(agent.wm.parameters()), "ac": [*agent.actor.parameters(), *agent.critic.net.parameters()]}
    before = {k: [p.detach().clone() for p in ps] for k, ps in groups.items()}
    agent.update(_structured_batch())
    for key, rate in (("wm", 1e-2), ("ac", 1e-4)):
        steps = torch.cat([(p.detach() - b).abs().flatten() for p, b in zip(groups[key], before[key])])
        moved = steps[steps > 0]
        assert len(moved) > 0.5 * len(steps)
        assert torch.allclose(moved, torch.full_like(moved, rate), rtol=5e-3, atol=0.0), (
            key,
            float(moved.min()),
            float(moved.max()),
        )


def test_acting_resets_rows_on_is_first():
    agent = DreamerAgent(DreamerConfig(**TINY), obs_size=3, act_size=2)
    obs = torch.randn(3, 3)
    state = agent.initial_state(3)
    _, state = agent.act(obs, state, torch.ones(3, dtype=torch.bool), explore=False)
    _, state = agent.act(obs, state, torch.zeros(3, dtype=torch.bool), explore=False)
    fresh = agent.initial_state(3)
    _, again = agent.act(obs, state, torch.tensor([True, False, False]), explore=False)
    _, ref = agent.act(obs, fresh, torch.ones(3, dtype=torch.bool), explore=False)
    torch.testing.assert_close(again["deter"][0], ref["deter"][0], rtol=0, atol=0)  # row 0 restarted
    assert not torch.equal(again["deter"][1], ref["deter"][1])  # row 1 kept its memory


def _trainer(seed=0, run_dir=None, **over):
    cfg = DreamerConfig(**{**TINY, "train_ratio": 8.0, "warmup": 10, **over})
    return DreamerTrainer(GymRows("Pendulum-v1", n_envs=2, seed=seed), cfg, seed=seed, run_dir=run_dir)


def _params(trainer):
    return torch.cat([p.detach().flatten() for p in trainer.agent.parameters()])


@pytest.mark.slow  # two seeded trainings (about 4 s); CI runs it with -m slow
def test_seeded_training_repeats_exactly():
    a, b = _trainer(), _trainer()
    a.train(64)
    b.train(64)
    assert a.agent.updates > 5
    assert torch.equal(_params(a), _params(b))
    c = _trainer(seed=1)
    c.train(64)
    assert not torch.equal(_params(a), _params(c))


def test_resume_makes_the_same_next_update(tmp_path):
    a = _trainer(run_dir=tmp_path / "a")
    a.train(64)
    ckpt = a.save(tmp_path / "mid.pt")
    a.update()
    b = _trainer(run_dir=tmp_path / "b")
    b.load(ckpt)
    assert b.agent.updates == a.agent.updates - 1 and b.agent_steps == a.agent_steps
    b.update()
    assert torch.equal(_params(a), _params(b))
    b.train(16)
    assert (
        b.history[-1]["wall_s"] > read_checkpoint(ckpt)["history"][-1]["wall_s"]
    )  # wall time counts on across resumes
    # a checkpoint without the replay still loads (documented as not exact)
    a.save_replay = False
    light = a.save(tmp_path / "light.pt")
    assert read_checkpoint(light)["replay"] is None
    c = _trainer()
    c.load(light)
    assert len(c.replay) == 0 and c.agent.updates == a.agent.updates


def test_interrupted_checkpoint_write_keeps_the_old_one(tmp_path, monkeypatch):
    a = _trainer(run_dir=tmp_path)
    a.train(32)
    path = a.save(tmp_path / "checkpoint.pt")
    good = path.read_bytes()

    def broken(obj, fh, *args, **kwargs):
        fh.write(b"partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(torch, "save", broken)
    with pytest.raises(KeyboardInterrupt):
        a.save(path)
    assert path.read_bytes() == good
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        read_checkpoint(tmp_path / "junk.pt")
    monkeypatch.undo()
    torch.save({"actor_state_dict": {}}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not an avist_ma Dreamer checkpoint"):
        read_checkpoint(tmp_path / "other.pt")


def test_config_errors_name_the_key():
    for kwargs, key in (
        (dict(size="3m"), "agent.size"),
        (dict(deter=30, blocks=8), "agent.deter"),
        (dict(lam=2.0), "agent.lam"),
        (dict(batch_length=1), "agent.batch_length"),
        (dict(actor_grad="pathwise"), "agent.actor_grad"),
        (dict(ac_lr=0.0), "agent.ac_lr"),
        (dict(action_repeat=0), "agent.action_repeat"),
        (dict(loss_scales={"recon": 1.0}), "agent.loss_scales"),
    ):
        with pytest.raises(ValueError, match=key.replace(".", r"\.")):
            DreamerConfig(**kwargs)
    with pytest.raises(ValueError, match=r"agent\.horizonn"):
        DreamerConfig.from_dict({"horizonn": 3})
    with pytest.raises(ValueError, match=r"agent\.lr must be a number, got 'fast'"):
        DreamerConfig(lr="fast")
    assert DreamerConfig(lr="1e-3", ac_lr="2e-4").lr == 1e-3  # YAML 1.1 reads 1e-3 as a string
    assert DreamerConfig(size="12m").deter == 2048 and DreamerConfig().classes == 4


class CountingRows:
    """Rows with fixed episode lengths; the reward of step t (from 0) of episode e is 10 e + t + 1, the obs (e, t)."""

    def __init__(self, lengths) -> None:
        self.lengths = np.asarray(lengths)
        self.rows, self.obs_size, self.act_size, self.reward_scale = len(lengths), 2, 1, 1.0
        self.episode, self.t = np.zeros(self.rows, int), np.zeros(self.rows, int)
        self.actions = []

    def reset(self) -> np.ndarray:
        return np.stack([self.episode, self.t], 1).astype(np.float32)

    def step(self, actions) -> RowStep:
        self.actions.append(np.array(actions, copy=True))
        reward = (10 * self.episode + self.t + 1).astype(np.float32)
        self.t += 1
        last = self.t == self.lengths
        final = self.reset()
        self.episode[last] += 1
        self.t[last] = 0
        return RowStep(self.reset(), final, reward, last, np.zeros(self.rows, bool), {"t": float(self.t.mean())})

    def close(self) -> None:
        pass


def test_action_repeat_holds_the_action_sums_the_rewards_and_ends_episodes_within_a_step():
    env = CountingRows([5, 7])
    rows = RepeatedRows(env, 3)
    first = rows.step(np.array([[0.5], [-0.5]]))  # control steps 1-3 of both
    assert (
        first.reward.tolist() == [1 + 2 + 3, 1 + 2 + 3]
        and not first.last.any()
        and first.obs.tolist() == [[0, 3], [0, 3]]
    )
    assert len(env.actions) == 3 and all(np.array_equal(a, [[0.5], [-0.5]]) for a in env.actions)
    second = rows.step(np.zeros((2, 1)))  # row 0 ends after its 5th step and flies one step of its next episode
    assert second.last.tolist() == [True, False] and second.reward.tolist() == [4 + 5, 4 + 5 + 6]
    assert second.final_obs.tolist() == [[0, 5], [0, 6]] and second.obs.tolist() == [[1, 1], [0, 6]]
    assert second.start_reward.tolist() == [10 + 1, 0] and not second.terminal.any()
    with pytest.raises(ValueError, match="action repeat"):
        RepeatedRows(env, 0)


def test_trainer_with_action_repeat_counts_control_steps_and_whole_episode_returns():
    env = CountingRows([5, 7])
    trainer = DreamerTrainer(env, DreamerConfig(**TINY, train_ratio=1.0, action_repeat=3, train_start=48), seed=0)
    trainer.train(2 * 3 * 40)  # 40 policy steps of 2 rows x 3 control steps
    assert trainer.agent_steps == 240 and len(env.actions) == 120
    # every episode that ended (row 0: every 5 control steps, row 1: every 7) returns the sum of its own rewards
    row0 = [sum(10 * e + t + 1 for t in range(5)) for e in range(120 // 5)]
    row1 = [sum(10 * e + t + 1 for t in range(7)) for e in range(120 // 7)]
    # (the trainer keeps the latest ten; returns grow with the time an episode ends, so they are the largest ten)
    assert sorted(trainer._returns) == sorted(row0 + row1)[-len(trainer._returns) :] and len(trainer._returns) >= 10
    # updates per agent-step as without repeat: policy steps 8-40 (agent-steps 48-240) owe 6 agent-steps x ratio / (4 x
    # 8) each
    assert trainer.agent.updates == (40 - 8 + 1) * 6 // 32


def test_policy_with_action_repeat_decides_every_kth_call():
    agent = DreamerAgent(DreamerConfig(**TINY, action_repeat=4), 5, 3, seed=0)
    calls = []
    act = agent.act
    agent.act = lambda *a, **k: (calls.append(1), act(*a, **k))[1]
    policy = DreamerPolicy(agent, None, 0)
    obs = np.random.default_rng(0).normal(size=(2, 2, 5))
    actions = [policy.act(None, obs * (1 + i)) for i in range(9)]
    assert len(calls) == 3  # calls 0, 4 and 8
    assert all(np.array_equal(actions[i], actions[0]) for i in range(4)) and not np.array_equal(actions[4], actions[0])
    policy.reset()
    policy.act(None, obs)
    assert len(calls) == 4


# ----------------------------------------------------------------------------- on the avist_ma tasks
def test_avist_rows_end_the_stream_of_a_collided_agent_with_its_last_frame():
    from avist_ma.envs.adapters.rows import AvistRows
    from avist_ma.envs.config import EnvConfig

    rows = AvistRows(EnvConfig(task="inspect", target="venus_express", n_agents=2), n_envs=2, seed=0)
    core = rows.core
    centre = core.target.parts["bus"].centroid
    core.world.set_agent_state(1, 0, centre, [1.0, 0, 0, 0])  # env 1, agent 0 -> row 2: inside the bus
    goal = core.goal_position[1, 0].copy()
    out = rows.step(np.full((4, 8), -1.0))
    assert out.last.tolist() == [False, False, True, False] and out.terminal.tolist() == [False, False, True, False]
    np.testing.assert_array_equal(out.final_obs[[0, 1, 3]], out.obs[[0, 1, 3]])
    # the last frame is from inside the bus (identity attitude: body offset = world offset), the next from the respawn
    np.testing.assert_allclose(out.final_obs[2, 14:17], goal - centre, atol=0.05)
    assert np.linalg.norm(out.obs[2, 14:17] - (goal - centre)) > 0.5
    rows.close()


def test_trainer_streams_mark_episode_ends(tmp_path):
    from avist_ma.envs.adapters.rows import AvistRows
    from avist_ma.envs.config import EnvConfig

    env = AvistRows(EnvConfig(task="track", n_agents=2, episode_seconds=1.0), n_envs=1, seed=0)  # 10-step episodes
    trainer = DreamerTrainer(env, DreamerConfig(**TINY, train_ratio=2.0), seed=0)
    first_limit = int(env.core.episode_limit[0])  # staggered: the first episode may be shorter
    trainer.train(2 * 25)
    env.close()
    n = trainer.replay.count
    assert n.tolist() == [n[0], n[0]] and trainer.agent.updates > 0
    last = trainer.replay.data["is_last"][0, : n[0]]
    first = trainer.replay.data["is_first"][0, : n[0]]
    ends = np.flatnonzero(last)
    assert ends[0] == first_limit and np.all(np.diff(ends) == 11)  # 10 steps + the last frame per later episode
    assert first[0] and np.all(first[ends + 1][ends + 1 < n[0]])
    assert not trainer.replay.data["is_terminal"][0, : n[0]].any()  # time limits are not terminal
    np.testing.assert_array_equal(trainer.replay.data["action"][0, ends], 0.0)


def test_dreamer_trains_and_acts_on_the_decision_level():
    from avist_ma.envs.adapters.rows import AvistRows
    from avist_ma.envs.config import EnvConfig

    cfg = EnvConfig(task="inspect", target="venus_express", goal="learned", n_agents=2, episode_seconds=4.0)
    env = AvistRows(cfg, n_envs=1, seed=0)
    assert (env.obs_size, env.act_size) == (env.core.observation_size, 3)  # goal moves, not thrusts
    trainer = DreamerTrainer(env, DreamerConfig(**TINY, train_ratio=4.0, warmup=4), seed=0)
    trainer.train(24)
    assert trainer.agent.updates > 0 and trainer.replay.data["action"].shape[-1] == 3
    covered = trainer.replay.data["obs"][0, : trainer.replay.count[0], env.core.observation_slices["coverage"]]
    assert covered.max() > 0  # the team's coverage reaches the rows it learns from
    env.close()


def test_curriculum_ramps_the_env_with_the_agent_steps():
    from avist_ma.envs.adapters.rows import AvistRows
    from avist_ma.envs.config import EnvConfig

    env = AvistRows(EnvConfig(task="track", n_agents=2), n_envs=1, seed=0)  # 2 rows
    seen = []
    env.set_curriculum = lambda scale, f=env.set_curriculum: (seen.append(scale), f(scale))
    trainer = DreamerTrainer(env, DreamerConfig(**TINY, train_ratio=0.5), seed=0, curriculum_steps=40)
    trainer.train(30)
    env.close()
    # one call per env step, before it, with the agent-steps done so far / 40
    np.testing.assert_allclose(seen, np.arange(0, 30, 2) / 40)
    assert env.core.curriculum == 28 / 40 and env.core.goals.walk.step_range[1][0, 0] < 0.1
    with pytest.raises(ValueError, match="curriculum_steps"):
        DreamerTrainer(GymRows("Pendulum-v1", n_envs=1, seed=0), DreamerConfig(**TINY), curriculum_steps=10)
    with pytest.raises(ValueError, match=r"agent\.curriculum_steps"):
        split_agent_config({"curriculum_steps": -1})


@pytest.mark.slow  # trains, resumes and evaluates through the CLI (about 4.5 s); CI runs it with -m slow
def test_cli_trains_dreamer_resumes_and_evaluates(tmp_path, cli):
    import json

    tiny = [
        "agent=dreamer",
        "task=track",
        "env.n_agents=2",
        "env.episode_seconds=3.0",
        "agent.n_envs=1",
        "agent.deter=32",
        "agent.hidden=16",
        "agent.units=16",
        "agent.classes=4",
        "agent.stoch=4",
        "agent.blocks=4",
        "agent.batch_size=2",
        "agent.batch_length=8",
        "agent.train_ratio=4.0",
        "agent.warmup=5",
        "eval_envs=1",
    ]
    run = cli("train", *tiny, "agent_steps=60", f"run_dir={tmp_path / 'run'}")
    assert run.returncode == 0, run.stderr
    ckpt = tmp_path / "run" / "checkpoint.pt"
    state = read_checkpoint(ckpt)
    assert state["agent_steps"] == 60 and state["agent"]["updates"] > 0
    m = json.loads((tmp_path / "run" / "report" / "metrics.json").read_text())
    assert m["task"] == "track" and len(m["morphologies"]) == 2
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(tmp_path / "run"))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {
        "loss/dyn",
        "loss/rep",
        "loss/rec",
        "loss/policy",
        "loss/value",
        "train/kl",
        "train/return_scale",
        "episode/return",
        "env/goal_distance",
    } <= tags, tags
    again = cli("train", *tiny, "agent_steps=20", f"resume={ckpt}", "eval=false", f"run_dir={tmp_path / 'more'}")
    assert again.returncode == 0, again.stderr
    resumed = read_checkpoint(tmp_path / "more" / "checkpoint.pt")
    assert resumed["agent_steps"] == 80 and resumed["agent"]["updates"] > state["agent"]["updates"]
    bad = cli("train", "agent=dreamer", "agent.train_ratoi=3")
    assert bad.returncode == 2 and "agent.train_ratoi" in bad.stderr
    wrong = cli("train", "agent=ppo", f"resume={ckpt}")
    assert wrong.returncode == 2 and "is a dreamer checkpoint" in wrong.stderr
    ev = cli("eval", f"checkpoint={ckpt}", "seconds=2", f"out={tmp_path / 'ev'}")
    assert ev.returncode == 0, ev.stderr
    assert json.loads((tmp_path / "ev" / "metrics.json").read_text())["steps"] == 20  # the checkpoint's task, 2 s of it


def test_presets_build_and_act():
    sizes = {}
    for size in ("1m", "12m"):
        agent = DreamerAgent(DreamerConfig(size=size), obs_size=23, act_size=8)
        sizes[size] = sum(p.numel() for p in agent.parameters() if p.requires_grad)
        action, state = agent.act(torch.randn(3, 23), agent.initial_state(3), torch.ones(3, dtype=torch.bool))
        assert action.shape == (3, 8) and float(action.abs().max()) <= 1.0
        assert state["deter"].shape == (3, agent.cfg.deter) and state["stoch"].shape == (3, 32, agent.cfg.classes)
    assert 0.4e6 < sizes["1m"] < 1.5e6 and 5e6 < sizes["12m"] < 15e6


def test_a_signal_stops_training_after_a_step_with_a_checkpoint_that_resumes_exactly(tmp_path):
    import os
    import signal

    a = _trainer(run_dir=tmp_path)
    handler = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt, match="resume from there"):  # without the handler: mid-step, no checkpoint
        a.train(100_000, log_every=2, on_log=lambda row: os.kill(os.getpid(), signal.SIGINT))
    assert signal.getsignal(signal.SIGINT) is handler  # the caller's handler is back
    assert 0 < read_checkpoint(tmp_path / "checkpoint.pt")["agent_steps"] == a.agent_steps < 100_000
    b = _trainer(run_dir=tmp_path / "b")
    b.load(tmp_path / "checkpoint.pt")
    assert b.agent.updates == a.agent.updates and torch.equal(_params(a), _params(b))
    a.update()
    b.update()
    assert torch.equal(_params(a), _params(b))  # the next update is the one the stopped run would have made
