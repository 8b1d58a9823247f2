"""The package's shape: functions stay short, no module reaches into another's private names, no import circles."""

import ast
import importlib
import pkgutil
import sys
from pathlib import Path

import avist_ma

ROOT = Path(avist_ma.__file__).parent
MODULES = sorted(ROOT.rglob("*.py"))


MAX_FUNCTION_LINES = 60
"""Code lines (docstring, comments and blank lines left out) one function may hold."""
LONG_FUNCTIONS = {
    # name: why it reads better whole
    "agents/dreamer/config.py:__post_init__": "one check per field, in field order",
    "envs/config.py:__post_init__": "one check per field, in field order",
    "scenarios/spec.py:parse_scenario": "one check per scenario key, in file order",
    "cli.py:main": "the subcommands' argument tables",
}
"""Functions allowed past :data:`MAX_FUNCTION_LINES`, each with its reason."""


def code_lines(node: ast.FunctionDef, lines: list[str]) -> int:
    body = node.body
    has_doc = body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant)
    doc = set(range(body[0].lineno, body[0].end_lineno + 1)) if has_doc else set()
    return sum(
        1
        for i in range(node.lineno, node.end_lineno + 1)
        if i not in doc and (s := lines[i - 1].strip()) and not s.startswith("#")
    )


def test_no_function_is_over_about_60_lines():
    long = {}
    for path in MODULES:
        source = path.read_text()
        lines = source.splitlines()
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                key = f"{path.relative_to(ROOT)}:{node.name}"
                if (n := code_lines(node, lines)) > MAX_FUNCTION_LINES and key not in LONG_FUNCTIONS:
                    long[key] = n
    assert not long, long


def test_no_private_name_crosses_a_module():
    """``obj._name`` is allowed on ``self``/``cls`` only (and on modules' own numba kernels, which are called, not
    reached into)."""
    crossings = []
    for path in MODULES:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
                base = node.value
                if isinstance(base, ast.Name) and base.id in ("self", "cls"):
                    continue
                crossings.append(f"{path.relative_to(ROOT)}:{node.lineno} .{node.attr}")
    allowed = {".__dict__"}
    assert [c for c in crossings if not any(c.endswith(a) for a in allowed)] == []


def test_no_import_circles():
    """No module depends on itself through others, counting imports inside functions too; and every module imports."""
    graph: dict[str, set[str]] = {}
    for path in MODULES:
        name = "avist_ma." + ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("avist_ma"):
                deps.add(node.module)
            elif isinstance(node, ast.Import):
                deps |= {a.name for a in node.names if a.name.startswith("avist_ma")}
        graph[name] = deps

    def resolve(dep):  # ``from avist_ma.envs import observations`` depends on the module or the package
        return dep if dep in graph else None

    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(node, stack):
        state[node] = 1
        for dep in map(resolve, graph.get(node, ())):
            if dep is None or dep == node or node.startswith(dep + "."):  # a package's own __init__ re-exports
                continue
            if state.get(dep) == 1:
                cycle.extend(stack[stack.index(dep) :] + [dep])
                return
            if dep not in state:
                visit(dep, stack + [dep])
        state[node] = 2

    for name in graph:
        if name not in state and not cycle:
            visit(name, [name])
    assert not cycle, " -> ".join(cycle)
    for info in pkgutil.walk_packages(avist_ma.__path__, "avist_ma."):
        importlib.import_module(info.name)
    assert "avist_ma.envs.core" in sys.modules


LAYERS = {
    "cache": 0,
    "assets": 0,
    "sim": 1,
    "safety": 2,
    "coverage": 3,
    "pilots": 4,
    "envs": 5,
    "agents": 6,
    "eval": 7,
    "scenarios": 8,
    "ros": 8,
    "sweep": 8,
    "cli": 9,
    "__init__": 10,
}
"""Each package's layer (DESIGN.md): a package imports only from packages of lower layers, never upward and never in
a circle (``cache`` and ``assets`` are the ground; the top-level ``avist_ma`` module and the CLI are the top)."""


def package_of(path: Path) -> str:
    parts = path.relative_to(ROOT).parts
    return parts[0].removesuffix(".py")


def test_packages_import_only_from_lower_layers():
    """Imports inside functions count too: a lazy import still ties two packages together."""
    assert {package_of(p) for p in MODULES} <= set(LAYERS), "a new package needs its layer in LAYERS"
    upward = []
    for path in MODULES:
        own = package_of(path)
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("avist_ma."):
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names if a.name.startswith("avist_ma.")]
            for name in names:
                dep = name.split(".")[1]
                if dep != own and LAYERS[dep] >= LAYERS[own]:
                    upward.append(f"{path.relative_to(ROOT)}:{node.lineno} imports {name} ({own} -> {dep})")
    assert not upward, upward
