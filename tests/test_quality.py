"""The tree's own rules: layering without import circles, a light ``import netfeat``, short
modules, and clean pyflakes / mypy runs (skipped only where the tool is not installed)."""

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
