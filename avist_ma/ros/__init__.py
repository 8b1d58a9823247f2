"""ROS 2 interface: episodes as ROS 2 bags (rosbags, MCAP, standard messages), a live Foxglove WebSocket view, and an
optional rclpy publisher. Needs the ``ros`` extra: ``pip install 'avist_ma[ros]'``."""

from avist_ma.ros.recorder import EpisodeRecorder, record_rollout
from avist_ma.ros.sinks import check_bag_path

__all__ = ["EpisodeRecorder", "check_bag_path", "record_rollout"]
