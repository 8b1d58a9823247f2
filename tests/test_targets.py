"""Procedural targets, mesh loading and the coverage mesh."""

import numpy as np
import pytest
import trimesh

from avist_ma.assets.targets import (
    BUILTIN_TARGETS,
    MeshFileError,
    coverage_mesh,
    get_target,
    load_target,
    random_station,
    venus_express,
)
from avist_ma.envs.config import EnvConfig


@pytest.fixture(scope="module")
def targets():
    return {name: build() for name, build in BUILTIN_TARGETS.items()}


def _extents(target, prefix):
    parts = [p for name, p in target.parts.items() if name.startswith(prefix)]
    assert parts, f"{target.name}: no part named {prefix}*"
    return parts, [np.sort(p.extents) for p in parts]


def _close(value, expected, rel=0.1):
    return abs(value - expected) <= rel * expected


@pytest.mark.parametrize("name", sorted(BUILTIN_TARGETS))
def test_parts_closed_with_outward_normals(targets, name):
    t = targets[name]
    assert np.isfinite(t.mesh.vertices).all()
    for part_name, part in t.parts.items():
        assert part.is_watertight and part.is_winding_consistent, part_name
        assert part.volume > 0, f"{part_name}: normals point inward"
        # outward: the centroid of a convex part lies behind each of its faces
        if part.is_convex:
            to_faces = part.triangles_center - part.centroid
            assert np.all(np.einsum("ij,ij->i", to_faces, part.face_normals) > 0), part_name
    np.testing.assert_allclose(t.bounding_radius, np.linalg.norm(t.mesh.vertices, axis=1).max())
    assert t.standoff > 0
    assert len(t.part_of_face) == len(t.mesh.faces)


def test_gateway_dimensions(targets):
    t = targets["gateway"]
    (ppe,), [e] = _extents(t, "ppe")
    assert _close(e[0], 3.0) and 5.0 <= e[2] <= 6.0  # 3 m diameter, 5-6 m long
    arrays, ext = _extents(t, "solar_array")
    assert len(arrays) == 2 and all(_close(x[1], 5.0) and _close(x[2], 20.0) for x in ext)
    _, [e] = _extents(t, "halo")
    assert _close(e[2], 7.0) and _close(e[0], 3.0)
    for prefix in ("ihab", "esprit", "docking_port", "radiator"):
        _extents(t, prefix)
    assert 20.0 <= t.bounds[1, 0] - t.bounds[0, 0] <= 30.0  # order of 20-30 m long


def test_iss_dimensions(targets):
    t = targets["iss"]
    _, [e] = _extents(t, "integrated_truss")
    assert _close(e[2], 109.0)
    arrays, ext = _extents(t, "solar_array")
    assert len(arrays) == 8 and all(_close(x[1], 12.0) and _close(x[2], 35.0) for x in ext)
    joints, _ = _extents(t, "bga")
    assert len(joints) == 8  # each wing on its rotary joint
    _extents(t, "sarj")
    _extents(t, "radiator")
    chain = [t.parts[n] for n in ("zvezda", "zarya", "unity", "destiny", "harmony", "pma2")]
    lo = min(p.bounds[0, 0] for p in chain)
    hi = max(p.bounds[1, 0] for p in chain)
    assert _close(hi - lo, 51.0)
    assert all(n in t.parts for n in ("columbus", "kibo", "tranquility"))
    wing_x = [p.bounds[:, 0] for n, p in t.parts.items() if n.startswith("solar_array")]
    assert _close(max(b[1] for b in wing_x) - min(b[0] for b in wing_x), 73.0 + 2.0)  # tip to tip ~73-75 m


def test_venus_express_dimensions(targets):
    t = targets["venus_express"]
    bus = t.parts["bus"]
    np.testing.assert_allclose(bus.extents, [1.5, 1.8, 1.4], rtol=1e-9)
    arrays, _ = _extents(t, "solar_array")
    span = max(p.bounds[1, 1] for p in arrays) - min(p.bounds[0, 1] for p in arrays)
    assert _close(span, 8.0)
    dish = t.parts["high_gain_dish"]
    assert _close(dish.extents[0], 1.3) and _close(dish.extents[1], 1.3)
    assert "main_engine_nozzle" in t.parts


def _touch_graph_connected(parts, tol=1e-6) -> bool:
    """Whether the parts' bounding boxes, touching or overlapping, link every part to every other."""
    boxes = [p.bounds for p in parts]
    seen, todo = {0}, [0]
    while todo:
        i = todo.pop()
        for j, b in enumerate(boxes):
            if j not in seen and np.all(boxes[i][0] <= b[1] + tol) and np.all(b[0] <= boxes[i][1] + tol):
                seen.add(j)
                todo.append(j)
    return len(seen) == len(boxes)


@pytest.mark.parametrize("seed", range(12))
def test_procedural_stations_are_closed_connected_and_sized(seed):
    t = get_target(f"station-{seed}")
    assert t.name == f"station-{seed}"
    for name, part in t.parts.items():
        assert part.is_watertight and part.is_winding_consistent and part.volume > 0, name
    assert _touch_graph_connected(list(t.parts.values())), "a part floats free of the station"
    extent = np.ptp(t.bounds, axis=0)
    np.testing.assert_allclose(t.bounds.sum(axis=0), 0.0, atol=1e-9)  # centred on its bounding box
    assert 8.0 <= extent.max() <= 140.0 and 2.0 <= t.standoff <= 5.0
    assert sum(n.startswith(("wing", "solar_array")) for n in t.parts) >= 2  # power: a pair of wings at least


def test_procedural_stations_follow_their_seed():
    assert random_station(4).content_hash == get_target("station-4").content_hash  # the same seed, the same station
    hashes = {random_station(s).content_hash for s in range(8)}
    assert len(hashes) == 8
    sizes = [np.ptp(random_station(s).bounds, axis=0).max() for s in range(12)]
    assert min(sizes) < 30.0 and max(sizes) > 90.0  # free-flyers and ISS-sized trusses both


def test_target_specs_are_checked_by_the_config():
    EnvConfig(task="inspect", target="station-12", target_mix=("gateway", "station-3"))
    with pytest.raises(ValueError, match=r"target=.station-x"):
        EnvConfig(task="inspect", target="station-x")
    with pytest.raises(ValueError, match=r"target_mix\[1\]=.mir"):
        EnvConfig(task="inspect", target_mix=("gateway", "mir"))
    with pytest.raises(ValueError, match="station-<seed>"):
        get_target("station-")


@pytest.mark.parametrize("ext", ["obj", "stl", "ply"])
def test_round_trip_through_files(tmp_path, ext):
    t = venus_express()
    path = tmp_path / f"vex.{ext}"
    t.mesh.export(path)
    loaded = load_target(path)
    np.testing.assert_allclose(loaded.mesh.area, t.mesh.area, rtol=1e-6)
    np.testing.assert_allclose(loaded.bounds, t.bounds, atol=1e-5)
    in_mm = load_target(path, units="mm", scale=1000.0)  # 1000 mm per file unit = 1 m per unit
    np.testing.assert_allclose(in_mm.bounds, t.bounds, atol=1e-5)
    assert get_target(str(path)).name == "vex"


def test_glb_scene_merges_parts(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.creation.box((1, 1, 1)), node_name="a")
    scene.add_geometry(
        trimesh.creation.icosphere(2), node_name="b", transform=trimesh.transformations.translation_matrix([3, 0, 0])
    )
    path = tmp_path / "two.glb"
    scene.export(path)
    t = load_target(path)
    assert sorted(t.parts) == ["a", "b"]
    np.testing.assert_allclose(t.bounds[1, 0], 4.0, atol=1e-6)


def test_degenerate_faces_removed(tmp_path):
    path = tmp_path / "deg.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\n")  # the second face has zero area
    assert len(load_target(path).mesh.faces) == 1


@pytest.mark.parametrize("ext", ["obj", "stl", "ply", "glb"])
def test_truncated_file_raises(tmp_path, ext):
    full = tmp_path / f"full.{ext}"
    venus_express().mesh.export(full)
    data = full.read_bytes()
    cut = tmp_path / f"cut.{ext}"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(MeshFileError, match="cut"):
        load_target(cut)


def test_bad_files_raise_naming_file_and_problem(tmp_path):
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    with pytest.raises(MeshFileError, match="empty.stl: file is empty"):
        load_target(empty)
    nan = tmp_path / "nan.obj"
    nan.write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(MeshFileError, match="nan.obj.*non-finite"):
        load_target(nan)
    with pytest.raises(MeshFileError, match="no such file"):
        load_target(tmp_path / "missing.ply")
    garbage = tmp_path / "garbage.ply"
    garbage.write_bytes(b"\x00\x01 not a mesh at all" * 10)
    with pytest.raises(MeshFileError, match="garbage.ply"):
        load_target(garbage)
    with pytest.raises(ValueError, match="units"):
        load_target(nan, units="furlong")


@pytest.mark.parametrize("max_edge", [0.25, 1.0])
def test_coverage_mesh_subdivision(max_edge):
    t = venus_express()
    cov = coverage_mesh(t, max_edge)
    edges = np.linalg.norm(cov.vertices[cov.faces] - np.roll(cov.vertices[cov.faces], 1, axis=1), axis=-1)
    assert edges.max() <= max_edge + 1e-9
    np.testing.assert_allclose(cov.total_area, t.mesh.area, rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(cov.normals, axis=1), 1.0, rtol=1e-9)
    # faces labelled as the bus lie on its six planes, normals along a box axis
    bus = cov.part_of_face == cov.part_names.index("bus")
    assert np.isclose(cov.areas[bus].sum(), 2 * (1.5 * 1.8 + 1.5 * 1.4 + 1.8 * 1.4))
    assert np.allclose(np.abs(cov.normals[bus]).max(axis=1), 1.0)
