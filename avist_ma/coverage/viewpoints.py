"""Candidate inspection viewpoints: points off the surface, the faces each one's camera would see, and what is left to
see from each.

Built once per target (the visibility of V cameras, one ray cast); afterwards the unseen reachable
area each viewpoint offers is a sum over its visible faces (a compiled loop over a CSR list,
O(N x visible pairs), no [N, F] x [F, V] product whose BLAS threads would take a core from the
physics). The greedy next-best-view inspector plans over them, and the learned inspector observes
the best few (``env.inspector.viewpoints``).

Distances are flight distances, not straight lines, once the viewpoints have a distance field: a
straight line to a viewpoint behind a solar array passes through it, and a goal moved along it is
pushed back out by the standoff every decision (on the ISS whole teams sat under a panel this way).
Viewpoints in straight-line sight of each other, the segment keeping ``clearance`` (the standoff)
from the target, form a graph; each agent joins it at its nearest viewpoint in sight, and heads for
the farthest viewpoint of its route it can see.
"""

from __future__ import annotations

import numba
import numpy as np

from avist_ma.coverage.tracker import CoverageTracker
from avist_ma.safety.sdf import SignedDistanceField

ANCHOR_CANDIDATES = 8
"""Nearest viewpoints tried as the one an agent joins the flight graph at."""
ROUTE_HOPS = 6
"""Viewpoints of a route tried as the next waypoint (the farthest in straight-line sight wins)."""


class Viewpoints:
    """V viewpoints [V, 3] m (target frame) with the reachable faces their cameras see."""

    def __init__(
        self,
        tracker: CoverageTracker,
        points: np.ndarray,
        cam_pos: np.ndarray,
        cam_rot: np.ndarray,
        field: SignedDistanceField | None = None,
        clearance: float = 0.0,
    ) -> None:
        cam_idx, face_idx = tracker.visibility.visible(cam_pos, cam_rot)
        weight = tracker.mesh.areas * tracker.reachable
        keep = weight[face_idx] > 0  # an unreachable face is never counted: drop it once here
        cam_idx, face_idx = cam_idx[keep], face_idx[keep]
        order = np.lexsort((face_idx, cam_idx))
        self.points = np.ascontiguousarray(points, dtype=np.float64)
        """Viewpoint positions [V, 3], m."""
        self.faces = np.ascontiguousarray(face_idx[order], dtype=np.int64)
        """Faces seen from each viewpoint, concatenated (viewpoint v's are ``faces[indptr[v]:indptr[v + 1]]``)."""
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(cam_idx, minlength=len(points)))]).astype(np.int64)
        self.weight = weight
        """Reachable area of each face [F], m^2."""
        self.reachable_area = float(weight.sum())
        self.view_area = self.gain(np.zeros((1, len(weight)), dtype=bool))[0]
        """Reachable area each viewpoint's camera sees [V], m^2."""
        self.field, self.clearance = field, float(clearance)
        """With a field: routes between viewpoints keep ``clearance`` from the target (flight distances, not straight
        lines)."""
        if field is not None:
            self._build_routes()

    def _build_routes(self) -> None:
        """The flight graph: two viewpoints are joined where the straight segment between them keeps the
        clearance; shortest routes over it (Dijkstra, all pairs: V is a few hundred)."""
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import shortest_path

        v = len(self.points)
        i, j = np.triu_indices(v, 1)
        clear = self.field.segments_clear(self.points[i], self.points[j], self.clearance)
        length = np.linalg.norm(self.points[i] - self.points[j], axis=-1)
        graph = csr_matrix((np.maximum(length[clear], 1e-9), (i[clear], j[clear])), shape=(v, v))
        self.route_length, self.predecessor = shortest_path(graph, directed=False, return_predecessors=True)
        """Shortest flight distance between viewpoints [V, V] m (inf: no route), and each route's
        predecessors [V, V] (``predecessor[t, u]``: the viewpoint before u on the route from t)."""

    def __len__(self) -> int:
        return len(self.points)

    def gain(self, seen: np.ndarray) -> np.ndarray:
        """Unseen reachable area each viewpoint's camera would see, [N, V] m^2, for ``seen`` [N, F] (bool)."""
        out = np.zeros((seen.shape[0], len(self.points)))
        _gains(np.ascontiguousarray(seen), self.indptr, self.faces, self.weight, out)
        return out

    def routes_from(self, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flight distance from each origin [N, K, 3] to every viewpoint, [N, K, V] m (inf where no route
        reaches it), and each origin's anchor [N, K]: the nearest of its ``ANCHOR_CANDIDATES`` nearest
        viewpoints it can fly to in a straight line (the nearest where none is clear), where its routes
        join the graph. Without routes: straight-line distances, anchors -1."""
        origin = np.asarray(origin, dtype=np.float64)
        direct = np.linalg.norm(self.points - origin[..., None, :], axis=-1)
        if self.field is None:
            return direct, np.full(origin.shape[:-1], -1, dtype=np.int64)
        e = min(ANCHOR_CANDIDATES, len(self.points))
        nearest = np.argpartition(direct, e - 1, axis=-1)[..., :e]
        nearest = np.take_along_axis(
            nearest, np.argsort(np.take_along_axis(direct, nearest, -1), axis=-1, kind="stable"), -1
        )
        clear = self.field.segments_clear(origin[..., None, :], self.points[nearest], self.clearance)
        anchor = np.take_along_axis(nearest, clear.argmax(-1)[..., None], -1)[
            ..., 0
        ]  # argmax: the first clear (0 if none)
        lengths = np.take_along_axis(direct, anchor[..., None], -1) + self.route_length[anchor]
        return lengths, anchor

    def waypoints(self, origin: np.ndarray, anchor: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Where each origin [..., 3] flies next on its route to viewpoint ``target`` [...] (from
        :meth:`routes_from`'s ``anchor``; origin and anchor broadcast against target): the farthest of the
        route's first ``ROUTE_HOPS`` viewpoints it can fly to in a straight line (the target itself once
        in sight; always it without routes), [..., 3] m."""
        target = np.asarray(target, dtype=np.int64)
        if self.field is None:
            return self.points[target]
        anchor = np.broadcast_to(anchor, target.shape)
        nodes = _route_prefix(self.predecessor, anchor.reshape(-1), target.reshape(-1), ROUTE_HOPS).reshape(
            target.shape + (ROUTE_HOPS,)
        )
        clear = self.field.segments_clear(
            np.asarray(origin, dtype=np.float64)[..., None, :], self.points[np.maximum(nodes, 0)], self.clearance
        )
        clear &= nodes >= 0
        clear[..., 0] = True  # the anchor: the route's start even where nothing is clear
        farthest = ROUTE_HOPS - 1 - clear[..., ::-1].argmax(-1)
        return self.points[np.take_along_axis(nodes, farthest[..., None], -1)[..., 0]]

    def best(
        self,
        origin: np.ndarray,
        gain: np.ndarray,
        count: int,
        routes: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """For each agent the ``count`` viewpoints with the most unseen area per metre of flight from ``origin``
        [N, K, 3] (:meth:`ranked`) as :meth:`describe` gives them, [N, K, 5 * count]. ``routes``: :meth:`routes_from`
        of ``origin``, if at hand."""
        routes = self.routes_from(origin) if routes is None else routes
        return self.describe(origin, self.ranked(gain, count, routes), gain, routes)

    def ranked(
        self, gain: np.ndarray, count: int, routes: tuple[np.ndarray, np.ndarray], exclude: np.ndarray | None = None
    ) -> np.ndarray:
        """Each agent's ``count`` viewpoints with the most unseen area per metre of flight (gain / (route length +
        1 m)), best first, [N, K, count] indices (-1 past the reachable viewpoints with anything left to see, and
        for those ``exclude`` [N, K, V] marks). ``routes``: :meth:`routes_from` of the agents' origins."""
        lengths = routes[0]
        share = gain[:, None, :] / max(self.reachable_area, 1e-12)
        score = np.where((share > 1e-9) & np.isfinite(lengths), share / (lengths + 1.0), -1.0)
        if exclude is not None:
            score = np.where(exclude, -1.0, score)
        top = np.argsort(-score, axis=-1, kind="stable")[..., :count]  # ties: the lower index first
        top = np.where(np.take_along_axis(score, top, -1) >= 0.0, top, -1)
        if top.shape[-1] < count:
            top = np.concatenate([top, np.full(top.shape[:-1] + (count - top.shape[-1],), -1)], axis=-1)
        return top

    def describe(
        self, origin: np.ndarray, index: np.ndarray, gain: np.ndarray, routes: tuple[np.ndarray, np.ndarray]
    ) -> np.ndarray:
        """Viewpoints ``index`` [N, K, C] (-1: none) as seen from ``origin`` [N, K, 3]: the direction of the next
        waypoint on the route (target frame), the route's length (m) and the unseen share of the viewpoint's own
        view, [N, K, 5 * C] (zeros where none)."""
        origin = np.asarray(origin, dtype=np.float64)
        lengths, anchor = routes
        valid, top = index >= 0, np.maximum(index, 0)
        out = np.zeros(index.shape + (5,))
        toward = self.waypoints(origin[..., None, :], anchor[..., None], top) - origin[..., None, :]
        out[..., :3] = toward / np.maximum(np.linalg.norm(toward, axis=-1, keepdims=True), 1e-9)
        out[..., 3] = np.take_along_axis(lengths, top, -1)
        out[..., 4] = np.take_along_axis(gain, top.reshape(len(gain), -1), -1).reshape(top.shape)
        out[..., 4] /= np.maximum(self.view_area[top], 1e-12)
        out[~valid] = 0.0
        return out.reshape(*index.shape[:-1], -1)


@numba.njit(cache=True)
def _gains(seen, indptr, faces, weight, out):
    for i in range(seen.shape[0]):
        for v in range(indptr.shape[0] - 1):
            total = 0.0
            for j in range(indptr[v], indptr[v + 1]):
                if not seen[i, faces[j]]:
                    total += weight[faces[j]]
            out[i, v] = total


@numba.njit(cache=True)
def _route_prefix(predecessor, anchor, target, hops):
    """The first ``hops`` viewpoints of each shortest route ``anchor[m]`` -> ``target[m]``, [M, hops] (-1 past its
    end)."""
    out = np.full((anchor.shape[0], hops), -1, dtype=np.int64)
    for m in range(anchor.shape[0]):
        node = anchor[m]
        out[m, 0] = node
        for h in range(1, hops):
            if node == target[m]:
                break
            node = predecessor[target[m], node]  # the neighbour one hop nearer the target
            if node < 0:
                break
            out[m, h] = node
    return out
