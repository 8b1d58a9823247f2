"""Coverage: visibility against analytic shapes and independent ray casting; team tracking."""

import numpy as np
import pytest
import trimesh
from conftest import render_or_skip
from trimesh.ray.ray_triangle import RayMeshIntersector  # pure numpy, independent of embree

from avist_ma.assets.targets import Target, coverage_mesh, lunar_gateway
from avist_ma.coverage.camera import CameraConfig
from avist_ma.coverage.export import UNSEEN_RGB, count_colors, export_ply, heatmap_png, view_bins
from avist_ma.coverage.tracker import CoverageConfig, CoverageTracker
from avist_ma.coverage.visibility import RayCaster, Visibility, reachable_faces

WIDE = dict(hfov_deg=120.0, vfov_deg=120.0, range_min=0.0, range_max=100.0)


def look_along(forward, up=(0.0, 0.0, 1.0)):
    """Camera-to-world rotation [3, 3] with +x along ``forward``."""
    f = np.asarray(forward, float) / np.linalg.norm(forward)
    up = np.asarray(up, float)
    if abs(f @ up) > 0.99:
        up = np.array([0.0, 1.0, 0.0])
    left = np.cross(up, f)
    left /= np.linalg.norm(left)
    return np.stack([f, left, np.cross(f, left)], axis=1)


def seen_faces(target, max_edge, camera, positions, forwards):
    mesh = coverage_mesh(target, max_edge)
    vis = Visibility(mesh, target.mesh, camera)
    rot = np.array([look_along(f) for f in forwards])
    cam, faces = vis.visible(np.asarray(positions, float), rot)
    return mesh, vis, cam, faces


def test_sphere_cap_fraction():
    radius, dist = 1.0, 3.0
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=radius)
    target = Target("sphere", {"sphere": sphere}, standoff=0.5)
    camera = CameraConfig(hfov_deg=80, vfov_deg=80, range_min=0.0, range_max=10.0, max_incidence_deg=90.0)
    mesh, _, _, faces = seen_faces(target, 10.0, camera, [[dist, 0, 0]], [[-1, 0, 0]])
    fraction = mesh.areas[faces].sum() / mesh.total_area
    assert abs(fraction - (1 - radius / dist) / 2) < 0.02


def _plate(size=2.0, centre=(5.0, 0.0, 0.0), tilt_deg=0.0):
    plate = trimesh.creation.box((0.02, size, size))  # thin plate, front face normal -x
    plate.apply_transform(trimesh.transformations.rotation_matrix(np.deg2rad(tilt_deg), [0, 0, 1]))
    plate.apply_translation(centre)
    return Target("plate", {"plate": plate}, standoff=0.5)


def _front_area_seen(target, camera, position=(0, 0, 0), forward=(1, 0, 0), tilt_deg=0.0):
    mesh, _, _, faces = seen_faces(target, 0.25, camera, [position], [forward])
    t = np.deg2rad(tilt_deg)
    front = mesh.normals @ np.array([-np.cos(t), -np.sin(t), 0.0]) > 0.99
    return mesh.areas[np.intersect1d(faces, np.flatnonzero(front))].sum() / mesh.areas[front].sum()


def test_occlusion_query_agrees_with_an_independent_first_hit():
    """RayCaster.clear (embree's occlusion query, stopped at a distance) against trimesh's
    pure-numpy first hit: a ray is clear exactly when its first hit lies beyond the limit."""
    box = trimesh.creation.box((2.0, 2.0, 2.0))
    rng = np.random.default_rng(3)
    origins = rng.uniform(-6, 6, (400, 3))
    origins = origins[np.abs(origins).max(axis=1) > 1.5]  # outside the box
    directions = rng.uniform(-1.5, 1.5, origins.shape) - origins  # about two in three aim at the box
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    limit = rng.uniform(0.5, 12.0, len(origins))
    first = np.full(len(origins), np.inf)
    loc, ray, _ = RayMeshIntersector(box).intersects_location(origins, directions, multiple_hits=True)
    np.minimum.at(first, ray, np.linalg.norm(loc - origins[ray], axis=1))
    margin = np.abs(first - limit) > 1e-3  # float32 rays: skip limits within a hair of the surface
    assert margin.sum() > 300 and (first < limit).sum() > 50 and (first > limit).sum() > 50
    clear = RayCaster(box).clear(origins, directions, limit)
    np.testing.assert_array_equal(clear[margin], (first >= limit)[margin])


def test_plate_in_band_seen_outside_band_or_behind_or_tilted_not():
    camera = CameraConfig(hfov_deg=60, vfov_deg=60, range_min=1.0, range_max=10.0, max_incidence_deg=60.0)
    assert _front_area_seen(_plate(), camera) == pytest.approx(1.0)
    assert _front_area_seen(_plate(centre=(12.0, 0, 0)), camera) == 0.0  # beyond range_max
    assert _front_area_seen(_plate(centre=(0.5, 0, 0), size=0.3), camera) == 0.0  # inside range_min
    assert _front_area_seen(_plate(), camera, forward=(-1, 0, 0)) == 0.0  # behind the camera
    assert _front_area_seen(_plate(tilt_deg=50), camera, tilt_deg=50) > 0.99  # within the incidence limit
    assert _front_area_seen(_plate(tilt_deg=70), camera, tilt_deg=70) == 0.0  # beyond it


def test_occlusion_hides_the_central_projection_of_the_near_face():
    d_box, d_plate, side = 2.0, 5.0, 1.0
    box = trimesh.creation.box((side, side, side))
    box.apply_translation([d_box + side / 2, 0, 0])  # near face at x = d_box, facing the camera
    plate = trimesh.creation.box((0.02, 6.0, 6.0))
    plate.apply_translation([d_plate + 0.01, 0, 0])  # front face at x = d_plate
    target = Target("occluded", {"box": box, "plate": plate}, standoff=0.5)
    camera = CameraConfig(hfov_deg=100, vfov_deg=100, range_min=0.0, range_max=20.0, max_incidence_deg=60.0)
    mesh, _, _, faces = seen_faces(target, 0.05, camera, [[0, 0, 0]], [[1, 0, 0]])
    plate_front = (mesh.part_of_face == 1) & (mesh.normals[:, 0] < -0.5)
    seen = np.zeros(len(mesh.faces), dtype=bool)
    seen[faces] = True
    hidden = mesh.areas[plate_front & ~seen].sum()
    expected = (d_plate / d_box) ** 2 * side * side
    assert abs(hidden - expected) / expected < 0.05


@pytest.fixture(scope="module")
def gateway():
    return lunar_gateway()


def _random_views(target, count, rng):
    base, faces = trimesh.sample.sample_surface(target.mesh, count, seed=int(rng.integers(1 << 30)))
    pos = base + target.mesh.face_normals[faces] * rng.uniform(3.0, 6.0, (count, 1))
    aim = base + rng.normal(scale=1.0, size=base.shape)
    return pos, aim - pos


def test_brute_force_grid_of_rays_agrees(gateway):
    rng = np.random.default_rng(3)
    camera = CameraConfig()
    mesh = coverage_mesh(gateway, 1.25)
    vis = Visibility(mesh, gateway.mesh, camera)
    reference = RayMeshIntersector(trimesh.Trimesh(mesh.vertices, mesh.faces, process=False))
    pos, fwd = _random_views(gateway, 3, rng)
    checked = 0
    th, tv = np.tan(np.deg2rad(camera.hfov_deg) / 2), np.tan(np.deg2rad(camera.vfov_deg) / 2)
    for p, f in zip(pos, fwd):
        rot = look_along(f)
        _, faces = vis.visible(p[None], rot[None])
        code_seen = set(faces.tolist())
        # every face the code calls seen: a ray aimed at its centroid reaches it first
        if faces.size:
            to_c = mesh.centroids[faces] - p
            dist = np.linalg.norm(to_c, axis=1)
            loc, ray_i, _ = reference.intersects_location(
                np.tile(p, (len(faces), 1)), to_c / dist[:, None], multiple_hits=False
            )
            first = np.full(len(faces), np.inf)
            first[ray_i] = np.linalg.norm(loc - p, axis=1)
            assert np.all(first >= dist - 1e-3)
        # a dense grid of rays over the field of view (first hit, then the same rules)
        u, v = np.meshgrid(np.linspace(-th, th, 120), np.linspace(-tv, tv, 90))
        dirs = (rot @ np.stack([np.ones(u.size), u.ravel(), v.ravel()])).T
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        hit_face = reference.intersects_first(np.tile(p, (len(dirs), 1)), dirs)
        grid = np.unique(hit_face[hit_face >= 0])
        c = mesh.centroids[grid] - p
        d = np.linalg.norm(c, axis=1)
        local = c @ rot
        rules = (
            (local[:, 0] > 0) & (np.abs(local[:, 1]) <= local[:, 0] * th) & (np.abs(local[:, 2]) <= local[:, 0] * tv)
        )
        rules &= (d >= camera.range_min) & (d <= camera.range_max)
        rules &= -np.einsum("ij,ij->i", mesh.normals[grid], c) >= camera.cos_max_incidence * d
        missed = [g for g in grid[rules] if g not in code_seen]
        # a face the grid finds but the code does not must be one whose centroid is hidden
        # (partly occluded) or too small for the grid to be sure of
        for g in missed:
            to_c = mesh.centroids[g] - p
            dist = np.linalg.norm(to_c)
            loc, _, _ = reference.intersects_location(p[None], (to_c / dist)[None], multiple_hits=False)
            blocked = len(loc) and np.linalg.norm(loc[0] - p) < dist - 1e-3
            assert blocked or mesh.areas[g] < (dist * 2 * th / 120) ** 2, g
        checked += rules.sum()
    assert checked > 100  # the views looked at real surface


def _tracker(target, n_envs, n_agents, tmp_path, **camera):
    return CoverageTracker(
        n_envs, n_agents, target, CoverageConfig(max_edge=0.25, camera=CameraConfig(**camera)), cache_dir=tmp_path
    )


def _quat_look(forward):
    r = look_along(forward)
    m = np.eye(4)
    m[:3, :3] = r
    return trimesh.transformations.quaternion_from_matrix(m)


def test_team_union_credit_monotone_and_reset(tmp_path):
    sphere = Target("sphere", {"sphere": trimesh.creation.icosphere(subdivisions=4, radius=1.0)}, standoff=0.5)
    tr = _tracker(sphere, 2, 2, tmp_path, **WIDE, max_incidence_deg=90.0)
    pos = np.array([[[3.0, 0, 0], [-3.0, 0, 0]], [[3.0, 0, 0], [3.0, 0.1, 0]]])
    quat = np.array(
        [[_quat_look([-1, 0, 0]), _quat_look([1, 0, 0])], [_quat_look([-1, 0, 0]), _quat_look([-1, -0.033, 0])]]
    )
    out = tr.update(pos, quat, np.zeros(2))
    # env 0: opposite cameras see disjoint caps; the union is the sum
    single = _tracker(sphere, 1, 1, tmp_path, **WIDE, max_incidence_deg=90.0)
    single.update(pos[:1, :1], quat[:1, :1], np.zeros(1))
    cap = single.coverage()[0]
    assert tr.coverage()[0] == pytest.approx(2 * cap, rel=1e-9)
    assert out.new_area_fraction[0] == pytest.approx(tr.coverage()[0])
    np.testing.assert_allclose(tr.agent_area[0], [cap * tr.total_area] * 2, rtol=0.02)
    # env 1: two cameras side by side; the lower index gets the shared faces
    assert tr.agent_area[1, 0] > 10 * tr.agent_area[1, 1]
    assert tr.redundant_views[1] > 0 and tr.redundant_views[0] == 0
    np.testing.assert_array_equal(np.unique(tr.first_seer[tr.seen]), [0, 1])
    before = tr.coverage().copy()
    moved = pos.copy()
    moved[1, 0] = [0, 3.0, 0]
    quat2 = quat.copy()
    quat2[1, 0] = _quat_look([0, -1, 0])
    tr.update(moved, quat2, np.ones(2))
    assert np.all(tr.coverage() >= before)
    seen_env0 = tr.seen[0].copy()
    tr.reset([1])
    assert not tr.seen[1].any() and tr.agent_area[1].sum() == 0 and np.isnan(tr.milestone_time[1]).all()
    np.testing.assert_array_equal(tr.seen[0], seen_env0)
    # inactive cameras see nothing
    tr.update(pos, quat, np.zeros(2), active=np.array([[True, True], [False, False]]))
    assert not tr.seen[1].any()


def test_sun_excludes_faces_away_from_it_and_shadowed(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    sun = (1.0, 0.0, 0.0)
    target = Target("sphere", {"sphere": sphere}, standoff=0.5)
    camera = CameraConfig(**WIDE, max_incidence_deg=90.0, sun_direction=sun)
    mesh, vis, _, faces = seen_faces(target, 10.0, camera, [[0, 3.0, 0]], [[0, -1, 0]])
    assert len(faces) > 0 and np.all(mesh.normals[faces] @ np.array(sun) > 0)
    # a plate shadowed by a box between it and the sun
    box = trimesh.creation.box((1, 1, 1))
    box.apply_translation([3.0, 0, 0])
    plate = trimesh.creation.box((0.02, 4, 4))  # front face normal +x, toward the sun
    target = Target("shadow", {"box": box, "plate": plate}, standoff=0.5)
    mesh, vis, _, faces = seen_faces(target, 0.1, camera, [[8.0, 0, 3.0]], [[-1, 0, -0.35]])
    plate_front = (mesh.part_of_face == 1) & (mesh.normals[:, 0] > 0.5)
    in_shadow = plate_front & (np.abs(mesh.centroids[:, 1]) < 0.45) & (np.abs(mesh.centroids[:, 2]) < 0.45)
    lit_region = plate_front & ((np.abs(mesh.centroids[:, 1]) > 0.55) | (np.abs(mesh.centroids[:, 2]) > 0.55))
    assert not vis.lit[in_shadow].any() and vis.lit[lit_region].all()
    assert (
        not np.isin(np.flatnonzero(in_shadow), faces).any() and np.isin(np.flatnonzero(lit_region), faces).mean() > 0.8
    )


def test_reachable_mask(tmp_path):
    camera = CameraConfig()
    box = Target("box", {"box": trimesh.creation.box((2, 2, 2))}, standoff=1.0)
    assert reachable_faces(box, coverage_mesh(box, 0.5), camera, cache_dir=tmp_path).all()
    # a thin rod whose end cap sits inside a big cylinder: that cap is never visible
    hub = trimesh.creation.cylinder(radius=1.0, height=2.0)
    rod = trimesh.creation.cylinder(radius=0.2, segment=[[0, 0, 0.5], [0, 0, 4.0]])
    joint = Target("joint", {"hub": hub, "rod": rod}, standoff=1.0)
    mesh = coverage_mesh(joint, 0.3)
    mask = reachable_faces(joint, mesh, camera, cache_dir=tmp_path)
    inner_cap = (mesh.part_of_face == 1) & (mesh.normals[:, 2] < -0.9)
    outer_top = (
        (mesh.part_of_face == 0) & (mesh.normals[:, 2] > 0.9) & (np.linalg.norm(mesh.centroids[:, :2], axis=1) > 0.4)
    )
    assert inner_cap.any() and not mask[inner_cap].any()
    assert mask[outer_top].all()
    again = reachable_faces(joint, mesh, camera, cache_dir=tmp_path)  # from the cache
    np.testing.assert_array_equal(again, mask)


def test_deterministic_and_exports(gateway, tmp_path):
    rng = np.random.default_rng(11)
    pos, fwd = _random_views(gateway, 8, rng)
    quat = np.array([_quat_look(f) for f in fwd])
    cfg = CoverageConfig()
    a = CoverageTracker(2, 4, gateway, cfg, cache_dir=tmp_path)
    b = CoverageTracker(2, 4, gateway, cfg, cache_dir=tmp_path)
    for tr in (a, b):
        tr.update(pos.reshape(2, 4, 3), quat.reshape(2, 4, 4), np.zeros(2))
    np.testing.assert_array_equal(a.seen, b.seen)
    np.testing.assert_array_equal(a.first_seer, b.first_seer)
    assert 0 < a.coverage()[0] <= a.coverage_reachable()[0] <= 1
    ply = export_ply(a.mesh, a.view_count[0], tmp_path / "seen.ply")
    back = trimesh.load(ply, process=False)
    assert len(back.faces) == len(a.mesh.faces)
    np.testing.assert_array_equal(back.visual.face_colors[:, :3], count_colors(a.view_count[0]))
    assert (count_colors(a.view_count[0])[a.view_count[0] == 0] == UNSEEN_RGB).all()
    with pytest.raises(ValueError, match="one value per face"):
        export_ply(a.mesh, a.view_count[0][:-1], tmp_path / "bad.ply")
    png = render_or_skip(lambda: heatmap_png(a.mesh, a.view_count[0], tmp_path / "heat.png", width=160, height=120))
    assert png.stat().st_size > 0


def test_heatmap_bins_hold_their_counts():
    counts = np.array([0, 1, 2, 3, 5, 9, 40, 100, 0, 7])
    key, edges = view_bins(counts, bins=8)
    assert (
        edges[0] == 1 and edges[-1] > counts.max() and (np.diff(edges) > 0).all()
    )  # integer edges from 1 past the top
    assert (key[counts == 0] == 0).all() and (key[counts > 0] >= 1).all()
    seen = counts > 0
    assert (edges[key[seen] - 1] <= counts[seen]).all() and (counts[seen] < edges[key[seen]]).all()
    key1, edges1 = view_bins(np.array([0, 1, 1]), bins=8)  # one count: one bin [1, 2)
    assert list(edges1) == [1, 2] and list(key1) == [0, 1, 1]


def test_invalid_camera_and_coverage_config():
    with pytest.raises(ValueError, match="hfov_deg"):
        CameraConfig(hfov_deg=0)
    with pytest.raises(ValueError, match="range"):
        CameraConfig(range_min=5, range_max=2)
    with pytest.raises(ValueError, match="sun_direction"):
        CameraConfig(sun_direction=(0, 0, 0))
    with pytest.raises(ValueError, match="rate_hz"):
        CoverageConfig(rate_hz=0)
    assert CoverageConfig(rate_hz=1.0).interval_steps(0.1) == 10


def test_count_views_off_keeps_coverage_and_credit(gateway, tmp_path):
    rng = np.random.default_rng(5)
    pos, fwd = _random_views(gateway, 8, rng)  # 2 updates x 2 envs x 2 agents
    quat = np.array([_quat_look(f) for f in fwd]).reshape(2, 2, 2, 4)
    pos = pos.reshape(2, 2, 2, 3)
    pos[1, :, 1], quat[1, :, 1] = pos[0, :, 0], quat[0, :, 0]  # the second update re-sees what agent 0 saw
    full = CoverageTracker(2, 2, gateway, CoverageConfig(), cache_dir=tmp_path)
    lean = CoverageTracker(2, 2, gateway, CoverageConfig(count_views=False), cache_dir=tmp_path)
    for step in range(2):  # the second update sees faces the first already saw
        a = full.update(pos[step], quat[step], np.full(2, float(step)))
        b = lean.update(pos[step], quat[step], np.full(2, float(step)))
        np.testing.assert_array_equal(a.new_area_fraction, b.new_area_fraction)
    np.testing.assert_array_equal(full.seen, lean.seen)
    np.testing.assert_array_equal(full.first_seer, lean.first_seer)
    assert full.redundant_views.sum() > 0 and lean.redundant_views.sum() == 0
    assert (lean.view_count <= 1).all() and full.view_count.max() >= 1
