"""The world model: symlog MLP encoder (and CNNs for camera images), RSSM (block GRU + 32 categorical latents),
decoders, reward and continue heads.

State of the RSSM (a dict of tensors over a batch): ``deter`` [B, deter] and ``stoch``
[B, stoch, classes] (one-hot samples). On ``is_first`` the previous state and action are zeroed
(the 2024+ reset). Features for every head: concat(deter, flattened stoch).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from avist_ma.agents.dreamer.config import DreamerConfig
from avist_ma.agents.dreamer.images import ConvDecoder, ConvEncoder, from_uint8
from avist_ma.agents.dreamer.networks import (
    MLP,
    BlockLinear,
    NormAct,
    TwoHot,
    categorical_kl,
    sample_onehot,
    symlog,
    unimix_logits,
)


class RSSM(nn.Module):
    def __init__(self, cfg: DreamerConfig, token_size: int, act_size: int) -> None:
        super().__init__()
        self.cfg = cfg
        d, h, g = cfg.deter, cfg.hidden, cfg.blocks
        self.dyn_in = nn.ModuleList([NormAct(d, h), NormAct(cfg.stoch * cfg.classes, h), NormAct(act_size, h)])
        self.dyn_hidden = BlockLinear(d + g * 3 * h, d, g)
        self.dyn_norm = nn.Sequential(nn.RMSNorm(d, eps=1e-4), nn.SiLU())
        self.dyn_gru = BlockLinear(d, 3 * d, g)
        self.obs_net = MLP(d + token_size, cfg.stoch * cfg.classes, 1, h)
        self.img_net = MLP(d, cfg.stoch * cfg.classes, cfg.imag_layers, h)

    def initial(self, batch: int) -> dict:
        c = self.cfg
        device = next(self.parameters()).device
        return {
            "deter": torch.zeros(batch, c.deter, device=device),
            "stoch": torch.zeros(batch, c.stoch, c.classes, device=device),
        }

    def feat(self, state: dict) -> torch.Tensor:
        return torch.cat([state["deter"], state["stoch"].flatten(-2)], -1)

    def _logits(self, x: torch.Tensor) -> torch.Tensor:
        return unimix_logits(x.reshape(*x.shape[:-1], self.cfg.stoch, self.cfg.classes), self.cfg.unimix)

    def core(self, deter: torch.Tensor, stoch: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """The block GRU: next deterministic state from (deter, stoch, action)."""
        g = self.cfg.blocks
        action = action / torch.clamp(action.abs(), min=1.0).detach()  # actions beyond [-1, 1] count as on the edge
        x = torch.cat([net(v) for net, v in zip(self.dyn_in, (deter, stoch.flatten(-2), action))], -1)
        groups = deter.reshape(*deter.shape[:-1], g, -1)
        x = torch.cat([groups, x[..., None, :].expand(*x.shape[:-1], g, x.shape[-1])], -1).flatten(-2)
        x = self.dyn_norm(self.dyn_hidden(x))
        x = self.dyn_gru(x).reshape(*deter.shape[:-1], g, -1)
        reset, cand, update = [part.flatten(-2) for part in x.chunk(3, -1)]
        reset = torch.sigmoid(reset)
        cand = torch.tanh(reset * cand)
        update = torch.sigmoid(update - 1.0)
        return update * cand + (1.0 - update) * deter

    def prior_logits(self, deter: torch.Tensor) -> torch.Tensor:
        return self._logits(self.img_net(deter))

    def obs_step(
        self, state: dict, prev_action: torch.Tensor, token: torch.Tensor, is_first: torch.Tensor, generator=None
    ):
        """Posterior step: returns (new state, posterior log-probs [B, stoch, classes])."""
        keep = (~is_first).float()[:, None]
        deter = self.core(state["deter"] * keep, state["stoch"] * keep[..., None], prev_action * keep)
        logits = self._logits(self.obs_net(torch.cat([deter, token], -1)))
        return {"deter": deter, "stoch": sample_onehot(logits, generator)}, logits

    def img_step(self, state: dict, action: torch.Tensor, generator=None) -> dict:
        deter = self.core(state["deter"], state["stoch"], action)
        return {"deter": deter, "stoch": sample_onehot(self.prior_logits(deter), generator)}

    def observe(
        self,
        tokens: torch.Tensor,
        prev_actions: torch.Tensor,
        is_first: torch.Tensor,
        state: dict | None = None,
        generator=None,
    ):
        """Posterior states over a sequence: tokens [B, T, E], prev_actions [B, T, A], is_first [B, T].

        Returns (states dict of [B, T, ...], posterior log-probs [B, T, stoch, classes]).
        """
        b, t = is_first.shape
        state = self.initial(b) if state is None else state
        deters, stochs, posts = [], [], []
        for i in range(t):
            state, post = self.obs_step(state, prev_actions[:, i], tokens[:, i], is_first[:, i], generator)
            deters.append(state["deter"])
            stochs.append(state["stoch"])
            posts.append(post)
        return {"deter": torch.stack(deters, 1), "stoch": torch.stack(stochs, 1)}, torch.stack(posts, 1)

    def kl_losses(self, deter: torch.Tensor, post: torch.Tensor) -> dict:
        """dyn = KL(sg(post) || prior), rep = KL(post || sg(prior)), each floored at free_nats (free bits)."""
        prior = self.prior_logits(deter)
        dyn = categorical_kl(post.detach(), prior)
        rep = categorical_kl(post, prior.detach())
        free = self.cfg.free_nats
        return {"dyn": torch.clamp(dyn, min=free), "rep": torch.clamp(rep, min=free), "kl": dyn.detach()}


class WorldModel(nn.Module):
    def __init__(self, cfg: DreamerConfig, obs_size: int, act_size: int, image_shapes: dict | None = None) -> None:
        super().__init__()
        self.cfg = cfg
        u = cfg.units
        self.encoder = MLP(obs_size, None, cfg.enc_layers, u)
        shapes = {name: tuple(shape) for name, shape in sorted((image_shapes or {}).items())}
        self.image_encoders = nn.ModuleDict({n: ConvEncoder(n, shape, cfg.cnn_depth) for n, shape in shapes.items()})
        """One CNN per camera image group (``env.images``), its token beside the vector encoder's."""
        token = (u if cfg.enc_layers else obs_size) + sum(e.out_size for e in self.image_encoders.values())
        self.rssm = RSSM(cfg, token, act_size)
        self.decoder = MLP(cfg.feat_size, obs_size, cfg.dec_layers, u)
        self.image_decoders = nn.ModuleDict(
            {n: ConvDecoder(n, cfg.feat_size, shape, cfg.cnn_depth) for n, shape in shapes.items()}
        )
        self.reward_head = MLP(cfg.feat_size, cfg.bins, cfg.head_layers, u, outscale=0.0)
        self.cont_head = MLP(cfg.feat_size, 1, cfg.head_layers, u)
        self.twohot = TwoHot(cfg.bins)

    def encode(self, obs: torch.Tensor, images: dict | None = None) -> torch.Tensor:
        """Tokens [..., E] of observations [..., D] and, with image groups, their images {name: [..., C, H, W]}."""
        token = self.encoder(symlog(obs))
        if not self.image_encoders:
            return token
        return torch.cat([token, *(enc(images[name]) for name, enc in self.image_encoders.items())], -1)

    def reward(self, feat: torch.Tensor) -> torch.Tensor:
        return self.twohot.pred(self.reward_head(feat))

    def cont(self, feat: torch.Tensor) -> torch.Tensor:
        """Probability of continuing (times gamma: the continue target is discounted)."""
        return torch.sigmoid(self.cont_head(feat)[..., 0])

    def loss(self, batch: dict, generator=None) -> tuple[dict, dict, dict]:
        """Per-step losses [B, T] (rec, rew, con, dyn, rep), posterior states, metrics."""
        obs, reward = batch["obs"], batch["reward"]
        images = {name: from_uint8(batch[f"image_{name}"]) for name in self.image_encoders}
        tokens = self.encode(obs, images)
        prev = torch.cat([torch.zeros_like(batch["action"][:, :1]), batch["action"][:, :-1]], 1)
        states, post = self.rssm.observe(tokens, prev, batch["is_first"], generator=generator)
        feat = self.rssm.feat(states)
        losses = self.rssm.kl_losses(states["deter"], post)
        kl = losses.pop("kl")
        losses["rec"] = ((self.decoder(feat) - symlog(obs)) ** 2).sum(-1)
        for name, decoder in self.image_decoders.items():  # an episode's last entry has no image of its own
            error = ((decoder(feat) - images[name]) ** 2).sum((-3, -2, -1))
            losses["rec"] = losses["rec"] + error * batch["image_valid"].float()
        losses["rew"] = self.twohot.loss(self.reward_head(feat), reward)
        cont_target = (1.0 - batch["is_terminal"].float()) * self.cfg.gamma
        losses["con"] = F.binary_cross_entropy_with_logits(self.cont_head(feat)[..., 0], cont_target, reduction="none")
        metrics = {
            "kl": float(kl.mean()),
            "post_entropy": float(-(post.detach().exp() * post.detach()).sum(-1).sum(-1).mean()),
        }
        return losses, states, metrics
