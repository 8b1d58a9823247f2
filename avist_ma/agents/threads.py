"""Act on one torch thread while the env steps (PPO's collection loop).

A forward pass on two threads leaves torch's idle OpenMP workers spinning for a while after
it, on the cores the physics rollout that follows needs: at 64 envs x 4 agents on 2 cores the
env step took 30 % longer (measured with PPO: 40 iterations of ``track``, env.step 4.5-4.8 s
-> 3.1-3.4 s). Learning updates, with the env idle, keep every thread. Dreamer's acting (a
recurrent model, heavier per row) measured no faster on one thread, so it keeps both.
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
