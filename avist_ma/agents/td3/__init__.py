"""TD3 from skrl on the fixed rows (envs x agents): ``agent`` builds skrl's agent with its networks, replay and own
random stream; ``trainer`` runs it on the off-policy loop the package shares with DreamerV3 and holds the learner
registry's functions."""

from avist_ma.agents.td3.trainer import (
    DEFAULTS,
    TD3Policy,
    TD3Trainer,
    check_agent_config,
    checkpoint_summary,
    export_policy,
    load_policy,
    read_checkpoint,
    settings_from,
    train,
    wrote,
)

__all__ = [
    "DEFAULTS",
    "TD3Policy",
    "TD3Trainer",
    "check_agent_config",
    "checkpoint_summary",
    "export_policy",
    "load_policy",
    "read_checkpoint",
    "settings_from",
    "train",
    "wrote",
]
