"""Where an episode's CDR messages go: a ROS 2 bag (MCAP), a Foxglove WebSocket server, or a live ROS 2 graph.

Each sink takes ``add(topic)`` once a topic and ``write(topic_name, stamp_ns, data)`` for each message; the bytes
are the same CDR in all three, serialized once by :mod:`avist_ma.ros.messages`.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from avist_ma.ros.messages import Topic, msgdef, typestore


def check_bag_path(path: str | Path) -> Path:
    """Fail before an episode runs where the bag cannot be written: an existing bag (never overwritten) or a
    folder that cannot be made or written."""
    path = Path(path)
    if path.exists():
        raise FileExistsError(f"a bag (or other file) already exists at {path}; remove it or record elsewhere")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path.parent):
            pass
    except OSError as exc:
        raise PermissionError(f"cannot write a bag into {path.parent}: {exc.strerror or exc}") from None
    return path


def _qos(latched: bool):
    """What ``ros2 bag play`` offers: transient local, depth 1 for latched topics (as tf2's static broadcaster),
    volatile, depth 10 otherwise; reliable both."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(sec=0, nsec=0)
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=1 if latched else 10,
        reliability=QosReliability.RELIABLE,
        durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
        deadline=zero,
        lifespan=zero,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=zero,
        avoid_ros_namespace_conventions=False,
    )


class BagSink:
    """A ROS 2 bag: a folder with ``metadata.yaml`` and one MCAP file (rosbag2 format 9, as ROS 2 Jazzy writes)."""

    def __init__(self, path: str | Path) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = check_bag_path(path)
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections = {}

    def add(self, topic: Topic) -> None:
        self.connections[topic.name] = self.writer.add_connection(
            topic.name, topic.msgtype, typestore=typestore(), offered_qos_profiles=[_qos(topic.latched)]
        )

    def write(self, name: str, stamp_ns: int, data: bytes) -> None:
        self.writer.write(self.connections[name], stamp_ns, data)

    def close(self) -> None:
        self.writer.close()


class FoxgloveSink:
    """Channels on a Foxglove WebSocket server (foxglove-sdk): ``ros2msg`` schemas, CDR messages, as
    foxglove_bridge serves a ROS 2 graph. A latched topic's last message is sent again to each new subscriber."""

    def __init__(self, host: str = "127.0.0.1", port: int = 8765) -> None:
        try:
            import foxglove
            from foxglove.websocket import Capability
        except ImportError as exc:
            raise RuntimeError("the live view needs foxglove-sdk: pip install 'avist_ma[ros]'") from exc
        self._foxglove = foxglove
        self.context = foxglove.Context()
        self.channels, self.latched, self.subscribed = {}, {}, 0
        sink = self

        class Listener(foxglove.ServerListener):
            def on_subscribe(self, client, channel) -> None:
                sink.subscribed += 1
                last = sink.latched.get(channel.topic)
                if last is not None:
                    sink.channels[channel.topic].log(last[1], log_time=last[0])

        self.server = foxglove.start_server(
            name="avist_ma",
            host=host,
            port=port,
            context=self.context,
            server_listener=Listener(),
            capabilities=[Capability.Time],
            supported_encodings=["cdr"],
        )

    @property
    def port(self) -> int:
        return self.server.port

    def add(self, topic: Topic) -> None:
        schema = self._foxglove.Schema(name=topic.msgtype, encoding="ros2msg", data=msgdef(topic.msgtype).encode())
        self.channels[topic.name] = self._foxglove.Channel(
            topic.name, schema=schema, message_encoding="cdr", context=self.context
        )
        if topic.latched:
            self.latched[topic.name] = None

    def write(self, name: str, stamp_ns: int, data: bytes) -> None:
        if name in self.latched:
            self.latched[name] = (stamp_ns, data)
        self.channels[name].log(data, log_time=stamp_ns)

    def broadcast_time(self, stamp_ns: int) -> None:
        self.server.broadcast_time(stamp_ns)

    def close(self) -> None:
        self.server.stop()


class RclpySink:
    """Publishers on a running ROS 2 graph, where rclpy is installed (a sourced ROS 2): the same CDR bytes,
    published raw, so that ``/tf`` reaches tf2 and RViz live."""

    def __init__(self, node_name: str = "avist_ma") -> None:
        try:
            import rclpy
            from rclpy.qos import DurabilityPolicy, QoSProfile
            from rosidl_runtime_py.utilities import get_message
        except ImportError as exc:
            raise RuntimeError(
                "ros=true needs rclpy from a sourced ROS 2 installation, which this Python cannot import; "
                "record a bag instead (avist-ma eval ... record=true) and play it with `ros2 bag play`"
            ) from exc
        self._rclpy, self._get_message = rclpy, get_message
        self._qos = lambda latched: QoSProfile(
            depth=1 if latched else 10,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        rclpy.init()
        self.node = rclpy.create_node(node_name)
        self.publishers = {}

    def add(self, topic: Topic) -> None:
        msg_class = self._get_message(topic.msgtype)
        self.publishers[topic.name] = self.node.create_publisher(msg_class, topic.name, self._qos(topic.latched))

    def write(self, name: str, stamp_ns: int, data: bytes) -> None:
        self.publishers[name].publish(data)  # rclpy publishes serialized bytes as they are

    def close(self) -> None:
        self.node.destroy_node()
        self._rclpy.shutdown()
