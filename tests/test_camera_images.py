"""Camera images (avist_ma/coverage/images.py, avist_ma/envs/camera_images.py): depth against ray-plane distances
worked out by hand, the seen mask against the tracker's seen faces, segmentation with a teammate in view, RGB
against the ray channels, the adapters' spaces, determinism and the errors."""

from dataclasses import replace

import numpy as np
import pytest
import trimesh
from conftest import render_or_skip
from scipy.spatial.transform import Rotation

from avist_ma.assets.spacecraft import MORPHOLOGIES
from avist_ma.assets.targets import Target, coverage_mesh
from avist_ma.coverage.camera import CameraConfig
from avist_ma.coverage.images import TARGET_PART_0, TEAMMATE, ImagesConfig, RayImager, pixel_directions
from avist_ma.coverage.tracker import CoverageConfig, CoverageTracker
from avist_ma.envs import EnvConfig
from avist_ma.envs.config import InspectorConfig
from avist_ma.envs.factory import build_core
from avist_ma.eval.policies import make_policy, policy_actions

CAMERA = CameraConfig(hfov_deg=60.0, vfov_deg=45.0, range_max=10.0)
NO_BOXES = (np.zeros((1, 1, 3)), np.tile(np.eye(3), (1, 1, 1, 1)), np.full((1, 1, 3), 0.01))


def hand_rays(rotation: np.ndarray, size: int) -> np.ndarray:
    """World directions of each pixel, worked out from the camera model: row r from the top, column c from the
    left, pixel centres at tan-space offsets of the two half angles; x boresight, y left, z up."""
    out = np.zeros((size, size, 3))
    for r in range(size):
        for c in range(size):
            u, v = (c + 0.5) / size * 2 - 1, (r + 0.5) / size * 2 - 1
            d = np.array([1.0, -u * np.tan(np.radians(30.0)), -v * np.tan(np.radians(22.5))])
            out[r, c] = rotation @ (d / np.linalg.norm(d))
    return out


def test_pixel_directions_are_the_camera_models():
    np.testing.assert_allclose(pixel_directions(CAMERA, 8).reshape(8, 8, 3), hand_rays(np.eye(3), 8), atol=1e-12)


def test_depth_is_the_ray_plane_distance_to_a_tilted_slab():
    """A 6 m x 6 m slab turned 25 deg about z and 10 deg about y, 5 m ahead of a camera that is rolled and
    pitched: each pixel's depth is the ray's distance to the slab's front plane times its cosine to the boresight
    (z-depth), where the hit lies on the front face; the rest sees nothing within range."""
    turn = Rotation.from_euler("zy", [25, 10], degrees=True).as_matrix()
    centre = np.array([5.0, 0.4, -0.3])
    slab = trimesh.creation.box(extents=(0.4, 6.0, 6.0))
    slab.apply_transform(np.r_[np.c_[turn, centre], [[0, 0, 0, 1]]])
    mesh = coverage_mesh(Target("slab", {"slab": slab}, standoff=0.5), 1.0)
    camera_rot = Rotation.from_euler("xy", [35, -8], degrees=True).as_matrix()  # roll, then a little pitch
    origin = np.array([0.0, 0.2, 0.1])
    images = RayImager(mesh, CAMERA, 24).render(origin[None, None], camera_rot[None, None], *NO_BOXES, None)
    depth = images["depth"][0, 0]
    normal, point = turn @ [-1.0, 0, 0], centre + turn @ [-0.2, 0, 0]
    rays = hand_rays(camera_rot, 24)
    t = ((point - origin) @ normal) / (rays @ normal)
    local = (origin + t[..., None] * rays - centre) @ turn  # the hit in the slab's frame
    inside = (np.abs(local[..., 1]) < 2.9) & (np.abs(local[..., 2]) < 2.9)
    off = (np.abs(local[..., 1]) > 3.6) | (np.abs(local[..., 2]) > 3.6)  # clear of the slab's edges and sides
    assert inside.sum() > 100 and off.sum() > 20
    boresight = camera_rot[:, 0]
    np.testing.assert_allclose(depth[inside], (t * (rays @ boresight))[inside], rtol=0, atol=2e-5)
    np.testing.assert_array_equal(depth[off], CAMERA.range_max)
    assert (images["segmentation"][0, 0][inside] == TARGET_PART_0).all()
    assert (images["segmentation"][0, 0][off] == 0).all()


def test_the_seen_mask_is_the_trackers_seen_faces_pixel_by_pixel():
    """A 1 m cube: a camera 3 m in front of its -x face sees that face whole and nothing else (the sides meet its
    rays at 90 deg). A second camera off to the side views the front face and the -y face: its mask is 1 on the
    front face's pixels and 0 on the side's."""
    cube = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    target = Target("cube", {"cube": cube}, standoff=0.3)
    tracker = CoverageTracker(1, 1, target, CoverageConfig(camera=CAMERA, max_edge=0.25))
    tracker.update(np.array([[[-3.5, 0.0, 0.0]]]), np.array([[[1.0, 0.0, 0.0, 0.0]]]), np.zeros(1))
    front = tracker.mesh.normals[:, 0] < -0.99
    np.testing.assert_array_equal(tracker.seen[0], front)

    position = np.array([-2.5, -2.5, 0.3])
    look = np.array([0.0, 0.0, 0.0]) - position
    yaw = np.arctan2(look[1], look[0])
    rotation = Rotation.from_euler("z", yaw).as_matrix()
    images = RayImager(tracker.mesh, CAMERA, 32).render(
        position[None, None], rotation[None, None], *NO_BOXES, tracker.seen
    )
    rays = hand_rays(rotation, 32)

    def hits(axis: int, value: float) -> np.ndarray:  # pixels whose ray meets that face of the cube (by hand)
        t = (value - position[axis]) / rays[..., axis]
        p = position + t[..., None] * rays
        others = [a for a in range(3) if a != axis]
        return (t > 0) & (np.abs(p[..., others]) < 0.45).all(axis=-1)

    on_front, on_side = hits(0, -0.5), hits(1, -0.5)
    assert on_front.sum() > 20 and on_side.sum() > 20 and not (on_front & on_side).any()
    mask = images["seen"][0, 0]
    assert (mask[on_front] == 1).all() and (mask[on_side] == 0).all()
    assert mask.sum() <= on_front.sum() + 2 * 32  # nothing else lit up but the front face's edge pixels


def test_a_teammate_in_view_is_segmented_and_nearer_than_the_target():
    """A 12U's box 1 m ahead, axis-aligned, in front of a wall 6 m ahead: pixels whose ray meets the box's near face
    (by hand) read teammate at its depth; the wall's pixels read the target's part; the camera's own box is never
    in its own image."""
    wall = trimesh.creation.box(extents=(0.2, 20.0, 20.0)).apply_translation([6.0, 0, 0])
    mesh = coverage_mesh(Target("wall", {"wall": wall}, standoff=0.5), 2.0)
    m = MORPHOLOGIES["12U"]
    half = np.asarray(m.half_extents)
    boxes = np.array([[[0.0, 0, 0], [1.0, 0, 0]]])  # box centres: the camera's own craft, its teammate
    rotations = np.tile(np.eye(3), (1, 2, 1, 1))
    images = RayImager(mesh, CAMERA, 32).render(boxes, rotations, boxes, rotations, np.tile(half, (1, 2, 1)), None)
    rays = hand_rays(np.eye(3), 32)
    near = 1.0 - half[0]
    p = near / rays[..., 0:1] * rays
    on_box = (np.abs(p[..., 1]) < half[1] - 0.01) & (np.abs(p[..., 2]) < half[2] - 0.01)
    clear = (np.abs(p[..., 1]) > half[1] + 0.03) | (np.abs(p[..., 2]) > half[2] + 0.03)
    seg, depth = images["segmentation"][0, 0], images["depth"][0, 0]
    assert on_box.sum() >= 4 and (seg[on_box] == TEAMMATE).all()
    np.testing.assert_allclose(depth[on_box], near, atol=1e-5)
    assert (seg[clear] == TARGET_PART_0).all()
    np.testing.assert_allclose(depth[clear], 5.9, atol=1e-4)  # the wall's near face, along the boresight
    assert (images["segmentation"][0, 1] == TARGET_PART_0).all()  # the teammate looks past the first craft's back


def test_rgb_shows_what_the_ray_channels_show():
    """The RGB camera takes the coverage camera's pose, roll and both angles: on a scene of two bars seen by a
    rolled camera, RGB's lit pixels and the ray segmentation's target pixels agree but for edge pixels."""
    from avist_ma.sim.render import CameraBatchRenderer

    parts = {
        "wall": trimesh.creation.box(extents=(0.2, 3.0, 1.0)).apply_translation([4.0, 0.5, 0.8]),
        "post": trimesh.creation.box(extents=(0.3, 0.3, 3.0)).apply_translation([5.0, -1.5, 0.0]),
    }
    target = Target("bars", parts, standoff=0.5)
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # rolled 90 deg
    rays = RayImager(coverage_mesh(target, 0.5), CAMERA, 64)
    seg = rays.render(np.zeros((1, 1, 3)), rotation[None, None], *NO_BOXES, None)["segmentation"][0, 0]
    renderer = render_or_skip(lambda: CameraBatchRenderer(target, 1, size=64))
    away, up = np.array([[[100.0, 100.0, 100.0]]]), np.array([[[1.0, 0, 0, 0]]])
    rgb = renderer.render(away, up, np.zeros((1, 1, 3)), rotation[None, None], [[MORPHOLOGIES["1U"]]], 60.0, 45.0)
    renderer.close()
    lit, solid = rgb[0, 0].max(axis=-1) > 20, seg > 0
    assert 0.1 < solid.mean() < 0.5
    assert (lit & solid).sum() / (lit | solid).sum() > 0.85


def test_the_core_takes_images_per_decision_and_every_k_steps():
    base = EnvConfig(task="inspect", target="venus_express", n_agents=2, episode_seconds=20.0, auto_reset=False)
    cfg = replace(base, images=ImagesConfig(channels=("depth", "seen", "segmentation"), size=16, every=3))
    env = build_core(cfg, n_envs=2, seed=3)
    first = {k: v.copy() for k, v in env.images.latest.items()}
    assert first["depth"].shape == (2, 2, 16, 16) and first["seen"].dtype == np.uint8
    action = np.full((2, 2, 8), -1.0)  # thrusters off: the crafts drift, the images change only when retaken
    for step in range(1, 7):
        before = env.images.latest["depth"].copy()
        env.step(action)
        changed = not np.array_equal(before, env.images.latest["depth"])
        assert changed == (step % 3 == 0), step
    env.close()

    decision = build_core(replace(cfg, goal="learned"), n_envs=1, seed=0)
    assert decision.core.images_each_step is False
    taken = []
    original = decision.images.update
    decision.images.update = lambda core: (taken.append(1), original(core))
    decision.step(np.zeros((1, 2, 3)))
    decision.close()
    assert len(taken) == 1  # one set a decision, not one a control step


def test_the_same_seed_gives_the_same_images_bit_for_bit():
    cfg = EnvConfig(
        task="inspect",
        target="venus_express",
        n_agents=3,
        images=ImagesConfig(channels=("depth", "seen", "segmentation")),
    )

    def run():
        env, pilot = build_core(cfg, n_envs=2, seed=11), make_policy("controller")
        obs = env.observe()
        for _ in range(25):
            obs = env.step(policy_actions(pilot, env, obs)).observation
        out = {k: v.copy() for k, v in env.images.latest.items()}
        env.close()
        return out

    a, b = run(), run()
    assert a["seen"].any() and all(np.array_equal(a[k], b[k]) for k in a)


def test_spaces_pass_the_official_checkers_with_images_on():
    import warnings

    from gymnasium.utils.env_checker import check_env
    from pettingzoo.test import parallel_api_test

    import avist_ma

    common = ["task=inspect", "target=venus_express", "env.episode_seconds=5", "env.images.size=16"]
    pz = avist_ma.make(
        [*common, "env.n_agents=2", "env.images.channels=[depth,seen,segmentation]"], adapter="pettingzoo"
    )
    parallel_api_test(pz, num_cycles=10)
    space = pz.observation_space("cubesat_0")
    assert set(space.spaces) == {"state", "depth", "seen", "segmentation"} and space["depth"].shape == (16, 16)
    pz.close()
    gym_env = avist_ma.make([*common, "env.images.channels=[depth]"], adapter="gymnasium")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker's notes on unbounded state boxes
        check_env(gym_env, skip_render_check=True)
    obs, _ = gym_env.reset(seed=0)
    assert gym_env.observation_space.contains(obs) and obs["depth"].max() <= CAMERA.range_max
    gym_env.close()


def test_the_rsl_rl_adapter_gives_the_cnn_its_groups():
    from avist_ma.envs.adapters.rsl_rl_env import AvistRslRlEnv

    cfg = EnvConfig(
        task="inspect",
        target="venus_express",
        n_agents=2,
        images=ImagesConfig(channels=("depth", "seen", "segmentation"), size=16),
    )
    env = AvistRslRlEnv(cfg, n_envs=3, seed=0)
    td = env.get_observations()
    assert td["camera"].shape == (6, 4, 16, 16)  # depth, seen, target mask, teammate mask
    assert float(td["camera"].min()) >= 0.0 and float(td["camera"].max()) <= 1.0
    latest = env.core.images.latest
    np.testing.assert_allclose(td["camera"][4, 0].numpy(), latest["depth"][2, 0] / CAMERA.range_max, atol=1e-7)
    env.close()


def test_bad_image_settings_are_clear_errors(monkeypatch):
    from avist_ma.envs.config_io import env_config_from_dict

    with pytest.raises(ValueError, match=r"images.channels=\['depth', 'colour'\] is invalid"):
        ImagesConfig(channels=("depth", "colour"))
    for key in ("size", "rgb_size", "every"):
        with pytest.raises(ValueError, match=f"images.{key}=0 is invalid"):
            ImagesConfig(channels=("depth",), **{key: 0})
    with pytest.raises(ValueError, match="image channels need task=inspect"):
        env_config_from_dict({"task": "track", "images": {"channels": ["depth"]}})
    from mujoco import gl_context

    monkeypatch.setattr(gl_context, "GLContext", None)
    with pytest.raises(RuntimeError, match="images.channels has rgb, but MuJoCo has no OpenGL backend"):
        build_core(EnvConfig(task="inspect", target="venus_express", images=ImagesConfig(channels=("rgb",))), n_envs=1)


def test_a_cnn_policy_trains_checkpoints_and_resumes(tmp_path):
    """PPO's actor reads the camera group through rsl-rl's CNNModel; the checkpoint holds the CNN, a resume goes
    on with its counters and optimizer, and the loaded policy acts from the images (they change its actions)."""
    from test_training import TINY

    from avist_ma.agents import ppo
    from avist_ma.eval.policies import policy_actions

    cfg = EnvConfig(
        task="inspect",
        target="venus_express",
        n_agents=2,
        episode_seconds=5.0,
        images=ImagesConfig(channels=("depth", "seen", "segmentation"), size=16),
    )
    agent = {**TINY, "actor": {**TINY["actor"], "cnn_cfg": {"output_channels": [4], "kernel_size": 3, "stride": 2}}}
    first = ppo.train(cfg, agent, tmp_path / "a", progress=False)
    state = ppo.read_checkpoint(first)
    assert state["iter"] == 2 and any(k.startswith("cnns.camera") for k in state["actor_state_dict"])
    assert state["infos"]["train_cfg"]["obs_groups"]["actor"] == ["policy", "camera"]
    second = ppo.train(cfg, agent, tmp_path / "b", resume=first, iterations=1, progress=False)
    state2 = ppo.read_checkpoint(second)
    assert state2["iter"] == 3 and int(state2["optimizer_state_dict"]["state"][0]["step"]) == 3 * 2
    for key, value in state["actor_state_dict"].items():
        assert value.shape == state2["actor_state_dict"][key].shape

    policy = ppo.load_policy(second)
    env = build_core(replace(cfg, auto_reset=False), n_envs=1, seed=0)
    obs = env.observe()
    action = policy_actions(policy, env, obs)
    assert action.shape == (1, 2, 8) and np.isfinite(action).all()
    env.images.latest["depth"][:] = 0.0  # blind the depth channel: the CNN's input, so the actions move
    assert not np.allclose(policy_actions(policy, env, obs), action)
    env.close()


def test_a_camera_inspector_sees_no_map_and_acts_in_its_cameras_frame():
    """``env.inspector.map_features=false``: no unseen patches, no candidate viewpoints in the observation; the
    action frame's x is the camera's boresight, so the boresight reads (1, 0, 0) in it; the map's choosers are
    refused."""
    from avist_ma.envs.config import InspectorConfig
    from avist_ma.sim.rotations import quat_to_matrix

    base = EnvConfig(task="inspect", target="venus_express", goal="learned", n_agents=2, episode_seconds=10.0)
    cfg = replace(
        base,
        inspector=replace(base.inspector, map_features=False),
        images=ImagesConfig(channels=("depth", "seen"), size=8),
    )
    env = build_core(cfg, n_envs=1, seed=2)
    names = [name for name, _ in env.layout]
    assert "viewpoints" not in names and "unseen_patches" not in names and "attitude" in names
    obs = env.observe()
    assert obs.shape == (1, 2, env.observation_size)
    attitude = obs[..., env.observation_slices["attitude"]]
    np.testing.assert_allclose(attitude[..., :3], np.broadcast_to([1.0, 0.0, 0.0], (1, 2, 3)), atol=1e-6)
    boresight = quat_to_matrix(env.world.quaternion)[..., :, 0]  # the default mount: the camera along body x
    np.testing.assert_allclose(env.action_frame[..., :, 0], boresight, atol=1e-9)
    env.close()
    for bad in ({"action": "viewpoint"}, {"residual": "greedy"}):
        with pytest.raises(ValueError, match="map_features=false is invalid"):
            InspectorConfig(map_features=False, **bad)


@pytest.mark.slow
def test_the_report_shows_each_camera_and_how_much_of_its_frame_is_target(tmp_path):
    """eval's camera frames: a picture of four instants, and the frames' median share of target, where the last
    sample equals the share an independent ray image of the final state gives."""
    from avist_ma.eval import evaluate
    from avist_ma.eval.camera_frames import CameraFrames

    cfg = EnvConfig(task="inspect", target="venus_express", n_agents=2, episode_seconds=20.0)
    metrics = evaluate(cfg, make_policy("controller"), tmp_path / "report", n_envs=2)
    assert "camera_frames.png" in metrics["files"] and (tmp_path / "report" / "camera_frames.png").stat().st_size > 5e3
    share = metrics["camera_on_target"]
    assert share["samples"] == 2 * 2 * 2 and 0.0 < share["median"] <= 1.0  # at 10 s and 20 s, 2 envs x 2 crafts

    env = build_core(replace(cfg, auto_reset=False), n_envs=2, seed=0)
    frames = CameraFrames(env, rgb=False).attach()
    obs, pilot = env.observe(), make_policy("controller")
    for _ in range(env.max_steps):
        obs = env.step(policy_actions(pilot, env, obs)).observation
    frames.detach()
    from avist_ma.sim.rotations import quat_to_matrix

    w = env.world
    rot = quat_to_matrix(w.quaternion)
    cam_pos, cam_rot = cfg.coverage.camera.pose(w.position, rot)
    half = np.array([[m.half_extents for m in team] for team in w.morphologies])
    image = RayImager(env.coverage.mesh, cfg.coverage.camera, 64).render(cam_pos, cam_rot, w.position, rot, half, None)
    np.testing.assert_array_equal(frames.on_target[-1], (image["segmentation"] >= TARGET_PART_0).mean(axis=(2, 3)))
    assert len(frames.pictures) == 4 and frames.pictures[-1][0] == pytest.approx(20.0)
    env.close()


def test_the_dreamer_image_encoder_and_decoder_keep_the_image_shape():
    import torch

    from avist_ma.agents.dreamer.images import ConvDecoder, ConvEncoder

    enc, dec = ConvEncoder("camera", (4, 32, 32), depth=8), ConvDecoder("camera", 40, (4, 32, 32), depth=8)
    assert enc.out_size == 32 * 4 * 4  # 32 -> 16 -> 8 -> 4 pixels, 8 -> 16 -> 32 channels
    tokens = enc(torch.rand(2, 3, 4, 32, 32))
    assert tokens.shape == (2, 3, enc.out_size)
    assert dec(torch.randn(2, 3, 40)).shape == (2, 3, 4, 32, 32)
    with pytest.raises(ValueError, match=r"image group 'rgb' is 24 x 24.*power of two"):
        ConvEncoder("rgb", (3, 24, 24), depth=8)


@pytest.mark.slow  # 7 s: a Dreamer run on the decision level with images
def test_dreamer_learns_from_camera_images_keeps_them_in_replay_and_acts_on_them(tmp_path):
    """DreamerV3 with ``env.images`` on: the replay keeps each entry's images (uint8, none on an episode's last
    frame, whose image the reset replaced), the world model reconstructs them, a checkpoint loads as a policy whose
    actions follow the images."""
    from avist_ma.agents.dreamer import trainer as dreamer
    from avist_ma.agents.learners import load_checkpoint_policy
    from avist_ma.eval.policies import policy_actions

    cfg = EnvConfig(
        task="inspect",
        target="venus_express",
        goal="learned",
        n_agents=2,
        episode_seconds=4.0,
        images=ImagesConfig(channels=("depth", "seen", "segmentation"), size=16),
        inspector=InspectorConfig(action="velocity_change", map_features=False),
    )
    tiny = dict(deter=32, hidden=16, classes=4, units=16, stoch=4, blocks=4, batch_size=4, batch_length=8, bins=31)
    agent = {**tiny, "n_envs": 1, "cnn_depth": 4, "train_ratio": 4.0, "warmup": 2, "device": "cpu"}
    ckpt = dreamer.train(cfg, agent, tmp_path / "run", seed=0, agent_steps=40, progress=False)
    state = dreamer.read_checkpoint(ckpt)
    assert state["image_shapes"] == {"camera": (4, 16, 16)} and state["agent"]["updates"] > 0
    replay = state["replay"]
    n = int(replay["count"][0])
    images, valid, last = replay["image_camera"][0, :n], replay["image_valid"][0, :n], replay["is_last"][0, :n]
    assert images.dtype == np.uint8 and images.shape[1:] == (4, 16, 16)
    assert last.any() and not valid[last].any() and valid[~last].all()  # each episode's last frame has no image
    assert images[~last].max() > 0 and not images[last].any()
    assert any(k.startswith("wm.image_decoders.camera") for k in state["agent"]["modules"])

    policy = load_checkpoint_policy(ckpt)
    env = build_core(replace(cfg, auto_reset=False), n_envs=1, seed=0)
    obs = env.observe()
    action = policy_actions(policy, env, obs)
    policy.reset()
    env.images.latest["depth"][:] = 0.0
    assert not np.allclose(policy_actions(policy, env, obs), action)
    env.close()


def test_experiment_inspector_dreamer_camera_is_the_camera_inspectors_env_with_dreamer():
    from avist_ma.agents.learners import get_learner
    from avist_ma.envs.config_io import env_config_from_dict
    from avist_ma.envs.factory import load_config

    both = {name: load_config([f"experiment={name}"]) for name in ("inspector_camera", "inspector_dreamer_camera")}
    camera, dreamer = (env_config_from_dict(c["env"]) for c in both.values())
    assert dreamer.images == camera.images and dreamer.images.enabled and not dreamer.inspector.map_features
    assert dreamer.inspector.action == camera.inspector.action == "look"
    assert dreamer.inspector.look_field == camera.inspector.look_field == "sphere"
    assert dreamer.inspector.greedy.cruise == camera.inspector.greedy.cruise == 0.4
    assert camera.inspector.critic_choice and both["inspector_camera"]["agent"]["choices_only"]  # PPO's choices
    agent = both["inspector_dreamer_camera"]["agent"]
    assert agent["name"] == "dreamer"
    get_learner("dreamer").api().check_agent_config(agent)


def test_a_recurrent_cnn_policy_trains_resumes_and_remembers(tmp_path):
    """agent.actor.rnn_type puts a GRU between the CNN latent and the MLP head (rsl-rl's recurrent PPO trains it):
    the checkpoint holds the CNN and the GRU, a resume goes on, and the loaded actor's action depends on what it saw
    before (the same observation after another history acts otherwise) until reset() clears its memory."""
    from test_training import TINY

    from avist_ma.agents import ppo

    cfg = EnvConfig(
        task="inspect",
        target="venus_express",
        n_agents=2,
        episode_seconds=2.0,  # episodes end inside a rollout: the padded trajectories and hidden-state resets run
        images=ImagesConfig(channels=("depth", "seen", "segmentation"), size=16),
    )
    cnn = {"output_channels": [4], "kernel_size": 3, "stride": 2}
    agent = {**TINY, "actor": {**TINY["actor"], "cnn_cfg": cnn, "rnn_type": "gru", "rnn_hidden_dim": 8}}
    first = ppo.train(cfg, agent, tmp_path / "a", progress=False)
    state = ppo.read_checkpoint(first)
    keys = state["actor_state_dict"]
    assert any(k.startswith("cnns.camera") for k in keys) and keys["rnn.rnn.weight_hh_l0"].shape == (3 * 8, 8)
    second = ppo.train(cfg, agent, tmp_path / "b", resume=first, iterations=1, progress=False)
    assert ppo.read_checkpoint(second)["iter"] == 3

    policy = ppo.load_policy(second)
    env = build_core(replace(cfg, auto_reset=False), n_envs=1, seed=0)
    obs = env.observe()
    policy.reset()
    fresh = policy_actions(policy, env, obs)
    again = policy_actions(policy, env, obs)  # the same input, but the GRU has seen it once already
    assert np.isfinite(again).all() and not np.allclose(fresh, again)
    policy.reset()
    np.testing.assert_array_equal(policy_actions(policy, env, obs), fresh)
    env.close()
    with pytest.raises(ValueError, match="agent.actor.rnn_type"):
        ppo.train_cfg_from({**agent, "actor": {**agent["actor"], "rnn_type": "transformer"}})
    with pytest.raises(ValueError, match="agent.actor.rnn_hidden_dim"):
        ppo.train_cfg_from({**agent, "actor": {**agent["actor"], "rnn_hidden_dim": 0}})
