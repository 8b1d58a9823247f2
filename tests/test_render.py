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
    assert model.nmesh == len(target.parts) and model.nmocap == 2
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
