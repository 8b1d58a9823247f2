"""Keep numpy's BLAS on one thread while an env steps: MuJoCo's rollout threads own the cores.

A matrix product big enough for OpenBLAS to thread (the coverage culling's cameras x patches
products are) wakes its worker threads, which then busy-wait for more work and take a core
from the rollout that follows. Single-threaded, those products cost tens of microseconds
more, and the next physics step runs at full speed (on 2 cores the inspect step's rollout
takes about 40 % less time).
"""

from __future__ import annotations

from contextlib import AbstractContextManager

from threadpoolctl import ThreadpoolController

_controller: ThreadpoolController | None = None


def single_threaded_blas() -> AbstractContextManager:
    """A context in which every BLAS library loaded in the process runs on one thread (restored on exit)."""
    global _controller
    if _controller is None:  # found once: scanning the loaded libraries takes milliseconds
        _controller = ThreadpoolController()
    return _controller.limit(limits=1, user_api="blas")
