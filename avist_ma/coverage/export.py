"""Coverage exports: per-face seen counts as a coloured PLY and as a PNG heatmap render."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from avist_ma.assets.targets import CoverageMesh

UNSEEN_RGB = np.array([214, 96, 77])
"""Unseen faces: a warm red, apart from the seen ramp's blues, greens and yellows."""
# seen counts 1..max run from dark blue through teal to yellow (a short viridis-like ramp)
_RAMP = np.array([[59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=float)


def count_colors(counts: np.ndarray) -> np.ndarray:
    """RGB uint8 [F, 3]: :data:`UNSEEN_RGB` for unseen, then a ramp over log(1 + count) up to the maximum."""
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


HEATMAP_VIEWS = ((135.0, -30.0), (315.0, -30.0), (45.0, 40.0))
"""(azimuth, elevation) in degrees of the heatmap's views (MuJoCo's sign: negative looks down): two from above, one from
below."""


def view_bins(counts: np.ndarray, bins: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Views-per-face bins for the heatmap: each face's bin [F] (0 = unseen, b >= 1: ``edges[b - 1] <= count <
    edges[b]``)
    and the integer bin edges (log-spaced from 1 to past the largest count)."""
    counts = np.asarray(counts)
    top = int(counts.max()) if counts.size else 0
    edges = np.unique(np.round(np.geomspace(1, top + 1, bins + 1)).astype(int)) if top > 0 else np.array([1, 2])
    key = np.where(counts > 0, np.searchsorted(edges, counts, side="right"), 0)
    return np.minimum(key, len(edges) - 1), edges


def heatmap_png(
    mesh: CoverageMesh,
    counts: np.ndarray,
    path: str | Path,
    width: int = 480,
    height: int = 400,
    bins: int = 8,
    views=HEATMAP_VIEWS,
    title: str | None = None,
) -> Path:
    """The coverage mesh coloured by views per face from each of ``views`` (offscreen MuJoCo, lit), side by side
    with a colour bar of views per face; unseen faces in :data:`UNSEEN_RGB`. ``width`` x ``height`` per view.

    MuJoCo colours per geom, so faces are grouped by bin (:func:`view_bins`), one mesh each.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    counts = np.asarray(counts)
    key, edges = view_bins(counts, bins)
    colours = matplotlib.colormaps["viridis"](np.linspace(0.0, 1.0, len(edges) - 1))[:, :3]
    palette = np.vstack([UNSEEN_RGB / 255.0, colours])  # bin 0 = unseen
    images = _render_bins(mesh, key, palette, views, width, height)
    fig = plt.figure(figsize=(3.2 * len(views) + 1.2, 3.4))
    grid = fig.add_gridspec(1, len(views) + 1, width_ratios=[1.0] * len(views) + [0.05])
    for i, (image, (azimuth, elevation)) in enumerate(zip(images, views)):
        ax = fig.add_subplot(grid[0, i])
        ax.imshow(image), ax.set_axis_off()
        ax.set_title(
            f"azimuth {azimuth:.0f} deg, {abs(elevation):.0f} deg {'above' if elevation < 0 else 'below'}", fontsize=8
        )
    bar = fig.colorbar(
        plt.cm.ScalarMappable(BoundaryNorm(edges, len(edges) - 1), ListedColormap(colours)),
        cax=fig.add_subplot(grid[0, -1]),
    )
    bar.set_label("views per face", fontsize=8), bar.ax.tick_params(labelsize=7)
    fig.legend(
        handles=[Patch(color=UNSEEN_RGB / 255.0, label=f"unseen ({(counts == 0).mean():.0%} of faces)")],
        loc="lower left",
        fontsize=8,
    )
    fig.suptitle(title or f"views per face: {(counts > 0).mean():.0%} of faces seen", fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _render_bins(
    mesh: CoverageMesh, key: np.ndarray, palette: np.ndarray, views, width: int, height: int
) -> list[np.ndarray]:
    """One lit MuJoCo render [H, W, 3] per (azimuth, elevation) of the faces coloured ``palette[key]``."""
    import mujoco

    from avist_ma.sim.render import overview_camera

    key = key.copy()
    # MuJoCo needs at least 4 vertices per mesh: a bin holding one face joins its nearest neighbour bin
    present, counts_per_bin = np.unique(key, return_counts=True)
    for b, c in zip(present, counts_per_bin):
        if c < 2 and len(present) > 1:
            others = present[present != b]
            key[key == b] = others[np.argmin(np.abs(others - b))]
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth, spec.visual.global_.offheight = max(width, 640), max(height, 480)
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.55, 0.55, 0.55]
    spec.visual.headlight.specular = [0.05, 0.05, 0.05]
    for direction in ([-0.4, -0.3, -1.0], [0.5, 0.6, 0.3]):  # a key light from above, a fill from below
        light = spec.worldbody.add_light()
        light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        light.dir, light.diffuse, light.castshadow = direction, [0.45, 0.45, 0.45], False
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
        g.rgba = list(palette[b]) + [1.0]
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    centre = 0.5 * (mesh.vertices.min(axis=0) + mesh.vertices.max(axis=0))
    camera = overview_camera(centre, np.linalg.norm(mesh.vertices - centre, axis=1).max())
    camera.distance *= 0.7
    images = []
    renderer = mujoco.Renderer(model, height=height, width=width)
    try:
        for azimuth, elevation in views:
            camera.azimuth, camera.elevation = azimuth, elevation
            renderer.update_scene(data, camera=camera)
            images.append(renderer.render().copy())
    finally:
        renderer.close()
    return images
