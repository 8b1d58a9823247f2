"""Act on one torch thread while the env steps (PPO's collection loop).

A forward pass on two threads leaves torch's idle OpenMP workers spinning for a while after
it, on the cores the physics rollout that follows needs, and on a small CPU the env step
slows by about a third. Learning updates, with the env idle, keep every thread. Dreamer's
acting (a recurrent model, heavier per row) is no faster on one thread, so it keeps both.
"""

from __future__ import annotations

from contextlib import contextmanager

import torch


@contextmanager
def one_torch_thread():
    """torch runs on one intra-op thread inside; the previous count is restored on exit."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)
