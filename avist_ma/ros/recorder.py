"""Record any rollout as ROS 2 messages: the recorder watches every control step of the batched core (at the
decision level too, where one decision is many control steps) and hands the messages to its sinks."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from avist_ma.ros.messages import EpisodeTopics, serialize
from avist_ma.ros.sinks import BagSink, check_bag_path


class EpisodeRecorder:
    """Writes one env's episode (``env_index``) to ``sinks`` at ``rate`` Hz of simulated time (default: every control
    step; a rate is rounded to a whole number of control steps). ``start`` writes the latched messages and the
    current state, then every ``1 / rate`` s the state as the core reaches it; ``finish`` writes the last state and
    the mesh coloured by views, and closes the sinks (``detach`` does the same but leaves them open).
    ``time_offset`` (s) shifts every stamp (the live view plays episodes one after another)."""

    def __init__(
        self,
        env,
        sinks,
        rate: float | None = None,
        coverage_period: float = 5.0,
        env_index: int = 0,
        pace=None,
    ) -> None:
        self.core = getattr(env, "core", env)  # the decision level steps its core
        self.topics = EpisodeTopics(self.core, env_index, coverage_period)
        control_rate = 1.0 / self.core.world.control_dt
        rate = control_rate if rate is None else float(rate)
        if not (np.isfinite(rate) and 0 < rate <= control_rate * (1 + 1e-9)):
            raise ValueError(f"record.rate must lie in (0, {control_rate:g}] Hz (the control rate), got {rate}")
        self.every = max(1, int(round(control_rate / rate)))
        self.sinks = list(sinks)
        self.pace = pace
        """``pace(stamp_ns)``, if given, runs after each state written (the live view keeps to real time)."""
        self._last = None  # step count of the last state written

    @property
    def time_offset(self) -> float:
        return self.topics.offset_ns * 1e-9

    @time_offset.setter
    def time_offset(self, seconds: float) -> None:
        self.topics.offset_ns = int(round(seconds * 1e9))

    def _write(self, messages) -> None:
        stamp = self.topics.stamp()
        for name, message in messages:
            data = serialize(message)
            for sink in self.sinks:
                sink.write(name, stamp, data)

    def add_topics(self) -> None:
        for sink in self.sinks:
            for topic in self.topics.topics:
                sink.add(topic)

    def start(self, add_topics: bool = True) -> EpisodeRecorder:
        """Write the latched messages and the current state, and watch the core's steps from now on."""
        if add_topics:
            self.add_topics()
        self._write(self.topics.static())
        self.record()
        self.core.step_observers.append(self)
        return self

    def record(self) -> None:
        self._write(self.topics.step())
        self._last = int(self.core.world.step_count[self.topics.i])
        if self.pace is not None:
            self.pace(self.topics.stamp())

    def __call__(self, core) -> None:
        """The core's step observer: write every ``every``-th control step."""
        if int(core.world.step_count[self.topics.i]) - self._last >= self.every:
            self.record()

    def detach(self) -> None:
        if self in self.core.step_observers:
            self.core.step_observers.remove(self)
        if int(self.core.world.step_count[self.topics.i]) != self._last:
            self.record()  # the last state, off the rate's grid
        self._write(self.topics.final())

    def finish(self) -> None:
        self.detach()
        for sink in self.sinks:
            sink.close()

    def __enter__(self) -> EpisodeRecorder:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.finish()


def record_rollout(
    env,
    policy,
    path: str | Path,
    steps: int | None = None,
    reset: bool = True,
    rate: float | None = None,
    coverage_period: float = 5.0,
    env_index: int = 0,
):
    """Roll ``policy`` out on ``env`` (auto-reset off) for one episode as :func:`avist_ma.eval.rollout` does, and
    record env ``env_index`` into a ROS 2 bag at ``path`` (a new folder; an existing one is an error). Returns the
    trajectory. The bag is closed whatever happens, so an episode cut short keeps what it recorded."""
    from avist_ma.eval.rollout import rollout

    check_bag_path(path)
    if env.config.auto_reset:
        raise ValueError("record_rollout needs an env built with auto_reset=False (one episode per env)")
    if reset:
        env.reset()
    recorder = EpisodeRecorder(env, [], rate=rate, coverage_period=coverage_period, env_index=env_index)
    recorder.sinks.append(BagSink(path))
    with recorder:
        return rollout(env, policy, steps=steps, reset=False)
