"""Pilots: the thrust-level policies that fly a goal (the classical controller, TorchScript policies, the shipped
PPO pilot)."""

from avist_ma.pilots.controller import ControllerConfig, ThrustAllocator, TrackingController
from avist_ma.pilots.torchscript import SHIPPED_PILOT, TorchScriptPilot, make_pilot

__all__ = [
    "SHIPPED_PILOT",
    "ControllerConfig",
    "ThrustAllocator",
    "TorchScriptPilot",
    "TrackingController",
    "make_pilot",
]
