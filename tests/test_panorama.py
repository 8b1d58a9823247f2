"""Panorama images (``env.images.field=sphere``, avist_ma/coverage/images.py): every direction about the camera in
the look action's azimuth and elevation. Ranges against a box's walls worked out by hand, a teammate behind the
camera, the pixel-action convention against the look action's own, and the errors."""

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from avist_ma.assets.spacecraft import MORPHOLOGIES
from avist_ma.assets.targets import Target, coverage_mesh
from avist_ma.coverage.camera import CameraConfig
from avist_ma.coverage.choice import PointedChoice
from avist_ma.coverage.images import (
    TARGET_PART_0,
    TEAMMATE,
    ImagesConfig,
    RayImager,
    sphere_coordinates,
    sphere_pixel_directions,
)
from avist_ma.coverage.visibility import RayCaster

CAMERA = CameraConfig(hfov_deg=60.0, vfov_deg=45.0, range_max=10.0)
NO_BOXES = (np.zeros((1, 1, 3)), np.tile(np.eye(3), (1, 1, 1, 1)), np.full((1, 1, 3), 0.01))


def test_panorama_pixels_look_where_their_azimuth_and_elevation_say():
    """Size 4: column centres at azimuths -135, -45, 45, 135 deg (left behind to right behind), rows at elevations
    67.5, 22.5 deg above and 22.5, 67.5 below the boresight; x boresight, y left, z up."""
    d = sphere_pixel_directions(4).reshape(4, 4, 3)
    for r, elevation in enumerate(np.radians([67.5, 22.5, -22.5, -67.5])):  # above the boresight is +z
        for c, right in enumerate(np.radians([-135.0, -45.0, 45.0, 135.0])):  # to the right is -y
            hand = [np.cos(elevation) * np.cos(right), -np.cos(elevation) * np.sin(right), np.sin(elevation)]
            np.testing.assert_allclose(d[r, c], hand, atol=1e-12)


def test_a_pixel_and_the_look_action_at_its_centre_share_a_direction():
    choice = PointedChoice.__new__(PointedChoice)
    choice.field, choice.camera = "sphere", CAMERA
    centre = (np.arange(6) + 0.5) / 6 * 2 - 1
    v, u = np.meshgrid(centre, centre, indexing="ij")
    action = np.stack([u, v], axis=-1).reshape(-1, 2)
    np.testing.assert_allclose(choice.camera_direction(action), sphere_pixel_directions(6), atol=1e-12)
    np.testing.assert_allclose(sphere_coordinates(3.0 * sphere_pixel_directions(6)), action, atol=1e-12)  # inverse


def test_panorama_depth_is_the_range_to_the_walls_of_a_box_around_the_camera():
    """A camera inside a closed 4 x 5 x 6 m box, off its centre and turned: each pixel's depth is its ray's range to
    the nearest wall, (wall - origin) / direction on the axis the ray leaves by, worked out in the box's frame; every
    pixel sees the target."""
    extents = np.array([4.0, 5.0, 6.0])
    box = trimesh.creation.box(extents=extents)
    mesh = coverage_mesh(Target("room", {"room": box}, standoff=0.1), 1.0)
    origin = np.array([0.7, -0.4, 1.1])
    camera_rot = Rotation.from_euler("zyx", [40, -15, 70], degrees=True).as_matrix()
    images = RayImager(mesh, CAMERA, 16, "sphere").render(origin[None, None], camera_rot[None, None], *NO_BOXES, None)
    rays = sphere_pixel_directions(16) @ camera_rot.T  # world frame
    wall = np.where(rays > 0, extents / 2, -extents / 2)
    with np.errstate(divide="ignore"):
        hand = np.where(np.abs(rays) > 1e-12, (wall - origin) / rays, np.inf).min(axis=1)
    np.testing.assert_allclose(images["depth"][0, 0].ravel(), hand, rtol=0, atol=2e-4)
    assert (images["segmentation"][0, 0] == TARGET_PART_0).all()


def test_a_teammate_behind_the_camera_is_in_its_panorama():
    """A 12U 0.6 m straight behind the camera (its box axis-aligned), a wall 6 m ahead: the pixels about azimuth 180 deg
    read teammate at the box's near face (range along the ray, by hand), those about the boresight the wall."""
    wall = trimesh.creation.box(extents=(0.2, 20.0, 20.0)).apply_translation([6.0, 0, 0])
    mesh = coverage_mesh(Target("wall", {"wall": wall}, standoff=0.5), 2.0)
    half = np.asarray(MORPHOLOGIES["12U"].half_extents)
    boxes = np.array([[[0.0, 0, 0], [-0.6, 0, 0]]])
    rotations = np.tile(np.eye(3), (1, 2, 1, 1))
    images = RayImager(mesh, CAMERA, 32, "sphere").render(
        boxes, rotations, boxes, rotations, np.tile(half, (1, 2, 1)), None
    )
    rays = sphere_pixel_directions(32).reshape(32, 32, 3)
    behind = rays[..., 0] < 0
    t = np.where(behind, (0.6 - half[0]) / np.where(behind, -rays[..., 0], 1.0), np.inf)  # to its near face
    hit = t[..., None] * rays
    on_box = behind & (np.abs(hit[..., 1]) < half[1] - 0.01) & (np.abs(hit[..., 2]) < half[2] - 0.01)
    seg, depth = images["segmentation"][0, 0], images["depth"][0, 0]
    assert on_box.sum() >= 4 and (seg[on_box] == TEAMMATE).all()
    np.testing.assert_allclose(depth[on_box], t[on_box], atol=1e-4)
    ahead = rays[..., 0] > np.cos(np.radians(30))
    assert ahead.sum() >= 4 and (seg[ahead] == TARGET_PART_0).all()
    np.testing.assert_allclose(depth[ahead], 5.9 / rays[..., 0][ahead], atol=1e-3)  # range to the wall's near face


def test_images_see_as_far_as_their_sight():
    """A camera at the centre of a closed 40 m cube: its walls, 20 m off, lie beyond the camera's 10 m, so the
    images show background at 10 m; with images.sight=50 every pixel reads its range to the nearest wall (by hand),
    and the look action points as far (at the wall, not 10 m along the ray)."""
    mesh = coverage_mesh(Target("hall", {"hall": trimesh.creation.box(extents=(40.0, 40.0, 40.0))}, 0.5), 4.0)
    near, far = ImagesConfig(channels=("depth",)), ImagesConfig(channels=("depth",), sight=50.0)
    assert near.seeing(CAMERA) is CAMERA and far.seeing(CAMERA).range_max == 50.0
    origin, rot = np.zeros((1, 1, 3)), np.tile(np.eye(3), (1, 1, 1, 1))
    blind = RayImager(mesh, near.seeing(CAMERA), 8, "sphere").render(origin, rot, *NO_BOXES, None)
    assert (blind["depth"] == 10.0).all() and (blind["segmentation"] == 0).all()
    seen = RayImager(mesh, far.seeing(CAMERA), 8, "sphere").render(origin, rot, *NO_BOXES, None)
    rays = sphere_pixel_directions(8)
    hand = (20.0 / np.abs(rays)).min(axis=1)  # the wall the ray leaves by
    np.testing.assert_allclose(seen["depth"][0, 0].ravel(), hand, atol=1e-3)
    assert (seen["segmentation"] == TARGET_PART_0).all()
    choice = PointedChoice.__new__(PointedChoice)
    choice.field, choice.camera = "sphere", far.seeing(CAMERA)
    choice.rays = RayCaster(mesh)
    ahead = choice.point(np.zeros((1, 1, 2)), origin, rot)  # the boresight, +x
    np.testing.assert_allclose(ahead[0, 0], [20.0, 0.0, 0.0], atol=1e-3)
    with pytest.raises(ValueError, match=r"images.sight=0.0 is invalid; allowed: null or a finite distance > 0 m"):
        ImagesConfig(channels=("depth",), sight=0.0)
    with pytest.raises(ValueError, match=r"images.sight=0.3 is invalid; allowed: beyond the camera's range_min"):
        ImagesConfig(channels=("depth",), sight=0.3).seeing(CAMERA)


def test_bad_panorama_settings_are_clear_errors():
    with pytest.raises(ValueError, match=r"images.field='fisheye' is invalid; allowed: one of \['view', 'sphere'\]"):
        ImagesConfig(channels=("depth",), field="fisheye")
    with pytest.raises(ValueError, match="images.field=sphere is a panorama of the ray channels"):
        ImagesConfig(channels=("depth", "rgb"), field="sphere")
