"""PPO's pointing actor started from a trained value map (``agent.teacher``): behaviour cloning before PPO learns.

PPO's Gaussian pointer learns from the pointing rows alone, about one decision in thirty, and its policy gradient
has too few of them to find where the unseen surface is (docs/results.md), while the value map
(:mod:`avist_ma.agents.value_map`) learns the same pointing by regression from the reward. Here the value map
flies PPO's own training envs for ``teacher.decisions`` decisions; at every row that points, the actor's mean is
fit to the map's best pixel (the label even where an ``explore`` draw flew instead, so the actor sees states off
the map's own path), and the actor's and critic's observation normalizers take in every observation, as PPO's
rollouts do. PPO then learns from this actor; with ``critic_iterations`` its first iterations update the critic
alone, so the actor's first policy gradients weigh its pointing against a value fit to the clone's own returns.
The teacher's decisions count in the PPO checkpoint's ``agent_steps``; the map's own are in its checkpoint
(``teacher_agent_steps`` of the summary).
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict

from avist_ma.agents.training import integer_setting

DEFAULTS = {
    "checkpoint": None,  # a value map's checkpoint.pt (avist-ma train agent=value_map); null: no cloning
    "decisions": 153600,  # decisions the value map flies PPO's envs (rows x env steps)
    "explore": 0.2,  # probability of a uniform pointing instead of the best pixel while it flies
    "epochs": 30,  # Adam epochs over the pointing rows
    "learning_rate": 1.0e-3,
    "batch_size": 128,
    "critic_iterations": 0,  # PPO's first this many iterations fit the critic alone, the cloned actor held
}


def teacher_settings(agent: dict) -> dict:
    """``agent.teacher`` over :data:`DEFAULTS`; a ValueError naming the bad ``agent.teacher.<key>``."""
    block = dict(agent.get("teacher") or {})
    unknown = sorted(set(block) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"agent.teacher: unknown key(s) {unknown}; allowed: {sorted(DEFAULTS)}")
    s = {**DEFAULTS, **block}
    for key, low in (("decisions", 1), ("epochs", 1), ("batch_size", 1), ("critic_iterations", 0)):
        try:
            s[key] = integer_setting(s, key, low)
        except ValueError as err:
            raise ValueError(str(err).replace("agent.", "agent.teacher.")) from None
    for key, low, high in (("explore", 0.0, 1.0), ("learning_rate", 1e-12, np.inf)):
        value = s[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
            raise ValueError(f"agent.teacher.{key} must be a number in [{low}, {high}], got {value!r}")
    if s["checkpoint"] is not None and not isinstance(s["checkpoint"], str):
        raise ValueError(f"agent.teacher.checkpoint must be a path or null, got {s['checkpoint']!r}")
    return s


def circular_error(mean: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Squared error [B] of look actions (u, v) [B, 2], each clipped to [-1, 1] as the env clips it, where ``u`` is
    an azimuth that wraps (u = -1 and u = 1 both point straight behind) and ``v`` an elevation that does not."""
    mean = mean.clamp(-1.0, 1.0)
    du = torch.remainder(mean[:, 0] - target[:, 0] + 1.0, 2.0) - 1.0
    return du.square() + (mean[:, 1] - target[:, 1]).square()


def fly_teacher(env, actor, critic, teacher, column: int, decisions: int) -> tuple[TensorDict, torch.Tensor]:
    """The teacher flies ``env`` (an :class:`~avist_ma.envs.adapters.rsl_rl_env.AvistRslRlEnv`) for at least
    ``decisions`` rows x steps; the actor's observations at the rows that point and the best pixel's action there.
    Every observation updates both models' normalizers."""
    core, rows, labels = env.core, [], []
    steps = -(-decisions // env.num_envs)
    obs = env.get_observations()
    actor.train(), critic.train()  # rsl-rl's normalizers learn only in training mode
    with torch.no_grad():  # not inference mode: the normalizers' statistics go on into PPO's autograd
        for _ in range(steps):
            actor.update_normalization(obs)
            critic.update_normalization(obs)
            pointing = obs["policy"][:, column] > 0.5
            best = teacher.best(core, pointing.numpy().reshape(core.n_envs, core.n_agents))
            flown = teacher.explored(best)
            rows.append(obs[pointing].clone())
            labels.append(torch.as_tensor(best.reshape(env.num_envs, -1)[pointing.numpy()], dtype=torch.float32))
            obs, _, _, _ = env.step(torch.as_tensor(flown.reshape(env.num_envs, -1), dtype=torch.float32))
    return torch.cat(rows), torch.cat(labels)


def clone_actor(actor, obs: TensorDict, labels: torch.Tensor, settings: dict, seed: int) -> list[float]:
    """Fit ``actor``'s mean to ``labels`` by :func:`circular_error` (Adam); each epoch's mean loss."""
    if len(labels) == 0:
        raise ValueError("agent.teacher: no agent pointed while the value map flew; raise agent.teacher.decisions")
    params = [p for name, p in actor.named_parameters() if "distribution" not in name]  # the std stays PPO's
    optimizer = torch.optim.Adam(params, lr=settings["learning_rate"])
    generator = torch.Generator().manual_seed(seed)
    losses = []
    actor.train()
    for _ in range(settings["epochs"]):
        order, total = torch.randperm(len(labels), generator=generator), 0.0
        for start in range(0, len(labels), settings["batch_size"]):
            batch = order[start : start + settings["batch_size"]]
            loss = circular_error(actor(obs[batch]), labels[batch]).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += float(loss.detach()) * len(batch)
        losses.append(total / len(labels))
    return losses


def clone_into(runner, settings: dict, seed: int, teacher=None) -> dict:
    """Clone the value map of ``settings["checkpoint"]`` (or the pointer ``teacher``: a
    :class:`~avist_ma.agents.value_map.ValueMapPointer`) into ``runner``'s actor on its own envs; a summary."""
    from avist_ma.agents.choice_advantages import choosing_column
    from avist_ma.agents.value_map_trainer import load_policy

    core = runner.env.core
    if core.images is None or core.config.images.field != "sphere" or core.config.inspector.look_field != "sphere":
        raise ValueError(
            "agent.teacher: a value map points over the panorama: it needs env.images.field=sphere and "
            "env.inspector.look_field=sphere (experiment=inspector_camera)"
        )
    if teacher is None:
        teacher = load_policy(settings["checkpoint"])
    teacher.explore, teacher.seed = float(settings["explore"]), int(seed)
    teacher.reset()
    actor, critic = runner.alg.actor, runner.alg.critic
    obs, labels = fly_teacher(runner.env, actor, critic, teacher, choosing_column(core), settings["decisions"])
    flown = -(-settings["decisions"] // runner.env.num_envs) * runner.env.num_envs
    with torch.no_grad():
        before = float(circular_error(actor(obs), labels).mean())
    losses = clone_actor(actor, obs, labels, settings, seed)
    runner.agent_steps += flown
    return {
        "checkpoint": settings["checkpoint"],
        "teacher_agent_steps": getattr(teacher, "agent_steps", None),
        "decisions": flown,
        "pointings": len(labels),
        "loss_before": before,
        "loss": losses[-1],
        "critic_iterations": settings["critic_iterations"],
    }
