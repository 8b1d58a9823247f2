"""An episode as ROS 2 messages: the TF tree, the target's mesh as a marker, goals, thrust, coverage, collisions.

Frames follow REP 103/105: ``world`` is the env's world frame (the target's Hill frame where ``env.world.orbit``
is on, so the target never moves in it and ``world -> target`` is static), ``target`` the target's mesh frame,
``<agent>/base_link`` each craft's body frame (at its centre of mass, x forward along the camera's boresight),
``<agent>/camera_optical`` its camera in optical axes (z along the boresight, x right, y down). Agents are named as
the PettingZoo adapter names them (``cubesat_0`` ...). Messages are rosbags' dataclasses of ROS 2 Jazzy's standard
types; :func:`serialize` turns one into CDR bytes, which every sink (bag, Foxglove, rclpy) carries unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
from scipy.spatial.transform import Rotation

from avist_ma.sim.rotations import quat_to_matrix

CAMERA_TO_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
"""The optical frame's axes (columns) in the camera frame (x boresight, y left, z up): x right, y down, z ahead."""

OVERLAY_LIFT = 0.02
"""m: the coverage overlay's triangles sit this far out along each face's normal, above the mesh marker."""


@dataclass(frozen=True)
class Topic:
    name: str
    msgtype: str
    latched: bool = False
    """Transient-local (``/tf_static``, the mesh): a late subscriber gets the last message."""


@cache
def typestore():
    """ROS 2 Jazzy's message types (rosbags; no ROS installation needed)."""
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError as exc:
        raise RuntimeError("ROS 2 bags and views need rosbags: pip install 'avist_ma[ros]'") from exc
    return get_typestore(Stores.ROS2_JAZZY)


def msg(msgtype: str, **fields):
    """One message of the standard type ``msgtype`` (e.g. ``geometry_msgs/msg/Point``)."""
    return typestore().types[msgtype](**fields)


def serialize(message) -> bytes:
    return bytes(typestore().serialize_cdr(message, message.__msgtype__))


def msgdef(msgtype: str) -> str:
    """The concatenated ``ros2msg`` definition of ``msgtype`` (what bags and Foxglove channels carry as schema)."""
    return typestore().generate_msgdef(msgtype, ros_version=2)[0]


def header(stamp_ns: int, frame: str):
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return msg(
        "std_msgs/msg/Header", stamp=msg("builtin_interfaces/msg/Time", sec=sec, nanosec=nanosec), frame_id=frame
    )


def quaternion_xyzw(rotation: np.ndarray) -> np.ndarray:
    """ROS's (x, y, z, w) of body-to-parent rotation matrices [..., 3, 3]."""
    return Rotation.from_matrix(np.asarray(rotation).reshape(-1, 3, 3)).as_quat().reshape(*np.shape(rotation)[:-2], 4)


def transform(stamp_ns: int, parent: str, child: str, position, xyzw):
    p, q = np.asarray(position, dtype=float), np.asarray(xyzw, dtype=float)
    return msg(
        "geometry_msgs/msg/TransformStamped",
        header=header(stamp_ns, parent),
        child_frame_id=child,
        transform=msg(
            "geometry_msgs/msg/Transform",
            translation=msg("geometry_msgs/msg/Vector3", x=p[0], y=p[1], z=p[2]),
            rotation=msg("geometry_msgs/msg/Quaternion", x=q[0], y=q[1], z=q[2], w=q[3]),
        ),
    )


def pose(position, xyzw):
    p, q = np.asarray(position, dtype=float), np.asarray(xyzw, dtype=float)
    return msg(
        "geometry_msgs/msg/Pose",
        position=msg("geometry_msgs/msg/Point", x=p[0], y=p[1], z=p[2]),
        orientation=msg("geometry_msgs/msg/Quaternion", x=q[0], y=q[1], z=q[2], w=q[3]),
    )


def multi_array(msgtype: str, values: np.ndarray, label: str, dtype):
    values = np.asarray(values, dtype=dtype).reshape(-1)
    layout = msg(
        "std_msgs/msg/MultiArrayLayout",
        dim=[msg("std_msgs/msg/MultiArrayDimension", label=label, size=len(values), stride=len(values))],
        data_offset=0,
    )
    return msg(msgtype, layout=layout, data=values)


IMAGE_ENCODINGS = {"depth": "32FC1", "seen": "mono8", "segmentation": "mono8", "rgb": "rgb8"}
"""``sensor_msgs/Image`` encodings of the camera channels (seen: 0 or 255; segmentation: the labels)."""


def image(stamp_ns: int, frame: str, pixels: np.ndarray, encoding: str):
    """A ``sensor_msgs/Image`` of ``pixels`` [H, W] or [H, W, 3], row 0 at the top (as the optical frame's y)."""
    data = np.ascontiguousarray(pixels)
    h, w = data.shape[:2]
    return msg(
        "sensor_msgs/msg/Image",
        header=header(stamp_ns, frame),
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=0,
        step=data.strides[0],
        data=data.view(np.uint8).reshape(-1),
    )


def camera_info(stamp_ns: int, frame: str, size: int, hfov_deg: float, vfov_deg: float):
    """The pinhole of a ``size`` x ``size`` image spanning ``hfov_deg`` x ``vfov_deg`` (pixel centres at whole
    coordinates, the optical axis through the image's centre), no distortion."""
    fx = size / 2 / np.tan(np.deg2rad(hfov_deg) / 2)
    fy = size / 2 / np.tan(np.deg2rad(vfov_deg) / 2)
    c = (size - 1) / 2
    return msg(
        "sensor_msgs/msg/CameraInfo",
        header=header(stamp_ns, frame),
        height=size,
        width=size,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=np.array([fx, 0, c, 0, fy, c, 0, 0, 1.0]),
        r=np.eye(3).reshape(-1),
        p=np.array([fx, 0, c, 0, 0, fy, c, 0, 0, 0, 1.0, 0]),
        binning_x=0,
        binning_y=0,
        roi=msg("sensor_msgs/msg/RegionOfInterest", x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
    )


def triangle_marker(stamp_ns: int, frame: str, ns: str, marker_id: int, triangles: np.ndarray, rgb: np.ndarray):
    """A ``TRIANGLE_LIST`` marker of ``triangles`` [F, 3, 3] (m, in ``frame``), face colours ``rgb`` [F, 3] uint8."""
    t = msg
    points = [t("geometry_msgs/msg/Point", x=x, y=y, z=z) for x, y, z in np.asarray(triangles, float).reshape(-1, 3)]
    face_colors = [
        t("std_msgs/msg/ColorRGBA", r=r / 255.0, g=g / 255.0, b=b / 255.0, a=1.0) for r, g, b in np.asarray(rgb, float)
    ]
    return t(
        "visualization_msgs/msg/Marker",
        header=header(stamp_ns, frame),
        ns=ns,
        id=int(marker_id),
        type=11,  # TRIANGLE_LIST
        action=0,  # ADD (replaces a marker of the same ns and id)
        pose=pose(np.zeros(3), (0.0, 0.0, 0.0, 1.0)),
        scale=t("geometry_msgs/msg/Vector3", x=1.0, y=1.0, z=1.0),
        color=t("std_msgs/msg/ColorRGBA", r=1.0, g=1.0, b=1.0, a=1.0),
        lifetime=t("builtin_interfaces/msg/Duration", sec=0, nanosec=0),  # forever
        frame_locked=True,
        points=points,
        colors=[c for c in face_colors for _ in range(3)],  # one colour a vertex
        texture_resource="",
        texture=t("sensor_msgs/msg/CompressedImage", header=header(0, ""), format="", data=np.zeros(0, np.uint8)),
        uv_coordinates=[],
        text="",
        mesh_resource="",
        mesh_file=t("visualization_msgs/msg/MeshFile", filename="", data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False,
    )


class EpisodeTopics:
    """The messages of one env of a batch (``env_index``), read from the batched core at any step.

    ``static`` gives the latched ones (``/tf_static`` and the mesh, unseen), ``step`` what changes each control step
    (and, every ``coverage_period`` s of simulated time, the faces first seen since the last overlay), ``final``
    the mesh coloured by views per face at the end.
    """

    def __init__(self, core, env_index: int = 0, coverage_period: float = 5.0) -> None:
        if not 0 <= env_index < core.n_envs:
            raise ValueError(f"record env_index must lie in [0, {core.n_envs}), got {env_index}")
        if not (np.isfinite(coverage_period) and coverage_period > 0):
            raise ValueError(f"record.coverage_period must be a positive number of seconds, got {coverage_period}")
        self.core, self.i, self.coverage_period = core, int(env_index), float(coverage_period)
        self.agents = [f"cubesat_{k}" for k in range(core.n_agents)]
        self.coverage = core.coverage  # None without inspection
        self.topics = [
            Topic("/tf_static", "tf2_msgs/msg/TFMessage", latched=True),
            Topic("/tf", "tf2_msgs/msg/TFMessage"),
            Topic("/collisions", "std_msgs/msg/Int32MultiArray"),
        ]
        self.images = core.images  # None without env.images
        self._image_version = -1
        for a in self.agents:
            self.topics += [Topic(f"/{a}/goal", "geometry_msgs/msg/PoseStamped")]
            self.topics += [Topic(f"/{a}/thrust", "std_msgs/msg/Float64MultiArray")]
            for name in self._camera_topics():
                kind = "sensor_msgs/msg/CameraInfo" if name.endswith("camera_info") else "sensor_msgs/msg/Image"
                self.topics += [Topic(f"/{a}/camera/{name}", kind)]
        marker = "visualization_msgs/msg/Marker"
        if core.target is not None:
            self.topics += [Topic("/target/mesh", marker, latched=True)]
        if self.coverage is not None:
            self.topics += [Topic("/target/coverage_markers", marker)]
            self.topics += [Topic("/coverage", "std_msgs/msg/Float64MultiArray")]
            self._sent = np.zeros(len(self.coverage.mesh.faces), dtype=bool)
        self._next_overlay = 0.0
        self.offset_ns = 0
        """Added to every stamp (the live view plays episodes one after another)."""

    def _camera_topics(self) -> list[str]:
        """Per craft: ``image`` (RGB) with its ``camera_info``, and ``depth``, ``seen``, ``segmentation`` with
        ``depth/camera_info``, as ``env.images`` has them."""
        if self.images is None:
            return []
        channels = self.images.config.channels
        names = ["image", "camera_info"] if "rgb" in channels else []
        rays = [c for c in ("depth", "seen", "segmentation") if c in channels]
        return names + rays + (["depth/camera_info"] if rays else [])

    def camera(self, stamp: int) -> list[tuple[str, object]]:
        """Each craft's latest images, once a set (the decision level takes one a decision)."""
        if self.images is None or self.images.version == self._image_version:
            return []
        self._image_version = self.images.version
        cam, cfg, out = self.core.config.coverage.camera, self.images.config, []
        for k, a in enumerate(self.agents):
            frame = f"{a}/camera_optical"
            for channel, pixels in self.images.latest.items():
                pixels = pixels[self.i, k]
                if channel == "seen":
                    pixels = pixels * np.uint8(255)
                name = "image" if channel == "rgb" else channel
                out.append((f"/{a}/camera/{name}", image(stamp, frame, pixels, IMAGE_ENCODINGS[channel])))
            if "rgb" in cfg.channels:
                info = camera_info(stamp, frame, cfg.rgb_size, cam.hfov_deg, cam.vfov_deg)
                out.append((f"/{a}/camera/camera_info", info))
            if cfg.ray_channels:
                info = camera_info(stamp, frame, cfg.size, cam.hfov_deg, cam.vfov_deg)
                out.append((f"/{a}/camera/depth/camera_info", info))
        return out

    def stamp(self) -> int:
        """The env's simulated time (plus ``offset_ns``), ns."""
        w = self.core.world
        return self.offset_ns + int(round(float(w.step_count[self.i]) * w.control_dt * 1e9))

    def _triangles(self, faces: np.ndarray, lift: float = 0.0) -> np.ndarray:
        mesh = self.coverage.mesh
        return mesh.vertices[mesh.faces[faces]] + lift * mesh.normals[faces][:, None, :]

    def mesh_marker(self, stamp_ns: int, counts: np.ndarray | None = None):
        """The coverage mesh coloured by views per face (as the report's heatmap), or, without inspection, the
        target's own mesh in grey."""
        from avist_ma.coverage.export import count_colors

        if self.coverage is None:
            mesh = self.core.target.mesh
            rgb = np.full((len(mesh.faces), 3), 180, dtype=np.uint8)
            return triangle_marker(stamp_ns, "target", "target", 0, mesh.vertices[mesh.faces], rgb)
        every = np.arange(len(self.coverage.mesh.faces))
        return triangle_marker(stamp_ns, "target", "target", 0, self._triangles(every), count_colors(counts))

    def static(self) -> list[tuple[str, object]]:
        stamp, camera = self.stamp(), self.core.config.coverage.camera
        optical = quat_to_matrix(np.asarray(camera.mount_quaternion, dtype=float)) @ CAMERA_TO_OPTICAL
        tf = (
            [transform(stamp, "world", "target", np.zeros(3), (0.0, 0.0, 0.0, 1.0))]
            if self.core.target is not None
            else []
        )
        tf += [
            transform(stamp, f"{a}/base_link", f"{a}/camera_optical", camera.mount_position, quaternion_xyzw(optical))
            for a in self.agents
        ]
        out = [("/tf_static", msg("tf2_msgs/msg/TFMessage", transforms=tf))]
        self._image_version = -1  # a new episode publishes its first images
        if self.core.target is not None:
            out.append(("/target/mesh", self.mesh_marker(stamp, None if self.coverage is None else 0 * self._sent)))
        if self.coverage is not None:
            self._sent[:] = False
            self._next_overlay = stamp * 1e-9
        return out

    def step(self) -> list[tuple[str, object]]:
        core, i, stamp = self.core, self.i, self.stamp()
        w = core.world
        body = quaternion_xyzw(quat_to_matrix(w.quaternion[i]))
        goal = quaternion_xyzw(core.goal_rotation[i])
        tf = [transform(stamp, "world", f"{a}/base_link", w.position[i, k], body[k]) for k, a in enumerate(self.agents)]
        out = [("/tf", msg("tf2_msgs/msg/TFMessage", transforms=tf))]
        for k, a in enumerate(self.agents):
            goal_pose = pose(core.goal_position[i, k], goal[k])
            out.append(
                (f"/{a}/goal", msg("geometry_msgs/msg/PoseStamped", header=header(stamp, "world"), pose=goal_pose))
            )
            thrust = multi_array("std_msgs/msg/Float64MultiArray", w.thrust_fraction[i, k], "thruster", np.float64)
            out.append((f"/{a}/thrust", thrust))
        collided = multi_array("std_msgs/msg/Int32MultiArray", core.monitor.collided[i], "agent", np.int32)
        out.append(("/collisions", collided))
        out += self.camera(stamp)
        if self.coverage is not None:
            cov = self.coverage
            values = [cov.coverage()[i], cov.coverage_reachable()[i]]
            out.append(("/coverage", multi_array("std_msgs/msg/Float64MultiArray", values, "total,reachable", float)))
            if stamp * 1e-9 >= self._next_overlay - 1e-9:
                out += self.overlay(stamp)
                self._next_overlay = stamp * 1e-9 + self.coverage_period
        return out

    def overlay(self, stamp_ns: int) -> list[tuple[str, object]]:
        """The faces first seen since the last overlay, lifted off the mesh, as a new marker (ns ``coverage``)."""
        from avist_ma.coverage.export import count_colors

        new = np.flatnonzero(self.coverage.seen[self.i] & ~self._sent)
        if len(new) == 0:
            return []
        self._sent[new] = True
        counts = self.coverage.view_count[self.i][new]
        marker_id = int(self._sent.sum())  # grows with every overlay: earlier ones stay on
        marker = triangle_marker(
            stamp_ns, "target", "coverage", marker_id, self._triangles(new, OVERLAY_LIFT), count_colors(counts)
        )
        return [("/target/coverage_markers", marker)]

    def final(self) -> list[tuple[str, object]]:
        if self.coverage is None:
            return []
        return [("/target/mesh", self.mesh_marker(self.stamp(), self.coverage.view_count[self.i]))]
