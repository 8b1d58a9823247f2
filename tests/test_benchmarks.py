"""Every benchmark script runs: ``--help`` imports all it uses and builds its arguments, so a broken import or a
renamed function fails here instead of at the next measurement."""

import runpy
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
SCRIPTS = sorted(p for p in BENCHMARKS.glob("*.py") if p.name != "common.py")


def test_every_benchmark_is_listed():
    assert len(SCRIPTS) >= 10 and (BENCHMARKS / "common.py").is_file()


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_benchmark_help_runs(script, monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", [str(script), "--help"])
    monkeypatch.setattr(sys, "path", [str(BENCHMARKS), *sys.path])
    before = set(sys.modules)
    try:
        with pytest.raises(SystemExit) as exit_:
            runpy.run_path(str(script), run_name="__main__")
    finally:  # the scripts' own modules (common, learn_compare, ...) are not left for other tests
        for name in set(sys.modules) - before:
            if str(getattr(sys.modules[name], "__file__", "") or "").startswith(str(BENCHMARKS)):
                del sys.modules[name]
    assert exit_.value.code in (0, None)
    out = capsys.readouterr().out
    assert "usage:" in out and script.name in out
