"""Build a batched env from an :class:`~avist_ma.envs.config.EnvConfig` (:func:`build_core`), and compose the Hydra
configs of ``configs/`` (:func:`load_config`); :func:`avist_ma.envs.adapters.make` puts an adapter over it.

    env = avist_ma.make(overrides=["task=inspect", "target=iss", "env.n_agents=6"], adapter="pettingzoo")
    env = avist_ma.make(task="inspect", target="venus_express", n_envs=8)   # EnvConfig fields as keywords

Nested config values map onto the dataclasses (``env.world.pushes.enabled=true``); an
unknown key or a bad value fails here with a message naming its full path.
"""

from __future__ import annotations

from pathlib import Path

from avist_ma.envs.config import CONFIG_DIR, EnvConfig
from avist_ma.envs.core import BatchedEnv


def build_core(config: EnvConfig, n_envs: int = 1, seed: int | None = 0, cache_dir=None):
    """The batched env a config asks for: a :class:`BatchedEnv`, or for ``goal=learned`` an
    :class:`~avist_ma.envs.inspector.InspectorEnv` (the same interface; actions are goal moves, not thrusts); with
    ``target_mix`` a :class:`~avist_ma.envs.target_mix.TargetMix` of one such core per target."""
    if config.target_mix:
        from avist_ma.envs.target_mix import TargetMix

        return TargetMix(config, build_core, n_envs=n_envs, seed=seed, cache_dir=cache_dir)
    if config.resolved_goal == "learned":
        from avist_ma.envs.inspector import InspectorEnv

        return InspectorEnv(config, n_envs=n_envs, seed=seed, cache_dir=cache_dir)
    return BatchedEnv(config, n_envs=n_envs, seed=seed, cache_dir=cache_dir)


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
