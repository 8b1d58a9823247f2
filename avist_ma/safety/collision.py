"""Exact collision and distance between agent boxes, the target and each other (python-fcl).

fcl calls cost ~30 us each from Python, so cheap bounds decide first:

- agent vs target: the distance field gives a clearance lower bound
  ``field(centre) - error_bound - circumradius``; fcl (box vs the target's BVH) runs only
  where that bound is under ``margin``;
- agent vs agent: bounding spheres about the centres of mass; fcl (box vs box) runs only
  for pairs whose sphere gap is under ``margin``.

Reported distances are exact where fcl ran and lower bounds elsewhere (``*_exact`` flags
say which), so every reported distance under ``margin`` is exact. A box wholly inside a
part touches no triangle of the BVH; the field's sign catches that case.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import igl
import numba
import numpy as np

from avist_ma.assets.spacecraft import Morphology
from avist_ma.assets.targets import Target
from avist_ma.safety.sdf import SignedDistanceField
from avist_ma.sim.rotations import quat_to_matrix, rotate


@dataclass
class CollisionStatus:
    """Per-agent collision state of a batch, arrays [N, K]."""

    target_distance: np.ndarray
    """Distance from the agent's box to the target, m (exact where ``target_exact``, else a lower bound; 0 in
    contact)."""
    target_exact: np.ndarray
    agent_distance: np.ndarray
    """Distance to the nearest other agent's box, m (exact where ``agent_exact``; inf with one agent)."""
    agent_exact: np.ndarray
    collided_target: np.ndarray
    collided_agent: np.ndarray

    @property
    def collided(self) -> np.ndarray:
        """Agent touches the target or another agent, [N, K] bool."""
        return self.collided_target | self.collided_agent

    @property
    def min_distance(self) -> np.ndarray:
        """Smaller of the target and agent distances, [N, K] m."""
        return np.minimum(self.target_distance, self.agent_distance)


def _transform(rotation: np.ndarray, translation: np.ndarray) -> fcl.Transform:
    return fcl.Transform(np.asarray(rotation, dtype=np.float64), np.asarray(translation, dtype=np.float64))


class CollisionChecker:
    """Collision queries against one target for batches of agents."""

    def __init__(self, target: Target | None, field: SignedDistanceField | None, margin: float = 1.0) -> None:
        """``target`` and ``field`` may both be None (free space: agent pairs only)."""
        if not np.isfinite(margin) or margin < 0:
            raise ValueError(f"margin must be a finite distance >= 0 in m, got {margin}")
        if (target is None) != (field is None):
            raise ValueError("give both a target and its distance field, or neither")
        self.target = target
        self.field = field
        self.margin = float(margin)
        self._boxes: dict[Morphology, fcl.Box] = {}
        if target is None:
            return
        mesh = target.mesh
        bvh = fcl.BVHModel()
        bvh.beginModel(len(mesh.vertices), len(mesh.faces))
        bvh.addSubModel(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int32))
        bvh.endModel()
        self._target_object = fcl.CollisionObject(bvh, fcl.Transform())
        self._vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
        self._faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)

    def _box_object(self, m: Morphology, position: np.ndarray, rotation: np.ndarray) -> fcl.CollisionObject:
        box = self._boxes.get(m)
        if box is None:
            box = self._boxes[m] = fcl.Box(*m.size)
        centre = position + rotation @ m.box_center  # the box centre is offset from the centre of mass
        return fcl.CollisionObject(box, _transform(rotation, centre))

    def _inside(self, point: np.ndarray) -> bool:
        """Exact inside test (generalized winding number > 1/2) for one point."""
        return bool(igl.fast_winding_number(self._vertices, self._faces, point[None].astype(np.float64))[0] > 0.5)

    @staticmethod
    def exact_distance(a: fcl.CollisionObject, b: fcl.CollisionObject) -> tuple[float, bool]:
        """(distance, in contact) between two fcl objects; distance 0 in contact.

        One distance query: fcl reports a distance <= 0 (-1) for objects in contact, so a separate
        collide call (a third of the cost) would add nothing."""
        d = float(fcl.distance(a, b, fcl.DistanceRequest(), fcl.DistanceResult()))
        return (d, False) if d > 0.0 else (0.0, True)

    def check(
        self,
        position: np.ndarray,
        quaternion: np.ndarray,
        morphologies: list[list[Morphology]],
        radius: np.ndarray | None = None,
        field_values: tuple[np.ndarray, np.ndarray] | None = None,
        rotation: np.ndarray | None = None,
    ) -> CollisionStatus:
        """Collision state of agents at ``position`` [N, K, 3] with attitude ``quaternion`` [N, K, 4].

        ``radius`` [N, K] (the morphologies' circumradii) and ``field_values`` (field distance
        and error bound at the positions, [N, K] each) and ``rotation`` (body-to-world matrices
        [N, K, 3, 3]) may be passed when the caller has them.
        """
        n, k = position.shape[:2]
        if radius is None:
            radius = np.array([[m.circumradius for m in team] for team in morphologies])
        if rotation is None:
            rotation = quat_to_matrix(quaternion)
        if self.field is None:
            no = np.zeros((n, k), dtype=bool)
            target_distance, target_exact, collided_target = np.full((n, k), np.inf), no, no.copy()
        else:
            target_distance, target_exact, collided_target = self._check_target(
                position, rotation, radius, morphologies, field_values
            )
        agent_distance, agent_exact, collided_agent = self._check_agents(position, rotation, radius, morphologies)
        return CollisionStatus(
            target_distance, target_exact, agent_distance, agent_exact, collided_target, collided_agent
        )

    def _check_target(self, position, rotation, radius, morphologies, field_values=None):
        n, k = position.shape[:2]
        if field_values is None:
            field_d, _, field_err = self.field.query(position)
        else:
            field_d, field_err = field_values
        target_distance = np.maximum(field_d - field_err - radius, 0.0)
        target_exact = np.zeros((n, k), dtype=bool)
        collided_target = field_d + field_err < 0.0  # centre of mass surely inside the target
        for i, j in zip(
            *(ix.tolist() for ix in np.nonzero(target_distance < self.margin))
        ):  # Python ints: cheaper indexing
            obj = self._box_object(morphologies[i][j], position[i, j], rotation[i, j])
            d, contact = self.exact_distance(obj, self._target_object)
            target_distance[i, j], target_exact[i, j] = d, True
            # no triangle touched: the box is clear of the target or wholly inside a part; the
            # field's sign decides unless the centre is within its error bound of the surface
            if contact:
                collided_target[i, j] = True
            elif abs(field_d[i, j]) > field_err[i, j]:
                collided_target[i, j] = field_d[i, j] < 0.0
            else:
                collided_target[i, j] = self._inside(position[i, j])

        return target_distance, target_exact, collided_target

    def _check_agents(self, position, rotation, radius, morphologies):
        n, k = position.shape[:2]
        agent_distance = np.full((n, k), np.inf)
        agent_exact = np.zeros((n, k), dtype=bool)
        collided_agent = np.zeros((n, k), dtype=bool)
        if k > 1:
            gap = np.empty((n, k, k))
            if not _sphere_gaps(
                np.ascontiguousarray(position, dtype=np.float64),
                np.ascontiguousarray(radius, dtype=np.float64),
                self.margin,
                gap,
                agent_distance,
            ):
                return (
                    agent_distance,
                    agent_exact,
                    collided_agent,
                )  # the usual case: every pair is decided by its spheres
            pair_distance = np.maximum(gap, 0.0)
            close = gap < self.margin
            exact = np.zeros_like(pair_distance, dtype=bool)
            for i, a, b in np.argwhere(np.triu(close, 1)):
                oa = self._box_object(morphologies[i][a], position[i, a], rotation[i, a])
                ob = self._box_object(morphologies[i][b], position[i, b], rotation[i, b])
                d, contact = self.exact_distance(oa, ob)
                pair_distance[i, a, b] = pair_distance[i, b, a] = d
                exact[i, a, b] = exact[i, b, a] = True
                collided_agent[i, a] |= contact
                collided_agent[i, b] |= contact
            nearest = pair_distance.argmin(axis=2)
            agent_distance = np.take_along_axis(pair_distance, nearest[..., None], axis=2)[..., 0]
            agent_exact = np.take_along_axis(exact, nearest[..., None], axis=2)[..., 0]
        return agent_distance, agent_exact, collided_agent


@numba.njit(cache=True)
def _sphere_gaps(position, radius, margin, gap, nearest) -> bool:
    """Gaps between the bounding spheres of every pair of agents of each env into ``gap`` [N, K, K]
    (inf on the diagonal), each agent's smallest one, floored at 0, into ``nearest`` [N, K]; True if
    any gap is under ``margin`` (those pairs need an exact check)."""
    close = False
    for i in range(position.shape[0]):
        for a in range(position.shape[1]):
            gap[i, a, a] = np.inf
            nearest[i, a] = np.inf
        for a in range(position.shape[1]):
            for b in range(a + 1, position.shape[1]):
                d0, d1, d2 = (
                    position[i, a, 0] - position[i, b, 0],
                    position[i, a, 1] - position[i, b, 1],
                    position[i, a, 2] - position[i, b, 2],
                )
                centres = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                gap[i, a, b] = centres - radius[i, a] - radius[i, b]
                gap[i, b, a] = centres - radius[i, b] - radius[i, a]
                nearest[i, a] = min(nearest[i, a], max(gap[i, a, b], 0.0))
                nearest[i, b] = min(nearest[i, b], max(gap[i, b, a], 0.0))
                close |= gap[i, a, b] < margin or gap[i, b, a] < margin
    return close


def box_corners(position: np.ndarray, quaternion: np.ndarray, m: Morphology) -> np.ndarray:
    """World coordinates of the 8 corners of an agent's box, [8, 3] m."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    local = signs * m.half_extents + m.box_center
    return position + rotate(np.broadcast_to(quaternion, (8, 4)), local)


class CollisionMonitor:
    """Per-episode collision record of a batch: sticky collided flags, first collision step, minimum distance."""

    def __init__(self, n_envs: int, n_agents: int) -> None:
        self.collided = np.zeros((n_envs, n_agents), dtype=bool)
        """Agent has collided since its env's reset."""
        self.first_collision_step = np.full((n_envs, n_agents), -1, dtype=np.int64)
        """Control step of the first collision, -1 if none."""
        self.min_target_distance = np.full((n_envs, n_agents), np.inf)
        """Smallest distance to the target since reset, m."""
        self.min_agent_distance = np.full((n_envs, n_agents), np.inf)
        """Smallest distance to another agent since reset, m."""

    def update(self, status: CollisionStatus, step: np.ndarray) -> np.ndarray:
        """Fold in one step's status (``step`` [N], each env's step count); return agents that collided just now."""
        new = np.empty(self.collided.shape, dtype=bool)
        _fold_in_status(
            status.collided_target,
            status.collided_agent,
            status.target_distance,
            status.agent_distance,
            np.asarray(step, dtype=np.int64).reshape(-1),
            self.collided,
            self.first_collision_step,
            self.min_target_distance,
            self.min_agent_distance,
            new,
        )
        return new

    @property
    def min_distance(self) -> np.ndarray:
        return np.minimum(self.min_target_distance, self.min_agent_distance)

    def reset(self, env_ids) -> None:
        self.collided[env_ids] = False
        self.first_collision_step[env_ids] = -1
        self.min_target_distance[env_ids] = np.inf
        self.min_agent_distance[env_ids] = np.inf


@numba.njit(cache=True)
def _fold_in_status(
    hit_target, hit_agent, target_distance, agent_distance, step, collided, first_step, min_target, min_agent, new
):
    for i in range(collided.shape[0]):
        for j in range(collided.shape[1]):
            hit = hit_target[i, j] or hit_agent[i, j]
            new[i, j] = hit and not collided[i, j]
            if new[i, j]:
                first_step[i, j] = step[i]
            collided[i, j] = collided[i, j] or hit
            min_target[i, j] = min(min_target[i, j], target_distance[i, j])
            min_agent[i, j] = min(min_agent[i, j], agent_distance[i, j])
