"""Observation and reward terms: small pure functions over batched arrays [N, K, ...].

The per-agent arithmetic runs in numba kernels, one pass over the batch each: a numpy
expression per term costs a few microseconds of call overhead, dozens of them a step. Kernels
compile on first use (a few seconds, once) and are cached beside the source.

Frames: every vector an agent observes is in its body frame. ``rotation`` arrays are
body-to-world matrices [N, K, 3, 3]; ``goal_rotation`` the goal attitude likewise.
Reward weights live in :class:`RewardWeights` (the reference implementation's by default).
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, fields

import numba
import numpy as np


# ----------------------------------------------------------------------------- observation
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
    _goal_error(_rows(rotation, (3, 3)), _rows(position, (3,)), _rows(goal_position, (3,)), _rows(goal_rotation, (3, 3)),
                offset.reshape(-1, 3), rel.reshape(-1, 3, 3), distance.reshape(-1))
    return offset, rel, distance


@numba.njit(cache=True)
def _goal_error(r, p, goal_p, goal_r, offset, rel, distance):
    for m in range(r.shape[0]):
        d0, d1, d2 = goal_p[m, 0] - p[m, 0], goal_p[m, 1] - p[m, 1], goal_p[m, 2] - p[m, 2]
        distance[m] = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        for i in range(3):
            offset[m, i] = r[m, 0, i] * d0 + r[m, 1, i] * d1 + r[m, 2, i] * d2
            for c in range(3):
                rel[m, i, c] = r[m, 0, i] * goal_r[m, 0, c] + r[m, 1, i] * goal_r[m, 1, c] + r[m, 2, i] * goal_r[m, 2, c]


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


def tracking_observation(previous_action, linear_velocity_body, angular_velocity_body, goal_offset_body, relative_rot) -> np.ndarray:
    """The paper's 23 values [a_prev 8, v 3, w 3, dp 3, dR 6], float32 [N, K, 23]."""
    shape = np.shape(goal_offset_body)[:-1]
    out = np.empty(shape + (23,), dtype=np.float32)
    _tracking_observation(_rows(previous_action, (8,)), _rows(linear_velocity_body, (3,)), _rows(angular_velocity_body, (3,)),
                          _rows(goal_offset_body, (3,)), _rows(relative_rot, (3, 3)), out.reshape(-1, 23))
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
                    mates[i, a, slot, c] = ((pos[i, b, 0] - pos[i, a, 0]) * rotation[i, a, 0, c] + (pos[i, b, 1] - pos[i, a, 1]) * rotation[i, a, 1, c]
                                            + (pos[i, b, 2] - pos[i, a, 2]) * rotation[i, a, 2, c])
                    mates[i, a, slot, 3 + c] = ((vel[i, b, 0] - vel[i, a, 0]) * rotation[i, a, 0, c] + (vel[i, b, 1] - vel[i, a, 1]) * rotation[i, a, 1, c]
                                                + (vel[i, b, 2] - vel[i, a, 2]) * rotation[i, a, 2, c])
                mates[i, a, slot, 6] = 1.0


def nearest_open_patch(position, rotation, centres, unseen_fraction) -> np.ndarray:
    """For each agent the nearest patch centre [P, 3] with unseen reachable area (``unseen_fraction``
    [N, P] above 1e-9): its direction in the body frame, distance (m) and unseen fraction, [N, K, 5]
    (zeros when every patch is seen)."""
    out = np.zeros(np.shape(position)[:2] + (5,))
    _nearest_open_patch(position, rotation, centres, unseen_fraction, out)
    return out


@numba.njit(cache=True)
def _nearest_open_patch(pos, rotation, centres, unseen_fraction, out):
    """:func:`nearest_open_patch` into ``out`` [N, K, 5] (zeros)."""
    for i in range(pos.shape[0]):
        for a in range(pos.shape[1]):
            best, best_d2 = -1, np.inf
            for p in range(centres.shape[0]):
                if unseen_fraction[i, p] > 1e-9:
                    d0, d1, d2 = centres[p, 0] - pos[i, a, 0], centres[p, 1] - pos[i, a, 1], centres[p, 2] - pos[i, a, 2]
                    dist2 = d0 * d0 + d1 * d1 + d2 * d2
                    if dist2 < best_d2:
                        best, best_d2 = p, dist2
            if best < 0:
                continue
            d0, d1, d2 = centres[best, 0] - pos[i, a, 0], centres[best, 1] - pos[i, a, 1], centres[best, 2] - pos[i, a, 2]
            dist = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            size = max(dist, 1e-9)
            u0, u1, u2 = d0 / size, d1 / size, d2 / size
            for c in range(3):
                out[i, a, c] = rotation[i, a, 0, c] * u0 + rotation[i, a, 1, c] * u1 + rotation[i, a, 2, c] * u2
            out[i, a, 3], out[i, a, 4] = dist, unseen_fraction[i, best]


# ----------------------------------------------------------------------------- reward
@dataclass(frozen=True)
class RewardWeights:
    """Weights and scales of the reward terms (reference values; inspect rescales, see core)."""

    action_rate: float = -16.0
    """x mean over thrusters of (u_t - u_{t-1})^2, u the applied thrust fraction."""
    action_magnitude: float = -16.0
    """x mean over thrusters of u^2 (fuel)."""
    position_tracking: float = -2.0
    """x d^2, clamped at ``position_tracking_clamp``."""
    position_tracking_clamp: float = -16.0
    position_precision: float = 16.0
    """x (1 - tanh(d / precision_scale))."""
    precision_scale: float = 0.1
    orientation: float = 64.0
    """x P (1 - tanh(|R_rel - I|_F / orientation_scale)), P = 1 - tanh(d / precision_scale)."""
    orientation_scale: float = 0.25
    calm: float = 128.0
    """x orientation term x (1 - tanh(|du| / calm_scale)): holding still at the goal."""
    calm_scale: float = 0.2
    angular_rate: float = 0.0
    """x |omega|^2, body rates in (rad/s)^2. Not a reference term (0 there): a learner that
    cannot yet earn the orientation reward (it counts only within ~0.1 m of the goal) may
    tumble to point its thrusters; a small weight rules that out and costs a slew little."""
    attitude: float = 0.0
    """x (1 - cos theta) / 2 = |R_rel - I|_F^2 / 8, theta the angle to the goal attitude, at any
    distance. Not a reference term (0 there): the orientation term counts only within ~0.1 m of the
    goal, so a learner that tracks at 0.3 m has no attitude signal at all; this one always has."""
    raw_action: float = -0.1
    """x mean of the raw action's excess beyond [-1, 1], squared (keeps unbounded policies bounded)."""
    coverage: float = 3000.0
    """x newly seen area / total area (inspect; the team reward, given to every agent)."""
    collision: float = -10000.0
    """once, when the agent collides (inspect)."""
    proximity: float = -1.0
    """x ((margin - clearance) / margin)^2 while inside the safety margin (inspect)."""
    tracking_scale: float = 1.0
    """Multiplies the six tracking terms (inspect sets it so tracking is ~1 per step)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not np.isfinite(value):
                raise ValueError(f"reward.{f.name} must be finite, got {value}")
        for key in ("precision_scale", "orientation_scale", "calm_scale"):
            if getattr(self, key) <= 0:
                raise ValueError(f"reward.{key} must be positive, got {getattr(self, key)}")


# Each term is a small compiled function of one agent's values; ``tracking_rewards`` runs them all
# in one pass. They loop over scalars: an array built per agent would cost more than the math.
@numba.njit(cache=True)
def squared_change(u: np.ndarray, u_prev: np.ndarray, m: int) -> float:
    """Sum over agent m's thrusters of (u - u_prev)^2."""
    acc = 0.0
    for i in range(u.shape[1]):
        d = u[m, i] - u_prev[m, i]
        acc += d * d
    return acc


@numba.njit(cache=True)
def squared_magnitude(u: np.ndarray, m: int) -> float:
    """Sum over agent m's thrusters of u^2."""
    acc = 0.0
    for i in range(u.shape[1]):
        acc += u[m, i] * u[m, i]
    return acc


@numba.njit(cache=True)
def squared_excess(action: np.ndarray, m: int) -> float:
    """Sum over agent m's thrusters of the raw action's excess beyond [-1, 1], squared."""
    acc = 0.0
    for i in range(action.shape[1]):
        e = max(abs(action[m, i]) - 1.0, 0.0)
        acc += e * e
    return acc


@numba.njit(cache=True)
def position_precision(distance: float, scale: float) -> float:
    return 1.0 - np.tanh(distance / scale)


@numba.njit(cache=True)
def attitude_error(r: np.ndarray, m: int) -> float:
    """|R_rel - I|_F of agent m's relative rotation, in [0, 2 sqrt 2]; its square is 4 (1 - cos theta)."""
    acc = 0.0
    for i in range(3):
        for j in range(3):
            e = r[m, i, j] - (1.0 if i == j else 0.0)
            acc += e * e
    return np.sqrt(acc)


@numba.njit(cache=True)
def orientation_alignment(err: float, precision: float, scale: float) -> float:
    """P (1 - tanh(|R_rel - I|_F / scale)): counts only once close to the goal position."""
    return precision * (1.0 - np.tanh(err / scale))


@numba.njit(cache=True)
def calm_at_goal(orientation_term: float, change: float, scale: float) -> float:
    """Orientation term x (1 - tanh(|u - u_prev| / scale)): holding still at the goal."""
    return orientation_term * (1.0 - np.tanh(np.sqrt(change) / scale))


def proximity_penalty(clearance: np.ndarray, margin: float) -> np.ndarray:
    if margin <= 0:
        return np.zeros_like(clearance)
    return np.minimum(np.maximum((margin - clearance) / margin, 0.0), 1.0) ** 2


_NO_OMEGA = np.zeros((0, 3))

TRACKING_TERMS = ("action_rate", "action_magnitude", "position_tracking", "position_precision", "orientation", "calm",
                  "attitude", "raw_action", "angular_rate")
"""The tracking reward components, in the order the kernel writes them."""


@numba.njit(cache=True)
def _tracking_kernel(w, action, u, u_prev, offset, rel, omega, out):
    """Every weighted tracking term of agents [M] into ``out`` [9, M], in ``TRACKING_TERMS`` order
    (``w``: the weights as a named tuple; ``omega`` with no rows: no angular-rate term)."""
    s = w.tracking_scale
    thrusters = u.shape[1]
    for m in range(action.shape[0]):
        change = squared_change(u, u_prev, m)
        d = np.sqrt(offset[m, 0] * offset[m, 0] + offset[m, 1] * offset[m, 1] + offset[m, 2] * offset[m, 2])
        precision = position_precision(d, w.precision_scale)
        err = attitude_error(rel, m)
        orient = orientation_alignment(err, precision, w.orientation_scale)
        out[0, m] = s * w.action_rate * (change / thrusters)
        out[1, m] = s * w.action_magnitude * (squared_magnitude(u, m) / thrusters)
        out[2, m] = s * max(w.position_tracking * d * d, w.position_tracking_clamp)
        out[3, m] = s * w.position_precision * precision
        out[4, m] = s * w.orientation * orient
        out[5, m] = s * w.calm * calm_at_goal(orient, change, w.calm_scale)
        out[6, m] = s * w.attitude * (err * err / 8.0)
        out[7, m] = s * w.raw_action * (squared_excess(action, m) / thrusters)
        if omega.shape[0]:
            out[8, m] = s * w.angular_rate * (omega[m, 0] * omega[m, 0] + omega[m, 1] * omega[m, 1] + omega[m, 2] * omega[m, 2])


_WeightTuple = collections.namedtuple("_WeightTuple", [f.name for f in fields(RewardWeights)])  # one class: one compiled kernel
_WEIGHT_TUPLES: dict[int, tuple] = {}


def _as_tuple(w: RewardWeights):
    """The weights as a named tuple (what a compiled kernel can read by name), made once per weights object."""
    hit = _WEIGHT_TUPLES.get(id(w))
    if hit is None or hit[0] is not w:
        hit = _WEIGHT_TUPLES[id(w)] = (w, _WeightTuple(*(float(getattr(w, f.name)) for f in fields(w))))
    return hit[1]


def tracking_rewards(w: RewardWeights, action, u, u_prev, goal_offset, relative_rot, angular_velocity=None) -> dict[str, np.ndarray]:
    """Every tracking component, weighted, [N, K] each (``angular_rate`` only with ``angular_velocity``):

    - action_rate: mean over thrusters of (u - u_prev)^2 (u the applied thrust fraction);
    - action_magnitude: mean of u^2 (fuel);
    - position_tracking: d^2, the weighted value clamped below at ``position_tracking_clamp``;
    - position_precision: P = 1 - tanh(d / precision_scale);
    - orientation: P (1 - tanh(|R_rel - I|_F / orientation_scale));
    - calm: the orientation term x (1 - tanh(|u - u_prev| / calm_scale));
    - attitude: |R_rel - I|_F^2 / 8 = (1 - cos theta) / 2;
    - raw_action: mean of the raw action's excess beyond [-1, 1], squared;
    - angular_rate: |omega|^2.
    """
    shape = np.shape(goal_offset)[:-1]
    omega = _NO_OMEGA if angular_velocity is None else _rows(angular_velocity, (3,))
    out = np.zeros((len(TRACKING_TERMS),) + shape)
    _tracking_kernel(_as_tuple(w), _rows(action, (8,)), _rows(u, (8,)), _rows(u_prev, (8,)), _rows(goal_offset, (3,)),
                     _rows(relative_rot, (3, 3)), omega, out.reshape(len(TRACKING_TERMS), -1))
    names = TRACKING_TERMS if angular_velocity is not None else TRACKING_TERMS[:-1]
    return dict(zip(names, out))


def component_means(components: dict[str, np.ndarray]) -> dict[str, float]:
    """Mean of each reward component over all agents, for the logs (one reduction for all of them)."""
    means = np.stack(list(components.values())).reshape(len(components), -1).mean(axis=1).tolist()
    return dict(zip(components, means))
