"""Policies by name: ``controller``, ``random``, ``zero``, ``greedy`` (an inspector), a PPO or Dreamer checkpoint path,
or ``module:function``.

A policy is anything with ``act(env, obs) -> actions [N, K, 8]`` (and optionally ``reset()``);
a plain function ``f(env, obs)`` works too.
"""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np


class RandomPolicy:
    """Uniform actions in [-1, 1], seeded."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, env, obs):
        return self.rng.uniform(-1.0, 1.0, (env.n_envs, env.n_agents, env.action_size))


class ZeroPolicy:
    """Fires nothing (the zero-thrust action of either thrust map); at the decision level, the zero action."""

    def act(self, env, obs):
        if env.action_size != 8:
            return np.zeros((env.n_envs, env.n_agents, env.action_size))
        return np.full((env.n_envs, env.n_agents, 8), -1.0 if env.world.config.thrust_map == "affine" else 0.0)


class GreedyPolicy:
    """The greedy next-best-view planner (:class:`~avist_ma.coverage.greedy.GreedyPlanner`) flying the decision
    level (``task=inspect env.goal=learned``) alone."""

    def act(self, env, obs):
        if not hasattr(env, "greedy_action"):
            raise ValueError(
                "policy=greedy plans goals at the decision level: fly it with task=inspect env.goal=learned"
            )
        if env.residual:
            raise ValueError(
                "the greedy planner's actions are whole actions; this env adds them to its own "
                "(env.inspector.residual=greedy): fly it with residual=none"
            )
        return env.greedy_action()

    __call__ = act


class FunctionPolicy:
    def __init__(self, fn) -> None:
        self.fn = fn

    def act(self, env, obs):
        return self.fn(env, obs)


def make_policy(spec: str, seed: int = 0, controller: dict | None = None):
    """Resolve a policy spec (see the module doc)."""
    if spec == "controller":
        from avist_ma.pilots.controller import ControllerConfig, TrackingController

        return TrackingController(ControllerConfig(**{k: v for k, v in (controller or {}).items() if k != "name"}))
    if spec == "random":
        return RandomPolicy(seed)
    if spec == "greedy":  # the next-best-view planner (task=inspect env.goal=learned)
        return GreedyPolicy()
    if spec == "zero":
        return ZeroPolicy()
    if spec.endswith(".pt") or Path(spec).is_file():
        from avist_ma.agents.learners import load_checkpoint_policy

        return load_checkpoint_policy(spec)
    if ":" in spec:
        module, _, name = spec.partition(":")
        try:
            obj = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as exc:
            raise ValueError(f"policy {spec!r}: cannot import {name} from {module}: {exc}") from exc
        obj = obj() if isinstance(obj, type) else obj
        return obj if hasattr(obj, "act") else FunctionPolicy(obj)
    raise ValueError(
        f"unknown policy {spec!r}: use controller, random, zero, greedy, a checkpoint file (.pt) or module:function"
    )


def policy_actions(policy, env, obs) -> np.ndarray:
    actions = policy.act(env, obs) if hasattr(policy, "act") else policy(env, obs)
    return np.asarray(actions, dtype=np.float64)
