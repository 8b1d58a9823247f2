"""CubeSat morphologies: box size, mass, inertia, centre of mass and 8 corner thrusters.

Every quantity here is plain data in the body frame. The body frame sits at the centre of
mass with its axes along the box edges; the box's geometric centre is at ``-com_offset``.

Thruster layout. The reference CubeSat points each corner thruster along
(+-0.408, +-0.408, +-0.816): each horizontal direction is parallel to its horizontal
offset, so no nonnegative combination of thrusts makes a torque about body z. Here each
corner thruster is canted partly tangentially (about body z), alternating the sense of
the cant between neighbouring corners (checkerboard sign ``sx * sy * sz``). The force
direction of the thruster at corner ``s * h`` (s in {-1, 1}^3, h = half extents) is

    d = normalize(-radial * (sx, sy, 0) - axial * (0, 0, sz) + tangential * sx sy sz * (-sy, sx, 0))

(the plume leaves the box outward, so the force points inward). The three coefficients
were chosen with the linear program in :func:`max_pure_wrench`: with the defaults every
1U..12U layout reaches a pure force of about 1.9 P along each axis and a pure torque of
at least 2 P h_min about each axis (tests/test_spacecraft.py checks the bounds).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from scipy.optimize import linprog, nnls

NUM_THRUSTERS = 8
"""Thrusters per CubeSat, one per box corner."""

# Corner signs in a fixed order: thruster i sits at CORNER_SIGNS[i] * half_extents.
CORNER_SIGNS = np.array(list(itertools.product((1.0, -1.0), repeat=3)))

# The 12 unit wrenches +-F_x .. +-tau_z every layout must reach with nonnegative thrusts.
_AXIS_WRENCHES = [s * np.eye(6)[j] for j in range(6) for s in (1.0, -1.0)]


@dataclass(frozen=True)
class Morphology:
    """One CubeSat body. Units SI; arrays in the body frame (origin at the centre of mass)."""

    name: str
    """Identifier used in configs and reports, e.g. ``"3U"``."""
    size: tuple[float, float, float]
    """Full box edge lengths along body x, y, z in m."""
    mass: float
    """Total mass in kg."""
    max_thrust: float = 1.0
    """Thrust P of each thruster at full command, N."""
    com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Centre of mass relative to the box's geometric centre, m (must lie inside the box)."""
    radial: float = 0.4
    """Thruster direction coefficient along the corner's horizontal offset (see module doc)."""
    axial: float = 0.9
    """Thruster direction coefficient along body z."""
    tangential: float = 1.1
    """Thruster direction coefficient about body z; its sign alternates between corners."""

    def __post_init__(self) -> None:
        size = tuple(float(s) for s in self.size)
        com = tuple(float(c) for c in self.com_offset)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "com_offset", com)
        if len(size) != 3 or not all(np.isfinite(size)) or min(size) <= 0.0:
            raise ValueError(
                f"morphology {self.name!r}: size must be 3 positive finite edge lengths in m, got {self.size}"
            )
        for key in ("mass", "max_thrust"):
            value = float(getattr(self, key))
            if not np.isfinite(value) or value <= 0.0:
                raise ValueError(f"morphology {self.name!r}: {key} must be positive and finite, got {value}")
        if len(com) != 3 or not all(np.isfinite(com)):
            raise ValueError(
                f"morphology {self.name!r}: com_offset must be 3 finite values in m, got {self.com_offset}"
            )
        if np.any(np.abs(com) >= np.asarray(size) / 2):
            raise ValueError(f"morphology {self.name!r}: com_offset {com} lies outside the box of size {size}")
        for key in ("radial", "axial", "tangential"):
            if not np.isfinite(float(getattr(self, key))):
                raise ValueError(f"morphology {self.name!r}: {key} must be finite")
        unreachable = [w for w in _AXIS_WRENCHES if nnls(self.wrench_matrix, w)[1] > 1e-9]
        if unreachable:
            raise ValueError(
                f"morphology {self.name!r}: thruster layout (radial={self.radial}, axial={self.axial}, "
                f"tangential={self.tangential}) cannot make the wrench(es) {[list(w) for w in unreachable]} "
                "with nonnegative thrusts"
            )

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> Morphology:
        """Build from a mapping (a YAML or Hydra node); unknown keys raise naming the key."""
        allowed = set(cls.__dataclass_fields__)
        unknown = set(cfg) - allowed
        if unknown:
            raise ValueError(f"morphology config: unknown key(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
        missing = {"name", "size", "mass"} - set(cfg)
        if missing:
            raise ValueError(f"morphology config: missing key(s) {sorted(missing)}")
        return cls(**{k: (tuple(v) if k in ("size", "com_offset") else v) for k, v in cfg.items()})

    @cached_property
    def half_extents(self) -> np.ndarray:
        """Half edge lengths, shape [3], m."""
        return np.asarray(self.size) / 2.0

    @cached_property
    def circumradius(self) -> float:
        """Radius of the smallest sphere about the centre of mass enclosing the box, m."""
        return float(np.linalg.norm(self.half_extents + np.abs(self.com_offset)))

    @cached_property
    def inertia(self) -> np.ndarray:
        """Inertia tensor about the centre of mass of a uniform solid box, shape [3, 3], kg m^2.

        The box is uniform about its geometric centre; an offset centre of mass comes from
        unmodelled internal mass and does not change the tensor (the ``com_offset`` is the
        point the body rotates about, not a reason to apply the parallel-axis theorem).
        """
        a, b, c = self.size
        return np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * self.mass / 12.0

    @cached_property
    def box_center(self) -> np.ndarray:
        """Geometric centre of the box in the body frame, shape [3], m."""
        return -np.asarray(self.com_offset)

    @cached_property
    def thruster_positions(self) -> np.ndarray:
        """Thruster mounting points (box corners) in the body frame, shape [8, 3], m."""
        return CORNER_SIGNS * self.half_extents + self.box_center

    @cached_property
    def thruster_directions(self) -> np.ndarray:
        """Unit force directions applied to the body by each thruster, shape [8, 3]."""
        sx, sy, sz = CORNER_SIGNS.T
        checker = sx * sy * sz
        zero = np.zeros_like(sx)
        d = (
            -self.radial * np.stack([sx, sy, zero], axis=1)
            - self.axial * np.stack([zero, zero, sz], axis=1)
            + self.tangential * checker[:, None] * np.stack([-sy, sx, zero], axis=1)
        )
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    @cached_property
    def wrench_matrix(self) -> np.ndarray:
        """Map from thrusts in N to body wrench [F; tau] about the centre of mass, shape [6, 8].

        Column i is [P d_i; r_i x P d_i] / P, i.e. per newton of thrust (the paper's
        F = sum a_i P_i d_i, tau = sum r_i x (a_i P_i d_i)).
        """
        d = self.thruster_directions
        return np.vstack([d.T, np.cross(self.thruster_positions, d).T])

    def to_config(self) -> dict[str, Any]:
        """The mapping :meth:`from_config` accepts."""
        return {
            k: (list(v) if isinstance(v, tuple) else v)
            for k, v in self.__dict__.items()
            if k in self.__dataclass_fields__
        }


def max_pure_wrench(wrench_matrix: np.ndarray, direction: np.ndarray, max_thrust: float, return_thrusts: bool = False):
    """Largest t such that thrusts in [0, max_thrust] produce exactly the wrench t * direction.

    A small LP: maximize t subject to W f = t * direction, 0 <= f <= max_thrust.
    Returns t (0 if only t = 0 is reachable), and with ``return_thrusts`` also the thrusts f [n] in N.
    """
    n = wrench_matrix.shape[1]
    a_eq = np.hstack([wrench_matrix, -np.asarray(direction, dtype=float)[:, None]])
    res = linprog(
        c=np.r_[np.zeros(n), -1.0],
        A_eq=a_eq,
        b_eq=np.zeros(wrench_matrix.shape[0]),
        bounds=[(0.0, max_thrust)] * n + [(0.0, None)],
        method="highs",
    )
    if res.status != 0:
        raise RuntimeError(f"thrust-authority LP failed: {res.message}")
    t = float(res.x[-1])
    return (t, res.x[:n].copy()) if return_thrusts else t


# Standard CubeSat units (10 cm per U); masses mid-range of typical flight units.
MORPHOLOGIES: dict[str, Morphology] = {
    m.name: m
    for m in (
        Morphology("1U", size=(0.10, 0.10, 0.10), mass=1.33, max_thrust=0.1),
        Morphology("3U", size=(0.10, 0.10, 0.34), mass=4.0, max_thrust=0.3),
        Morphology("6U", size=(0.10, 0.226, 0.366), mass=10.0, max_thrust=0.8),
        Morphology("12U", size=(0.226, 0.226, 0.366), mass=20.0, max_thrust=1.5),
    )
}
"""Built-in morphologies by name."""


def get_morphology(spec: str | Morphology | Mapping[str, Any]) -> Morphology:
    """Resolve a morphology from a built-in name, a :class:`Morphology`, or a config mapping."""
    if isinstance(spec, Morphology):
        return spec
    if isinstance(spec, str):
        try:
            return MORPHOLOGIES[spec]
        except KeyError:
            raise ValueError(
                f"unknown morphology {spec!r}; built-in: {sorted(MORPHOLOGIES)} (or pass a config mapping)"
            ) from None
    if isinstance(spec, Mapping):
        return Morphology.from_config(spec)
    raise TypeError(f"morphology must be a name, a Morphology or a mapping, got {type(spec).__name__}")
