"""A live view: fly a policy and serve the episode's topics over the Foxglove WebSocket protocol as it flies.

Open Foxglove, choose "Open connection", "Foxglove WebSocket", ``ws://127.0.0.1:8765``. The topics and frames are
the bag's (:mod:`avist_ma.ros.messages`); the server also broadcasts the simulated time, so Foxglove's clock is the
episode's. With ``ros=True`` the same messages go to a running ROS 2 graph through rclpy as well.
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from avist_ma.eval.policies import policy_actions
from avist_ma.ros.recorder import EpisodeRecorder
from avist_ma.ros.sinks import FoxgloveSink, RclpySink


class RealTime:
    """Sleeps so that simulated time runs ``speed`` times as fast as the wall clock (``inf``: no waiting), and
    tells the Foxglove server the time."""

    def __init__(self, sink: FoxgloveSink, speed: float) -> None:
        if not (speed > 0):
            raise ValueError(f"speed must be positive (inf: as fast as it computes), got {speed}")
        self.sink, self.speed = sink, float(speed)
        self.start_wall, self.start_stamp = None, 0

    def __call__(self, stamp_ns: int) -> None:
        if self.start_wall is None:
            self.start_wall, self.start_stamp = time.perf_counter(), stamp_ns
        wait = self.start_wall + (stamp_ns - self.start_stamp) * 1e-9 / self.speed - time.perf_counter()
        if np.isfinite(wait) and wait > 0:
            time.sleep(wait)
        self.sink.broadcast_time(stamp_ns)


def serve(
    env,
    policy,
    host: str = "127.0.0.1",
    port: int = 8765,
    speed: float = 1.0,
    episodes: int = 0,
    wait_for_client: float | None = None,
    ros: bool = False,
    rate: float | None = None,
    coverage_period: float = 5.0,
    on_ready=None,
) -> int:
    """Fly ``policy`` on ``env`` (auto-reset off) for ``episodes`` episodes (0: until interrupted), env 0 served
    live. ``wait_for_client``: seconds to wait for a first subscriber before flying (None: forever, 0: none).
    ``on_ready(port)`` runs once the server listens. Returns the number of episodes flown."""
    if env.config.auto_reset:
        raise ValueError("the live view needs an env built with auto_reset=False (one episode at a time)")
    if episodes < 0:
        raise ValueError(f"episodes must be >= 0 (0: until interrupted), got {episodes}")
    sinks = [RclpySink()] if ros else []  # its clear error before a server starts
    sink = FoxgloveSink(host, port)
    sinks.append(sink)
    try:
        recorder = EpisodeRecorder(env, sinks, rate=rate, coverage_period=coverage_period, pace=RealTime(sink, speed))
        recorder.add_topics()  # advertised now, so that a client can subscribe before the first episode
        if on_ready is not None:
            on_ready(sink.port)
        started = time.perf_counter()
        while wait_for_client != 0 and sink.subscribed == 0:
            if wait_for_client is not None and time.perf_counter() - started > wait_for_client:
                break
            time.sleep(0.02)
        offset, flown = 0.0, 0
        for episode in itertools.count():
            if episodes and episode >= episodes:
                break
            obs = env.observe() if episode == 0 else env.reset()  # the first: the built env's, as eval flies it
            if hasattr(policy, "reset"):
                policy.reset()
            recorder.time_offset = offset
            recorder.start(add_topics=False)
            try:
                for _ in range(env.max_steps):
                    obs = env.step(policy_actions(policy, env, obs)).observation
            finally:
                recorder.detach()
            offset = recorder.time_offset + (env.max_steps + 1) * env.step_seconds
            flown += 1
        return flown
    finally:
        for s in sinks:
            s.close()
