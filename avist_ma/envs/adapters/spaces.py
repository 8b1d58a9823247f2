"""Observation spaces and per-agent observations shared by the PettingZoo and gymnasium adapters: the state vector
alone, or with ``env.images`` on a ``Dict`` of ``state`` and one ``Box`` per image channel (the core's latest
images, sliced per agent)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces


def observation_space(core) -> spaces.Box | spaces.Dict:
    state = spaces.Box(-np.inf, np.inf, shape=(core.observation_size,), dtype=np.float32)
    images = getattr(core, "images", None)
    if images is None:
        return state
    boxes = {
        c: spaces.Box(low, high, shape=shape, dtype=dtype) for c, (shape, dtype, low, high) in images.spaces().items()
    }
    return spaces.Dict({"state": state, **boxes})


def agent_observation(core, observation: np.ndarray, agent: int):
    """Agent ``agent``'s observation of env 0 from the core's ``observation`` [K, D] (and its images)."""
    state = np.asarray(observation[agent], dtype=np.float32)
    images = getattr(core, "images", None)
    if images is None:
        return state
    return {"state": state, **{c: image[0, agent].copy() for c, image in images.latest.items()}}
