"""Scenario files: a situation written down in YAML, validated with messages naming the key.

```yaml
name: thruster_stuck_off                # default: the file name
description: a 6U flies a circle; thruster 2 sticks off at 20 s
env: {task: track, goal: circle, n_agents: 1, morphologies: [6U]}   # any EnvConfig field
seed: 0
duration: 90                            # s
policy: controller                      # controller | random | zero | CHECKPOINT.pt | module:function
controller: {position_bandwidth: 2.0}   # optional ControllerConfig fields
initial:                                # optional explicit states (else seeded spawns)
  - {agent: 0, position: [0, 0, 0], quaternion: [1, 0, 0, 0], velocity: [0, 0, 0], angular_velocity: [0, 0, 0]}
goals:                                  # optional fixed goal poses (held until the end)
  - {agent: 0, position: [0, 0, 0], look_at: [5, 0, 0]}   # or rotation: 3x3; default: camera to the nearest surface
events:                                 # timed, in s
  - {time: 10, type: push, agent: 0, force: [1.5, 0, 0], torque: [0, 0, 0], duration: 0.1}
  - {time: 20, type: thruster_fault, agent: 0, thruster: 2, efficiency: 0.0}
  - {time: 30, type: camera_off, agent: 0}         # and camera_on
checks:
  - {type: no_collision}
  - {type: min_target_distance, at_least: 1.0}
  - {type: min_agent_distance, at_least: 0.5}
  - {type: coverage, at_least: 0.3, by: 600, area: reachable}     # area: reachable | total
  - {type: position_error, at_most: 0.3, after: 40, agent: 0}     # max error from `after` on
  - {type: recovers_after_push, at_most: 0.1, within: 5.0}        # every push, explicit or random
  - {type: delta_v, at_most: 5.0}                                  # m/s per agent
```

Checks and events name agents by index; ``agent`` omitted in a check means every agent.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

EVENT_KEYS = {
    "push": {"time", "type", "agent", "force", "torque", "duration"},
    "thruster_fault": {"time", "type", "agent", "thruster", "efficiency"},
    "camera_off": {"time", "type", "agent"},
    "camera_on": {"time", "type", "agent"},
}
CHECK_KEYS = {
    "no_collision": set(),
    "min_target_distance": {"at_least"},
    "min_agent_distance": {"at_least"},
    "coverage": {"at_least", "by", "area"},
    "position_error": {"at_most", "after", "agent"},
    "recovers_after_push": {"at_most", "within", "agent"},
    "delta_v": {"at_most", "agent"},
}
TOP_KEYS = {
    "name",
    "description",
    "env",
    "seed",
    "duration",
    "policy",
    "controller",
    "initial",
    "goals",
    "events",
    "checks",
}


class ScenarioError(ValueError):
    """An invalid scenario file; the message names the file and the key."""


@dataclass
class Scenario:
    name: str
    env: dict
    duration: float
    checks: list[dict]
    description: str = ""
    seed: int = 0
    policy: str = "controller"
    controller: dict = field(default_factory=dict)
    initial: list[dict] = field(default_factory=list)
    goals: list[dict] = field(default_factory=list)
    events: list[dict] = field(default_factory=list)
    path: Path | None = None

    @property
    def env_config(self):
        """The validated EnvConfig (auto-reset off; pushes switched on, never random, when only explicit pushes are
        wanted)."""
        from avist_ma.envs.config_io import env_config_from_dict

        data = {**self.env, "auto_reset": False}
        if "episode_seconds" not in data:
            data["episode_seconds"] = self.duration
        if any(e["type"] == "push" for e in self.events):
            world = dict(data.get("world") or {})
            pushes = dict(world.get("pushes") or {})
            if not pushes.get("enabled", False):
                pushes.update(enabled=True, interval=[1e9, 1e9])
            world["pushes"] = pushes
            data["world"] = world
        try:
            return env_config_from_dict(data)
        except ValueError as exc:
            raise ScenarioError(f"{self._where()}: {exc}") from None

    def _where(self) -> str:
        return str(self.path) if self.path is not None else self.name


def _fail(where: str, key: str, message: str):
    raise ScenarioError(f"{where}: {key}: {message}")


def _number(where, key, value, lo=None, integer=False):
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)
    if ok and integer:
        ok = float(value).is_integer()
    if not ok:
        _fail(where, key, f"expected {'an integer' if integer else 'a number'}, got {value!r}")
    if lo is not None and value < lo:
        _fail(where, key, f"must be >= {lo}, got {value!r}")
    return int(value) if integer else float(value)


def _vector(where, key, value, n=3):
    if not isinstance(value, (list, tuple)) or len(value) != n:
        _fail(where, key, f"expected a list of {n} numbers, got {value!r}")
    return [_number(where, f"{key}[{i}]", v) for i, v in enumerate(value)]


def _mapping_list(where, key, value):
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        _fail(where, key, f"expected a list of mappings, got {value!r}")
    return value


def _agent(where, key, value, n_agents):
    a = _number(where, key, value, lo=0, integer=True)
    if a >= n_agents:
        _fail(where, key, f"agent {a} does not exist (the team has {n_agents})")
    return a


def parse_scenario(data: Any, where: str = "scenario", path: Path | None = None) -> Scenario:
    if not isinstance(data, dict):
        _fail(where, "(top level)", f"expected a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        _fail(where, unknown[0], f"unknown key; allowed: {sorted(TOP_KEYS)}")
    for key in ("env", "duration", "checks"):
        if key not in data:
            _fail(where, key, "missing (required)")
    if not isinstance(data["env"], dict):
        _fail(where, "env", f"expected a mapping of EnvConfig fields, got {data['env']!r}")
    scenario = Scenario(
        name=str(data.get("name") or (path.stem if path else "scenario")),
        env=dict(data["env"]),
        duration=_number(where, "duration", data["duration"], lo=0.1),
        checks=[],
        description=str(data.get("description", "")),
        seed=_number(where, "seed", data.get("seed", 0), lo=0, integer=True),
        policy=str(data.get("policy", "controller")),
        controller=dict(data.get("controller") or {}),
        path=path,
    )
    cfg = scenario.env_config  # validates env.* (names the key)
    k = cfg.n_agents
    for i, s in enumerate(_mapping_list(where, "initial", data.get("initial"))):
        w = f"initial[{i}]"
        bad = sorted(set(s) - {"agent", "position", "quaternion", "velocity", "angular_velocity"})
        if bad:
            _fail(where, f"{w}.{bad[0]}", "unknown key")
        if "position" not in s:
            _fail(where, f"{w}.position", "missing (required)")
        scenario.initial.append(
            {
                "agent": _agent(where, f"{w}.agent", s.get("agent", i), k),
                "position": _vector(where, f"{w}.position", s["position"]),
                "quaternion": _vector(where, f"{w}.quaternion", s.get("quaternion", [1, 0, 0, 0]), 4),
                "velocity": _vector(where, f"{w}.velocity", s.get("velocity", [0, 0, 0])),
                "angular_velocity": _vector(where, f"{w}.angular_velocity", s.get("angular_velocity", [0, 0, 0])),
            }
        )
        if np.linalg.norm(scenario.initial[-1]["quaternion"]) < 1e-9:
            _fail(where, f"{w}.quaternion", "must be nonzero")
    for i, g in enumerate(_mapping_list(where, "goals", data.get("goals"))):
        w = f"goals[{i}]"
        bad = sorted(set(g) - {"agent", "position", "look_at", "rotation"})
        if bad:
            _fail(where, f"{w}.{bad[0]}", "unknown key")
        if "position" not in g:
            _fail(where, f"{w}.position", "missing (required)")
        goal = {
            "agent": _agent(where, f"{w}.agent", g.get("agent", i), k),
            "position": _vector(where, f"{w}.position", g["position"]),
        }
        if "look_at" in g:
            goal["look_at"] = _vector(where, f"{w}.look_at", g["look_at"])
        if "rotation" in g:
            rows = g["rotation"]
            if not isinstance(rows, list) or len(rows) != 3:
                _fail(where, f"{w}.rotation", "expected a 3 x 3 list")
            goal["rotation"] = [_vector(where, f"{w}.rotation[{r}]", row) for r, row in enumerate(rows)]
        scenario.goals.append(goal)
    for i, e in enumerate(_mapping_list(where, "events", data.get("events"))):
        w = f"events[{i}]"
        kind = e.get("type")
        if kind not in EVENT_KEYS:
            _fail(where, f"{w}.type", f"expected one of {sorted(EVENT_KEYS)}, got {kind!r}")
        bad = sorted(set(e) - EVENT_KEYS[kind])
        if bad:
            _fail(where, f"{w}.{bad[0]}", f"unknown key for a {kind} event; allowed: {sorted(EVENT_KEYS[kind])}")
        ev = {
            "type": kind,
            "time": _number(where, f"{w}.time", e.get("time"), lo=0.0),
            "agent": _agent(where, f"{w}.agent", e.get("agent", 0), k),
        }
        if ev["time"] >= scenario.duration:
            _fail(where, f"{w}.time", f"{ev['time']} s is not before the end ({scenario.duration} s)")
        if kind == "push":
            ev["force"] = _vector(where, f"{w}.force", e.get("force", [0, 0, 0]))
            ev["torque"] = _vector(where, f"{w}.torque", e.get("torque", [0, 0, 0]))
            ev["duration"] = _number(where, f"{w}.duration", e.get("duration", 0.1), lo=0.0)
        if kind == "thruster_fault":
            ev["thruster"] = _number(where, f"{w}.thruster", e.get("thruster"), lo=0, integer=True)
            if ev["thruster"] > 7:
                _fail(where, f"{w}.thruster", f"thrusters are 0..7, got {ev['thruster']}")
            ev["efficiency"] = _number(where, f"{w}.efficiency", e.get("efficiency", 0.0), lo=0.0)
            if ev["efficiency"] > 1:
                _fail(where, f"{w}.efficiency", f"must lie in [0, 1], got {ev['efficiency']}")
        scenario.events.append(ev)
    checks = _mapping_list(where, "checks", data["checks"])
    if not checks:
        _fail(where, "checks", "at least one check is needed")
    for i, c in enumerate(checks):
        w = f"checks[{i}]"
        kind = c.get("type")
        if kind not in CHECK_KEYS:
            _fail(where, f"{w}.type", f"expected one of {sorted(CHECK_KEYS)}, got {kind!r}")
        bad = sorted(set(c) - CHECK_KEYS[kind] - {"type"})
        if bad:
            _fail(where, f"{w}.{bad[0]}", f"unknown key for a {kind} check; allowed: {sorted(CHECK_KEYS[kind])}")
        check = {"type": kind}
        for key in ("at_least", "at_most"):
            if key in CHECK_KEYS[kind]:
                if key not in c:
                    _fail(where, f"{w}.{key}", "missing (required)")
                check[key] = _number(where, f"{w}.{key}", c[key])
        for key, default in (("after", 0.0), ("within", 5.0), ("by", scenario.duration)):
            if key in CHECK_KEYS[kind]:
                check[key] = _number(where, f"{w}.{key}", c.get(key, default), lo=0.0)
        if "by" in check and check["by"] > scenario.duration:
            _fail(where, f"{w}.by", f"{check['by']} s is after the end ({scenario.duration} s)")
        if "area" in CHECK_KEYS[kind]:
            check["area"] = c.get("area", "reachable")
            if check["area"] not in ("reachable", "total"):
                _fail(where, f"{w}.area", f"expected reachable or total, got {check['area']!r}")
        if kind == "coverage" and cfg.task != "inspect":
            _fail(where, f"{w}.type", "a coverage check needs env.task: inspect")
        if "agent" in c:
            check["agent"] = _agent(where, f"{w}.agent", c["agent"], k)
        scenario.checks.append(check)
    return scenario


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate one scenario file."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such scenario file")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{path}: not valid YAML: {exc}") from None
    return parse_scenario(data, where=str(path), path=path)
