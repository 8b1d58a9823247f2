"""Actor-critic learned in imagination: lambda-returns, percentile return normalization, a slow critic.

Shapes: imagined trajectories are [B, H + 1, ...] (index 0 = the replayed start state);
replayed sequences are [B, T, ...]. Losses are returned per step; the agent averages them.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from avist_ma.agents.dreamer.config import DreamerConfig
from avist_ma.agents.dreamer.networks import MLP, BoundedNormal, TwoHot


def lambda_return(
    last: torch.Tensor, term: torch.Tensor, rew: torch.Tensor, boot: torch.Tensor, disc: float, lam: float
) -> torch.Tensor:
    """TD(lambda) returns [B, T - 1] of sequences [B, T].

    ``rew[:, t]`` is the reward received on arriving at step t; ``term`` ends the value (no
    bootstrap), ``last`` cuts the recursion (bootstrap from ``boot`` there); the last step
    bootstraps from ``boot[:, -1]``.
    """
    live = (1.0 - term[:, 1:]) * disc
    cont = (1.0 - last[:, 1:]) * lam
    interm = rew[:, 1:] + (1.0 - cont) * live * boot[:, 1:]
    out = [boot[:, -1]]
    for t in reversed(range(live.shape[1])):
        out.append(interm[:, t] + live[:, t] * cont[:, t] * out[-1])
    return torch.stack(list(reversed(out))[:-1], 1)


class PercentileNormalizer(nn.Module):
    """Return scale: debiased EMAs of the ``low`` and ``high`` percentiles; scale = max(limit, high - low)."""

    def __init__(self, rate: float = 0.01, limit: float = 1.0, low: float = 5.0, high: float = 95.0) -> None:
        super().__init__()
        self.rate, self.limit, self.q = rate, limit, (low / 100.0, high / 100.0)
        self.register_buffer("low", torch.zeros(()))
        self.register_buffer("high", torch.zeros(()))
        self.register_buffer("corr", torch.zeros(()))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        flat = x.detach().flatten().float()
        lo, hi = torch.quantile(flat, self.q[0]), torch.quantile(flat, self.q[1])
        m = self.rate
        self.low.mul_(1 - m).add_(m * lo)
        self.high.mul_(1 - m).add_(m * hi)
        self.corr.mul_(1 - m).add_(m)

    def stats(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(offset, scale); before any update (1 - rate)^0 debiasing is undefined, so (0, limit)."""
        if float(self.corr) == 0.0:
            return torch.zeros((), device=self.low.device), torch.tensor(self.limit, device=self.low.device)
        lo, hi = self.low / self.corr, self.high / self.corr
        return lo, torch.clamp(hi - lo, min=self.limit)


class Actor(nn.Module):
    def __init__(self, cfg: DreamerConfig, act_size: int) -> None:
        super().__init__()
        self.cfg = cfg
        self.net = MLP(cfg.feat_size, 2 * act_size, cfg.ac_layers, cfg.units, outscale=cfg.actor_outscale)

    def forward(self, feat: torch.Tensor) -> BoundedNormal:
        return BoundedNormal(self.net(feat), self.cfg.minstd, self.cfg.maxstd)


class Critic(nn.Module):
    """Value as 255-bin two-hot logits (zero-initialized output), with a slow EMA copy."""

    def __init__(self, cfg: DreamerConfig) -> None:
        super().__init__()
        self.net = MLP(cfg.feat_size, cfg.bins, cfg.ac_layers, cfg.units, outscale=0.0)
        self.slow = copy.deepcopy(self.net)
        for p in self.slow.parameters():
            p.requires_grad_(False)
        self.twohot = TwoHot(cfg.bins)
        self.rate = cfg.slow_rate

    @torch.no_grad()
    def update_slow(self) -> None:
        for slow, fast in zip(self.slow.parameters(), self.net.parameters()):
            slow.mul_(1 - self.rate).add_(self.rate * fast)

    def loss(self, feat: torch.Tensor, target: torch.Tensor, slowreg: float) -> torch.Tensor:
        """Two-hot loss toward ``target`` plus ``slowreg`` times the loss toward the slow critic's prediction."""
        logits = self.net(feat)
        with torch.no_grad():
            slow = self.twohot.pred(self.slow(feat))
        logp = torch.log_softmax(logits, -1)
        return self.twohot.loss(logits, target, logp) + slowreg * self.twohot.loss(logits, slow, logp)


def imagination_losses(
    cfg: DreamerConfig,
    actor: Actor,
    critic: Critic,
    retnorm: PercentileNormalizer,
    feat: torch.Tensor,
    action: torch.Tensor,
    reward: torch.Tensor,
    cont: torch.Tensor,
    value: torch.Tensor | None = None,
) -> tuple[dict, torch.Tensor, dict]:
    """Policy (normalized advantages and an entropy bonus) and value losses [B, H].

    ``feat`` [B, H + 1, F] imagined features, ``action`` [B, H + 1, A] the actions sampled there,
    ``reward`` and ``cont`` [B, H + 1] predicted by the world model (cont already discounted).
    REINFORCE (``value`` None): the policy loss is -log pi(a) x the advantage. Backprop
    (``value`` [B, H + 1], the critic's values along ``feat``, given with ``feat`` and ``reward``
    differentiable in the actor's parameters): the policy loss is minus the normalized advantage
    itself, whose gradient is the lambda-return's, through the world model.
    Returns (losses, the lambda-returns [B, H], metrics).
    """
    backprop = cfg.actor_grad == "backprop"
    if backprop != (value is not None):
        raise ValueError(
            f"actor_grad={cfg.actor_grad}: the critic's values along the trajectory are given with backprop only"
        )
    feat, cont = feat.detach(), cont.detach()
    weight = torch.cumprod(cont, 1)
    if backprop:
        ret_grad = lambda_return(torch.zeros_like(cont), 1.0 - cont, reward, value, 1.0, cfg.lam)
        ret, value = ret_grad.detach(), value.detach()
    else:
        with torch.no_grad():
            value = critic.twohot.pred(critic.net(feat))
            ret = lambda_return(torch.zeros_like(cont), 1.0 - cont, reward, value, 1.0, cfg.lam)
    retnorm.update(ret)
    _, scale = retnorm.stats()
    adv = (ret - value[:, :-1]) / scale
    policy = actor(feat[:, :-1])
    entropy = policy.entropy()
    if backprop:
        objective = (ret_grad - value[:, :-1]) / scale
    else:
        objective = policy.log_prob(action[:, :-1].detach()) * adv
    w = weight[:, :-1]
    losses = {
        "policy": w * -(objective + cfg.actent * entropy),
        "value": w * critic.loss(feat[:, :-1], ret, cfg.slowreg),
    }
    metrics = {
        "return_scale": float(scale),
        "imag_return": float(ret.mean()),
        "actor_entropy": float(entropy.detach().mean()),
        "actor_std": float(policy.std.detach().mean()),
        "imag_reward": float(reward.detach().mean()),
    }
    return losses, ret, metrics


def replay_value_loss(
    cfg: DreamerConfig, critic: Critic, feat: torch.Tensor, batch: dict, boot: torch.Tensor
) -> torch.Tensor:
    """The critic on replayed states [B, T - 1]: lambda-returns of the real rewards, bootstrapped from the imagined
    returns."""
    last, term = batch["is_last"].float(), batch["is_terminal"].float()
    with torch.no_grad():
        ret = lambda_return(last, term, batch["reward"], boot, cfg.gamma, cfg.lam)
    return (1.0 - last[:, :-1]) * critic.loss(feat[:, :-1], ret, cfg.slowreg)
