"""Reward terms of both levels: one small function each, registered by name; their weights live in
``configs/task/*.yaml``.

A reward is the weighted sum of the terms its config names: ``env.reward`` at the control level (each control step,
:class:`RewardInputs`), ``env.inspector.reward`` at the decision level (each decision of ``env.goal=learned``,
:class:`DecisionInputs`). Adding a term is one function here, decorated with :func:`reward_term`, and one line
``name: weight`` in the task's YAML file. Terms are computed in the order they are defined here, whatever the
config's order, so the sum is the same bit for bit.

The nine tracking terms of the paper share one compiled pass over the batch
(``_tracking_kernel``): a numpy expression per term would cost a few microseconds of call
overhead each, dozens of times a step. Each named term reads its row of that pass.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields

import numba
import numpy as np


@dataclass(frozen=True)
class RewardParams:
    """Shape parameters of the tracking terms (not weights: those are ``env.reward``)."""

    tracking_scale: float = 1.0
    """Multiplies every tracking term's weight (inspect sets 1/208: a perfect tracking step earns about 1)."""
    position_saturation: float = 8.0
    """d^2 counts up to this, m^2 (with the reference weight -2 the position term bottoms out at -16)."""
    precision_scale: float = 0.1
    """P = 1 - tanh(d / precision_scale), m."""
    orientation_scale: float = 0.25
    """Orientation term: 1 - tanh(|R_rel - I|_F / orientation_scale)."""
    calm_scale: float = 0.2
    """Calm term: 1 - tanh(|u - u_prev| / calm_scale)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{f.name}={value!r} is invalid; expected a positive number")


@dataclass
class RewardInputs:
    """What the reward terms read at one control step; arrays [N, K, ...]."""

    params: RewardParams
    action: np.ndarray
    """Raw policy action [N, K, 8] (already clipped to the env's ``action_clip``)."""
    thrust: np.ndarray
    """Applied thrust fraction u in [0, 1], [N, K, 8]."""
    previous_thrust: np.ndarray
    goal_offset: np.ndarray
    """Goal position in the body frame [N, K, 3], m."""
    goal_attitude: np.ndarray
    """Goal attitude in the body frame R^T R_goal [N, K, 3, 3]."""
    angular_velocity: np.ndarray
    """Body rates [N, K, 3], rad/s."""
    target_distance: np.ndarray
    """Clearance to the target [N, K], m."""
    agent_distance: np.ndarray
    """Clearance to the nearest teammate [N, K], m."""
    safety_margin: float
    collided: np.ndarray
    """Agents that collided this step [N, K] bool."""
    new_area_fraction: np.ndarray | None = None
    """Newly seen area / total area this step, per env [N] (inspect only)."""
    _tracking: np.ndarray | None = field(default=None, repr=False)

    @property
    def clearance(self) -> np.ndarray:
        """Distance to the nearest obstacle (target or teammate) [N, K], m."""
        return np.minimum(self.target_distance, self.agent_distance)

    @property
    def tracking(self) -> np.ndarray:
        """The nine unweighted tracking values [9, N, K], in ``TRACKING_TERMS`` order (one compiled pass)."""
        if self._tracking is None:
            self._tracking = self.weighted_tracking(_UNIT_WEIGHTS)
        return self._tracking

    def weighted_tracking(self, weights: np.ndarray) -> np.ndarray:
        """The tracking values times ``weights`` [9] (row by row), [9, N, K], in one compiled pass."""
        p, shape = self.params, self.goal_offset.shape[:-1]
        out = np.zeros((len(TRACKING_TERMS),) + shape)
        _tracking_kernel(
            p.position_saturation,
            p.precision_scale,
            p.orientation_scale,
            p.calm_scale,
            weights,
            _rows(self.action, 8),
            _rows(self.thrust, 8),
            _rows(self.previous_thrust, 8),
            _rows(self.goal_offset, 3),
            self.goal_attitude.reshape(-1, 3, 3),
            _rows(self.angular_velocity, 3),
            out.reshape(len(TRACKING_TERMS), -1),
        )
        return out


@dataclass
class DecisionInputs:
    """What the decision-level terms read of one decision; arrays [N, K] unless noted."""

    new_coverage: np.ndarray
    """Newly seen reachable area / reachable area over the decision, per env [N] (the team's)."""
    own_coverage: np.ndarray
    """Reachable area each agent saw first over the decision / reachable area [N, K] (its share of the team's)."""
    chosen_unseen: np.ndarray
    """Where an agent chose a viewpoint this decision (``action=viewpoint`` or ``look``): the unseen reachable area in
    that viewpoint's camera view when chosen / reachable area [N, K]; 0 where it did not choose."""
    delta_v: np.ndarray
    """Fuel-equivalent delta-v spent over the decision, m/s."""
    clearance: np.ndarray
    """Smallest clearance to the target or a teammate over the decision, m."""
    safety_margin: float
    collided: np.ndarray
    """Agents that collided during the decision, bool."""


@dataclass(frozen=True)
class RewardTerm:
    name: str
    fn: Callable[[RewardInputs], np.ndarray]
    """Unweighted value [N, K] of the term."""
    tracking: bool
    """A tracking term: its weight is multiplied by ``RewardParams.tracking_scale``."""
    needs_coverage: bool
    """Reads the coverage update (inspect only)."""
    row: int | None = None
    """Its row of the compiled tracking pass, which then computes it weighted (the nine tracking terms)."""


REWARD_TERMS: dict[str, RewardTerm] = {}
"""Every control-level term by name (of :class:`RewardInputs`), in the order they are summed."""
DECISION_TERMS: dict[str, RewardTerm] = {}
"""Every decision-level term by name (of :class:`DecisionInputs`), in the order they are summed."""
LEVELS = {"control": REWARD_TERMS, "decision": DECISION_TERMS}


def reward_term(
    tracking: bool = False,
    needs_coverage: bool = False,
    row: int | None = None,
    level: str = "control",
    name: str | None = None,
):
    """Register a function as the reward term ``name`` (default: the function's name) of ``level``."""

    def register(fn):
        term = name or fn.__name__
        LEVELS[level][term] = RewardTerm(term, fn, tracking, needs_coverage, row)
        return fn

    return register


TRACKING_TERMS = (
    "action_rate",
    "action_magnitude",
    "position_tracking",
    "position_precision",
    "orientation",
    "calm",
    "attitude",
    "raw_action",
    "angular_rate",
)
"""The tracking terms, in the order of the compiled pass's rows."""
_UNIT_WEIGHTS = np.ones(len(TRACKING_TERMS))


@reward_term(tracking=True, row=0)
def action_rate(x: RewardInputs) -> np.ndarray:
    """Mean over thrusters of (u_t - u_{t-1})^2, u the applied thrust fraction."""
    return x.tracking[0]


@reward_term(tracking=True, row=1)
def action_magnitude(x: RewardInputs) -> np.ndarray:
    """Mean over thrusters of u^2 (fuel)."""
    return x.tracking[1]


@reward_term(tracking=True, row=2)
def position_tracking(x: RewardInputs) -> np.ndarray:
    """d^2, saturating at ``position_saturation`` (m^2), d the distance to the goal."""
    return x.tracking[2]


@reward_term(tracking=True, row=3)
def position_precision(x: RewardInputs) -> np.ndarray:
    """P = 1 - tanh(d / precision_scale)."""
    return x.tracking[3]


@reward_term(tracking=True, row=4)
def orientation(x: RewardInputs) -> np.ndarray:
    """P (1 - tanh(|R_rel - I|_F / orientation_scale)): counts only once close to the goal position."""
    return x.tracking[4]


@reward_term(tracking=True, row=5)
def calm(x: RewardInputs) -> np.ndarray:
    """The orientation term x (1 - tanh(|u - u_prev| / calm_scale)): holding still at the goal."""
    return x.tracking[5]


@reward_term(tracking=True, row=6)
def attitude(x: RewardInputs) -> np.ndarray:
    """|R_rel - I|_F^2 / 8 = (1 - cos theta) / 2, at any distance. Not a reference term (weight 0 there):
    the orientation term counts only within ~0.1 m of the goal, this one always."""
    return x.tracking[6]


@reward_term(tracking=True, row=7)
def raw_action(x: RewardInputs) -> np.ndarray:
    """Mean over thrusters of the raw action's excess beyond [-1, 1], squared (keeps unbounded policies bounded)."""
    return x.tracking[7]


@reward_term(tracking=True, row=8)
def angular_rate(x: RewardInputs) -> np.ndarray:
    """|omega|^2, (rad/s)^2. Not a reference term (weight 0 there): a learner that cannot yet earn the
    orientation reward may tumble to point its thrusters; a small weight rules that out."""
    return x.tracking[8]


@reward_term(needs_coverage=True)
def coverage(x: RewardInputs) -> np.ndarray:
    """Newly seen area / total area this step: the team's reward, given to every agent."""
    return np.broadcast_to(x.new_area_fraction[:, None], x.collided.shape).copy()


@reward_term()
def proximity(x: RewardInputs) -> np.ndarray:
    """((margin - clearance) / margin)^2 while inside the safety margin (0 outside; 1 at contact)."""
    return proximity_penalty(x.clearance, x.safety_margin)


@reward_term()
def collision(x: RewardInputs) -> np.ndarray:
    """1 on the step an agent collides."""
    return x.collided


@reward_term(level="decision", name="coverage")
def decision_coverage(x: DecisionInputs) -> np.ndarray:
    """Newly seen reachable area / reachable area over the decision: the team's reward, given to every agent."""
    return np.broadcast_to(x.new_coverage[:, None], x.collided.shape).copy()


@reward_term(level="decision", name="own_coverage")
def decision_own_coverage(x: DecisionInputs) -> np.ndarray:
    """Reachable area the agent saw first over the decision / reachable area: its own share of the team's new
    coverage (the agents' shares sum to the team's), so a shared policy's credit for a view goes to the agent that
    took it."""
    return x.own_coverage


@reward_term(level="decision", name="chosen_unseen")
def decision_chosen_unseen(x: DecisionInputs) -> np.ndarray:
    """At a choice, the unseen reachable area its viewpoint's view holds / reachable area: what the choice promises,
    paid the decision it is made (a shaping term from the map, which the reward may read: it is not observed)."""
    return x.chosen_unseen


@reward_term(level="decision", name="delta_v")
def decision_delta_v(x: DecisionInputs) -> np.ndarray:
    """Delta-v spent over the decision, m/s."""
    return x.delta_v


@reward_term(level="decision", name="proximity")
def decision_proximity(x: DecisionInputs) -> np.ndarray:
    """((margin - clearance) / margin)^2 at the decision's closest (0 outside the safety margin)."""
    return proximity_penalty(x.clearance, x.safety_margin)


@reward_term(level="decision", name="collision")
def decision_collision(x: DecisionInputs) -> np.ndarray:
    """1 on the decision during which an agent collides."""
    return x.collided.astype(float)


def proximity_penalty(clearance: np.ndarray, margin: float) -> np.ndarray:
    if margin <= 0:
        return np.zeros_like(clearance)
    return np.minimum(np.maximum((margin - clearance) / margin, 0.0), 1.0) ** 2


def merged_weights(defaults: dict | None, overrides: dict | None) -> dict[str, float]:
    """Term name -> weight: a task's YAML weights with a config's overrides merged on top."""
    return {**(defaults or {}), **(overrides or {})}


def check_weights(weights: dict, has_coverage: bool, key: str = "env.reward", level: str = "control") -> None:
    """Every name a known term of ``level`` that this task can compute, every weight a finite number."""
    terms = LEVELS[level]
    for name, w in weights.items():
        term = terms.get(name)
        if term is None:
            raise ValueError(
                f"{key}.{name} is not a reward term of the {level} level; known terms: {list(terms)} "
                "(a new one is a function in avist_ma/envs/rewards.py)"
            )
        if term.needs_coverage and not has_coverage:
            raise ValueError(f"{key}.{name} needs the coverage of task=inspect")
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not np.isfinite(w):
            raise ValueError(f"{key}.{name}={w!r} is invalid; expected a finite number")


class WeightedReward:
    """The configured terms times their weights, [N, K] each, in definition order. The tracking
    terms come weighted out of their compiled pass (the same products, one call instead of nine);
    the plan is made once per env, so a step pays only for the terms themselves."""

    def __init__(self, weights: dict[str, float], params: RewardParams | None, level: str = "control") -> None:
        self.tracking_weights = np.zeros(len(TRACKING_TERMS))
        self.plan = []
        for name, term in LEVELS[level].items():
            if name in weights:
                w = params.tracking_scale * weights[name] if term.tracking else weights[name]
                if term.row is not None:
                    self.tracking_weights[term.row] = w
                self.plan.append((name, term.row, term.fn, w))
        self.uses_tracking = any(row is not None for _, row, _, _ in self.plan)

    def __call__(self, inputs: RewardInputs | DecisionInputs) -> dict[str, np.ndarray]:
        table = inputs.weighted_tracking(self.tracking_weights) if self.uses_tracking else None
        return {name: table[row] if row is not None else w * fn(inputs) for name, row, fn, w in self.plan}


def weighted_terms(weights: dict[str, float], params: RewardParams, inputs: RewardInputs) -> dict[str, np.ndarray]:
    """Each configured term times its weight (see :class:`WeightedReward`)."""
    return WeightedReward(weights, params)(inputs)


def component_means(components: dict[str, np.ndarray]) -> dict[str, float]:
    """Mean of each reward component over all agents, for the logs (one reduction for all of them)."""
    means = np.stack(list(components.values())).reshape(len(components), -1).mean(axis=1).tolist()
    return dict(zip(components, means))


# ----------------------------------------------------------------------------- the compiled pass
def _rows(x: np.ndarray, width: int) -> np.ndarray:
    return np.asarray(x).reshape(-1, width)


@numba.njit(cache=True)
def _tracking_kernel(
    saturation, precision_scale, orientation_scale, calm_scale, w, action, u, u_prev, offset, rel, omega, out
):
    """The tracking values of agents [M] times ``w`` [9] into ``out`` [9, M], in ``TRACKING_TERMS`` order."""
    thrusters = u.shape[1]
    for m in range(action.shape[0]):
        change, magnitude, excess = 0.0, 0.0, 0.0
        for i in range(thrusters):
            d = u[m, i] - u_prev[m, i]
            change += d * d
            magnitude += u[m, i] * u[m, i]
            e = max(abs(action[m, i]) - 1.0, 0.0)
            excess += e * e
        d = np.sqrt(offset[m, 0] * offset[m, 0] + offset[m, 1] * offset[m, 1] + offset[m, 2] * offset[m, 2])
        precision = 1.0 - np.tanh(d / precision_scale)
        err = 0.0
        for i in range(3):
            for j in range(3):
                e = rel[m, i, j] - (1.0 if i == j else 0.0)
                err += e * e
        err = np.sqrt(err)  # |R_rel - I|_F in [0, 2 sqrt 2]; its square is 4 (1 - cos theta)
        orient = precision * (1.0 - np.tanh(err / orientation_scale))
        out[0, m] = w[0] * (change / thrusters)
        out[1, m] = w[1] * (magnitude / thrusters)
        out[2, m] = w[2] * (min(d * d, saturation))
        out[3, m] = w[3] * (precision)
        out[4, m] = w[4] * (orient)
        out[5, m] = w[5] * (orient * (1.0 - np.tanh(np.sqrt(change) / calm_scale)))
        out[6, m] = w[6] * (err * err / 8.0)
        out[7, m] = w[7] * (excess / thrusters)
        out[8, m] = w[8] * (omega[m, 0] * omega[m, 0] + omega[m, 1] * omega[m, 1] + omega[m, 2] * omega[m, 2])
