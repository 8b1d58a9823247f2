"""Read a recorded bag back (rosbags, no ROS needed): its topics and counts, the TF tree over time, the target's
mesh marker; and draw the scene from the bag's own data (what RViz or Foxglove's 3D panel would show)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from avist_ma.ros.messages import OVERLAY_LIFT, typestore


@dataclass
class BagContents:
    path: Path
    topics: dict[str, tuple[str, int]]
    """topic -> (message type, message count)."""
    stamps: dict[str, np.ndarray] = field(default_factory=dict)
    """topic -> log times of its messages, s."""
    static: dict[str, tuple[str, np.ndarray, np.ndarray]] = field(default_factory=dict)
    """child frame -> (parent, translation [3], rotation (x, y, z, w)) from ``/tf_static``."""
    frames: dict[str, tuple[str, np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)
    """child frame -> (parent, times [T] s, translations [T, 3], rotations [T, 4]) from ``/tf``."""
    meshes: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)
    """Each ``/target/mesh`` marker: its time (s), triangles [F, 3, 3] m and face colours [F, 3] in [0, 1]."""
    overlays: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)
    """Each ``/target/coverage_markers`` marker, the same way."""
    coverage: tuple[np.ndarray, np.ndarray] | None = None
    """``/coverage``: times [T] s and (total, reachable) [T, 2]."""

    def summary(self) -> str:
        total = sum(n for _, n in self.topics.values())
        end = max((s[-1] for s in self.stamps.values() if len(s)), default=0.0)
        lines = [f"bag {self.path}: {total} messages over {end:.1f} s, {len(self.topics)} topics"]
        width = max(len(t) for t in self.topics) if self.topics else 0
        lines += [f"  {t:<{width}}  {n:>7}  {kind}" for t, (kind, n) in sorted(self.topics.items())]
        if self.coverage is not None:
            lines.append(f"  final coverage {self.coverage[1][-1, 0]:.3f} (reachable {self.coverage[1][-1, 1]:.3f})")
        return "\n".join(lines)

    @property
    def mesh(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The last mesh marker's triangles and colours (views per face at the end)."""
        return self.meshes[-1][1:] if self.meshes else None

    def mesh_at(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """What a playback shows at ``t``: the first mesh marker with the colours of the overlays published by then
        (each overlay face lies just off a mesh face: matched by centroid), or from the last mesh marker's time on,
        that marker."""
        if not self.meshes:
            return None
        if t >= self.meshes[-1][0] or not self.overlays:
            return self.mesh
        from scipy.spatial import cKDTree

        triangles, colors = self.meshes[0][1], self.meshes[0][2].copy()
        shown = [o for o in self.overlays if o[0] <= t]
        if shown:
            tri = np.concatenate([o[1] for o in shown])
            distance, face = cKDTree(triangles.mean(axis=1)).query(tri.mean(axis=1))
            on = distance <= OVERLAY_LIFT * 1.01
            colors[face[on]] = np.concatenate([o[2] for o in shown])[on]
        return triangles, colors

    def nearest_time(self, t: float | None) -> float:
        times = next(iter(self.frames.values()))[1] if self.frames else np.zeros(1)
        return float(times[-1] if t is None else times[np.argmin(np.abs(times - t))])


def _vec(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z])


def _quat(q) -> np.ndarray:
    return np.array([q.x, q.y, q.z, q.w])


def read_bag(path: str | Path) -> BagContents:
    """Everything :func:`draw_bag` and the tests read from a bag folder."""
    try:
        from rosbags.rosbag2 import Reader
    except ImportError as exc:
        raise RuntimeError("reading bags needs rosbags: pip install 'avist_ma[ros]'") from exc
    path = Path(path)
    if not (path / "metadata.yaml").is_file():
        raise FileNotFoundError(f"{path} is not a ROS 2 bag folder (no metadata.yaml in it)")
    ts = typestore()
    tf: dict[str, list] = {}
    with Reader(path) as reader:
        out = BagContents(path, {c.topic: (c.msgtype, c.msgcount) for c in reader.connections})
        stamps: dict[str, list] = {}
        coverage = []
        for conn, stamp, data in reader.messages():
            stamps.setdefault(conn.topic, []).append(stamp * 1e-9)
            if conn.topic in ("/tf", "/tf_static", "/target/mesh", "/target/coverage_markers", "/coverage"):
                message = ts.deserialize_cdr(data, conn.msgtype)
            if conn.topic == "/tf_static":
                for t in message.transforms:
                    out.static[t.child_frame_id] = (
                        t.header.frame_id,
                        _vec(t.transform.translation),
                        _quat(t.transform.rotation),
                    )
            elif conn.topic == "/tf":
                for t in message.transforms:
                    tf.setdefault(t.child_frame_id, []).append(
                        (t.header.frame_id, stamp * 1e-9, _vec(t.transform.translation), _quat(t.transform.rotation))
                    )
            elif conn.topic in ("/target/mesh", "/target/coverage_markers"):
                points = np.array([[p.x, p.y, p.z] for p in message.points]).reshape(-1, 3, 3)
                colors = np.array([[c.r, c.g, c.b] for c in message.colors[::3]])
                (out.meshes if conn.topic == "/target/mesh" else out.overlays).append((stamp * 1e-9, points, colors))
            elif conn.topic == "/coverage":
                coverage.append((stamp * 1e-9, *message.data))
    out.stamps = {k: np.array(v) for k, v in stamps.items()}
    for child, rows in tf.items():
        out.frames[child] = (rows[0][0], np.array([r[1] for r in rows]), np.array([r[2] for r in rows]),
                             np.array([r[3] for r in rows]))  # fmt: skip
    if coverage:
        c = np.array(coverage)
        out.coverage = c[:, 0], c[:, 1:]
    return out


def draw_bag(contents: BagContents, png: str | Path, time: float | None = None) -> Path:
    """At ``time`` (default: the end), as a playback shows it: the target's mesh marker with the coverage overlays
    published by then (at the end: coloured by views per face), each craft's path from ``/tf`` so far and its
    camera's optical axis from the TF tree (``/tf`` then ``/tf_static``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    at = contents.nearest_time(time)
    fig = plt.figure(figsize=(9, 7))
    ax = fig.add_subplot(projection="3d")
    if contents.meshes:
        tri, rgb = contents.mesh_at(at)
        ax.add_collection3d(Poly3DCollection(tri, facecolors=rgb, edgecolors="none", alpha=0.9))
        span = np.ptp(tri.reshape(-1, 3), axis=0).max()
    else:
        span = 10.0
    for child, (_, times, pos, quat) in sorted(contents.frames.items()):
        k = int(np.argmin(np.abs(times - at)))
        (line,) = ax.plot(*pos[: k + 1].T, lw=1.0, label=child.split("/")[0])
        ax.scatter(*pos[k], color=line.get_color(), s=18)
        camera = f"{child.split('/')[0]}/camera_optical"
        if camera in contents.static:  # the optical z axis (the boresight) of the static mount, in the world
            _, mount_p, mount_q = contents.static[camera]
            body = Rotation.from_quat(quat[k])
            origin = pos[k] + body.apply(mount_p)
            boresight = (body * Rotation.from_quat(mount_q)).apply([0.0, 0.0, 1.0])
            ax.quiver(*origin, *(boresight * 0.15 * span), color=line.get_color(), lw=1.5)
    everything = [contents.mesh[0].reshape(-1, 3)] if contents.mesh is not None else []
    everything += [f[2] for f in contents.frames.values()]
    pts = np.concatenate(everything) if everything else np.zeros((1, 3))
    mid, half = (pts.max(0) + pts.min(0)) / 2, np.ptp(pts, axis=0).max() / 2 + 1e-6
    ax.set_xlim(mid[0] - half, mid[0] + half), ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_xlabel("x (m)"), ax.set_ylabel("y (m)"), ax.set_zlabel("z (m)")
    title = f"{contents.path.parent.name}/{contents.path.name} at {at:.1f} s: /target/mesh, /tf, camera_optical z"
    if contents.coverage is not None:
        j = int(np.argmin(np.abs(contents.coverage[0] - at)))
        title += f"\ncoverage {contents.coverage[1][j, 0]:.3f} (reachable {contents.coverage[1][j, 1]:.3f})"
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return Path(png)
