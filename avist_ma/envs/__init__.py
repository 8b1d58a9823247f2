"""What an agent experiences: the batched task core and its three thin adapters."""

from avist_ma.envs.adapters.gym_env import AvistGymEnv, register_envs
from avist_ma.envs.config import EnvConfig
from avist_ma.envs.core import BatchedEnv, StepResult

register_envs()

__all__ = ["AvistGymEnv", "BatchedEnv", "EnvConfig", "StepResult", "register_envs"]
