"""Episodes as ROS 2 bags (avist_ma/ros): read back with rosbags, every figure checked against the world's own
state, the TF tree's shape, the marker's triangles, the metadata ``ros2 bag`` reads, and the errors that come
before an episode flies."""

from dataclasses import replace

import numpy as np
import pytest
import yaml

pytest.importorskip("rosbags")

from avist_ma.cli import main  # noqa: E402
from avist_ma.coverage.export import UNSEEN_RGB  # noqa: E402
from avist_ma.envs import EnvConfig  # noqa: E402
from avist_ma.envs.factory import build_core  # noqa: E402
from avist_ma.eval.policies import make_policy  # noqa: E402
from avist_ma.ros import record_rollout  # noqa: E402
from avist_ma.ros.bag_view import draw_bag, read_bag  # noqa: E402
from avist_ma.sim.rotations import quat_to_matrix  # noqa: E402

INSPECT = EnvConfig(task="inspect", target="venus_express", n_agents=2, episode_seconds=12.0, auto_reset=False)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 12 s inspection episode (orbit goals, the classical controller), recorded at the control rate."""
    env = build_core(INSPECT, n_envs=1, seed=4)
    try:
        path = tmp_path_factory.mktemp("bag") / "episode"
        traj = record_rollout(env, make_policy("controller"), path, coverage_period=2.0)
        mesh = env.coverage.mesh
        yield read_bag(path), traj, mesh, path
    finally:
        env.close()


def test_topics_and_message_counts(recorded):
    bag, traj, _, _ = recorded
    steps = len(traj.time)  # the state after the reset and after each of the 120 control steps
    assert steps == 121
    expected = {"/tf": steps, "/tf_static": 1, "/collisions": steps, "/coverage": steps, "/target/mesh": 2}
    for agent in ("cubesat_0", "cubesat_1"):
        expected |= {f"/{agent}/goal": steps, f"/{agent}/thrust": steps}
    assert {t: n for t, (_, n) in bag.topics.items() if t != "/target/coverage_markers"} == expected
    assert 1 <= bag.topics["/target/coverage_markers"][1] <= 12 / 2.0 + 1  # one overlay every 2 s at most
    assert bag.topics["/tf"][0] == "tf2_msgs/msg/TFMessage"
    assert bag.topics["/target/mesh"][0] == "visualization_msgs/msg/Marker"


def test_each_crafts_tf_is_the_worlds_state_at_every_step(recorded):
    bag, traj, _, _ = recorded
    for k in range(2):
        parent, times, position, xyzw = bag.frames[f"cubesat_{k}/base_link"]
        assert parent == "world"
        np.testing.assert_allclose(times, traj.time[:, 0], atol=1e-9)
        np.testing.assert_allclose(position, traj.position[:, 0, k], rtol=0, atol=1e-12)
        wxyz = np.c_[xyzw[:, 3], xyzw[:, :3]]  # ROS's (x, y, z, w) against the world's (w, x, y, z)
        same = np.abs(np.sum(wxyz * traj.quaternion[:, 0, k], axis=1))  # q and -q are one rotation
        np.testing.assert_allclose(same, 1.0, atol=1e-12)


def test_stamps_increase_strictly_on_every_topic(recorded):
    bag, traj, _, _ = recorded
    for topic, stamps in bag.stamps.items():
        assert np.all(np.diff(stamps) > 0), topic
    np.testing.assert_allclose(bag.stamps["/target/mesh"], [0.0, traj.time[-1, 0]])


def test_the_tf_tree_is_connected_and_no_frame_has_two_parents(recorded):
    bag, _, _, _ = recorded
    parents = {child: p for child, (p, *_) in bag.static.items()}
    for child, (p, *_) in bag.frames.items():
        assert child not in parents, f"{child} has a parent in /tf_static and in /tf"
        parents[child] = p
    frames = {"target"} | {f"cubesat_{k}/{f}" for k in range(2) for f in ("base_link", "camera_optical")}
    assert set(parents) == frames
    for frame in frames:  # every frame reaches the root, without a cycle
        seen = [frame]
        while seen[-1] != "world":
            seen.append(parents[seen[-1]])
            assert len(seen) <= 3
    assert parents["cubesat_1/camera_optical"] == "cubesat_1/base_link"


def test_the_optical_frame_looks_along_the_boresight(recorded):
    """REP 103: the optical frame's z is the camera's boresight (body +x at the default mount), x right (body -y),
    y down (body -z); composed with the craft's /tf it is the boresight in the world."""
    bag, traj, _, _ = recorded
    _, translation, xyzw = bag.static["cubesat_0/camera_optical"]
    np.testing.assert_allclose(translation, 0.0)
    r = quat_to_matrix(np.r_[xyzw[3], xyzw[:3]])  # optical -> body
    np.testing.assert_allclose(r @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(r @ [1, 0, 0], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(r @ [0, 1, 0], [0, 0, -1], atol=1e-12)
    body = quat_to_matrix(traj.quaternion[-1, 0, 0])
    np.testing.assert_allclose(body @ r @ [0, 0, 1], body[:, 0], atol=1e-12)


def test_the_mesh_marker_is_the_coverage_mesh_coloured_by_views_at_the_end(recorded):
    bag, traj, mesh, _ = recorded
    triangles, rgb = bag.mesh
    np.testing.assert_array_equal(triangles, mesh.vertices[mesh.faces])
    unseen = traj.seen_counts[0] == 0
    assert 0 < unseen.sum() < len(unseen)
    np.testing.assert_allclose(rgb[unseen], np.tile(UNSEEN_RGB / 255.0, (unseen.sum(), 1)), atol=1e-12)
    assert not np.isclose(rgb[~unseen], UNSEEN_RGB / 255.0).all(axis=1).any()
    np.testing.assert_allclose(bag.coverage[1][:, 1], traj.coverage_reachable[:, 0], atol=1e-15)
    np.testing.assert_allclose(bag.coverage[1][:, 0], traj.coverage[:, 0], atol=1e-15)


def test_the_metadata_is_what_ros2_bag_reads(recorded):
    bag, _, _, path = recorded
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == [f.name for f in path.glob("*.mcap")]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts == {t: n for t, (_, n) in bag.topics.items()}
    assert info["message_count"] == sum(counts.values()) == sum(len(s) for s in bag.stamps.values())
    assert info["duration"]["nanoseconds"] == 12_000_000_000
    meta = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in info["topics_with_message_count"]}
    assert all(m["serialization_format"] == "cdr" for m in meta.values())
    assert meta["/tf_static"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert meta["/tf"]["offered_qos_profiles"][0]["durability"] == "volatile"


def test_the_picture_is_drawn_from_the_bag_as_a_playback_shows_it(recorded, tmp_path):
    bag, traj, _, _ = recorded
    png = draw_bag(bag, tmp_path / "scene.png", time=6.0)
    assert png.stat().st_size > 10_000 and bag.nearest_time(6.0) == pytest.approx(6.0)
    red = UNSEEN_RGB / 255.0
    shown = [~np.isclose(bag.mesh_at(t)[1], red).all(axis=1) for t in (0.0, 6.0, 11.9)]
    assert shown[0].sum() < shown[1].sum() < shown[2].sum()  # the overlays grow the colouring
    for earlier, later in zip(shown, shown[1:]):
        assert not (earlier & ~later).any()  # a face once seen stays seen
    assert not (shown[2] & (traj.seen_counts[0] == 0)).any()  # only faces the episode saw
    np.testing.assert_array_equal(bag.mesh_at(12.0)[1], bag.mesh[1])  # at the end: the final marker


def test_the_recording_benchmark_records_the_bare_episode(load_benchmark, capsys):
    result = load_benchmark("bag_recording").main(["--target", "venus_express", "--seconds", "4"])
    assert result["same_episode"] and result["messages"]["/tf"] == 41 and result["bag_mb"] > 0
    assert "same episode: True" in capsys.readouterr().out


def test_the_decision_level_records_every_control_step_and_a_lower_rate(tmp_path):
    cfg = replace(INSPECT, goal="learned", episode_seconds=20.0)
    env = build_core(cfg, n_envs=1, seed=0)
    try:
        traj = record_rollout(env, make_policy("greedy"), tmp_path / "decisions", rate=2.0)
    finally:
        env.close()
    bag = read_bag(tmp_path / "decisions")
    _, times, position, _ = bag.frames["cubesat_0/base_link"]
    np.testing.assert_allclose(times, np.arange(0.0, 20.0 + 1e-9, 0.5))  # 2 Hz of the 10 Hz control steps
    on_decisions = np.isin(np.round(times, 6), np.round(traj.time[:, 0], 6))
    assert on_decisions.sum() == len(traj.time) >= 3  # every decision's end is on the 2 Hz grid
    np.testing.assert_allclose(position[on_decisions], traj.position[:, 0, 0], atol=1e-12)


def test_free_space_tracking_has_no_target_frame(tmp_path):
    env = build_core(EnvConfig(task="track", n_agents=1, episode_seconds=2.0, auto_reset=False), n_envs=2, seed=1)
    try:
        traj = record_rollout(env, make_policy("controller"), tmp_path / "track", env_index=1)
    finally:
        env.close()
    bag = read_bag(tmp_path / "track")
    assert set(bag.topics) == {"/tf", "/tf_static", "/collisions", "/cubesat_0/goal", "/cubesat_0/thrust"}
    assert set(bag.static) == {"cubesat_0/camera_optical"}
    np.testing.assert_allclose(bag.frames["cubesat_0/base_link"][2], traj.position[:, 1, 0], atol=1e-12)


def test_the_same_seed_records_the_same_bag(tmp_path):
    from rosbags.rosbag2 import Reader

    def messages(path):
        env = build_core(replace(INSPECT, episode_seconds=3.0), n_envs=1, seed=7)
        try:
            record_rollout(env, make_policy("controller"), path)
        finally:
            env.close()
        with Reader(path) as reader:
            return [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]

    first, second = messages(tmp_path / "a"), messages(tmp_path / "b")
    assert len(first) > 100 and first == second


def test_bad_paths_and_rates_fail_before_the_episode_flies(tmp_path):
    env = build_core(replace(INSPECT, episode_seconds=2.0), n_envs=1, seed=0)
    policy = make_policy("controller")
    try:
        (tmp_path / "taken").mkdir()
        with pytest.raises(FileExistsError, match="already exists"):
            record_rollout(env, policy, tmp_path / "taken")
        (tmp_path / "a_file").write_text("")
        with pytest.raises(PermissionError, match="cannot write a bag into"):
            record_rollout(env, policy, tmp_path / "a_file" / "bag")
        with pytest.raises(ValueError, match=r"record.rate must lie in \(0, 10\] Hz"):
            record_rollout(env, policy, tmp_path / "fast", rate=40.0)
        with pytest.raises(ValueError, match="record.coverage_period"):
            record_rollout(env, policy, tmp_path / "never", coverage_period=0.0)
        assert int(env.world.step_count[0]) == 0  # nothing flew
    finally:
        env.close()


@pytest.mark.slow
def test_eval_records_into_the_report_and_never_overwrites_a_bag(tmp_path, capsys):
    out = tmp_path / "report"
    args = ["eval", "policy=controller", "task=inspect", "target=venus_express", "env.n_agents=1", "seconds=3"]
    assert main([*args, f"out={out}", "record=true", "record.rate=5"]) == 0
    bag = read_bag(out / "bag")
    assert bag.topics["/tf"][1] == 16  # 3 s at 5 Hz, both ends
    mcap = next((out / "bag").glob("*.mcap"))
    before = mcap.stat().st_mtime_ns, mcap.read_bytes()
    assert main([*args, f"out={out}", "record=true"]) == 2
    assert "already exists" in capsys.readouterr().err
    assert (mcap.stat().st_mtime_ns, mcap.read_bytes()) == before
    assert main([*args, f"out={tmp_path / 'other'}", "record.rate=5"]) == 2
    assert "need record=true" in capsys.readouterr().err


def test_the_bag_command_summarises_and_draws(recorded, tmp_path, capsys):
    _, _, _, path = recorded
    assert main(["bag", str(path), "--out", str(tmp_path / "s.png")]) == 0
    text = capsys.readouterr().out
    assert "/tf " in text and "tf2_msgs/msg/TFMessage" in text and (tmp_path / "s.png").is_file()
    assert main(["bag", str(tmp_path)]) == 2
    assert "not a ROS 2 bag folder" in capsys.readouterr().err


def test_the_ros_option_says_clearly_when_rclpy_is_missing(capsys):
    try:
        import rclpy  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("rclpy is installed here")
    assert main(["view", "policy=controller", "task=track", "ros=true", "episodes=1", "seconds=1"]) == 2
    assert "ros=true needs rclpy" in capsys.readouterr().err


def test_camera_images_go_into_the_bag_once_a_set_with_their_pinhole(tmp_path):
    """With env.images on, each craft's depth (32FC1), seen mask and segmentation (mono8) and their camera_info are
    recorded once per image set (one a decision), in the craft's optical frame; the last depth is the env's."""
    from rosbags.rosbag2 import Reader

    from avist_ma.coverage.images import ImagesConfig
    from avist_ma.ros.messages import typestore

    cfg = replace(
        INSPECT,
        goal="learned",
        episode_seconds=4.0,
        images=ImagesConfig(channels=("depth", "seen", "segmentation"), size=16),
    )
    env = build_core(cfg, n_envs=1, seed=0)
    try:
        traj = record_rollout(env, make_policy("greedy"), tmp_path / "images")
        last_depth = env.images.latest["depth"][0, 1].copy()
    finally:
        env.close()
    decisions = len(traj.time) - 1
    bag = read_bag(tmp_path / "images")
    for name in ("depth", "seen", "segmentation", "depth/camera_info"):
        assert bag.topics[f"/cubesat_1/camera/{name}"][1] == decisions + 1  # the reset's set, then one a decision
    ts = typestore()
    with Reader(tmp_path / "images") as reader:
        wanted = [c for c in reader.connections if c.topic.startswith("/cubesat_1/camera/depth")]
        messages = {c.topic: [] for c in wanted}
        for conn, _, data in reader.messages(connections=wanted):
            messages[conn.topic].append(ts.deserialize_cdr(data, conn.msgtype))
    depth = messages["/cubesat_1/camera/depth"][-1]
    assert (depth.encoding, depth.height, depth.width, depth.step) == ("32FC1", 16, 16, 64)
    assert depth.header.frame_id == "cubesat_1/camera_optical"
    np.testing.assert_array_equal(depth.data.view(np.float32).reshape(16, 16), last_depth)
    info = messages["/cubesat_1/camera/depth/camera_info"][-1]
    fx, fy = 8 / np.tan(np.radians(30.0)), 8 / np.tan(np.radians(22.5))  # half the image over tan(half angle)
    np.testing.assert_allclose(info.k, [fx, 0, 7.5, 0, fy, 7.5, 0, 0, 1], rtol=1e-12)
