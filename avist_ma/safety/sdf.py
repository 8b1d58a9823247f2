"""Signed distance field of a target: built once, cached on disk, queried in batches.

Layout: a two-level grid over the target's bounding box plus ``padding``. The coarse level
is a dense grid of spacing ``tile_cells * cell``; its cells are the tiles. Tiles within a
band of the surface (``band_out`` outside, ``band_in`` inside) also hold a fine grid of
spacing ``cell``, (tile_cells + 1)^3 nodes each, so a query inside one needs no neighbour.
Everything else reads the coarse level. The ISS fits in a few hundred MB this way where a
dense 0.1 m grid would need ~4 GB.

Node values are exact signed distances (libigl: AABB-tree point-mesh distance, sign by
generalized winding number, so overlapping closed parts read as their union: negative
inside any part). Between nodes the field is trilinear.

Error bound. Signed distance is 1-Lipschitz, and a trilinear value is a convex combination
of its 8 corner values, each within |corner - x| of the true value; so the error at x is at
most the largest corner distance, h sqrt(3) / 2 for a cell of size h (``error_bound``). The
real error is far smaller away from edges (benchmarks/collision.py measures it).

Beyond the grid the value is d(c) + |x - c| with c the nearest grid point, and the error
bound is set so that value - bound is the distance to the target's bounding box (a lower
bound of the true distance).
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import igl
import numpy as np

from avist_ma.assets.targets import Target
from avist_ma.cache import atomic_write, default_cache_dir
from avist_ma.sim.rotations import norm

_FORMAT_VERSION = 2


@dataclass(frozen=True)
class SDFConfig:
    """Resolution and extent of a signed distance field (m)."""

    cell: float | None = None
    """Fine grid spacing near the surface, m (error bound cell * sqrt(3) / 2); None: the
    target's standoff / 30 (0.1 m for the Gateway, 0.17 m for the ISS)."""
    tile_cells: int = 8
    """Fine cells per tile edge; the coarse spacing is ``tile_cells * cell``."""
    band_out: float = 1.5
    """Distance outside the surface covered by the fine grid, m."""
    band_in: float = 0.5
    """Depth inside the surface covered by the fine grid, m."""
    padding: float = 10.0
    """Margin around the target's bounding box covered by the grid, m."""

    def __post_init__(self) -> None:
        for key in ("cell", "band_out", "band_in", "padding"):
            value = getattr(self, key)
            if key == "cell" and value is None:
                continue
            if not np.isfinite(value) or value < 0 or (key == "cell" and value == 0):
                raise ValueError(f"sdf.{key} must be a finite length >= 0 (cell > 0), got {value}")
        if int(self.tile_cells) != self.tile_cells or self.tile_cells < 1:
            raise ValueError(f"sdf.tile_cells must be an integer >= 1, got {self.tile_cells}")

    def resolved(self, target: Target) -> "SDFConfig":
        """This config with ``cell`` filled in for ``target``."""
        return self if self.cell is not None else replace(self, cell=target.standoff / 30.0)


def _exact_signed_distance(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Distance to the nearest triangle, negative where the generalized winding number exceeds 1/2."""
    out = np.empty(len(points))
    for lo in range(0, len(points), 1 << 20):  # chunks bound the temporary memory
        chunk = np.ascontiguousarray(points[lo : lo + (1 << 20)], dtype=np.float64)
        unsigned = np.sqrt(igl.point_mesh_squared_distance(chunk, vertices, faces)[0])
        inside = igl.fast_winding_number(vertices, faces, chunk) > 0.5
        out[lo : lo + len(chunk)] = np.where(inside, -unsigned, unsigned)
    return out


class SignedDistanceField:
    """Batched distance and gradient queries; build with :meth:`for_target`."""

    config: SDFConfig
    origin: np.ndarray
    """World position of grid node (0, 0, 0), m."""
    coarse: np.ndarray
    """Coarse node values [cx + 1, cy + 1, cz + 1], float32, m."""
    tile_index: np.ndarray
    """Fine tile slot of each coarse cell, or -1, [cx, cy, cz] int32."""
    tiles: np.ndarray
    """Fine node values of the active tiles, [n_tiles, T + 1, T + 1, T + 1] float32, m."""
    build_seconds: float
    """Time the build took (0 when loaded from cache)."""

    def __init__(
        self,
        config: SDFConfig,
        origin: np.ndarray,
        coarse: np.ndarray,
        tile_index: np.ndarray,
        tiles: np.ndarray,
        target_bounds: np.ndarray,
        build_seconds: float = 0.0,
    ):
        self.config = config
        self.target_bounds = np.asarray(target_bounds, dtype=np.float64)
        self.origin = np.asarray(origin, dtype=np.float64)
        self.tile_index = tile_index
        self.build_seconds = build_seconds
        t = config.tile_cells
        self._coarse_cell = config.cell * t
        self._fine_shape = np.array(tile_index.shape) * t  # fine cells per axis
        self._fine_top = self._fine_shape - 1e-9  # largest fine-grid coordinate inside the grid
        self._tile_index_flat = tile_index.reshape(-1)
        # fine tiles then coarse nodes in one flat array, so one gather serves a query that
        # mixes fine and coarse points (tiles and coarse are views into it: no second copy)
        self._values = np.concatenate([np.asarray(tiles, dtype=np.float32).reshape(-1), np.asarray(coarse, dtype=np.float32).reshape(-1)])
        self.tiles = self._values[: tiles.size].reshape(tiles.shape)
        self.coarse = self._values[tiles.size :].reshape(coarse.shape)
        n = t + 1
        sy, sz = coarse.shape[1], coarse.shape[2]
        self._fine_strides = np.array([n * n, n, 1])
        self._coarse_strides = np.array([sy * sz, sz, 1])
        self._corner_offsets = np.stack([_CELL_CORNERS @ self._fine_strides, _CELL_CORNERS @ self._coarse_strides])  # [2, 8]
        self._coarse_start = tiles.size
        self._max_coarse_cell = np.array(tile_index.shape) - 1
        self._error_bounds = np.array([self.fine_error_bound, self._coarse_cell * np.sqrt(3) / 2 + 1e-4])
        self._cell_sizes = np.array([config.cell, self._coarse_cell])

    # ------------------------------------------------------------------ build
    @classmethod
    def build(cls, target: Target, config: SDFConfig = SDFConfig()) -> "SignedDistanceField":
        """Compute the field from scratch (see the module doc)."""
        t0 = time.perf_counter()
        config = config.resolved(target)
        v = np.ascontiguousarray(target.mesh.vertices, dtype=np.float64)
        f = np.ascontiguousarray(target.mesh.faces, dtype=np.int64)
        t = config.tile_cells
        coarse_cell = config.cell * t
        lo = target.bounds[0] - config.padding
        n_cells = np.maximum(1, np.ceil((target.bounds[1] + config.padding - lo) / coarse_cell).astype(int))
        axes = [lo[i] + coarse_cell * np.arange(n_cells[i] + 1) for i in range(3)]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        coarse = _exact_signed_distance(nodes, v, f).reshape(tuple(n_cells + 1)).astype(np.float32)

        centres = np.stack(np.meshgrid(*[a[:-1] + coarse_cell / 2 for a in axes], indexing="ij"), axis=-1).reshape(-1, 3)
        d_centre = _exact_signed_distance(centres, v, f)
        half_diagonal = coarse_cell * np.sqrt(3) / 2
        active = (d_centre <= config.band_out + half_diagonal) & (d_centre >= -(config.band_in + half_diagonal))
        tile_index = np.full(len(centres), -1, dtype=np.int32)
        tile_index[active] = np.arange(active.sum(), dtype=np.int32)
        tile_index = tile_index.reshape(tuple(n_cells))

        offsets = config.cell * np.stack(np.meshgrid(*[np.arange(t + 1)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
        corners = centres[active] - coarse_cell / 2
        fine_points = (corners[:, None, :] + offsets[None]).reshape(-1, 3)
        tiles = _exact_signed_distance(fine_points, v, f).astype(np.float32).reshape(-1, t + 1, t + 1, t + 1)
        return cls(config, lo, coarse, tile_index, tiles, target.bounds, time.perf_counter() - t0)

    @classmethod
    def for_target(cls, target: Target, config: SDFConfig = SDFConfig(), cache_dir: str | Path | None = None) -> "SignedDistanceField":
        """Load the field from the on-disk cache (keyed by mesh content and config), or build and cache it."""
        cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        config = config.resolved(target)
        key = hashlib.sha256(json.dumps([_FORMAT_VERSION, target.content_hash, asdict(config)]).encode()).hexdigest()[:32]
        path = cache_dir / "sdf" / f"{target.name}-{key}.npz"
        if path.is_file():
            try:
                with np.load(path) as z:
                    return cls(config, z["origin"], z["coarse"], z["tile_index"], z["tiles"], z["target_bounds"])
            except (OSError, ValueError, KeyError):
                pass  # a damaged cache entry is rebuilt below
        field = cls.build(target, config)
        atomic_write(
            path,
            lambda fh: np.savez(fh, origin=field.origin, coarse=field.coarse, tile_index=field.tile_index,
                                tiles=field.tiles, target_bounds=field.target_bounds),
        )
        return field

    # ------------------------------------------------------------------ queries
    @property
    def nbytes(self) -> int:
        """Memory held by the field's arrays, bytes."""
        return self.coarse.nbytes + self.tile_index.nbytes + self.tiles.nbytes

    @property
    def fine_error_bound(self) -> float:
        """Largest interpolation error inside the fine band, m."""
        return self.config.cell * np.sqrt(3) / 2 + 1e-4  # + float32 rounding of the node values

    def query(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Signed distance [...], unit gradient [..., 3] and error bound [...] at points [..., 3].

        The gradient points away from the nearest surface (the direction to the surface is
        its negative). Distances in m, negative inside the target.
        """
        points = np.asarray(points, dtype=np.float64)
        if points.shape[-1:] != (3,):
            raise ValueError(f"points must have shape [..., 3], got {points.shape}")
        shape = points.shape[:-1]
        p = points.reshape(-1, 3)
        cfg = self.config
        t = cfg.tile_cells
        g = (p - self.origin) * (1.0 / cfg.cell)  # fine-grid coordinates
        gc = np.minimum(np.maximum(g, 0.0), self._fine_top)  # np.clip's arithmetic without its overhead
        off_grid = g - gc
        beyond = (off_grid * off_grid).sum(1) > 0.0

        cell = gc.astype(np.int64)  # gc >= 0: truncation is floor
        tile = cell // t
        ty, tz = self.tile_index.shape[1:]
        slot = self._tile_index_flat[(tile[:, 0] * ty + tile[:, 1]) * tz + tile[:, 2]]
        coarse = (slot < 0).astype(np.int64)  # 0: in a fine tile, 1: the coarse grid
        # fine cell: node (slot, local) of the tiles; coarse cell: node ci of the coarse grid
        c = gc / t  # coarse-grid coordinates
        ci = np.minimum(c.astype(np.int64), self._max_coarse_cell)
        fine_base = slot.astype(np.int64) * (t + 1) ** 3 + (cell - tile * t) @ self._fine_strides
        coarse_base = self._coarse_start + ci @ self._coarse_strides
        base = np.where(coarse, coarse_base, fine_base)
        frac = np.where(coarse[:, None], c - ci, gc - cell)
        dist, grad = _trilinear(self._values, base, self._corner_offsets[coarse], frac, self._cell_sizes[coarse])
        err = self._error_bounds[coarse]

        if beyond.any():
            direction = off_grid[beyond]
            outside = np.sqrt((direction * direction).sum(1)) * cfg.cell  # distance beyond the grid
            dist[beyond] += outside
            grad[beyond] = direction / (outside / cfg.cell)[:, None]
            pb = p[beyond]
            box_distance = norm(pb - np.minimum(np.maximum(pb, self.target_bounds[0]), self.target_bounds[1]))
            err[beyond] = np.maximum(dist[beyond] - box_distance, 0.0)
        length = norm(grad, keepdims=True)
        grad = np.where(length > 1e-12, grad / np.maximum(length, 1e-12), 0.0)
        return dist.reshape(shape), grad.reshape(shape + (3,)), err.reshape(shape)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance only, [...] m."""
        return self.query(points)[0]


_CELL_CORNERS = np.array([(dx, dy, dz) for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)], dtype=np.int64)


def _trilinear(values: np.ndarray, base: np.ndarray, offsets: np.ndarray, frac: np.ndarray, h: np.ndarray):
    """Trilinear value and gradient in cells whose corner (0,0,0) sits at flat index ``base`` [P];
    ``offsets`` [P, 8] are the corners' flat offsets (x-major, as unpacked below), ``h`` [P] the cell sizes."""
    c = values[base[:, None] + offsets].astype(np.float64).reshape(-1, 2, 2, 2)  # one gather, corners [P, x, y, z]
    fx, fy, fz = frac[:, 0], frac[:, 1, None], frac[:, 2, None, None]
    # interpolate along z, then y, then x; each pair of corners at once
    dz = c[..., 1] - c[..., 0]  # [P, x, y]
    cz = c[..., 0] + dz * fz
    dy = cz[..., 1] - cz[..., 0]  # [P, x]
    cy = cz[..., 0] + dy * fy
    gx = cy[:, 1] - cy[:, 0]
    value = cy[:, 0] + gx * fx
    dzy = dz[..., 0] * (1 - fy) + dz[..., 1] * fy  # [P, x]: the z slope at y
    pair = np.stack([dy, dzy], axis=1)  # [P, (y, z) slope, x]
    gyz = pair[..., 0] * (1 - fx)[:, None] + pair[..., 1] * fx[:, None]
    return value, np.concatenate([gx[:, None], gyz], axis=1) / h[:, None]
