"""The tree's own rules: layering without import circles, a light ``import netfeat``, short
modules and functions, no private name imported across files, and clean pyflakes / mypy runs
(skipped only where the tool is not installed)."""

from __future__ import annotations

import ast
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
TESTS = Path(__file__).resolve().parent
PACKAGE = SRC / "netfeat"

#: Functions longer than :data:`MAX_FUNCTION_LINES` that predate the rule, as ``module:qualified name``
#: with today's length.  The list only shrinks: split a function and remove its entry (the test fails
#: on an entry that is no longer long, so the list cannot go stale); the goal is an empty list.
LONG_FUNCTIONS: dict[str, int] = {
    "netfeat.bench.scaling:run_scaling": 100,
    "netfeat.experiments.report:_report": 100,
    "netfeat.models.vision:feature_information": 98,
    "netfeat.scenarios.random:random_scene": 94,
}
MAX_FUNCTION_LINES = 80

#: Private names (one leading underscore) imported from another file, as ``importer: module.name``,
#: that predate the rule.  Shrinking like :data:`LONG_FUNCTIONS`; the goal is an empty list.
PRIVATE_IMPORTS: frozenset[str] = frozenset({
    "netfeat.experiments.sweep_config: netfeat.experiments.config._typed",
    "netfeat.experiments.sweep_table: netfeat.experiments.sweep_config._DEFAULTS",
    "netfeat.experiments.sweep_table: netfeat.experiments.sweep_config._FIELDS",
    "netfeat.experiments.sweep_table: netfeat.experiments.sweep_config._canonical",
    "netfeat.selection.decentralized: netfeat.selection.base._Timer",
    "netfeat.selection.greedy: netfeat.selection.base._Timer",
    "netfeat.selection.sampling: netfeat.selection.base._Timer",
})

#: Source files whose mypy errors are tolerated for now (paths from the repository root, e.g.
#: ``"src/netfeat/io.py"``); an error anywhere else fails the test.  Empty: ``mypy src`` is clean.
MYPY_PENDING: tuple[str, ...] = ()


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """Every netfeat module that ``path`` imports, at module level or inside functions."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    modules = {_module_name(p) for p in PACKAGE.rglob("*.py")}
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            # ``from pkg import sub`` imports the submodule pkg.sub where there is one.
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod for a in node.names]
        else:
            continue
        out.update(t for t in targets if t in modules and t != name)
    return out


def _function_lengths(source: str, module: str) -> dict[str, int]:
    """``{"module:Class.method": lines}`` of every function in ``source``, nested ones included
    (a function's lines run from its ``def`` to its last line, docstring and comments included)."""
    out: dict[str, int] = {}

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                out[f"{module}:{prefix}{child.name}"] = (child.end_lineno or child.lineno) - child.lineno + 1
                walk(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                walk(child, f"{prefix}{child.name}.")
            else:
                walk(child, prefix)

    walk(ast.parse(source), "")
    return out


def _private_imports(path: Path, modules: set[str]) -> set[str]:
    """``importer: module.name`` for every private name that ``path`` imports from another module
    (``from .base import _Timer``); private *modules* (``from . import _team``) are package
    internals and allowed."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    return _private_imports_in(path.read_text(), name, package, modules)


def _private_imports_in(source: str, name: str, package: str, modules: set[str]) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.ImportFrom):
            continue
        if node.level:
            base = package.split(".")
            mod = ".".join(base[: len(base) - node.level + 1] + ([node.module] if node.module else []))
        else:
            mod = node.module or ""
        for alias in node.names:
            private = alias.name.startswith("_") and not alias.name.startswith("__")
            if private and f"{mod}.{alias.name}" not in modules:
                out.add(f"{name}: {mod}.{alias.name}")
    return out


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(u: str) -> list[str] | None:
        state[u] = 1
        stack.append(u)
        for v in sorted(graph.get(u, ())):
            if state.get(v) == 1:
                return stack[stack.index(v):] + [v]
            if v not in state and (found := visit(v)):
                return found
        stack.pop()
        state[u] = 2
        return None

    for u in sorted(graph):
        if u not in state and (found := visit(u)):
            return found
    return None


def test_no_import_circle_counting_function_level_imports():
    graph = {_module_name(p): _imports(p) for p in PACKAGE.rglob("*.py")}
    assert _cycle(graph) is None, " -> ".join(_cycle(graph) or [])
    # The detector itself can fail: a planted circle is found.
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_layers_import_only_downwards():
    """Numerics never import the experiments, plotting, the CLI or the benchmark."""
    upper = ("netfeat.experiments", "netfeat.plotting", "netfeat.cli", "netfeat.bench")
    for p in PACKAGE.rglob("*.py"):
        name = _module_name(p)
        if name == "netfeat" or name.startswith(upper) or name == "netfeat.__main__":
            continue
        bad = sorted(m for m in _imports(p) if m.startswith(upper))
        assert not bad, f"{name} imports {bad}"
    for p in (PACKAGE / "plotting").rglob("*.py"):
        bad = sorted(m for m in _imports(p) if m.startswith(upper[:1] + upper[2:]))
        assert not bad, f"{_module_name(p)} imports {bad}"


def test_import_netfeat_loads_the_core_only():
    code = ("import netfeat, sys; print([m for m in sys.modules "
            "if m.startswith(('netfeat.experiments', 'sqlite3', 'matplotlib'))])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_no_module_over_450_lines():
    long = {str(p.relative_to(SRC)): n for p in PACKAGE.rglob("*.py") if (n := len(p.read_text().splitlines())) > 450}
    assert not long, long


def test_no_function_over_80_lines():
    lengths: dict[str, int] = {}
    for p in PACKAGE.rglob("*.py"):
        lengths.update(_function_lengths(p.read_text(), _module_name(p)))
    long = {f: n for f, n in lengths.items() if n > MAX_FUNCTION_LINES}
    new = {f: n for f, n in long.items() if f not in LONG_FUNCTIONS}
    assert not new, f"functions over {MAX_FUNCTION_LINES} lines (split them): {new}"
    grown = {f: (LONG_FUNCTIONS[f], n) for f, n in long.items() if f in LONG_FUNCTIONS and n > LONG_FUNCTIONS[f]}
    assert not grown, f"allow-listed functions grew (allowed, now): {grown}"
    stale = sorted(set(LONG_FUNCTIONS) - set(long))
    assert not stale, f"no longer over {MAX_FUNCTION_LINES} lines (or gone): remove from LONG_FUNCTIONS: {stale}"
    # The measure itself can fail: a planted 81-line function is found, nested and in a class.
    body = "\n".join(["    x = 0"] * 79)
    planted = _function_lengths(f"class C:\n    def f(self):\n    {body.replace(chr(10), chr(10) + '    ')}\n"
                                f"        return x\n", "m")
    assert planted == {"m:C.f": 81}


def test_no_private_name_imported_across_files():
    modules = {_module_name(p) for p in PACKAGE.rglob("*.py")}
    found: set[str] = set()
    for p in PACKAGE.rglob("*.py"):
        found |= _private_imports(p, modules)
    new = sorted(found - PRIVATE_IMPORTS)
    assert not new, f"private names imported across files (make them public or move them): {new}"
    stale = sorted(PRIVATE_IMPORTS - found)
    assert not stale, f"no longer imported: remove from PRIVATE_IMPORTS: {stale}"
    # The detector itself can fail: a private name is found, a private module and a dunder are not.
    planted = "from .base import _Timer, Selection\nfrom .. import _linalg\nfrom ..x import __version__\n"
    assert _private_imports_in(planted, "netfeat.selection.greedy", "netfeat.selection", modules) == {
        "netfeat.selection.greedy: netfeat.selection.base._Timer"}


@pytest.mark.skipif(importlib.util.find_spec("pyflakes") is None, reason="pyflakes is not installed")
def test_pyflakes_clean():
    r = subprocess.run([sys.executable, "-m", "pyflakes", str(SRC), str(TESTS)], capture_output=True, text=True)
    assert r.returncode == 0 and not r.stdout.strip(), r.stdout + r.stderr


@pytest.mark.skipif(importlib.util.find_spec("mypy") is None, reason="mypy is not installed")
def test_mypy_clean():
    root = SRC.parent
    r = subprocess.run([sys.executable, "-m", "mypy", "src"], capture_output=True, text=True, cwd=root, timeout=400)
    errors = [line for line in r.stdout.splitlines() if ": error:" in line]
    unexpected = [e for e in errors if not e.startswith(MYPY_PENDING)]
    assert not unexpected, "\n".join(unexpected)
    assert "error" not in r.stderr.lower(), r.stderr
