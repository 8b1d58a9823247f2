"""Configuration of the task envs: plain dataclasses, validated at construction.

Hydra YAML under ``configs/`` maps onto these (see :func:`avist_ma.envs.make`); a bad value
fails at build with a message naming the key.
"""

from __future__ import annotations

import copy
import functools
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import yaml

from avist_ma.assets.spacecraft import get_morphology
from avist_ma.coverage.greedy import GreedyConfig
from avist_ma.coverage.images import ImagesConfig
from avist_ma.coverage.tracker import CoverageConfig
from avist_ma.envs.paths import PATTERNS
from avist_ma.envs.rewards import RewardParams, check_weights, merged_weights
from avist_ma.safety.filter import SafetyFilterConfig
from avist_ma.safety.sdf import SDFConfig
from avist_ma.sim.fuel import FuelConfig
from avist_ma.sim.world import WorldConfig

TASKS = ("track", "inspect")
GOALS = ("random_walk", "orbit", "mixed", "learned") + PATTERNS
COLLISION_RULES = ("respawn", "reset_env", "freeze")
DEFAULT_INSPECT_BUDGET = 10.0
"""``env.fuel.budget`` of ``task=inspect`` unless set, m/s per craft per 600 s episode (docs/guide.md says why)."""
CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"
"""The Hydra configs, shipped inside the package."""


RETIRED = {
    ("inspector", "action_frame"): "viewpoint",
    ("inspector", "frame_viewpoint"): "best",
    ("inspector", "observation"): "relative",
    ("inspector", "distance_cap"): float("inf"),
    ("inspector", "routes"): True,
    ("inspector", "reward", "goal_delta_v"): 0.0,
    ("inspector", "reward", "action"): 0.0,
    ("inspector", "reward", "raw_action"): 0.0,
}
"""Keys the config no longer has, each with the one value whose behaviour remains: a record or checkpoint written
with one at that value still loads (it is dropped); at any other value it is refused, naming the key."""


def drop_retired(env: dict) -> dict:
    """``env`` (a config's ``env`` mapping) without the :data:`RETIRED` keys; a ValueError for one set otherwise."""
    env = copy.deepcopy(dict(env))
    for path, kept in RETIRED.items():
        parent = env
        for key in path[:-1]:
            parent = parent.get(key) if isinstance(parent, dict) else None
        if not isinstance(parent, dict) or path[-1] not in parent:
            continue
        value = parent.pop(path[-1])
        if value != kept:
            raise ValueError(
                f"env.{'.'.join(path)}={value!r}: this setting was removed; only its former default {kept!r} remains"
            )
    return env


@functools.cache
def task_defaults(task: str) -> dict:
    """The ``env`` block of ``configs/task/<task>.yaml``: the task's reward weights and parameters live there only."""
    with open(CONFIG_DIR / "task" / f"{task}.yaml") as fh:
        return yaml.safe_load(fh)["env"]


@dataclass(frozen=True)
class InspectorConfig:
    """The decision level of ``goal=learned`` (:mod:`avist_ma.envs.inspector`): every ``decision_seconds``
    each agent picks a bounded move and a pilot flies it."""

    decision_seconds: float = 1.0
    """Time between decisions, s (a whole number of control steps)."""
    max_move: float = 0.5
    """Largest goal move per decision, m (the goal ramps there at most ``max_move / decision_seconds`` m/s)."""
    action: str = "move"
    """What an action asks: ``move`` (the goal's next move, up to ``max_move``: its velocity over the decision)
    or ``velocity_change`` (a change of the goal's velocity, up to ``max_move / decision_seconds`` per decision,
    its speed at most ``max_move / decision_seconds``: the zero action coasts, and the delta-v an action costs
    grows with the action itself rather than with how it differs from the last one; the goal's velocity is
    then observed) or ``viewpoint`` (a whole route: the action scores the ``viewpoints`` candidate viewpoints the
    agent observes; where it has none to fly to (none yet, reached, or mostly seen, the greedy planner's rule) it
    takes the best-scored one no teammate holds, and its goal flies the route there the way the greedy planner
    flies its own choice (``greedy``'s ``cruise`` and ``pass_radius``, braking under ``max_accel``). The action
    counts only at those choices, which the observation flags) or ``look`` (a direction ``(u, v)`` in [-1, 1]
    across the camera's field of view, the image's left and top at -1, or around it with ``look_field``: the agent
    takes the candidate viewpoint that looks nearest where that ray meets the target, and its goal flies the route
    there as with ``viewpoint``; a camera inspector, ``map_features=false``, chooses where to look from its images
    this way)."""
    look_field: str = "view"
    """Where ``action=look`` may point: ``view`` (``(u, v)`` across the camera's field of view, what its images show)
    or ``sphere`` (any direction around the camera: azimuth ``u`` x 180 deg to the right of the boresight, elevation
    ``v`` x 90 deg below it, so it may ask to turn and look where its images do not reach; the ray is cast against
    the target's mesh, as the routes' flight graph is, never observed). ``(u, v)`` near zero means the same in both."""
    route_speeds: tuple[float, ...] = ()
    """With ``action=viewpoint``, the route speeds an agent chooses among, as shares of the top speed
    (``max_move / decision_seconds``): the action then ends with one score per speed, and the best-scored speed flies
    the route it chooses with it (held until it chooses again). Empty: every route at ``greedy.cruise``. The fuel a
    route costs follows its speed, and the budget left is observed, so the speed is the trade of fuel for time."""
    max_accel: float = float("inf")
    """Largest change of the goal's velocity per second, m/s^2: each decision's velocity moves from the last
    one toward the asked move by at most ``max_accel * decision_seconds``, so a team's delta-v is bounded
    by the time it flies (inf: the goal takes each move at once). With ``action=velocity_change`` a unit
    action is then that bound's whole change, where it is less than ``max_move / decision_seconds``."""
    max_lead: float = float("inf")
    """Largest distance a goal may lead its craft at a decision's end (where the craft would coast to), m: a
    craft held back (by the safety filter, or lagging its pilot) is not pulled on by a goal that runs on
    ahead (inf: no bound)."""
    max_range: float = 15.0
    """Goals stay within this distance of the target's bounding box, m (a keep-in zone beside the standoff's
    keep-out zone: a team that coasts away is stopped at its edge; inf: no bound)."""
    clearance: float = 1.0
    """Goals stay at least the target's standoff + this from its surface, m."""
    pilot: str = "controller"
    """Who flies the goals: ``controller`` (the classical one), ``default`` (the PPO pilot shipped in
    the package) or a PPO checkpoint path."""
    pilot_feedforward: bool = True
    """Whether the controller pilot feeds the goal's velocity and acceleration forward (its
    ``translation_feedforward``; on by default). False: it follows the goal's position with a lag (0.5 m at
    0.5 m/s) instead of chasing each decision's step of the goal's velocity, which spends less fuel
    (``experiment=inspector`` turns it off). The PPO pilots always observe the goal's velocity."""
    max_slew: float = float("inf")
    """Fastest turn of the goal's camera direction, deg/s: each decision it turns toward the nearest surface of the
    goal's end by at most this (inf: all the way, the camera snapping to the surface). A slower camera asks less
    torque of the thrusters, which spend fuel on it unless reaction wheels turn the craft (``env.world.wheels``)."""
    patches: int = 4
    """Nearest patches with unseen reachable area in each observation."""
    viewpoints: int = 4
    """Best candidate viewpoints (most unseen area per metre) in each observation."""
    candidate_viewpoints: int = 256
    """Candidate viewpoints, drawn area-weighted over the surface (seeded) and lifted off it."""
    viewpoint_lift: float = 2.0
    """How far the candidates lie beyond standoff + clearance along their face's normal, m."""
    teammate_range: float = 10.0
    """Teammates farther than this are seen at this distance (their direction kept), m: how far the team spreads
    depends on the target's size, and a policy should not read a larger target's spread as something it never
    saw."""
    residual: str = "none"
    """A classical inspector whose action the policy's is added to (residual learning): ``none`` (the policy's
    action is the whole action) or ``greedy`` (:class:`~avist_ma.coverage.greedy.GreedyPlanner`'s action +
    ``residual_scale`` x the policy's, clipped to [-1, 1]; the observation then ends with greedy's action, so a
    zero policy flies greedy). A learner then starts from greedy's coverage and learns what to change of it."""
    residual_scale: float = 0.25
    """With ``residual=greedy``, the policy's action is scaled by this before it is added to greedy's: the smaller
    it is, the closer a learner starts and stays to greedy's plan."""
    reward: dict[str, float] | None = None
    """Weights of the decision-level reward terms, merged onto ``configs/task/inspect.yaml``'s
    ``env.inspector.reward``."""
    greedy: GreedyConfig = field(default_factory=GreedyConfig)
    """How the greedy inspector plans (``policy=greedy``, ``residual=greedy``)."""
    map_features: bool = True
    """Whether the agents see the map: the unseen patches and the candidate viewpoints in the observation, and the
    action frame's x toward the best viewpoint. False (a camera inspector, ``env.images`` on): neither; the action
    frame's x is the camera's boresight (z near the surface normal) and the observation adds the camera's attitude
    in that frame (boresight and up). Needs ``action`` move or velocity_change and no residual."""
    critic_choice: bool = False
    """With ``action`` viewpoint or look: whether the centralized critic's ``state()`` adds each agent's held
    viewpoint as its route sees it (direction of the next waypoint, route length, unseen share of its view). The
    action counts only at a choice, and its worth shows over the route that follows: a critic that sees the choice
    values it the decision it is made, so the choice's advantage need not wait for the route's coverage. The actor
    never observes it."""
    critic_map: bool = False
    """With ``map_features`` false (a camera inspector): whether the centralized critic's ``state()`` adds the map
    the actor does not observe, each agent's nearest unseen patches and best candidate viewpoints in its action
    frame. The critic is not deployed, so it may read the map: a critic that knows where unseen surface is left
    can tell a choice that leaves the team a good next one from one that does not."""

    def __post_init__(self) -> None:
        for key in ("decision_seconds", "max_move"):
            value = getattr(self, key)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{key}={value!r} is invalid; expected a positive number")
        if self.action not in ("move", "velocity_change", "viewpoint", "look"):
            raise ValueError(f"action={self.action!r} is invalid; expected move, velocity_change, viewpoint or look")
        if not (self.max_accel > 0):  # inf allowed, NaN not
            raise ValueError(f"max_accel={self.max_accel!r} is invalid; expected a positive number (m/s^2) or inf")
        if not (self.max_lead > 0):
            raise ValueError(f"max_lead={self.max_lead!r} is invalid; expected a positive length (m) or inf")
        if not (self.max_slew > 0):
            raise ValueError(f"max_slew={self.max_slew!r} is invalid; expected a positive rate (deg/s) or inf")
        if not (self.max_range > 0):
            raise ValueError(f"max_range={self.max_range!r} is invalid; expected a positive length (m) or inf")
        if not (np.isfinite(self.clearance) and self.clearance >= 0):
            raise ValueError(f"clearance={self.clearance!r} is invalid; expected a number >= 0")
        for key in ("patches", "viewpoints", "candidate_viewpoints"):
            value = getattr(self, key)
            if int(value) != value or value < 1:
                raise ValueError(f"{key}={value!r} is invalid; expected an integer >= 1")
        if not (np.isfinite(self.teammate_range) and self.teammate_range > 0):
            raise ValueError(f"teammate_range={self.teammate_range!r} is invalid; expected a positive length (m)")
        if not (np.isfinite(self.viewpoint_lift) and self.viewpoint_lift >= 0):
            raise ValueError(f"viewpoint_lift={self.viewpoint_lift!r} is invalid; expected a number >= 0")
        if self.residual not in ("none", "greedy"):
            raise ValueError(f"residual={self.residual!r} is invalid; expected none or greedy")
        if not (np.isfinite(self.residual_scale) and self.residual_scale > 0):
            raise ValueError(f"residual_scale={self.residual_scale!r} is invalid; expected a positive number")
        if not isinstance(self.pilot_feedforward, bool):
            raise ValueError(f"pilot_feedforward={self.pilot_feedforward!r} is invalid; expected true or false")
        if not isinstance(self.map_features, bool):
            raise ValueError(f"map_features={self.map_features!r} is invalid; expected true or false")
        if not isinstance(self.critic_choice, bool):
            raise ValueError(f"critic_choice={self.critic_choice!r} is invalid; expected true or false")
        if self.critic_choice and self.action not in ("viewpoint", "look"):
            raise ValueError("critic_choice is for action=viewpoint or look: the critic sees the viewpoint chosen")
        if not isinstance(self.critic_map, bool):
            raise ValueError(f"critic_map={self.critic_map!r} is invalid; expected true or false")
        if self.critic_map and self.map_features:
            raise ValueError("critic_map is for map_features=false: with the map in the observation the critic has it")
        object.__setattr__(self, "route_speeds", tuple(float(v) for v in self.route_speeds))
        if any(not (np.isfinite(v) and 0 < v <= 1) for v in self.route_speeds):
            raise ValueError(
                f"route_speeds={list(self.route_speeds)!r} is invalid; expected shares of the top speed in (0, 1]"
            )
        if self.route_speeds and self.action != "viewpoint":
            raise ValueError("route_speeds is for action=viewpoint: the speed of the routes an agent chooses")
        if self.look_field not in ("view", "sphere"):
            raise ValueError(f"look_field={self.look_field!r} is invalid; expected view or sphere")
        if self.action == "look" and self.residual != "none":
            raise ValueError("residual=greedy is invalid with action=look: greedy's actions are goal moves")
        if not self.map_features and (self.action == "viewpoint" or self.residual != "none"):
            raise ValueError(
                "map_features=false is invalid with action=viewpoint or residual=greedy: both choose from the map"
            )
        if self.pilot not in ("controller", "default") and not str(self.pilot).endswith(".pt"):
            raise ValueError(f"pilot={self.pilot!r} is invalid; expected controller, default or a PPO checkpoint (.pt)")


@dataclass(frozen=True)
class EnvConfig:
    """One task env family; ``n_agents`` CubeSats per env."""

    task: str = "track"
    """``track``: follow goals; ``inspect``: tracking + safety + team coverage."""
    n_agents: int = 4
    morphologies: tuple[str | dict, ...] = ("1U", "3U", "6U", "12U")
    """Morphology set (names, or mappings of Morphology fields for custom craft): agent k gets entry k mod len
    (``morphology_draw="cycle"``) or a random entry per reset."""
    morphology_draw: str = "cycle"
    target: str | None = None
    """Built-in target name or mesh file; None: free space (track only). Inspect defaults to ``gateway``."""
    target_mix: tuple[str, ...] = ()
    """Targets the envs are split over, in equal shares (for training: one core per target, the same
    observation and action spaces); empty: every env flies ``target``."""
    episode_seconds: float | None = None
    """None: 60 s for track, 600 s for inspect."""
    goal: str | None = None
    """``random_walk``, ``orbit`` (inspect default), ``mixed`` (a random pattern per agent) or a pattern name."""
    goal_speed: float = 0.25
    """Speed along fixed trajectories and orbits, m/s."""
    walk_speed_spread: float = 0.0
    """Random-walk goals: each episode scales its env's step range by a factor drawn uniformly
    in [1 - spread, 1]. 0 is the reference walk, whose smoothed steps keep the goal near 0.55 m/s
    (+- about 0.09) all the time; 1 spreads episodes over 0 to that speed, so a learner also
    meets the slow goals of fixed trajectories (0.25 m/s by default)."""
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """World vector that fixes the goal attitude's roll (random-walk goals, look-at goals)."""
    pattern_up: str = "plane"
    """Roll on fixed trajectories: ``plane`` (body z along the pattern plane's normal, never
    degenerate since the heading lies in the plane) or ``world`` (``up``; the roll flips where
    the heading passes ``up``)."""
    look_at: str = "surface"
    """Inspect goal attitude: camera boresight toward the nearest ``surface`` point or the target ``centre``."""
    look_at_target: bool = False
    """``task=track`` around a target: goal attitudes point the camera at it as the inspect task's do
    (``look_at``) instead of along the path, so a tracking policy flown around a target inspects it
    (``benchmarks/paper.py f``). Needs a target and fixed-path goals (not random walks)."""
    spawn_offset: float = 0.2
    """Spawn within +- this of the goal's start per axis, m (the reference reset)."""
    spawn_speed: float = 0.2
    """Initial velocity components drawn in +- this, m/s."""
    spawn_spin_deg: float = 10.0
    """Initial angular velocity components drawn in +- this, deg/s."""
    curriculum_spawn_motion: bool = False
    """A training curriculum (``BatchedEnv.set_curriculum``) also scales the spawn speed and spin by
    its difficulty, so its easiest episodes start at rest. Off: they start as configured."""
    curriculum_spawn_attitude: bool = True
    """A training curriculum below difficulty 1 spawns each craft within difficulty x 180 deg of its
    goal's attitude. Off: spawn attitudes are uniformly random at every difficulty (only the goal
    speeds ramp), so a policy meets every starting attitude from its first episode."""
    spawn_box: float = 20.0
    """Free-space goals start inside +- this box, m."""
    min_separation: float = 2.0
    """Smallest distance between two agents' spawn points, m."""
    collision: str = "respawn"
    """What happens to an agent that collides: ``respawn`` near its goal, ``reset_env``, or ``freeze`` (masked)."""
    auto_reset: bool = True
    """Reset envs whose episode ended (the batched adapters); PettingZoo turns it off."""
    observe_goal_velocity: bool = False
    """Append the goal's velocity, body frame, to the observation (3 values after the paper's 23).
    A memoryless policy (PPO's MLP) cannot infer it from one frame; a recurrent one (DreamerV3) can."""
    neighbors: int = 3
    """Teammates in the inspect observation (nearest first, zero-padded with a mask)."""
    unseen_patches: int = 48
    """Clusters of target faces used to point each agent at unseen surface (inspect)."""
    safety_margin: float = 1.0
    """Clearance below which the proximity penalty acts and distances are exact (fcl), m."""
    action_clip: float = 10.0
    """Actions are clipped to +- this before anything reads them (costs, observation): a finite but
    huge action then cannot make a reward or observation overflow. Thrust uses [-1, 1] of it."""
    world: WorldConfig = field(default_factory=WorldConfig)
    reward: dict[str, float] | None = None
    """Weight of each reward term by name (``avist_ma/envs/rewards.py``), merged onto the task's
    weights in ``configs/task/<task>.yaml``; see :attr:`resolved_reward`."""
    reward_params: dict[str, float] | None = None
    """:class:`~avist_ma.envs.rewards.RewardParams` fields, merged onto the task's likewise."""
    coverage: CoverageConfig = field(default_factory=lambda: CoverageConfig(count_views=False))
    """The envs need only what is new (the reward); evaluation sets ``count_views`` for heatmaps."""
    safety: SafetyFilterConfig = field(default_factory=SafetyFilterConfig)
    sdf: SDFConfig = field(default_factory=SDFConfig)
    inspector: InspectorConfig = field(default_factory=InspectorConfig)
    """The decision level of ``goal=learned``."""
    fuel: FuelConfig = field(default_factory=FuelConfig)
    """Each craft's delta-v budget per episode (:mod:`avist_ma.sim.fuel`; unset: 10 m/s to inspect, unlimited to
    track)."""
    images: ImagesConfig = field(default_factory=ImagesConfig)
    """Camera images as observations (:mod:`avist_ma.coverage.images`; off by default, inspect only)."""
    threads: int = 0
    """Threads of the world's MuJoCo rollout (one env each at most) and of the coverage rays' largest batches (0:
    every core; ``world.n_threads``, where set, wins for the world). The distance queries are numba loops of
    microseconds per step and run on the calling thread."""

    def __post_init__(self) -> None:
        def bad(key, value, allowed):
            raise ValueError(f"{key}={value!r} is invalid; allowed: {allowed}")

        if self.safety.enabled is None:  # the filter's default: on at the decision level, where a pilot flies goals
            object.__setattr__(self, "safety", replace(self.safety, enabled=self.goal == "learned"))
        if self.fuel.budget is None:  # the budget's default: a CubeSat's to inspect, unlimited for the paper's tracking
            budget = DEFAULT_INSPECT_BUDGET if self.task == "inspect" else float("inf")
            object.__setattr__(self, "fuel", replace(self.fuel, budget=budget))

        if isinstance(self.threads, bool) or int(self.threads) != self.threads or self.threads < 0:
            raise ValueError(f"threads={self.threads!r} is invalid; expected an integer >= 0 (0: every core)")
        if self.task not in TASKS:
            bad("task", self.task, TASKS)
        from pathlib import Path

        from avist_ma.assets.targets import BUILTIN_TARGETS, MESH_SUFFIXES, is_builtin

        allowed = f"a built-in target {sorted(BUILTIN_TARGETS)}, station-<seed> or a mesh file {MESH_SUFFIXES}"
        specs = {"target": self.target} if self.target is not None else {}
        specs.update({f"target_mix[{i}]": spec for i, spec in enumerate(self.target_mix)})
        for key, spec in specs.items():
            if not is_builtin(spec) and Path(str(spec)).suffix.lower() not in MESH_SUFFIXES:
                bad(key, spec, allowed)
        if int(self.n_agents) != self.n_agents or self.n_agents < 1:
            bad("n_agents", self.n_agents, "an integer >= 1")
        if not self.morphologies:
            bad("morphologies", self.morphologies, "a non-empty list of morphology names or configs")
        for m in self.morphologies:
            get_morphology(m)
        if self.morphology_draw not in ("cycle", "random"):
            bad("morphology_draw", self.morphology_draw, ("cycle", "random"))
        if self.goal is not None and self.goal not in GOALS:
            bad("goal", self.goal, GOALS)
        if self.collision not in COLLISION_RULES:
            bad("collision", self.collision, COLLISION_RULES)
        if self.pattern_up not in ("plane", "world"):
            bad("pattern_up", self.pattern_up, ("plane", "world"))
        if self.look_at not in ("surface", "centre"):
            bad("look_at", self.look_at, ("surface", "centre"))
        if self.look_at_target and (self.resolved_target is None or self.resolved_goal in ("random_walk", "learned")):
            bad("look_at_target", True, f"true only with a target and a fixed-path goal (goal={self.resolved_goal!r}, "
                f"target={self.resolved_target!r})")  # fmt: skip
        if self.episode_seconds is not None and not (np.isfinite(self.episode_seconds) and self.episode_seconds > 0):
            bad("episode_seconds", self.episode_seconds, "a positive number of seconds")
        for key in ("goal_speed", "min_separation", "spawn_box"):
            value = getattr(self, key)
            if not (np.isfinite(value) and value > 0):
                bad(key, value, "a positive number")
        for key in ("spawn_offset", "spawn_speed", "spawn_spin_deg", "safety_margin"):
            value = getattr(self, key)
            if not (np.isfinite(value) and value >= 0):
                bad(key, value, "a number >= 0")
        for key in ("curriculum_spawn_motion", "curriculum_spawn_attitude"):
            if not isinstance(getattr(self, key), bool):
                bad(key, getattr(self, key), "true or false")
        if not (np.isfinite(self.walk_speed_spread) and 0.0 <= self.walk_speed_spread <= 1.0):
            bad("walk_speed_spread", self.walk_speed_spread, "a number in [0, 1]")
        if np.linalg.norm(self.up) < 1e-9:
            bad("up", self.up, "a nonzero vector")
        if int(self.neighbors) != self.neighbors or self.neighbors < 0:
            bad("neighbors", self.neighbors, "an integer >= 0")
        if int(self.unseen_patches) != self.unseen_patches or self.unseen_patches < 1:
            bad("unseen_patches", self.unseen_patches, "an integer >= 1")
        if self.goal == "orbit" and self.resolved_target is None:
            bad("goal", self.goal, "orbit needs a target")
        if self.images.enabled and self.task != "inspect":
            bad("images.channels", list(self.images.channels), "image channels need task=inspect")
        if self.goal == "learned" and self.task != "inspect":
            bad("goal", self.goal, "learned (the inspector's goals) needs task=inspect")
        if not (np.isfinite(self.action_clip) and self.action_clip >= 1.0):
            bad("action_clip", self.action_clip, "a number >= 1 (the thrust range)")
        check_weights(self.resolved_reward, has_coverage=self.task == "inspect", key="reward")
        check_weights(self.resolved_decision_reward, has_coverage=True, key="inspector.reward", level="decision")
        allowed = [f.name for f in fields(RewardParams)]
        unknown = sorted(set(self.reward_params or {}) - set(allowed))
        if unknown:
            bad("reward_params", self.reward_params, f"keys among {allowed} (unknown: {unknown})")
        try:
            self.resolved_reward_params  # noqa: B018 (validates the merged parameters)
        except ValueError as exc:
            raise ValueError(f"reward_params.{exc}") from None

    # resolved defaults ------------------------------------------------------
    @property
    def resolved_target(self) -> str | None:
        return self.target if self.target is not None or self.task == "track" else "gateway"

    @property
    def resolved_goal(self) -> str:
        if self.goal is not None:
            return self.goal
        return "orbit" if self.task == "inspect" else "random_walk"

    @property
    def resolved_episode_seconds(self) -> float:
        if self.episode_seconds is not None:
            return float(self.episode_seconds)
        return 600.0 if self.task == "inspect" else 60.0

    @property
    def resolved_reward(self) -> dict[str, float]:
        """Control-level term name -> weight: the task's defaults with ``reward`` merged on top."""
        return merged_weights(task_defaults(self.task).get("reward"), self.reward)

    @property
    def resolved_decision_reward(self) -> dict[str, float]:
        """Decision-level term name -> weight (``env.goal=learned``): ``configs/task/inspect.yaml``'s
        ``env.inspector.reward`` with ``inspector.reward`` merged on top."""
        return merged_weights(task_defaults("inspect").get("inspector", {}).get("reward"), self.inspector.reward)

    @property
    def resolved_reward_params(self) -> RewardParams:
        return RewardParams(**{**task_defaults(self.task).get("reward_params", {}), **(self.reward_params or {})})
