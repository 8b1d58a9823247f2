"""PPO's actor loss over the decisions that choose (``agent.choices_only``).

With ``env.inspector.action`` viewpoint or look an agent's action takes effect only where it chooses a viewpoint
(its last one reached or seen), which its observation flags (``choosing``): about one decision in thirty. Every
other row's action does nothing, so its advantage only adds noise to the policy gradient. Here those rows get a zero
advantage and the choosing rows' advantages are normalized among themselves and scaled by the batch's share of
them, so the surrogate's mean over a minibatch weighs the choices as rsl-rl weighs every row. The critic still
learns from every row.
"""

from __future__ import annotations

import torch


def choice_advantages(advantages: torch.Tensor, choosing: torch.Tensor) -> torch.Tensor:
    """Advantages [T, R, 1] with the rows not ``choosing`` [T, R] (bool) set to zero and the others normalized to
    mean 0 and std 1 among themselves, divided by their share of all rows (all zero where none chooses)."""
    mask = choosing.reshape(advantages.shape).bool()
    count = int(mask.sum())
    if count == 0:
        return torch.zeros_like(advantages)
    chosen = advantages[mask]
    std = chosen.std() if count > 1 else torch.ones((), dtype=advantages.dtype)
    normalized = (advantages - chosen.mean()) / (std + 1e-8)
    return torch.where(mask, normalized * (mask.numel() / count), torch.zeros_like(advantages))


def choosing_column(core) -> int:
    """The observation's column of the ``choosing`` flag (a clear error where the env's actions always count)."""
    slices = core.observation_slices
    if "choosing" not in slices:
        raise ValueError(
            "agent.choices_only=true needs env.inspector.action=viewpoint or look (an action that counts only at "
            f"the choices its observation flags); this env's observation has {sorted(slices)}"
        )
    return slices["choosing"].start
