"""avist_ma: multi-agent CubeSat inspection environments around space-station meshes."""

import os

# Offscreen rendering is the norm here (servers, CI): MuJoCo reads this when it is imported.
# A user who wants a window sets MUJOCO_GL=glfw before importing avist_ma.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"


def make(*args, **kwargs):
    """Build an env from the Hydra configs or keyword overrides (see :func:`avist_ma.envs.adapters.make`)."""
    from avist_ma.envs.adapters import make as _make

    return _make(*args, **kwargs)
