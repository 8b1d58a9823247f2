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
import numba
import numpy as np

from avist_ma.assets.targets import Target
from avist_ma.cache import atomic_write, default_cache_dir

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

    def resolved(self, target: Target) -> SDFConfig:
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
        self._values = np.concatenate(
            [np.asarray(tiles, dtype=np.float32).reshape(-1), np.asarray(coarse, dtype=np.float32).reshape(-1)]
        )
        # fine tiles then coarse nodes in one flat array (tiles and coarse are views into it: no second copy)
        self.tiles = self._values[: tiles.size].reshape(tiles.shape)
        self.coarse = self._values[tiles.size :].reshape(coarse.shape)
        coarse_cell = config.cell * t
        fine_top = np.array(tile_index.shape) * t - 1e-9  # largest fine-grid coordinate inside the grid
        coarse_error = coarse_cell * np.sqrt(3) / 2 + 1e-4
        # the query kernel's constants, packed (each argument of a compiled call costs ~0.2 us)
        self._grid_real = np.concatenate(
            [
                self.origin,
                fine_top,
                self.target_bounds[0],
                self.target_bounds[1],
                [config.cell, coarse_cell, self.fine_error_bound, coarse_error],
            ]
        )
        sy, sz = coarse.shape[1], coarse.shape[2]
        self._grid_int = np.array([t, *tile_index.shape, sy * sz, sz, tiles.size], dtype=np.int64)
        self._tile_index_flat = tile_index.reshape(-1)

    # ------------------------------------------------------------------ build
    @classmethod
    def build(cls, target: Target, config: SDFConfig = SDFConfig()) -> SignedDistanceField:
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

        centres = np.stack(np.meshgrid(*[a[:-1] + coarse_cell / 2 for a in axes], indexing="ij"), axis=-1).reshape(
            -1, 3
        )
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
    def for_target(
        cls, target: Target, config: SDFConfig = SDFConfig(), cache_dir: str | Path | None = None
    ) -> SignedDistanceField:
        """Load the field from the on-disk cache (keyed by mesh content and config), or build and cache it."""
        cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        config = config.resolved(target)
        key = hashlib.sha256(json.dumps([_FORMAT_VERSION, target.content_hash, asdict(config)]).encode()).hexdigest()[
            :32
        ]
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
            lambda fh: np.savez(
                fh,
                origin=field.origin,
                coarse=field.coarse,
                tile_index=field.tile_index,
                tiles=field.tiles,
                target_bounds=field.target_bounds,
            ),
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
        p = np.ascontiguousarray(points.reshape(-1, 3))
        dist, grad, err = np.empty(len(p)), np.empty((len(p), 3)), np.empty(len(p))
        _query(p, self._values, self._tile_index_flat, self._grid_real, self._grid_int, dist, grad, err)
        return dist.reshape(shape), grad.reshape(shape + (3,)), err.reshape(shape)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance only, [...] m."""
        return self.query(points)[0]

    def push_out(self, points: np.ndarray, clearance: float, slack: float = 0.0, iterations: int = 50) -> np.ndarray:
        """``points`` [..., 3] whose distance (less its error bound) is under ``clearance``, moved out
        along the gradient to ``clearance + slack``; the others as they are. A few rounds: one step
        lands on the level set up to its curvature."""
        points = np.asarray(points, dtype=np.float64)
        flat = points.reshape(-1, 3)
        for _ in range(iterations):
            d, grad, err = self.query(flat)
            short = d - err < clearance
            if not short.any():
                break
            flat = np.where(short[:, None], flat + grad * (clearance - d + err + slack)[:, None], flat)
        return flat.reshape(points.shape)

    def segments_clear(
        self, start: np.ndarray, end: np.ndarray, clearance: float, resolution: float = 0.25
    ) -> np.ndarray:
        """Whether each straight segment ``start`` -> ``end`` [..., 3] keeps at least ``clearance`` from the
        target, [...] bool. Sphere tracing: the field is 1-Lipschitz, so from a point at distance d the next
        max(d - clearance, ``resolution``) m are clear; a dip below ``clearance`` shorter than ``resolution``
        can be missed by at most ``resolution / 2`` m."""
        if not resolution > 0:
            raise ValueError(f"resolution={resolution!r} is invalid; expected a positive length (m)")
        a, b = np.broadcast_arrays(np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64))
        shape = a.shape[:-1]
        out = np.empty(int(np.prod(shape)), dtype=np.bool_)
        _segments_clear(
            np.ascontiguousarray(a.reshape(-1, 3)),
            np.ascontiguousarray(b.reshape(-1, 3)),
            float(clearance),
            float(resolution),
            self._values,
            self._tile_index_flat,
            self._grid_real,
            self._grid_int,
            out,
        )
        return out.reshape(shape)


@numba.njit(cache=True)
def _segments_clear(a, b, clearance, resolution, values, tile_index, real, ints, out):
    """:meth:`SignedDistanceField.segments_clear` into ``out`` [M]."""
    p, dist, grad, err = np.empty((1, 3)), np.empty(1), np.empty((1, 3)), np.empty(1)
    for m in range(a.shape[0]):
        d0, d1, d2 = b[m, 0] - a[m, 0], b[m, 1] - a[m, 1], b[m, 2] - a[m, 2]
        length = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        clear, t = True, 0.0
        while True:
            s = min(t, length) / max(length, 1e-12)
            p[0, 0], p[0, 1], p[0, 2] = a[m, 0] + d0 * s, a[m, 1] + d1 * s, a[m, 2] + d2 * s
            _query(p, values, tile_index, real, ints, dist, grad, err)
            if dist[0] < clearance:
                clear = False
                break
            if t >= length:
                break
            t += max(dist[0] - clearance, resolution)
        out[m] = clear


@numba.njit(cache=True)
def _query(p, values, tile_index, real, ints, dist, grad, err):
    """Trilinear value and gradient of the two-level grid at points ``p`` [P, 3] into
    ``dist`` [P], ``grad`` [P, 3] (unit) and ``err`` [P]; ``real`` and ``ints`` are the
    field's packed constants (see ``SignedDistanceField.__init__``)."""
    t, cx, cy, cz, coarse_sx, coarse_sy, coarse_start = ints[0], ints[1], ints[2], ints[3], ints[4], ints[5], ints[6]
    n = t + 1
    cell, coarse_cell, fine_error, coarse_error = real[12], real[13], real[14], real[15]
    inv_cell = 1.0 / cell
    for i in range(p.shape[0]):
        # fine-grid coordinates clamped into the grid, and how far the point lies beyond it (fine cells)
        x0, x1, x2 = (p[i, 0] - real[0]) * inv_cell, (p[i, 1] - real[1]) * inv_cell, (p[i, 2] - real[2]) * inv_cell
        g0, g1, g2 = min(max(x0, 0.0), real[3]), min(max(x1, 0.0), real[4]), min(max(x2, 0.0), real[5])
        o0, o1, o2 = x0 - g0, x1 - g1, x2 - g2
        k0, k1, k2 = int(g0), int(g1), int(g2)  # g >= 0: truncation is floor
        slot = tile_index[((k0 // t) * cy + k1 // t) * cz + k2 // t]
        if slot >= 0:  # a fine tile: its own (t + 1)^3 nodes
            s0, s1, s2 = n * n, n, 1
            base = slot * n * n * n + (k0 % t) * s0 + (k1 % t) * s1 + (k2 % t)
            fx, fy, fz = g0 - k0, g1 - k1, g2 - k2
            h, e = cell, fine_error
        else:  # the coarse grid
            s0, s1, s2 = coarse_sx, coarse_sy, 1
            c0, c1, c2 = g0 / t, g1 / t, g2 / t
            i0, i1, i2 = min(int(c0), cx - 1), min(int(c1), cy - 1), min(int(c2), cz - 1)
            base = coarse_start + i0 * s0 + i1 * s1 + i2
            fx, fy, fz = c0 - i0, c1 - i1, c2 - i2
            h, e = coarse_cell, coarse_error
        v000, v001 = np.float64(values[base]), np.float64(values[base + s2])
        v010, v011 = np.float64(values[base + s1]), np.float64(values[base + s1 + s2])
        v100, v101 = np.float64(values[base + s0]), np.float64(values[base + s0 + s2])
        v110, v111 = np.float64(values[base + s0 + s1]), np.float64(values[base + s0 + s1 + s2])
        # interpolate along z, then y, then x; the slopes along the way are the gradient
        dz00, dz01, dz10, dz11 = v001 - v000, v011 - v010, v101 - v100, v111 - v110
        z00, z01, z10, z11 = v000 + dz00 * fz, v010 + dz01 * fz, v100 + dz10 * fz, v110 + dz11 * fz
        dy0, dy1 = z01 - z00, z11 - z10
        y0, y1 = z00 + dy0 * fy, z10 + dy1 * fy
        gx = y1 - y0
        d = y0 + gx * fx
        gy = dy0 * (1 - fx) + dy1 * fx
        gz = (dz00 * (1 - fy) + dz01 * fy) * (1 - fx) + (dz10 * (1 - fy) + dz11 * fy) * fx
        gx, gy, gz = gx / h, gy / h, gz / h
        beyond2 = o0 * o0 + o1 * o1 + o2 * o2
        if beyond2 > 0.0:  # d(c) + |x - c|; the bound makes d - err the distance to the target's box
            r = np.sqrt(beyond2)
            d += r * cell
            gx, gy, gz = o0 / r, o1 / r, o2 / r
            b2 = 0.0
            for a in range(3):
                q = p[i, a] - min(max(p[i, a], real[6 + a]), real[9 + a])
                b2 += q * q
            e = max(d - np.sqrt(b2), 0.0)
        length = np.sqrt(gx * gx + gy * gy + gz * gz)
        if length > 1e-12:
            gx, gy, gz = gx / length, gy / length, gz / length
        else:
            gx, gy, gz = 0.0, 0.0, 0.0
        dist[i], grad[i, 0], grad[i, 1], grad[i, 2], err[i] = d, gx, gy, gz, e
