"""Reading a checkpoint file, whichever learner wrote it, with an error that names the problem."""

from __future__ import annotations

from pathlib import Path

import torch


def load_file(path: str | Path):
    """What ``torch.save`` wrote at ``path``; a clear error when there is nothing or it is unreadable."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    try:
        return torch.load(path, weights_only=False, map_location="cpu")
    except Exception as exc:
        raise ValueError(f"{path} is not a readable checkpoint: {exc}") from exc


def load_learner_file(path: str | Path, wrote, learner: str, label: str = ""):
    """:func:`load_file`, then a clear error unless ``wrote(state)``: the file is this learner's."""
    path = Path(path)
    state = load_file(path)
    if not wrote(state):
        kind = f"{label} " if label else ""
        raise ValueError(f"{path} is not an avist_ma {kind}checkpoint (written by `avist-ma train agent={learner}`)")
    return state
