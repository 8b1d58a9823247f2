"""Who flies a goal at the thrust level: the classical controller or a TorchScript policy.

:func:`make_pilot` builds the pilot ``env.inspector.pilot`` names: ``controller``
(:class:`~avist_ma.pilots.controller.TrackingController`), ``default`` (the PPO pilot shipped beside this
module, ``track_ppo.pt``) or a TorchScript file. A pilot is called as ``pilot(core, observation)`` and returns
thrust commands [N, K, 8] in [-1, 1].
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from avist_ma.pilots.controller import ControllerConfig, TrackingController

SHIPPED_PILOT = Path(__file__).resolve().parent / "track_ppo.pt"
"""The thrust-level PPO pilot shipped inside the package (``README.md`` beside it says how it was made)."""


class TorchScriptPilot:
    """A thrust-level policy exported as TorchScript (``avist_ma.agents.ppo.export_policy``): the first
    ``obs_size`` values of the core's observation (the track layout with the goal's velocity) in, 8 thrusts out."""

    def __init__(self, path: str | Path, obs_size: int = 26) -> None:
        import torch

        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"env.inspector.pilot: no pilot file at {path}")
        try:
            self.module = torch.jit.load(str(path), map_location="cpu")
        except Exception as exc:
            raise ValueError(
                f"env.inspector.pilot: {path} is not a TorchScript pilot (export one with "
                f"avist_ma.agents.ppo.export_policy): {exc}"
            ) from None
        self.obs_size = obs_size

    def __call__(self, env, obs: np.ndarray) -> np.ndarray:
        import torch

        n, k, _ = obs.shape
        with torch.inference_mode():
            rows = torch.as_tensor(np.ascontiguousarray(obs[..., : self.obs_size]).reshape(n * k, -1))
            return self.module(rows).double().numpy().reshape(n, k, -1)


def make_pilot(spec: str, feedforward: bool = True):
    """``controller`` (the classical controller; ``feedforward``: of the goal's velocity and acceleration too),
    ``default`` (the shipped PPO pilot) or a TorchScript pilot file."""
    if spec == "controller":
        return TrackingController(ControllerConfig(translation_feedforward=feedforward))
    if spec == "default":
        return TorchScriptPilot(SHIPPED_PILOT)
    return TorchScriptPilot(spec)
