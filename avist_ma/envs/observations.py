"""Observation terms: small pure functions over batched arrays [N, K, ...], and the observation's layout.

The per-agent arithmetic runs in numba kernels, one pass over the batch each: a numpy
expression per term costs a few microseconds of call overhead, dozens of them a step. Kernels
compile on first use (a few seconds, once) and are cached beside the source. Reward terms
are in :mod:`avist_ma.envs.rewards`.

Frames: every vector an agent observes is in its body frame. ``rotation`` arrays are
body-to-world matrices [N, K, 3, 3]; ``goal_rotation`` the goal attitude likewise.
"""

from __future__ import annotations

import numba
import numpy as np

from avist_ma.sim.fuel import FUEL_SCALE


def observation_layout(config) -> list[tuple[str, int]]:
    """The named parts of one agent's observation, in order, with their sizes (an
    :class:`~avist_ma.envs.config.EnvConfig` decides which are present)."""
    parts = [
        ("previous_action", 8),
        ("linear_velocity", 3),
        ("angular_velocity", 3),
        ("goal_offset", 3),
        ("goal_attitude", 6),
    ]
    if config.observe_goal_velocity:
        parts.append(("goal_velocity", 3))
    if config.task == "inspect":
        parts += [
            ("surface_distance", 1),
            ("surface_direction", 3),
            ("teammates", 7 * config.neighbors),
            ("coverage", 1),
            ("unseen_patch", 5),
        ]
        if config.fuel.limited:
            parts.append(("fuel", 2))
    return parts


# ----------------------------------------------------------------------------- observation
def decision_layout(config) -> list[tuple[str, int]]:
    """The named parts of one agent's observation at the decision level (``env.goal=learned``), in order, with their
    sizes (:mod:`avist_ma.envs.inspector` computes them)."""
    icfg = config.inspector
    parts = [("velocity", 3)]
    if icfg.action == "velocity_change":
        parts.append(("goal_velocity", 3))
    parts += [
        ("surface_distance", 1),
        ("surface_direction", 3),
        ("teammates", 7 * config.neighbors),
        ("coverage", 1),
    ]
    if icfg.map_features:
        parts += [("unseen_patches", 5 * icfg.patches), ("viewpoints", 5 * icfg.viewpoints)]
    else:  # a camera inspector: where its camera points instead of where the map says to go
        parts += [("attitude", 6)]
    if config.fuel.limited:
        parts.append(("fuel", 2))
    if icfg.action in ("viewpoint", "look"):
        parts.append(("choosing", 1))
    if icfg.residual == "greedy":
        parts.append(("base_action", 3))
    return parts


def fuel_left(remaining: np.ndarray, reserve: float, time_left: np.ndarray) -> np.ndarray:
    """The ``fuel`` part [N, K, 2]: the delta-v a craft may still fly on (``remaining`` [N, K] m/s less the braking
    ``reserve``, in units of :data:`~avist_ma.sim.fuel.FUEL_SCALE`) and the share of its episode still to fly
    (``time_left`` [N] in [0, 1]): together, the delta-v per second it can afford."""
    usable = np.maximum(remaining - reserve, 0.0) / FUEL_SCALE
    return np.stack([usable, np.broadcast_to(time_left[:, None], usable.shape)], axis=-1)


def to_body(rotation: np.ndarray, v: np.ndarray) -> np.ndarray:
    """World vectors [N, K, 3] in the body frame: R^T v."""
    out = np.empty(np.shape(v))
    _transpose_times(_rows(rotation, (3, 3)), _rows(v, (3,)), out.reshape(-1, 3))
    return out


def goal_error(rotation: np.ndarray, position: np.ndarray, goal_position: np.ndarray, goal_rotation: np.ndarray):
    """The goal seen from each agent, in one pass: its offset in the body frame R^T (p_goal - p) [N, K, 3],
    its attitude in the body frame R^T R_goal [N, K, 3, 3], and its distance [N, K] m."""
    shape = np.shape(position)[:-1]
    offset, rel, distance = np.empty(shape + (3,)), np.empty(shape + (3, 3)), np.empty(shape)
    _goal_error(
        _rows(rotation, (3, 3)),
        _rows(position, (3,)),
        _rows(goal_position, (3,)),
        _rows(goal_rotation, (3, 3)),
        offset.reshape(-1, 3),
        rel.reshape(-1, 3, 3),
        distance.reshape(-1),
    )
    return offset, rel, distance


@numba.njit(cache=True)
def _goal_error(r, p, goal_p, goal_r, offset, rel, distance):
    for m in range(r.shape[0]):
        d0, d1, d2 = goal_p[m, 0] - p[m, 0], goal_p[m, 1] - p[m, 1], goal_p[m, 2] - p[m, 2]
        distance[m] = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        for i in range(3):
            offset[m, i] = r[m, 0, i] * d0 + r[m, 1, i] * d1 + r[m, 2, i] * d2
            for c in range(3):
                rel[m, i, c] = (
                    r[m, 0, i] * goal_r[m, 0, c] + r[m, 1, i] * goal_r[m, 1, c] + r[m, 2, i] * goal_r[m, 2, c]
                )


def _rows(x: np.ndarray, tail: tuple) -> np.ndarray:
    """``x`` as rows [M, *tail]: a view of the [N, K, ...] arrays of the step (the kernels take any
    dtype and memory layout, so nothing is converted or copied)."""
    return np.asarray(x).reshape((-1,) + tail)


@numba.njit(cache=True)
def _transpose_times(r, v, out):
    """out[m] = r[m]^T v[m] for matrices r [M, 3, 3] and vectors v [M, 3]."""
    for m in range(r.shape[0]):
        for i in range(3):
            out[m, i] = r[m, 0, i] * v[m, 0] + r[m, 1, i] * v[m, 1] + r[m, 2, i] * v[m, 2]


def tracking_observation(
    previous_action, linear_velocity_body, angular_velocity_body, goal_offset_body, relative_rot
) -> np.ndarray:
    """The paper's 23 values [a_prev 8, v 3, w 3, dp 3, dR 6], float32 [N, K, 23]."""
    shape = np.shape(goal_offset_body)[:-1]
    out = np.empty(shape + (23,), dtype=np.float32)
    _tracking_observation(
        _rows(previous_action, (8,)),
        _rows(linear_velocity_body, (3,)),
        _rows(angular_velocity_body, (3,)),
        _rows(goal_offset_body, (3,)),
        _rows(relative_rot, (3, 3)),
        out.reshape(-1, 23),
    )
    return out


@numba.njit(cache=True)
def _tracking_observation(a, v, w, dp, r, out):
    for m in range(out.shape[0]):
        for i in range(8):
            out[m, i] = a[m, i]
        for i in range(3):
            out[m, 8 + i] = v[m, i]
            out[m, 11 + i] = w[m, i]
            out[m, 14 + i] = dp[m, i]
            out[m, 17 + i] = r[m, i, 0]  # the 6D rotation: the first two columns
            out[m, 20 + i] = r[m, i, 1]


def nearest_teammates(position, velocity, rotation, active, count: int) -> np.ndarray:
    """Each agent's ``count`` nearest flying teammates, nearest first: their position and velocity
    relative to it in its body frame and a 1, [N, K, count, 7] (rows past the flying mates zero)."""
    n, k = np.shape(position)[:2]
    mates = np.zeros((n, k, count, 7))
    if count and k > 1:
        _nearest_teammates(position, velocity, rotation, active, mates)
    return mates


@numba.njit(cache=True)
def _nearest_teammates(pos, vel, rotation, active, mates):
    """:func:`nearest_teammates` into ``mates`` [N, K, M, 7] (zeros)."""
    n, k, m = pos.shape[0], pos.shape[1], mates.shape[2]
    gap = np.empty(k)
    for i in range(n):
        for a in range(k):
            for b in range(k):
                d0, d1, d2 = pos[i, b, 0] - pos[i, a, 0], pos[i, b, 1] - pos[i, a, 1], pos[i, b, 2] - pos[i, a, 2]
                gap[b] = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) if b != a and active[i, b] else np.inf
            order = np.argsort(gap, kind="mergesort")  # stable: ties go to the lower index
            for slot in range(min(m, k - 1)):
                b = order[slot]
                if not np.isfinite(gap[b]):
                    break
                for c in range(3):
                    mates[i, a, slot, c] = (
                        (pos[i, b, 0] - pos[i, a, 0]) * rotation[i, a, 0, c]
                        + (pos[i, b, 1] - pos[i, a, 1]) * rotation[i, a, 1, c]
                        + (pos[i, b, 2] - pos[i, a, 2]) * rotation[i, a, 2, c]
                    )
                    mates[i, a, slot, 3 + c] = (
                        (vel[i, b, 0] - vel[i, a, 0]) * rotation[i, a, 0, c]
                        + (vel[i, b, 1] - vel[i, a, 1]) * rotation[i, a, 1, c]
                        + (vel[i, b, 2] - vel[i, a, 2]) * rotation[i, a, 2, c]
                    )
                mates[i, a, slot, 6] = 1.0


def layout_slices(layout: list[tuple[str, int]]) -> dict[str, slice]:
    """Where each named part of ``layout`` lies in an observation vector."""
    out, start = {}, 0
    for name, size in layout:
        out[name] = slice(start, start + size)
        start += size
    return out
