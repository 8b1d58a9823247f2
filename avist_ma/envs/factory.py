"""Build any env from the Hydra configs in ``configs/`` or from keyword overrides.

    env = avist_ma.make(overrides=["task=inspect", "target=iss", "env.n_agents=6"], adapter="pettingzoo")
    env = avist_ma.make(task="inspect", target="venus_express", n_envs=8)   # EnvConfig fields as keywords

Nested config values map onto the dataclasses (``env.world.pushes.enabled=true``); an
unknown key or a bad value fails here with a message naming its full path.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, Mapping

from avist_ma.envs.config import EnvConfig

CONFIG_DIR = Path(__file__).resolve().parents[2] / "configs"
"""The repository's Hydra configs (an editable install finds them here)."""

ADAPTERS = ("batched", "pettingzoo", "gymnasium", "rsl_rl")


def build_dataclass(cls: type, data: Mapping[str, Any], path: str) -> Any:
    """Instantiate dataclass ``cls`` from a mapping, recursing into dataclass-typed fields."""
    if not isinstance(data, Mapping):
        raise ValueError(f"{path}: expected a mapping of {cls.__name__} fields, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {[f'{path}.{k}' for k in unknown]}; allowed: {sorted(names)}")
    kwargs = {}
    for key, value in data.items():
        hint = hints[key]
        options = typing.get_args(hint) if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union else (hint,)
        nested = next((t for t in options if dataclasses.is_dataclass(t)), None)
        if nested is not None and isinstance(value, Mapping):
            value = build_dataclass(nested, value, f"{path}.{key}")
        elif isinstance(value, list):
            value = tuple(value)
        kwargs[key] = value
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: {exc}") from exc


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


def make(overrides: list[str] = (), adapter: str | None = None, n_envs: int | None = None, seed: int | None = None, config_dir=None, **env_fields):
    """Build an env: ``batched`` (BatchedEnv), ``pettingzoo``, ``gymnasium`` or ``rsl_rl``."""
    cfg = load_config(overrides, config_dir)
    env_dict = {**(cfg.get("env") or {}), **env_fields}
    if isinstance(env_dict.get("morphologies"), list):
        env_dict["morphologies"] = tuple(m if isinstance(m, str) else dict(m) for m in env_dict["morphologies"])
    env_cfg = build_dataclass(EnvConfig, env_dict, "env")
    adapter = adapter or cfg.get("adapter", "batched")
    if adapter not in ADAPTERS:
        raise ValueError(f"adapter={adapter!r} is invalid; allowed: {ADAPTERS}")
    n_envs = int(n_envs if n_envs is not None else cfg.get("n_envs", 1))
    seed = seed if seed is not None else cfg.get("seed", 0)
    if adapter == "batched":
        from avist_ma.envs.core import BatchedEnv

        return BatchedEnv(env_cfg, n_envs=n_envs, seed=seed)
    if adapter == "pettingzoo":
        from avist_ma.envs.pettingzoo_env import AvistParallelEnv

        return AvistParallelEnv(env_cfg, seed=seed)
    if adapter == "gymnasium":
        from avist_ma.envs.gym_env import AvistGymEnv

        return AvistGymEnv(env_cfg)
    from avist_ma.envs.rsl_rl_env import AvistRslRlEnv

    return AvistRslRlEnv(env_cfg, n_envs=n_envs, seed=seed)
