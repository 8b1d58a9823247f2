"""pytest plugin: every ``scenario_*.yaml`` under the test paths is collected as one test.

Installed with avist_ma (entry point ``pytest11``), so a user's CI checks a policy with no
Python written: put scenario files in the test folder and run ``pytest``. A recorded golden
trace beside a file (``scenario_x.trace.npz``, written by ``avist-ma scenario run FILE
--record``) is compared too. ``--scenario-report DIR`` writes each scenario's report folder.
"""

from __future__ import annotations

from pathlib import Path

import pytest


def pytest_addoption(parser):
    group = parser.getgroup("avist_ma")
    group.addoption("--scenario-report", default=None, help="write each scenario's report folder under this directory")


def pytest_collect_file(parent, file_path: Path):
    if file_path.suffix in (".yaml", ".yml") and file_path.name.startswith("scenario_"):
        return ScenarioFile.from_parent(parent, path=file_path)
    return None


def golden_path(path: Path) -> Path:
    return path.with_name(path.name.rsplit(".", 1)[0] + ".trace.npz")


class ScenarioFile(pytest.File):
    def collect(self):
        yield ScenarioItem.from_parent(self, name=self.path.stem)


class ScenarioFailed(Exception):
    pass


class ScenarioItem(pytest.Item):
    def runtest(self):
        from avist_ma.scenarios.runner import run_scenario

        report = self.config.getoption("--scenario-report")
        golden = golden_path(self.path)
        result = run_scenario(
            self.path,
            golden=golden if golden.is_file() else None,
            out_dir=Path(report) / self.path.stem if report else None,
        )
        if not result.passed:
            raise ScenarioFailed(result.summary())

    def repr_failure(self, excinfo):
        if isinstance(excinfo.value, ScenarioFailed):
            return str(excinfo.value)
        return super().repr_failure(excinfo)

    def reportinfo(self):
        return self.path, 0, f"scenario: {self.name}"
