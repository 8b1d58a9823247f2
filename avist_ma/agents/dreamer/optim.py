"""The 2024+ DreamerV3 optimizer: adaptive gradient clipping, then LaProp (RMS scaling before momentum), linear warm-up.

Per parameter tensor p with gradient g, at step t (from 1):
    g <- g / max(1, |g| / (agc * max(1e-3, |p|)))          (AGC, norms over the tensor)
    v <- b2 v + (1 - b2) g^2;   u = g / (sqrt(v / (1 - b2^t)) + eps)
    m <- b1 m + (1 - b1) u;     p <- p - lr_t m / (1 - b1^t),   lr_t = lr min(1, t / warmup)
"""

from __future__ import annotations

import torch


class LaProp(torch.optim.Optimizer):
    def __init__(
        self,
        params,
        lr: float = 4e-5,
        agc: float = 0.3,
        eps: float = 1e-20,
        beta1: float = 0.9,
        beta2: float = 0.999,
        warmup: int = 1000,
        pmin: float = 1e-3,
    ) -> None:
        super().__init__(params, dict(lr=lr, agc=agc, eps=eps, beta1=beta1, beta2=beta2, warmup=warmup, pmin=pmin))

    @torch.no_grad()
    def step(self, closure=None):
        for group in self.param_groups:
            for p in group["params"]:
                if p.grad is None:
                    continue
                g = p.grad
                state = self.state[p]
                if not state:
                    state["step"] = 0
                    state["nu"] = torch.zeros_like(p)
                    state["mu"] = torch.zeros_like(p)
                state["step"] += 1
                t = state["step"]
                if group["agc"]:
                    upper = group["agc"] * torch.clamp(torch.linalg.vector_norm(p), min=group["pmin"])
                    g = g / torch.clamp(torch.linalg.vector_norm(g) / upper, min=1.0)
                b1, b2 = group["beta1"], group["beta2"]
                state["nu"].mul_(b2).addcmul_(g, g, value=1 - b2)
                u = g / ((state["nu"] / (1 - b2**t)).sqrt() + group["eps"])
                state["mu"].mul_(b1).add_(u, alpha=1 - b1)
                lr = group["lr"] * (min(1.0, t / group["warmup"]) if group["warmup"] else 1.0)
                p.add_(state["mu"], alpha=-lr / (1 - b1**t))
        return None
