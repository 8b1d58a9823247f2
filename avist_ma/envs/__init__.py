"""What an agent experiences: the batched task core and its three thin adapters."""

from avist_ma.envs.config import EnvConfig
from avist_ma.envs.core import BatchedEnv, StepResult
from avist_ma.envs.gym_env import AvistGymEnv, register_envs

register_envs()

__all__ = ["AvistGymEnv", "BatchedEnv", "EnvConfig", "StepResult", "register_envs"]
