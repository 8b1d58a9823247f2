"""Build any env from the Hydra configs in ``configs/`` or from keyword overrides.

    env = avist_ma.make(overrides=["task=inspect", "target=iss", "env.n_agents=6"], adapter="pettingzoo")
    env = avist_ma.make(task="inspect", target="venus_express", n_envs=8)   # EnvConfig fields as keywords

Nested config values map onto the dataclasses (``env.world.pushes.enabled=true``); an
unknown key or a bad value fails here with a message naming its full path.
"""

from __future__ import annotations

from pathlib import Path

from avist_ma.envs.config import CONFIG_DIR
from avist_ma.envs.config_io import as_count, env_config_from_dict

ADAPTERS = ("batched", "pettingzoo", "gymnasium", "rsl_rl")


def load_config(overrides: list[str] = (), config_dir: str | Path | None = None) -> dict:
    """Compose ``config.yaml`` with Hydra overrides; returns a plain dict."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    config_dir = Path(config_dir) if config_dir is not None else CONFIG_DIR
    if not (config_dir / "config.yaml").is_file():
        raise FileNotFoundError(f"no config.yaml in {config_dir}; pass config_dir=")
    from hydra.errors import HydraException

    # env.* and agent.* keys are checked against the dataclasses and the learners' configs (with
    # better messages than Hydra's struct mode), so let them through whether or not a YAML file
    # mentions them
    overrides = [f"++{o}" if o.startswith(("env.", "agent.")) else o for o in overrides]
    with initialize_config_dir(config_dir=str(config_dir), version_base=None):
        try:
            cfg = compose(config_name="config", overrides=list(overrides))
        except HydraException as exc:  # unknown group option, malformed override, ...
            raise ValueError(f"bad config override in {list(overrides)}: {exc}") from exc
    return OmegaConf.to_container(cfg, resolve=True)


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
        from avist_ma.envs.cores import build_core

        return build_core(env_cfg, n_envs=n_envs, seed=seed)
    if adapter == "pettingzoo":
        from avist_ma.envs.pettingzoo_env import AvistParallelEnv

        return AvistParallelEnv(env_cfg, seed=seed)
    if adapter == "gymnasium":
        from avist_ma.envs.gym_env import AvistGymEnv

        return AvistGymEnv(env_cfg)
    from avist_ma.envs.rsl_rl_env import AvistRslRlEnv

    return AvistRslRlEnv(env_cfg, n_envs=n_envs, seed=seed)
