"""Observation and reward terms: small pure functions over batched arrays [N, K, ...].

Frames: every vector an agent observes is in its body frame. ``rotation`` arrays are
body-to-world matrices [N, K, 3, 3]; ``goal_rotation`` the goal attitude likewise.
Reward weights live in :class:`RewardWeights` (the reference implementation's by default).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from avist_ma.sim.rotations import norm


# ----------------------------------------------------------------------------- observation
def to_body(rotation: np.ndarray, v: np.ndarray) -> np.ndarray:
    """World vectors [N, K, 3] in the body frame."""
    return np.einsum("nkji,nkj->nki", rotation, v)


def relative_rotation(rotation: np.ndarray, goal_rotation: np.ndarray) -> np.ndarray:
    """R_rel = R^T R_goal: the goal attitude in the body frame, [N, K, 3, 3]."""
    return np.matmul(rotation.swapaxes(-1, -2), goal_rotation)  # matmul: about twice einsum's speed here


def rotation_6d(r: np.ndarray) -> np.ndarray:
    """6D representation: the first two columns of each rotation, [..., 6]."""
    return np.concatenate([r[..., :, 0], r[..., :, 1]], axis=-1)


def tracking_observation(previous_action, linear_velocity_body, angular_velocity_body, goal_offset_body, relative_rot) -> np.ndarray:
    """The paper's 23 values [a_prev 8, v 3, w 3, dp 3, dR 6], float32 [N, K, 23]."""
    return np.concatenate(
        [previous_action, linear_velocity_body, angular_velocity_body, goal_offset_body, rotation_6d(relative_rot)], axis=-1
    ).astype(np.float32)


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


def _mean_last(x: np.ndarray) -> np.ndarray:
    return x.sum(-1) / x.shape[-1]  # np.mean's arithmetic without its Python overhead


def action_rate_penalty(u: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
    du = u - u_prev
    return _mean_last(du * du)


def action_magnitude_penalty(u: np.ndarray) -> np.ndarray:
    return _mean_last(u * u)


def raw_action_excess(action: np.ndarray) -> np.ndarray:
    excess = np.maximum(np.abs(action) - 1.0, 0.0)
    return _mean_last(excess * excess)


def position_precision(distance: np.ndarray, scale: float) -> np.ndarray:
    return 1.0 - np.tanh(distance / scale)


_EYE = np.eye(3)


def attitude_error(relative_rot: np.ndarray) -> np.ndarray:
    """|R_rel - I|_F, in [0, 2 sqrt 2]; its square is 4 (1 - cos theta)."""
    e = relative_rot - _EYE
    return np.sqrt((e * e).sum(axis=(-2, -1)))  # np.linalg.norm's Frobenius arithmetic without its overhead


def orientation_alignment(err: np.ndarray, precision: np.ndarray, scale: float) -> np.ndarray:
    """P (1 - tanh(|R_rel - I|_F / scale)): counts only once close to the goal position."""
    return precision * (1.0 - np.tanh(err / scale))


def calm_at_goal(orientation_term: np.ndarray, u: np.ndarray, u_prev: np.ndarray, scale: float) -> np.ndarray:
    return orientation_term * (1.0 - np.tanh(norm(u - u_prev) / scale))


def proximity_penalty(clearance: np.ndarray, margin: float) -> np.ndarray:
    if margin <= 0:
        return np.zeros_like(clearance)
    return np.minimum(np.maximum((margin - clearance) / margin, 0.0), 1.0) ** 2


def angular_rate_penalty(angular_velocity: np.ndarray) -> np.ndarray:
    return (angular_velocity * angular_velocity).sum(-1)


def tracking_rewards(w: RewardWeights, action, u, u_prev, goal_offset, relative_rot, angular_velocity=None) -> dict[str, np.ndarray]:
    """Every tracking component, weighted, [N, K] each (``angular_rate`` only with ``angular_velocity``)."""
    d = norm(goal_offset)
    precision = position_precision(d, w.precision_scale)
    err = attitude_error(relative_rot)
    orient = orientation_alignment(err, precision, w.orientation_scale)
    s = w.tracking_scale
    return {
        "action_rate": s * w.action_rate * action_rate_penalty(u, u_prev),
        "action_magnitude": s * w.action_magnitude * action_magnitude_penalty(u),
        "position_tracking": s * np.maximum(w.position_tracking * d * d, w.position_tracking_clamp),
        "position_precision": s * w.position_precision * precision,
        "orientation": s * w.orientation * orient,
        "calm": s * w.calm * calm_at_goal(orient, u, u_prev, w.calm_scale),
        "attitude": s * w.attitude * (err * err / 8.0),
        "raw_action": s * w.raw_action * raw_action_excess(action),
    } | ({} if angular_velocity is None else {"angular_rate": s * w.angular_rate * angular_rate_penalty(angular_velocity)})


def component_means(components: dict[str, np.ndarray]) -> dict[str, float]:
    """Mean of each reward component over all agents, for the logs (one reduction for all of them)."""
    means = np.stack(list(components.values())).reshape(len(components), -1).mean(axis=1).tolist()
    return dict(zip(components, means))
