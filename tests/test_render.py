"""Offscreen rendering of targets and agents (needs MUJOCO_GL=egl and Mesa's EGL)."""

import os

import numpy as np
from conftest import render_or_skip

os.environ.setdefault("MUJOCO_GL", "egl")

from avist_ma.assets.spacecraft import MORPHOLOGIES  # noqa: E402
from avist_ma.assets.targets import venus_express  # noqa: E402
from avist_ma.sim.render import SceneRenderer, build_render_model  # noqa: E402
from avist_ma.sim.world import World  # noqa: E402


def test_render_model_holds_target_and_agent_boxes_only():
    target = venus_express()
    model = build_render_model(target, [MORPHOLOGIES["3U"], MORPHOLOGIES["6U"]])
    assert model.nmesh == len(target.parts) and model.nmocap == 3  # the view camera and two agents
    assert model.nmeshface == len(target.mesh.faces)
    np.testing.assert_allclose(model.geom_size[-1], MORPHOLOGIES["6U"].half_extents)
    # the physics models stay free of the target mesh
    world = World(1, ["3U", "6U"])
    assert all(m.nmesh == 0 for m in world.models)
    world.close()


def test_offscreen_frame_shows_target_and_agent():
    target = venus_express()
    renderer = render_or_skip(lambda: SceneRenderer(target, [MORPHOLOGIES["12U"]], width=160, height=120))
    empty = renderer.render(np.array([[100.0, 100.0, 100.0]]), np.array([[1.0, 0, 0, 0]]))
    assert empty.shape == (120, 160, 3) and empty.dtype == np.uint8
    assert (empty.max(axis=2) > 30).mean() > 0.05  # the target covers part of the frame
    # an agent placed between the camera and the target changes the picture
    cam = renderer.camera
    az, el = np.deg2rad(cam.azimuth), np.deg2rad(cam.elevation)
    towards_camera = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    with_agent = renderer.render(-towards_camera[None] * 0.5 * cam.distance, np.array([[1.0, 0, 0, 0]]))
    renderer.close()
    assert np.abs(with_agent.astype(int) - empty.astype(int)).sum() > 0


def test_camera_view_shows_exactly_the_parts_the_coverage_model_sees():
    """Small cubes placed inside and just outside the inspection camera's field of view, the camera
    rolled 90 deg about its boresight: the rendered segmentation holds exactly the cubes whose faces
    the coverage model counts as seen (so the render uses the camera's pose, roll and both FOV angles)."""
    import trimesh

    from avist_ma.assets.targets import Target, coverage_mesh
    from avist_ma.coverage.camera import CameraConfig
    from avist_ma.coverage.visibility import Visibility

    camera = CameraConfig(hfov_deg=60.0, vfov_deg=45.0)
    # camera-to-world: boresight world +x, camera up = world +y (rolled 90 deg), camera left = world -z
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    angles = {
        "centre": (0, 0),
        "left25": (25, 0),
        "up18": (0, 18),
        "corner": (-20, -15),  # inside (h +-30, v +-22.5)
        "up25": (0, 25),
        "left35": (35, 0),
        "down26": (0, -26),
    }  # outside
    parts = {}
    for name, (az, el) in angles.items():
        az, el = np.deg2rad(az), np.deg2rad(el)
        direction = rotation @ np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        parts[name] = trimesh.creation.box(extents=(0.3, 0.3, 0.3)).apply_translation(5.0 * direction)
    target = Target("cubes", parts, standoff=0.5)

    mesh = coverage_mesh(target, 0.5)
    _, faces = Visibility(mesh, target.mesh, camera).visible(np.zeros((1, 3)), rotation[None])
    centres = np.array([p.centroid for p in parts.values()])
    nearest = np.argmin(np.linalg.norm(mesh.centroids[faces][:, None] - centres[None], axis=-1), axis=1)
    seen = {list(parts)[i] for i in np.unique(nearest)}
    assert seen == {"centre", "left25", "up18", "corner"}  # the camera model as derived by hand

    renderer = render_or_skip(lambda: SceneRenderer(target, [], width=64, height=48))
    seg = renderer.camera_view(np.zeros(3), rotation, camera.hfov_deg, camera.vfov_deg, height=240, segmentation=True)
    image = renderer.camera_view(np.zeros(3), rotation, camera.hfov_deg, camera.vfov_deg, height=240)
    renderer.close()
    assert seg.shape == (240, 335) and image.shape == (240, 335, 3)  # aspect tan(30) / tan(22.5)
    in_image = {renderer.model.geom(i).name.removeprefix("target_") for i in np.unique(seg) if i >= 0}
    assert in_image == seen
