"""Inspection targets: procedural station meshes at real scale, and any mesh file a user loads.

A :class:`Target` is a set of named closed parts (trimesh primitives with outward normals)
in the target frame (the world frame of the envs: target at the origin, quasi-static).
Parts may touch or overlap; the union is the solid. Built-ins:

- ``gateway``: Lunar Gateway (PPE with two roll-out arrays, HALO, I-Hab, ESPRIT, docking
  ports, radiators), modules along x, arrays along y;
- ``iss``: International Space Station (integrated truss along y, 8 array wings on rotary
  joints, radiators, pressurized module chain along x with side modules);
- ``venus_express``: box bus, two solar wings along y, high-gain dish on +z, main engine
  nozzle on -z;
- ``station-<seed>`` (e.g. ``station-7``): a procedural station drawn from the seed
  (:func:`random_station`), from a 15 m free-flyer to a 130 m truss station: the targets a
  learned inspector trains on so that it meets the ones above as targets never seen.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import trimesh

SECTIONS = 32
"""Facets around each procedural cylinder."""


@dataclass
class Target:
    """A target mesh made of named closed parts, in the target frame (m)."""

    name: str
    """Identifier, e.g. ``"gateway"`` or a file's stem."""
    parts: dict[str, trimesh.Trimesh]
    """Named closed parts; their union is the target."""
    standoff: float
    """Suggested minimum distance of an inspecting agent from the surface, m."""

    @cached_property
    def mesh(self) -> trimesh.Trimesh:
        """All parts in one mesh (faces ordered part by part, as in ``parts``)."""
        return trimesh.util.concatenate(list(self.parts.values()))

    @cached_property
    def part_of_face(self) -> np.ndarray:
        """Index into ``part_names`` of each face of ``mesh``, [F]."""
        return np.repeat(np.arange(len(self.parts)), [len(p.faces) for p in self.parts.values()])

    @property
    def part_names(self) -> list[str]:
        return list(self.parts)

    @cached_property
    def bounding_radius(self) -> float:
        """Radius of the smallest origin-centred sphere holding the target, m."""
        return float(np.linalg.norm(self.mesh.vertices, axis=1).max())

    @property
    def bounds(self) -> np.ndarray:
        """Axis-aligned bounds [[min x, y, z], [max x, y, z]], m."""
        return self.mesh.bounds

    @cached_property
    def content_hash(self) -> str:
        """SHA-256 of the vertices and faces: a cache key for anything derived from the geometry."""
        m = self.mesh
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(m.vertices, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(m.faces, dtype=np.int64).tobytes())
        return h.hexdigest()


# ----------------------------------------------------------------------------- primitives
def _box(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2))


def _cylinder(radius: float, p0, p1, sections: int = SECTIONS) -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=radius, segment=np.array([p0, p1], float), sections=sections)


def _revolved(profile, base, axis=(0.0, 0.0, 1.0), sections: int = 48) -> trimesh.Trimesh:
    """Solid of revolution of a closed (radius, height) profile about ``axis`` through ``base``."""
    mesh = trimesh.creation.revolve(np.asarray(profile, float), sections=sections)
    align = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], axis)
    mesh.apply_transform(trimesh.transformations.translation_matrix(base) @ align)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _centred(name: str, parts: dict[str, trimesh.Trimesh], standoff: float) -> Target:
    """Shift all parts so the target's bounding box is centred on the origin."""
    lo = np.min([p.bounds[0] for p in parts.values()], axis=0)
    hi = np.max([p.bounds[1] for p in parts.values()], axis=0)
    shift = trimesh.transformations.translation_matrix(-(lo + hi) / 2)
    for p in parts.values():
        p.apply_transform(shift)
    return Target(name, parts, standoff)


# ----------------------------------------------------------------------------- built-ins
def lunar_gateway() -> Target:
    """Lunar Gateway, initial configuration: about 23 m long, arrays 45 m tip to tip."""
    x = lambda x0, x1, r: _cylinder(r, (x0, 0, 0), (x1, 0, 0))  # noqa: E731 - module along x
    parts = {
        "ppe": x(0.0, 5.5, 1.5),  # Power and Propulsion Element, 3 m x 5.5 m
        "halo": x(5.5, 12.5, 1.5),  # Habitation and Logistics Outpost, 7 m x 3 m
        "ihab": x(12.5, 18.5, 2.1),  # International Habitat
        "esprit": x(18.5, 22.5, 1.5),  # refuelling and telecommunications element
        "docking_port_aft": x(22.5, 23.3, 0.65),
        "docking_port_halo_zenith": _cylinder(0.65, (9.0, 0, 1.4), (9.0, 0, 2.3)),
        "docking_port_halo_nadir": _cylinder(0.65, (9.0, 0, -1.4), (9.0, 0, -2.3)),
        "docking_port_ihab_side": _cylinder(0.65, (15.5, 2.0, 0), (15.5, 2.9, 0)),
        "radiator_halo_port": _box((7.5, -4.0, -0.03), (10.5, -1.4, 0.03)),
        "radiator_halo_starboard": _box((7.5, 1.4, -0.03), (10.5, 4.0, 0.03)),
    }
    for side, s in (("port", -1.0), ("starboard", 1.0)):
        parts[f"array_boom_{side}"] = _cylinder(0.1, (2.75, s * 1.4, 0), (2.75, s * 2.6, 0), sections=12)
        y0, y1 = sorted((s * 2.5, s * 22.5))
        parts[f"solar_array_{side}"] = _box((0.25, y0, -0.03), (5.25, y1, 0.03))  # roll-out array, 20 x 5 m
    return _centred("gateway", parts, standoff=3.0)


def iss() -> Target:
    """International Space Station: truss 109 m along y, module chain 51 m along x."""
    x = lambda x0, x1, r: _cylinder(r, (x0, 0, 0), (x1, 0, 0))  # noqa: E731
    parts = {
        "zvezda": x(-25.5, -12.5, 2.1),
        "zarya": x(-12.5, 0.0, 2.1),
        "unity": x(0.0, 5.5, 2.25),
        "destiny": x(5.5, 14.0, 2.15),
        "harmony": x(14.0, 23.5, 2.2),
        "pma2": x(23.5, 25.5, 0.9),
        "columbus": _cylinder(2.2, (19.0, 2.0, 0), (19.0, 9.0, 0)),
        "kibo": _cylinder(2.2, (19.0, -2.0, 0), (19.0, -13.0, 0)),
        "tranquility": _cylinder(2.2, (2.75, 0, -2.0), (2.75, 0, -9.0)),
        "z1_strut": _box((6.5, -1.5, 1.8), (9.0, 1.5, 4.0)),
        "integrated_truss": _box((5.5, -54.5, 4.0), (10.0, 54.5, 8.5)),
    }
    zc = 6.25  # truss mid-height
    for side, s in (("port", -1.0), ("starboard", 1.0)):
        parts[f"sarj_{side}"] = _cylinder(2.6, (7.75, s * 26.0, zc), (7.75, s * 28.5, zc))  # solar alpha rotary joint
        y0, y1 = sorted((s * 12.0, s * 15.0))
        parts[f"radiator_{side}"] = _box((10.0, y0, zc - 0.05), (23.5, y1, zc + 0.05))
        for station in (36.0, 50.0):
            yc = s * station
            for end, (root, tip, joint) in (("fore", (11.5, 46.5, (10.0, 11.5))), ("aft", (4.0, -31.0, (4.0, 5.5)))):
                tag = f"{side}_{int(station)}_{end}"
                # beta gimbal: the rotary joint each wing turns on
                parts[f"bga_{tag}"] = _cylinder(0.8, (joint[0], yc, zc), (joint[1], yc, zc), sections=16)
                lo, hi = sorted((root, tip))
                parts[f"solar_array_{tag}"] = _box((lo, yc - 6.0, zc - 0.05), (hi, yc + 6.0, zc + 0.05))  # 35 x 12 m
    return _centred("iss", parts, standoff=5.0)


def venus_express() -> Target:
    """Venus Express: 1.5 x 1.8 x 1.4 m bus, 8 m across the solar wings."""
    dish_r, dish_depth, shell = 0.65, 0.2, 0.03
    rr = np.linspace(0.0, dish_r, 12)
    bottom = np.c_[rr, dish_depth * (rr / dish_r) ** 2]
    dish_profile = np.vstack([bottom, (bottom + [0.0, shell])[::-1], bottom[:1]])
    nozzle_profile = [(0.08, 0.0), (0.25, -0.45), (0.27, -0.45), (0.10, 0.0), (0.08, 0.0)]
    parts = {
        "bus": _box((-0.75, -0.9, -0.7), (0.75, 0.9, 0.7)),
        "hga_mast": _cylinder(0.08, (0, 0, 0.7), (0, 0, 1.0), sections=12),
        "high_gain_dish": _revolved(dish_profile, base=(0.0, 0.0, 1.0)),  # 1.3 m dish
        "main_engine_nozzle": _revolved(nozzle_profile, base=(0.0, 0.0, -0.7)),
    }
    for side, s in (("port", -1.0), ("starboard", 1.0)):
        parts[f"solar_yoke_{side}"] = _cylinder(0.05, (0, s * 0.9, 0), (0, s * 1.1, 0), sections=12)
        y0, y1 = sorted((s * 1.1, s * 4.0))
        parts[f"solar_array_{side}"] = _box((-0.7, y0, -0.02), (0.7, y1, 0.02))
    return _centred("venus_express", parts, standoff=2.0)


def random_station(seed: int) -> Target:
    """A station drawn from ``seed``: a chain of 2-6 pressurized modules along x (3-12 m long, radius
    1.2-2.4 m) with up to 3 side modules along y or z; then either (probability 0.6) a truss across y
    above the chain (half-length 10-60 m) carrying 1-2 pairs of solar wings per side (8-35 x 4-12 m,
    along x) and radiators, or one pair of roll-out arrays on a module (5-22 x 2-6 m, along y).
    The standoff grows with the size (2 m at 10 m across, 5 m beyond 120 m)."""
    rng = np.random.default_rng(seed)
    parts: dict[str, trimesh.Trimesh] = {}
    modules, x0 = [], 0.0
    for i in range(int(rng.integers(2, 7))):
        length, radius = rng.uniform(3.0, 12.0), rng.uniform(1.2, 2.4)
        parts[f"module_{i}"] = _cylinder(radius, (x0, 0, 0), (x0 + length, 0, 0))
        modules.append((x0 + length / 2, radius))
        x0 += length
    for j in range(int(rng.integers(0, 4))):
        xc, radius = modules[int(rng.integers(len(modules)))]
        axis, sign = int(rng.choice([1, 2])), float(rng.choice([-1.0, 1.0]))
        p0, p1 = np.array([xc, 0.0, 0.0]), np.array([xc, 0.0, 0.0])
        p0[axis], p1[axis] = sign * 0.5 * radius, sign * (radius + rng.uniform(3.0, 10.0))
        parts[f"side_module_{j}"] = _cylinder(rng.uniform(0.8, min(radius, 2.0)), p0, p1)
    thin = 0.05
    if rng.uniform() < 0.6:  # a truss station
        xc, radius = modules[int(rng.integers(len(modules)))]
        half, width = rng.uniform(10.0, 60.0), rng.uniform(1.5, 4.0)
        z0 = radius + 0.5
        parts["truss_strut"] = _box((xc - 1.0, -1.0, radius * 0.5), (xc + 1.0, 1.0, z0))
        parts["truss"] = _box((xc - width / 2, -half, z0), (xc + width / 2, half, z0 + width))
        zc = z0 + width / 2
        wing_length, wing_width = rng.uniform(8.0, 35.0), rng.uniform(4.0, 12.0)
        stations = [0.85] if rng.uniform() < 0.5 else [0.55, 0.9]
        for side, s in (("port", -1.0), ("starboard", 1.0)):
            for st in stations:
                yc = s * (half * st)
                for end, sign in (("fore", 1.0), ("aft", -1.0)):
                    root = xc + sign * width / 2
                    lo, hi = sorted((root, root + sign * wing_length))
                    parts[f"wing_{side}_{int(100 * st)}_{end}"] = _box(
                        (lo, yc - wing_width / 2, zc - thin), (hi, yc + wing_width / 2, zc + thin)
                    )
            if rng.uniform() < 0.5:
                y0, y1 = sorted((s * half * 0.2, s * half * 0.35))
                parts[f"radiator_{side}"] = _box(
                    (xc + width / 2, y0, zc - thin), (xc + width / 2 + rng.uniform(4.0, 14.0), y1, zc + thin)
                )
    else:  # arrays on a module, as on a free-flyer
        xc, radius = modules[int(rng.integers(len(modules)))]
        length, width = rng.uniform(5.0, 22.0), rng.uniform(2.0, 6.0)
        for side, s in (("port", -1.0), ("starboard", 1.0)):
            y0, y1 = sorted((s * (radius + 0.8), s * (radius + 0.8 + length)))
            parts[f"array_boom_{side}"] = _cylinder(
                0.1, (xc, s * radius * 0.5, 0), (xc, s * (radius + 0.9), 0), sections=12
            )
            parts[f"solar_array_{side}"] = _box((xc - width / 2, y0, -thin), (xc + width / 2, y1, thin))
    extent = float(np.max(np.ptp(np.concatenate([p.bounds for p in parts.values()]), axis=0)))
    return _centred(f"station-{seed}", parts, standoff=round(float(np.clip(2.0 + (extent - 10.0) / 37.0, 2.0, 5.0)), 1))


STATION = re.compile(r"station-(\d+)")
"""Spec of a procedural station: ``station-<seed>``."""


def is_builtin(spec) -> bool:
    """Whether ``spec`` names a built-in target (a procedural station included)."""
    return isinstance(spec, str) and (spec in BUILTIN_TARGETS or STATION.fullmatch(spec) is not None)


BUILTIN_TARGETS: dict[str, Callable[[], Target]] = {
    "gateway": lunar_gateway,
    "iss": iss,
    "venus_express": venus_express,
}
"""Procedural targets by name."""

# ----------------------------------------------------------------------------- files
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "km": 1000.0, "in": 0.0254, "ft": 0.3048}
"""Length units a mesh file may be in, with their size in m."""

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")


class MeshFileError(ValueError):
    """A mesh file that cannot be used as a target; the message names the file and the problem."""


def load_target(
    path: str | Path,
    scale: float = 1.0,
    units: str = "m",
    name: str | None = None,
    standoff: float | None = None,
) -> Target:
    """Load a mesh file (OBJ, STL, PLY, GLB, ...) as a target.

    Scenes are merged (each geometry becomes a part). Degenerate and duplicate faces are
    removed. Vertices are multiplied by ``scale`` and converted from ``units`` to m.
    ``standoff`` defaults to 10% of the bounding radius, at least 1 m.
    """
    path = Path(path)
    if units not in UNITS:
        raise ValueError(f"units {units!r} unknown; allowed: {sorted(UNITS)}")
    if not np.isfinite(scale) or scale <= 0:
        raise ValueError(f"scale must be positive and finite, got {scale}")
    if not path.is_file():
        raise MeshFileError(f"{path}: no such file")
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise MeshFileError(f"{path}: unsupported mesh format {path.suffix!r}; supported: {MESH_SUFFIXES}")
    if path.stat().st_size == 0:
        raise MeshFileError(f"{path}: file is empty")
    if path.suffix.lower() == ".stl":
        _check_stl_length(path)
    try:
        loaded = trimesh.load(path, process=False)
    except Exception as exc:  # trimesh raises many types for a corrupt file
        raise MeshFileError(f"{path}: cannot be read as a mesh ({type(exc).__name__}: {exc})") from exc

    if isinstance(loaded, trimesh.Scene):
        meshes = {}
        for node in loaded.graph.nodes_geometry:
            transform, geom_name = loaded.graph[node]
            geom = loaded.geometry[geom_name]
            if isinstance(geom, trimesh.Trimesh):
                meshes[str(node)] = geom.copy().apply_transform(transform)
    elif isinstance(loaded, trimesh.Trimesh):
        meshes = {"mesh": loaded}
    elif isinstance(loaded, trimesh.PointCloud):
        raise MeshFileError(f"{path}: has vertices but no faces (truncated file?)")
    else:
        raise MeshFileError(f"{path}: holds no triangle mesh (got {type(loaded).__name__})")

    parts = {}
    factor = scale * UNITS[units]
    for part_name, mesh in meshes.items():
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces, dtype=np.int64)
        if not np.isfinite(vertices).all():
            raise MeshFileError(f"{path}: part {part_name!r} has non-finite vertex coordinates")
        if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
            raise MeshFileError(f"{path}: part {part_name!r} has faces indexing missing vertices (truncated file?)")
        mesh = trimesh.Trimesh(vertices * factor, faces, process=True)
        mesh.update_faces(mesh.nondegenerate_faces())
        mesh.update_faces(mesh.unique_faces())
        mesh.remove_unreferenced_vertices()
        if len(mesh.faces):
            parts[part_name] = mesh
    if not parts:
        raise MeshFileError(f"{path}: contains no non-degenerate triangles")
    target = Target(name or path.stem, parts, standoff=0.0)
    target.standoff = float(standoff) if standoff is not None else max(1.0, 0.1 * target.bounding_radius)
    return target


def _check_stl_length(path: Path) -> None:
    """A binary STL states its triangle count; an ASCII one ends with ``endsolid``."""
    data = path.read_bytes()
    size = len(data)
    if data[:5].lower() == b"solid" and b"facet" in data[:1024]:
        if b"endsolid" not in data[-256:]:
            raise MeshFileError(f"{path}: ASCII STL has no closing 'endsolid' line (truncated file?)")
        return
    if size < 84:
        raise MeshFileError(f"{path}: {size} bytes is too short for a binary STL header (truncated file?)")
    count = int.from_bytes(data[80:84], "little")
    if size < 84 + 50 * count:
        raise MeshFileError(
            f"{path}: binary STL header states {count} triangles ({84 + 50 * count} bytes), file has {size} bytes "
            f"(truncated)"
        )


def get_target(spec: str | Path | Target, **load_kwargs) -> Target:
    """A built-in target by name, a mesh file path, or a :class:`Target` as is."""
    if isinstance(spec, Target):
        return spec
    if isinstance(spec, str) and spec in BUILTIN_TARGETS:
        return BUILTIN_TARGETS[spec]()
    if isinstance(spec, str) and (station := STATION.fullmatch(spec)):
        return random_station(int(station.group(1)))
    if Path(spec).suffix.lower() in MESH_SUFFIXES:
        return load_target(spec, **load_kwargs)
    raise ValueError(
        f"unknown target {spec!r}; built-in: {sorted(BUILTIN_TARGETS)}, station-<seed>, or a mesh file {MESH_SUFFIXES}"
    )


# ----------------------------------------------------------------------------- coverage mesh
@dataclass(frozen=True)
class CoverageMesh:
    """The target subdivided so that no edge exceeds ``max_edge`` (m); per-face data [F, ...]."""

    vertices: np.ndarray
    """[V, 3] m."""
    faces: np.ndarray
    """[F, 3] vertex indices."""
    areas: np.ndarray
    """[F] m^2."""
    normals: np.ndarray
    """[F, 3] outward unit normals."""
    centroids: np.ndarray
    """[F, 3] m."""
    part_of_face: np.ndarray
    """[F] index into ``part_names``."""
    part_names: tuple[str, ...]
    max_edge: float

    @property
    def total_area(self) -> float:
        return float(self.areas.sum())


def coverage_mesh(target: Target, max_edge: float) -> CoverageMesh:
    """Subdivide every face of ``target`` until no edge is longer than ``max_edge`` m."""
    if not np.isfinite(max_edge) or max_edge <= 0:
        raise ValueError(f"max_edge must be a positive length in m, got {max_edge}")
    mesh = target.mesh
    longest = float(mesh.edges_unique_length.max())
    iterations = max(1, int(np.ceil(np.log2(max(longest / max_edge, 1.0)))) + 1)
    vertices, faces, index = trimesh.remesh.subdivide_to_size(
        mesh.vertices, mesh.faces, max_edge=max_edge, max_iter=iterations, return_index=True
    )
    sub = trimesh.Trimesh(vertices, faces, process=False)
    return CoverageMesh(
        vertices=np.asarray(sub.vertices),
        faces=np.asarray(sub.faces),
        areas=np.asarray(sub.area_faces),
        normals=np.asarray(sub.face_normals),
        centroids=np.asarray(sub.triangles_center),
        part_of_face=target.part_of_face[index],
        part_names=tuple(target.part_names),
        max_edge=float(max_edge),
    )
