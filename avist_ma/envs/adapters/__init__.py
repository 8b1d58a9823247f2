"""The thin adapters over the batched core: PettingZoo ``ParallelEnv``, gymnasium ``Env`` (one agent), rsl-rl
``VecEnv`` and the fixed rows of the off-policy learners. None computes a number an agent sees: each reshapes what
the core computed.

    env = avist_ma.make(overrides=["task=inspect", "target=iss", "env.n_agents=6"], adapter="pettingzoo")
    env = avist_ma.make(task="inspect", target="venus_express", n_envs=8)   # EnvConfig fields as keywords

Nested config values map onto the dataclasses (``env.world.pushes.enabled=true``); an unknown key or a bad value
fails here with a message naming its full path.
"""

from __future__ import annotations

from avist_ma.envs.config_io import as_count, env_config_from_dict
from avist_ma.envs.factory import build_core, load_config

ADAPTERS = ("batched", "pettingzoo", "gymnasium", "rsl_rl")
"""What :func:`make` can build: the batched core itself or one of the adapters over it."""


def make(
    overrides: list[str] = (),
    adapter: str | None = None,
    n_envs: int | None = None,
    seed: int | None = None,
    config_dir=None,
    **env_fields,
):
    """Build an env: ``batched`` (BatchedEnv), ``pettingzoo``, ``gymnasium`` or ``rsl_rl``."""
    if "task" in env_fields and not any(o.startswith("task=") for o in overrides):
        overrides = [
            f"task={env_fields['task']}",
            *overrides,
        ]  # the task's own YAML: its goals, episode length, reward weights
    cfg = load_config(overrides, config_dir)
    env_dict = dict(cfg.get("env") or {})
    for key, value in env_fields.items():  # keyword sections merge onto the YAML's, as an override would
        env_dict[key] = (
            {**env_dict[key], **value} if isinstance(value, dict) and isinstance(env_dict.get(key), dict) else value
        )
    env_cfg = env_config_from_dict(env_dict)
    adapter = adapter or cfg.get("adapter", "batched")
    if adapter not in ADAPTERS:
        raise ValueError(f"adapter={adapter!r} is invalid; allowed: {ADAPTERS}")
    n_envs = as_count(n_envs if n_envs is not None else cfg.get("n_envs", 1), "n_envs")
    seed = seed if seed is not None else cfg.get("seed", 0)
    if adapter == "batched":
        return build_core(env_cfg, n_envs=n_envs, seed=seed)
    if adapter == "pettingzoo":
        from avist_ma.envs.adapters.pettingzoo_env import AvistParallelEnv

        return AvistParallelEnv(env_cfg, seed=seed)
    if adapter == "gymnasium":
        from avist_ma.envs.adapters.gym_env import AvistGymEnv

        return AvistGymEnv(env_cfg)
    from avist_ma.envs.adapters.rsl_rl_env import AvistRslRlEnv

    return AvistRslRlEnv(env_cfg, n_envs=n_envs, seed=seed)
