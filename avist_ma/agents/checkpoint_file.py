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
