"""The decision level's look action (``env.inspector.action=look``): a direction in the camera's field of view picks
the candidate viewpoint that looks nearest where that ray meets the target, checked against trimesh's own
ray-triangle intersector and a nearest-point search done by hand."""

from dataclasses import replace

import numpy as np
import pytest
import trimesh

from avist_ma.envs import EnvConfig
from avist_ma.envs.config import InspectorConfig
from avist_ma.envs.inspector import InspectorEnv

BASE = EnvConfig(task="inspect", target="venus_express", goal="learned", n_agents=3, episode_seconds=20.0)
LOOK = replace(BASE, inspector=replace(BASE.inspector, action="look", map_features=False))


def hand_ray(cam_rot: np.ndarray, u: float, v: float, hfov_deg: float, vfov_deg: float) -> np.ndarray:
    """The world direction of image point (u, v) (from the left and the top, in [-1, 1]): x boresight, y left, z up."""
    d = np.array([1.0, -u * np.tan(np.radians(hfov_deg) / 2), -v * np.tan(np.radians(vfov_deg) / 2)])
    return cam_rot @ (d / np.linalg.norm(d))


def first_hit(mesh, origin: np.ndarray, direction: np.ndarray) -> np.ndarray | None:
    """The nearest hit of one ray on the coverage mesh by trimesh's pure-numpy intersector (not embree)."""
    surface = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    hits, _, _ = trimesh.ray.ray_triangle.RayMeshIntersector(surface).intersects_location(origin[None], direction[None])
    if not len(hits):
        return None
    return hits[np.argmin(np.linalg.norm(hits - origin, axis=1))]


def test_pointing_meets_the_target_where_an_independent_ray_does_or_range_max_along_a_miss():
    env = InspectorEnv(LOOK, n_envs=1, seed=4)
    env.reset()
    camera = LOOK.coverage.camera
    mesh = env.coverage.mesh
    # two cameras 6 m off the target's centre looking back at it, one looking away from it
    centre = mesh.vertices.mean(axis=0)
    toward = np.array([[-1.0, 0, 0], [0, -1.0, 0], [0, 0, 1.0]]).T  # x boresight -x, y -y, z up
    away = np.diag([1.0, 1.0, 1.0])
    cam_pos = np.array([[centre + [6.0, 0.1, -0.6], centre + [6.0, 0.0, -0.7], centre + [0.0, 9.0, 0.0]]])
    cam_rot = np.stack([toward, toward, away])[None]
    action = np.array([[[0.2, -0.1], [-0.25, 0.2], [0.5, 0.5]]])
    pointed = env.choice.point(action, cam_pos, cam_rot)
    for j in range(2):
        ray = hand_ray(cam_rot[0, j], *action[0, j], camera.hfov_deg, camera.vfov_deg)
        hit = first_hit(mesh, cam_pos[0, j], ray)
        assert hit is not None and np.linalg.norm(hit - cam_pos[0, j]) < camera.range_max
        np.testing.assert_allclose(pointed[0, j], hit, atol=2e-3)  # embree casts in float32
    ray = hand_ray(away, *action[0, 2], camera.hfov_deg, camera.vfov_deg)
    assert first_hit(mesh, cam_pos[0, 2], ray) is None
    np.testing.assert_allclose(pointed[0, 2], cam_pos[0, 2] + camera.range_max * ray, atol=1e-9)
    env.close()


def test_images_sight_reaches_the_images_and_the_pointing_alike():
    """``images.sight=30``: the depth channel's space ends at 30 m, not the camera's 10, and a ray that misses the
    target points 30 m along it; coverage still counts within the camera's own range."""
    from avist_ma.coverage.images import ImagesConfig

    cfg = replace(LOOK, images=ImagesConfig(channels=("depth",), sight=30.0))
    env = InspectorEnv(cfg, n_envs=1, seed=4)
    env.reset()
    assert env.images.spaces()["depth"][3] == 30.0 and cfg.coverage.camera.range_max == 10.0
    assert env.coverage.visibility.camera.range_max == 10.0
    away, cam_pos = np.eye(3)[None, None], env.coverage.mesh.vertices.mean(axis=0) + np.array([[[0.0, 9.0, 0.0]]])
    pointed = env.choice.point(np.array([[[0.5, 0.5]]]), cam_pos, away)
    ray = hand_ray(np.eye(3), 0.5, 0.5, cfg.coverage.camera.hfov_deg, cfg.coverage.camera.vfov_deg)
    np.testing.assert_allclose(pointed[0, 0], cam_pos[0, 0] + 30.0 * ray, atol=1e-9)
    env.close()


def test_agents_take_the_free_viewpoint_that_looks_nearest_where_they_point():
    """Every agent points at its image's centre at the first decision (nobody holds a viewpoint): in agent order
    each takes the candidate whose look point is nearest its ray's hit and that no teammate before it took. The
    action counts only where an agent points again, which the observation's last entry flags."""
    env = InspectorEnv(LOOK, n_envs=2, seed=7)
    obs = env.reset()
    assert env.action_size == 2 and env.layout[-1] == ("choosing", 1)
    np.testing.assert_array_equal(obs[..., -1], 1.0)
    cam_pos, cam_rot = LOOK.coverage.camera.world_pose(env.world.position, env.world.quaternion)
    action = np.zeros((2, 3, 2))
    pointed = env.choice.point(action, cam_pos, cam_rot)
    expected = np.full((2, 3), -1)
    for e in range(2):
        for j in range(3):
            distance = np.linalg.norm(env.choice.looks - pointed[e, j], axis=1)
            distance[[t for t in expected[e] if t >= 0]] = np.inf
            expected[e, j] = int(np.argmin(distance))
    start = env.goal.copy()
    env.step(action)
    np.testing.assert_array_equal(env.choice.target, expected)
    assert len(set(expected[0])) == 3 and len(set(expected[1])) == 3
    assert (np.linalg.norm(env.goal - start, axis=-1) > 0).any()  # the goals set off along their routes
    # an agent that is not due keeps its viewpoint whatever it points at
    keep = ~env.choice.choosing
    held = env.choice.target.copy()
    env.step(np.random.default_rng(0).uniform(-1, 1, (2, 3, 2)))
    np.testing.assert_array_equal(env.choice.target[keep], held[keep])
    env.close()


def test_the_same_seed_and_pointing_fly_the_same_episode_bit_for_bit():
    a, b = InspectorEnv(LOOK, n_envs=2, seed=5), InspectorEnv(LOOK, n_envs=2, seed=5)
    a.reset(), b.reset()
    rng = np.random.default_rng(3)
    for _ in range(12):
        action = rng.uniform(-1, 1, (2, 3, 2))
        ra, rb = a.step(action), b.step(action)
        np.testing.assert_array_equal(ra.observation, rb.observation)
        np.testing.assert_array_equal(a.choice.target, b.choice.target)
    a.close(), b.close()


def test_look_action_errors_name_what_is_wrong():
    with pytest.raises(ValueError, match="residual=greedy is invalid with action=look"):
        InspectorConfig(action="look", residual="greedy")
    with pytest.raises(ValueError, match="viewpoint or look"):
        InspectorConfig(action="point")
    env = InspectorEnv(LOOK, n_envs=1, seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.zeros((1, 3, 3)))  # two values an agent, not three
    with pytest.raises(ValueError, match="env.inspector.action=look"):
        env.greedy_action()
    env.close()


def test_look_field_sphere_points_anywhere_around_the_camera():
    """With ``look_field=sphere`` (u, v) is azimuth x 180 deg right of the boresight and elevation x 90 deg below it:
    u = 1 points straight behind (at a target the camera faces away from), u = 0.5 to the image's right, v = 1
    straight down; the hits are trimesh's own along those directions worked out by hand."""
    env = InspectorEnv(replace(LOOK, inspector=replace(LOOK.inspector, look_field="sphere")), n_envs=1, seed=4)
    env.reset()
    mesh = env.coverage.mesh
    centre = mesh.vertices.mean(axis=0)
    away = np.diag([1.0, 1.0, 1.0])  # boresight +x, left +y, up +z
    cam_pos = np.array([[centre + [6.0, 0.1, -0.2], centre + [0.2, 6.0, -0.3], centre + [0.1, -0.2, 6.0]]])
    action = np.array([[[1.0, 0.0], [0.5, 0.0], [0.0, 1.0]]])
    by_hand = np.array([[-1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])  # behind, to the right (-y), below (-z)
    np.testing.assert_allclose(env.choice.camera_direction(action)[0], by_hand, atol=1e-12)
    pointed = env.choice.point(action, cam_pos, np.tile(away, (1, 3, 1, 1)))
    for j in range(3):
        hit = first_hit(mesh, cam_pos[0, j], by_hand[j])
        assert hit is not None
        np.testing.assert_allclose(pointed[0, j], hit, atol=2e-3)
    # near the boresight both fields point the same way (to first order)
    small = np.array([[[0.01, -0.02]]])
    view = InspectorEnv(LOOK, n_envs=1, seed=4)
    np.testing.assert_allclose(
        view.choice.camera_direction(small * np.pi / np.tan(np.radians(LOOK.coverage.camera.hfov_deg) / 2) * [1, 0]),
        env.choice.camera_direction(small * np.array([1, 0])),
        atol=1e-4,
    )
    view.close()
    env.close()
    with pytest.raises(ValueError, match="look_field"):
        InspectorConfig(action="look", look_field="hemisphere")


def test_look_rules_point_the_same_way_in_sphere_coordinates():
    """benchmarks/look_rules.py's image rules, given ``look_field=sphere``, turn their image coordinates into azimuth
    and elevation: the camera direction each action stands for is the same in both fields."""
    import sys
    from pathlib import Path
    from types import SimpleNamespace

    sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
    from look_rules import InSphere

    view_action = np.array([[[0.7, -0.4], [0.0, 0.0], [-1.0, 1.0]]])
    pointer = SimpleNamespace(act=lambda env, obs: view_action)
    env = InspectorEnv(LOOK, n_envs=1, seed=4)
    sphere_action = InSphere(pointer).act(env, None)
    view_direction = env.choice.camera_direction(view_action)
    env.choice.field = "sphere"
    np.testing.assert_allclose(env.choice.camera_direction(sphere_action), view_direction, atol=1e-12)
    env.close()


def test_the_unseen_rule_reads_a_panorama_in_the_actions_coordinates():
    """With ``images.field=sphere`` look_rules.py's ``unseen`` rule points at the centre of the panorama block with
    the most unseen target pixels, in the action's own azimuth and elevation (a pixel and its action share them)."""
    import sys
    from pathlib import Path

    from avist_ma.coverage.images import TARGET_PART_0, ImagesConfig

    sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
    from look_rules import BLOCK, UnseenPointer

    sphere = replace(LOOK, inspector=replace(LOOK.inspector, look_field="sphere"))
    cfg = replace(sphere, images=ImagesConfig(channels=("depth", "seen", "segmentation"), size=32, field="sphere"))
    env = InspectorEnv(cfg, n_envs=1, seed=4)
    env.reset()
    segmentation = np.full((1, 3, 32, 32), TARGET_PART_0, dtype=np.uint8)
    seen = np.ones((1, 3, 32, 32), dtype=np.uint8)
    blocks = [(2, 5), (7, 0), (4, 4)]  # (row, column) of each agent's one unseen block, 8 x 8 blocks
    for j, (r, c) in enumerate(blocks):
        seen[0, j, r * BLOCK : (r + 1) * BLOCK, c * BLOCK : (c + 1) * BLOCK] = 0
    env.images.latest.update(segmentation=segmentation, seen=seen)
    centre = (np.arange(8) + 0.5) / 8 * 2 - 1
    expected = np.array([[[centre[c], centre[r]] for r, c in blocks]])
    np.testing.assert_allclose(UnseenPointer().act(env, None), expected, atol=1e-12)
    # a second, smaller unseen patch much nearer: 8 pixels at 5 m outweigh 16 at 40 m once counted exp(-depth / 25)
    seen[0, :, 6 * BLOCK : 6 * BLOCK + 2, BLOCK : 2 * BLOCK] = 0  # block (6, 1), half unseen
    depth = np.full((1, 3, 32, 32), 40.0, dtype=np.float32)
    depth[0, :, 6 * BLOCK : 7 * BLOCK, BLOCK : 2 * BLOCK] = 5.0
    env.images.latest.update(seen=seen, depth=depth)
    np.testing.assert_allclose(UnseenPointer().act(env, None), expected, atol=1e-12)  # most pixels: as before
    near = UnseenPointer(near=25.0).act(env, None)
    np.testing.assert_allclose(near, np.tile([centre[1], centre[6]], (1, 3, 1)), atol=1e-12)
    env.close()


def test_the_choice_log_counts_each_pointing_once_with_what_its_viewpoint_had_left():
    """benchmarks/look_choices.py logs each decision's pointings after the env took them: one row per agent whose
    observation flagged a choice, the chosen viewpoint's unseen area as it was when chosen, and whether the agent's
    next observation flags a choice again."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
    from look_choices import ChoiceLog

    env = InspectorEnv(LOOK, n_envs=2, seed=4)
    obs = env.reset()
    flags, gains = [], []
    log = ChoiceLog(lambda env, obs: np.tile([0.3, -0.2], (env.n_envs, env.n_agents, 1)))
    for _ in range(6):
        flags.append(obs[..., -1] > 0.5)  # the observation's choice flag, the pointer's own reading
        gains.append(env.viewpoint_gain.copy())
        obs = env.step(log.act(env, obs)).observation
    log.act(env, obs)  # logs the last decision's choices
    rows = np.concatenate(log.rows)
    assert len(rows) == sum(int(f.sum()) for f in flags[:6]) and flags[0].all()  # everyone points first
    again = np.concatenate([np.asarray(flags[t + 1] if t < 5 else obs[..., -1] > 0.5)[flags[t]] for t in range(6)])
    np.testing.assert_array_equal(rows[:, 2], again)
    assert (rows[:, 0] >= 0).all() and np.isin(rows[: int(flags[0].sum()), 0], gains[0]).all()
    env.close()
