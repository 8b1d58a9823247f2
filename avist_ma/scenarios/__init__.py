"""Deterministic scenario tests: YAML situations, a runner, golden traces, a pytest plugin."""

from pathlib import Path

from avist_ma.scenarios.spec import Scenario, ScenarioError, load_scenario, parse_scenario

LIBRARY = Path(__file__).parent / "library"
"""The shipped scenarios (``scenario_*.yaml``)."""


def run_scenario(*args, **kwargs):
    from avist_ma.scenarios.runner import run_scenario as run

    return run(*args, **kwargs)


__all__ = ["LIBRARY", "Scenario", "ScenarioError", "load_scenario", "parse_scenario", "run_scenario"]
