"""The one-line training progress bar every learner shows: in its own units, or in seconds of a wall-clock budget."""

from __future__ import annotations


def progress_bar(desc: str, total: int, unit: str, wall_seconds: float | None = None):
    """A tqdm bar over ``total`` ``unit``s (agent-steps are shown scaled: 1.2M), or over ``wall_seconds`` when given."""
    from tqdm import tqdm

    if wall_seconds is None:
        return tqdm(total=total, desc=desc, unit=unit, unit_scale=unit == "step", dynamic_ncols=True, mininterval=1.0)
    return tqdm(
        total=float(wall_seconds),
        desc=desc,
        unit="s",
        dynamic_ncols=True,
        mininterval=1.0,
        bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s{postfix}",
    )
