"""The live view (avist_ma/ros/live.py): a WebSocket client on localhost speaks the Foxglove protocol to the server,
subscribes to /tf, decodes the CDR it gets and finds the same poses as a rollout of the same seed; the server stops
by itself once its episode is flown."""

import json
import struct
import threading
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("foxglove")
pytest.importorskip("rosbags")
sync_client = pytest.importorskip("websockets.sync.client")

from avist_ma.envs import EnvConfig  # noqa: E402
from avist_ma.envs.factory import build_core  # noqa: E402
from avist_ma.eval import rollout  # noqa: E402
from avist_ma.eval.policies import make_policy  # noqa: E402
from avist_ma.ros.live import serve  # noqa: E402
from avist_ma.ros.messages import typestore  # noqa: E402

CFG = EnvConfig(task="inspect", target="venus_express", n_agents=2, episode_seconds=3.0, auto_reset=False)
MESSAGE_DATA = 1  # the protocol's binary opcode for a message: opcode, subscription id u32, log time u64, payload


def test_a_client_receives_tf_that_matches_the_rollout_and_the_server_stops_by_itself():
    env = build_core(CFG, n_envs=1, seed=5)
    ready, box = threading.Event(), {}

    def run():
        box["flown"] = serve(
            env,
            make_policy("controller"),
            port=0,
            speed=30.0,
            episodes=1,
            wait_for_client=20.0,
            on_ready=lambda port: (box.setdefault("port", port), ready.set()),
        )

    server = threading.Thread(target=run, daemon=True)
    server.start()
    assert ready.wait(20.0)
    received = []
    with sync_client.connect(f"ws://127.0.0.1:{box['port']}", subprotocols=["foxglove.sdk.v1"]) as ws:
        channels = {}
        while "/tf" not in channels:
            message = json.loads(ws.recv(timeout=10.0))
            if message["op"] == "advertise":
                channels |= {c["topic"]: c for c in message["channels"]}
        assert channels["/tf"]["encoding"] == "cdr" and channels["/tf"]["schemaName"] == "tf2_msgs/msg/TFMessage"
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channels["/tf"]["id"]}]}))
        while len(received) < 5:
            frame = ws.recv(timeout=10.0)
            if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                _, subscription, log_time = struct.unpack_from("<BIQ", frame)
                tf = typestore().deserialize_cdr(frame[13:], "tf2_msgs/msg/TFMessage")
                received.append((subscription, log_time, tf))
    server.join(timeout=30.0)
    assert not server.is_alive() and box["flown"] == 1
    env.close()

    reference_env = build_core(CFG, n_envs=1, seed=5)
    traj = rollout(reference_env, make_policy("controller"), reset=False)  # eval's episode of the seed
    reference_env.close()
    for step, (subscription, log_time, tf) in enumerate(received):
        assert subscription == 7 and log_time == round(traj.time[step, 0] * 1e9)
        assert [t.child_frame_id for t in tf.transforms] == ["cubesat_0/base_link", "cubesat_1/base_link"]
        for k, t in enumerate(tf.transforms):
            p = t.transform.translation
            np.testing.assert_allclose([p.x, p.y, p.z], traj.position[step, 0, k], atol=1e-12)


def test_bad_arguments_are_clear_errors():
    env = build_core(replace(CFG, episode_seconds=1.0), n_envs=1, seed=0)
    try:
        with pytest.raises(ValueError, match="episodes must be >= 0"):
            serve(env, make_policy("controller"), port=0, episodes=-1)
        with pytest.raises(ValueError, match="speed must be positive"):
            serve(env, make_policy("controller"), port=0, speed=0.0, wait_for_client=0)
        assert serve(env, make_policy("controller"), port=0, speed=float("inf"), episodes=2, wait_for_client=0) == 2
    finally:
        env.close()
    auto = build_core(replace(CFG, auto_reset=True, episode_seconds=1.0), n_envs=1, seed=0)
    try:
        with pytest.raises(ValueError, match="auto_reset=False"):
            serve(auto, make_policy("controller"), port=0)
    finally:
        auto.close()
