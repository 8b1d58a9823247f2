"""Coverage exports: per-face seen counts as a coloured PLY and as a PNG heatmap render."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from avist_ma.assets.targets import CoverageMesh

UNSEEN_RGB = np.array([90, 90, 90])
# seen counts 1..max run from dark blue through teal to yellow (a short viridis-like ramp)
_RAMP = np.array([[59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float)


def count_colors(counts: np.ndarray) -> np.ndarray:
    """RGB uint8 [F, 3]: grey for unseen, then a ramp over log(1 + count) up to the maximum."""
    counts = np.asarray(counts)
    colors = np.tile(UNSEEN_RGB, (len(counts), 1)).astype(float)
    seen = counts > 0
    if seen.any():
        top = np.log1p(counts.max())
        t = np.log1p(counts[seen]) / top if top > np.log1p(1) else np.zeros(seen.sum())
        pos = t * (len(_RAMP) - 1)
        lo = np.minimum(np.floor(pos).astype(int), len(_RAMP) - 2)
        frac = (pos - lo)[:, None]
        colors[seen] = _RAMP[lo] * (1 - frac) + _RAMP[lo + 1] * frac
    return colors.round().astype(np.uint8)


def export_ply(mesh: CoverageMesh, counts: np.ndarray, path: str | Path) -> Path:
    """Write the coverage mesh with per-face colours (and the counts as a face attribute) to PLY."""
    counts = np.asarray(counts)
    if counts.shape != (len(mesh.faces),):
        raise ValueError(f"counts must have one value per face ({len(mesh.faces)}), got shape {counts.shape}")
    colors = np.c_[count_colors(counts), np.full(len(counts), 255, dtype=np.uint8)]
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, face_colors=colors, process=False)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tm.export(path)
    return path


def heatmap_png(mesh: CoverageMesh, counts: np.ndarray, path: str | Path, width: int = 960, height: int = 720, bins: int = 8) -> Path:
    """Render the coverage mesh coloured by seen count (offscreen MuJoCo) to a PNG file.

    MuJoCo colours per geom, so faces are grouped into ``bins`` colour bins, one mesh each.
    """
    import mujoco

    from avist_ma.sim.render import overview_camera, save_png

    counts = np.asarray(counts)
    colors = count_colors(counts)
    key = np.zeros(len(counts), dtype=int)
    seen = counts > 0
    if seen.any():
        key[seen] = 1 + np.minimum((np.log1p(counts[seen]) / np.log1p(counts.max()) * (bins - 1)).astype(int), bins - 2)
    # MuJoCo needs at least 4 vertices per mesh: a bin holding one face joins its nearest neighbour bin
    present, counts_per_bin = np.unique(key, return_counts=True)
    for b, c in zip(present, counts_per_bin):
        if c < 2 and len(present) > 1:
            others = present[present != b]
            key[key == b] = others[np.argmin(np.abs(others - b))]
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth, spec.visual.global_.offheight = max(width, 640), max(height, 480)
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    for b in np.unique(key):
        faces = np.flatnonzero(key == b)
        tri = mesh.vertices[mesh.faces[faces]].reshape(-1, 3)
        m = spec.add_mesh()
        m.name = f"bin{b}"
        m.uservert = tri.astype(np.float32).ravel().tolist()
        m.userface = np.arange(len(tri), dtype=np.int32).tolist()
        m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        g = spec.worldbody.add_geom()
        g.type, g.meshname = mujoco.mjtGeom.mjGEOM_MESH, m.name
        g.contype = g.conaffinity = 0
        g.rgba = list(colors[faces].mean(axis=0) / 255.0) + [1.0]
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    centre = 0.5 * (mesh.vertices.min(axis=0) + mesh.vertices.max(axis=0))
    camera = overview_camera(centre, np.linalg.norm(mesh.vertices - centre, axis=1).max())
    renderer = mujoco.Renderer(model, height=height, width=width)
    try:
        renderer.update_scene(data, camera=camera)
        image = renderer.render()
    finally:
        renderer.close()
    return save_png(image, path)
