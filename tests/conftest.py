import dataclasses
import importlib.util
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

# One cache of distance fields and reachable masks for the whole pytest run, never the
# user's: the Gateway's field is built once (~15 s) and shared by every test that needs it.
os.environ["AVIST_MA_CACHE"] = tempfile.mkdtemp(prefix="avist_ma_test_cache_")

from avist_ma.assets.spacecraft import MORPHOLOGIES
from avist_ma.sim.world import World, WorldConfig


@pytest.fixture
def load_benchmark(monkeypatch):
    """``load_benchmark("learn_compare")``: benchmarks/learn_compare.py as a fresh module under test (benchmarks/ on
    the path for its ``common`` import), dropped again after the test."""
    benchmarks = Path(__file__).resolve().parents[1] / "benchmarks"
    monkeypatch.syspath_prepend(str(benchmarks))
    loaded = []

    def load(name: str):
        spec = importlib.util.spec_from_file_location(f"{name}_under_test", benchmarks / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        loaded.append(spec.name)
        return module

    yield load
    for name in loaded:
        sys.modules.pop(name, None)


@pytest.fixture
def one_torch_thread():
    """Tiny models run fastest on one thread (and a parallel job does not thrash them)."""
    from avist_ma.agents.training import one_torch_thread

    with one_torch_thread():
        yield


@pytest.fixture
def make_world():
    """Build worlds and close their thread pools after the test."""
    worlds = []

    def make(n_envs=1, team=("3U",), seed=0, **cfg):
        w = World(n_envs, list(team), WorldConfig(**cfg), seed=seed)
        worlds.append(w)
        return w

    yield make
    for w in worlds:
        w.close()


def pure_wrench_command(m, wrench):
    """Thrust fractions in [0, 1] producing exactly ``wrench`` (N, N m) on morphology ``m``."""
    from scipy.optimize import nnls

    thrusts, residual = nnls(m.wrench_matrix, np.asarray(wrench, dtype=float))
    assert residual < 1e-12 and thrusts.max() <= m.max_thrust
    return thrusts / m.max_thrust


MORPHS = list(MORPHOLOGIES.values())


def render_or_skip(render):
    """Call ``render()``; skip the test when no OpenGL backend exists here, unless CI requires one."""
    try:
        return render()
    except Exception as exc:
        if os.environ.get("AVIST_MA_REQUIRE_RENDER"):
            raise
        pytest.skip(f"offscreen rendering unavailable: {exc}")


@dataclasses.dataclass
class CliResult:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def cli(capsys):
    """``avist-ma ARGS`` in this process (``avist_ma.cli.main``): exit code and what it printed. One subprocess test
    (``test_training.py``) checks the console script itself; the rest need not pay its imports each time."""
    from avist_ma import cli as cli_module

    def run(*args) -> CliResult:
        capsys.readouterr()
        try:
            code = cli_module.main([str(a) for a in args])
        except SystemExit as exc:  # argparse's --help and usage errors
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        out = capsys.readouterr()
        return CliResult(code, out.out, out.err)

    return run
