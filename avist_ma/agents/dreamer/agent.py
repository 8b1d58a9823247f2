"""The DreamerV3 agent: one world model and one actor-critic shared by every row (agent x env).

``act`` steps every row in one forward pass, carrying each row's recurrent state (reset where
``is_first``); ``update`` makes one gradient step on a replayed batch [B, T]: world-model
losses, then imagination from the (detached) posterior states, actor and critic losses, and the
critic's loss on the replayed returns, all summed with the method's loss scales into one
optimizer step. All randomness (latent samples, action noise) comes from the agent's own
``torch.Generator``, so a seeded run repeats exactly and a checkpoint resumes exactly (on the device type it was
written on: a CPU generator's state does not fit a CUDA one, so there the stream is seeded again from the seed and the
update count).
"""

from __future__ import annotations

import contextlib

import torch
from torch import nn

from avist_ma.agents.dreamer.behavior import Actor, Critic, PercentileNormalizer, imagination_losses, replay_value_loss
from avist_ma.agents.dreamer.config import DreamerConfig
from avist_ma.agents.dreamer.optim import LaProp
from avist_ma.agents.dreamer.world_model import WorldModel


class DreamerAgent(nn.Module):
    def __init__(
        self,
        cfg: DreamerConfig,
        obs_size: int,
        act_size: int,
        seed: int = 0,
        device: str | torch.device = "cpu",
        image_shapes: dict | None = None,
    ) -> None:
        super().__init__()
        self.cfg, self.obs_size, self.act_size = cfg, int(obs_size), int(act_size)
        self.image_shapes = {name: tuple(shape) for name, shape in (image_shapes or {}).items()}
        """Each camera image group the world model encodes and decodes, (C, H, W) ({}: none)."""
        self.device, self.seed = torch.device(device), int(seed)
        torch.manual_seed(seed)  # initial weights, drawn on the CPU whatever the device: the same on every device
        self.wm = WorldModel(cfg, obs_size, act_size, self.image_shapes)
        self.actor = Actor(cfg, act_size)
        self.critic = Critic(cfg)
        self.retnorm = PercentileNormalizer(cfg.retnorm_rate, cfg.retnorm_limit, cfg.retnorm_low, cfg.retnorm_high)
        self.to(self.device)
        behavior = [*self.actor.parameters(), *self.critic.net.parameters()]
        if cfg.ac_lr is None:  # one group: the method
            params = [*self.wm.parameters(), *behavior]
        else:
            params = [{"params": list(self.wm.parameters())}, {"params": behavior, "lr": cfg.ac_lr}]
        self.opt = LaProp(
            params, lr=cfg.lr, agc=cfg.agc, eps=cfg.eps, beta1=cfg.beta1, beta2=cfg.beta2, warmup=cfg.warmup
        )
        self.generator = torch.Generator(device=self.device).manual_seed(seed)
        self.updates = 0

    # ------------------------------------------------------------------ acting
    def initial_state(self, rows: int) -> dict:
        return {**self.wm.rssm.initial(rows), "action": torch.zeros(rows, self.act_size, device=self.device)}

    @torch.no_grad()
    def act(
        self, obs: torch.Tensor, state: dict, is_first: torch.Tensor, explore: bool = True, images: dict | None = None
    ) -> tuple[torch.Tensor, dict]:
        """Actions [R, A] in [-1, 1] for observations [R, D] (and their camera images {group: [R, C, H, W]} in [0,
        1], where the model has image groups); ``is_first`` [R] bool resets a row's state."""
        token = self.wm.encode(obs, images)
        rssm, _ = self.wm.rssm.obs_step(
            {"deter": state["deter"], "stoch": state["stoch"]}, state["action"], token, is_first, self.generator
        )
        dist = self.actor(self.wm.rssm.feat(rssm))
        action = (dist.sample(self.generator) if explore else dist.mean).clamp(-1.0, 1.0)
        return action, {**rssm, "action": action}

    # ------------------------------------------------------------------ learning
    def imagine(self, start: dict, horizon: int, grad: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        """Roll the prior forward under the actor: features [B, H + 1, F] and actions [B, H + 1, A].

        ``grad``: keep the graph, with reparameterized actions, so the return can be differentiated
        into the actor (``actor_grad=backprop``); the same random numbers are drawn either way.
        """
        rssm = self.wm.rssm
        sample = (lambda dist: dist.rsample(self.generator)) if grad else (lambda dist: dist.sample(self.generator))
        with torch.set_grad_enabled(grad):
            state = start
            feats = [rssm.feat(state)]
            actions = []
            for _ in range(horizon):
                actions.append(sample(self.actor(feats[-1])))
                state = rssm.img_step(state, actions[-1], self.generator)
                feats.append(rssm.feat(state))
            actions.append(sample(self.actor(feats[-1])))
            return torch.stack(feats, 1), torch.stack(actions, 1)

    def losses(self, batch: dict) -> tuple[dict, dict]:
        """Every loss term (means over its steps) and metrics for one replayed batch of tensors [B, T, ...]."""
        cfg = self.cfg
        wm_losses, states, metrics = self.wm.loss(batch, self.generator)
        b, t = batch["is_first"].shape
        k = cfg.imag_last or t
        start = {key: v[:, -k:].reshape(b * k, *v.shape[2:]).detach() for key, v in states.items()}
        backprop = cfg.actor_grad == "backprop"
        # backprop: gradients flow through the world model and critic into the actions, not into their weights
        with frozen(self.wm, self.critic.net) if backprop else contextlib.nullcontext():
            feat, action = self.imagine(start, cfg.imag_horizon, grad=backprop)
            with torch.set_grad_enabled(backprop):
                reward = self.wm.reward(feat)
                cont = self.wm.cont(feat)
                value = self.critic.twohot.pred(self.critic.net(feat)) if backprop else None
        ac_losses, ret, ac_metrics = imagination_losses(
            cfg, self.actor, self.critic, self.retnorm, feat, action, reward, cont, value
        )
        replayed = self.wm.rssm.feat(states).detach()[:, -k:]
        tail = {key: v[:, -k:] for key, v in batch.items()}
        repval = (
            replay_value_loss(cfg, self.critic, replayed, tail, ret[:, 0].reshape(b, k))
            if k > 1
            else torch.zeros(1, device=self.device)
        )
        losses = {**{key: v.mean() for key, v in {**wm_losses, **ac_losses}.items()}, "repval": repval.mean()}
        return losses, {**metrics, **ac_metrics}

    def update(self, batch: dict) -> dict:
        """One optimizer step on a batch of numpy arrays from :class:`~avist_ma.agents.dreamer.replay.Replay`."""
        tensors = {key: torch.as_tensor(v).to(self.device, non_blocking=True) for key, v in batch.items()}
        losses, metrics = self.losses(tensors)
        scales = self.cfg.loss_scales
        total = sum(scales[key] * value for key, value in losses.items())
        if not torch.isfinite(total):
            raise FloatingPointError(
                f"dreamer: non-finite loss at update {self.updates}: { {k: float(v) for k, v in losses.items()} }"
            )
        self.opt.zero_grad(set_to_none=True)
        total.backward()
        self.opt.step()
        self.critic.update_slow()
        self.updates += 1
        return {
            **{f"loss/{k}": float(v.detach()) for k, v in losses.items()},
            **metrics,
            "loss/total": float(total.detach()),
        }

    # ------------------------------------------------------------------ checkpoints
    def checkpoint_state(self) -> dict:
        return {
            "modules": self.state_dict(),
            "opt": self.opt.state_dict(),
            "generator": self.generator.get_state(),
            "generator_device": self.device.type,
            "updates": self.updates,
        }

    def load_checkpoint_state(self, state: dict) -> None:
        self.load_state_dict(state["modules"])
        self.opt.load_state_dict(state["opt"])
        self.updates = int(state["updates"])
        if state.get("generator_device", "cpu") == self.device.type:
            self.generator.set_state(state["generator"])
        else:  # written on another device type: a fresh stream, the same for every resume at this update count
            self.generator.manual_seed(self.seed * 1_000_003 + self.updates)


@contextlib.contextmanager
def frozen(*modules: nn.Module):
    """The modules' parameters take no gradient inside (gradients still flow through them to their inputs)."""
    params = [p for m in modules for p in m.parameters() if p.requires_grad]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)
