"""The batched physics world (MuJoCo): N envs x K CubeSats."""

from avist_ma.sim.disturbances import FaultConfig, PushConfig
from avist_ma.sim.orbit import OrbitConfig
from avist_ma.sim.world import World, WorldConfig

__all__ = ["FaultConfig", "OrbitConfig", "PushConfig", "World", "WorldConfig"]
