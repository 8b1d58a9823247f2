"""Stop a training loop cleanly on SIGINT (Ctrl-C) or SIGTERM: after the current step, with a checkpoint.

Without it a signal ends the process mid-step and the run resumes from its last ``save_every``
checkpoint; with it the loop sees the request, finishes the step, writes ``checkpoint.pt`` and
raises, so nothing done is lost. Python delivers signals to the main thread only, so elsewhere
(and when the run has no folder to checkpoint to) the caller's handling is left as it is.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable
from contextlib import contextmanager


@contextmanager
def stop_on_signal(request: Callable[[str], None], enabled: bool = True):
    """Inside, SIGINT and SIGTERM call ``request(signal_name)`` instead of ending the process; the previous handlers
    return on exit."""
    if not enabled or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {
        s: signal.signal(s, lambda signum, frame: request(signal.Signals(signum).name))
        for s in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def stopped(signal_name: str, agent_steps: int, checkpoint) -> KeyboardInterrupt:
    """The error a stopped ``train`` raises once its checkpoint is written."""
    return KeyboardInterrupt(
        f"training stopped by {signal_name} at {agent_steps:,} agent-steps; {checkpoint} holds it: resume from there"
    )
