"""What every learner's training shares: the device, the progress bar, stopping on a signal, reading checkpoint
files, acting on one torch thread.

The device (``agent.device``): ``auto`` (CUDA where torch sees it, else the CPU), ``cpu``, ``cuda`` or ``cuda:N``. The
env stays numpy on the CPU; observations cross to the learner's device once a step and actions come back once.
Checkpoints are read onto the CPU (``map_location``) and then moved, so one written on any device loads on any other.

Stopping: SIGINT (Ctrl-C) or SIGTERM ends a training loop cleanly, after the current step and with its checkpoint
written. Without it a signal ends the process mid-step and the run resumes from its last ``save_every`` checkpoint;
with it the loop sees the request, finishes the step, writes ``checkpoint.pt`` and raises :class:`TrainingStopped`,
so nothing done is lost. Python delivers signals to the main thread only, so elsewhere (and when the run has no folder
to checkpoint to) the caller's handling is left as it is.

One torch thread: a forward pass on two threads leaves torch's idle OpenMP workers spinning for a while after it, on
the cores the physics rollout that follows needs, and on a small CPU the env step slows by about a third. Learning
updates, with the env idle, keep every thread.
"""

from __future__ import annotations

import re
import signal
import threading
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import torch

CHECKPOINT_FORMAT = 1
"""The layout version of the checkpoints this package's learners write."""


DEVICES = "auto, cpu, cuda or cuda:N"


def resolve_device(device: str | None = "auto", key: str = "agent.device") -> torch.device:
    """The torch device ``key`` names: ``auto`` (or None) is CUDA where torch sees a GPU, else the CPU; ``cuda`` or
    ``cuda:N`` without that GPU is a ValueError naming ``key``."""
    name = "auto" if device is None else str(device).strip().lower()
    if name == "auto":
        return torch.device("cuda", 0) if torch.cuda.is_available() else torch.device("cpu")
    if name == "cpu":
        return torch.device("cpu")
    if not re.fullmatch(r"cuda(:\d+)?", name):
        raise ValueError(f"{key} must be one of {DEVICES}, got {device!r}")
    if not torch.cuda.is_available():
        built = f"built for CUDA {torch.version.cuda}" if torch.version.cuda else "a CPU-only build"
        raise ValueError(
            f"{key}={device}: torch sees no CUDA device here (torch {torch.__version__}, {built}); use "
            f"{key}=cpu or {key}=auto"
        )
    index = int(name.partition(":")[2] or 0)
    if index >= torch.cuda.device_count():
        raise ValueError(f"{key}={device}: there are {torch.cuda.device_count()} CUDA device(s), numbered from 0")
    return torch.device("cuda", index)


class HostToDevice:
    """Copies numpy arrays to ``device`` once a step: through a reused pinned buffer per name on CUDA (an
    asynchronous copy), as a plain view on the CPU (no copy at all)."""

    def __init__(self, device: torch.device) -> None:
        self.device = torch.device(device)
        self._pinned: dict[str, torch.Tensor] = {}

    def __call__(self, name: str, array, dtype: torch.dtype = torch.float32) -> torch.Tensor:
        host = torch.as_tensor(array, dtype=dtype)
        if self.device.type != "cuda":
            return host
        buffer = self._pinned.get(name)
        if buffer is None or buffer.shape != host.shape or buffer.dtype != host.dtype:
            buffer = self._pinned[name] = torch.empty(host.shape, dtype=host.dtype, pin_memory=True)
        buffer.copy_(host)
        # the copy is queued on the device's stream, ahead of the forward pass that reads it; the buffer is written
        # again only after that pass's actions came back to the host, which waits for the stream
        return buffer.to(self.device, non_blocking=True)


class TrainingStopped(KeyboardInterrupt):
    """Training ended early on SIGINT or SIGTERM, with its checkpoint written (a KeyboardInterrupt, so that code
    that handles Ctrl-C goes on handling it)."""

    def __init__(self, signal_name: str, agent_steps: int, checkpoint: str | Path) -> None:
        self.signal_name, self.agent_steps, self.checkpoint = signal_name, int(agent_steps), Path(checkpoint)
        super().__init__(
            f"training stopped by {signal_name} at {agent_steps:,} agent-steps; {checkpoint} holds it: resume from "
            f"there"
        )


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


@contextmanager
def one_torch_thread():
    """torch runs on one intra-op thread inside; the previous count is restored on exit."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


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


def written_by(algo: str) -> Callable[[object], bool]:
    """The registry's ``wrote(state)`` for learner ``algo``: a checkpoint of this package's format, by that learner."""

    def wrote(state) -> bool:
        return isinstance(state, dict) and state.get("algo") == algo and state.get("format") == CHECKPOINT_FORMAT

    wrote.__doc__ = f"Whether a loaded checkpoint file is a {algo} one of this package."
    return wrote


def agent_settings(agent: dict, defaults: dict) -> dict:
    """The ``agent`` block (less its ``name``) over ``defaults``; a ValueError naming any unknown ``agent.<key>``."""
    agent = {k: v for k, v in dict(agent).items() if k != "name"}
    unknown = sorted(set(agent) - set(defaults))
    if unknown:
        raise ValueError(f"agent: unknown key(s) {[f'agent.{k}' for k in unknown]}; allowed: {sorted(defaults)}")
    return {**defaults, **agent}


def integer_setting(settings: dict, key: str, low: int) -> int:
    """``settings[key]`` as an int; a ValueError naming ``agent.<key>`` unless it is an integer >= ``low``."""
    value = settings[key]
    if value is None or isinstance(value, bool) or int(value) != value or value < low:
        raise ValueError(f"agent.{key} must be an integer >= {low}, got {value!r}")
    return int(value)


def checkpoint_summary(state: dict) -> dict:
    """The registry's summary of a loaded checkpoint: its env config, history and agent-steps."""
    return {"env": state["env"], "history": state["history"], "agent_steps": int(state["agent_steps"])}
