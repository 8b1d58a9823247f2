"""Collision avoidance: distance field, exact fcl checks, an optional safety filter."""

from avist_ma.safety.collision import CollisionChecker, CollisionMonitor, CollisionStatus
from avist_ma.safety.filter import SafetyFilter, SafetyFilterConfig
from avist_ma.safety.sdf import SDFConfig, SignedDistanceField

__all__ = [
    "CollisionChecker",
    "CollisionMonitor",
    "CollisionStatus",
    "SDFConfig",
    "SafetyFilter",
    "SafetyFilterConfig",
    "SignedDistanceField",
]
