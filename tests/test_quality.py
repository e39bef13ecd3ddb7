"""The tree's own rules: layering without import circles, a light ``import netfeat``, short
modules and functions, no private name imported across files, no re-export from a plain module, and
clean pyflakes / ruff / mypy runs
(skipped only where the tool is not installed)."""

from __future__ import annotations

import ast
import importlib.util
import shutil
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
TESTS = Path(__file__).resolve().parent
PACKAGE = SRC / "netfeat"

#: Functions longer than :data:`MAX_FUNCTION_LINES` that predate the rule, as ``module:qualified name``
#: with today's length.  The list only shrinks: split a function and remove its entry (the test fails
#: on an entry that is no longer long, so the list cannot go stale); the goal is an empty list.
LONG_FUNCTIONS: dict[str, int] = {}
MAX_FUNCTION_LINES = 80

#: Private names (one leading underscore) imported from another file, as ``importer: module.name``,
#: that predate the rule.  Shrinking like :data:`LONG_FUNCTIONS`; empty now, and to stay so.
PRIVATE_IMPORTS: frozenset[str] = frozenset()

#: Names that a plain module (not a package's ``__init__``) re-exports: lists in ``__all__`` without
#: defining them, or imports without using them, as ``module: name``.  Shrinking like
#: :data:`LONG_FUNCTIONS`: import a name from the module that defines it.  Empty now, and to stay so.
REEXPORTS: frozenset[str] = frozenset()

#: Source files whose mypy errors are tolerated for now (paths from the repository root, e.g.
#: ``"src/netfeat/io.py"``); an error anywhere else fails the test.  Empty: ``mypy src`` is clean.
MYPY_PENDING: tuple[str, ...] = ()


@lru_cache(maxsize=None)
def _parse(source: str, mode: str = "exec") -> ast.AST:
    """``ast.parse(source)``, once per source text: every rule below walks the same files (the trees are only read)."""
    return ast.parse(source, mode=mode)


@lru_cache(maxsize=None)
def _package_modules() -> frozenset[str]:
    """The module names of every file under src/netfeat."""
    return frozenset(_module_name(p) for p in PACKAGE.rglob("*.py"))


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@lru_cache(maxsize=None)
def _imports(path: Path) -> frozenset[str]:
    """Every netfeat module that ``path`` imports, at module level or inside functions."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    modules = _package_modules()
    out = set()
    for node in ast.walk(_parse(path.read_text())):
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
    return frozenset(out)


def _docstring_lines(tree: ast.AST) -> set[int]:
    """Line numbers of every docstring in ``tree`` (module, classes, functions): documentation,
    which the numpydoc rule asks for, is not counted against a module's or a function's length."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                    and isinstance(first.value.value, str)):
                out.update(range(first.lineno, (first.end_lineno or first.lineno) + 1))
    return out


def _code_lines(source: str) -> int:
    """Lines of ``source`` that are not docstrings (comments and blank lines count)."""
    return len(source.splitlines()) - len(_docstring_lines(_parse(source)))


def _function_lengths(source: str, module: str) -> dict[str, int]:
    """``{"module:Class.method": lines}`` of every function in ``source``, nested ones included
    (a function's lines run from its ``def`` to its last line, comments included, its docstrings not)."""
    out: dict[str, int] = {}
    tree = _parse(source)
    docs = _docstring_lines(tree)

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                span = range(child.lineno, (child.end_lineno or child.lineno) + 1)
                out[f"{module}:{prefix}{child.name}"] = len(span) - len(docs.intersection(span))
                walk(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                walk(child, f"{prefix}{child.name}.")
            else:
                walk(child, prefix)

    walk(tree, "")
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
    for node in ast.walk(_parse(source)):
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


def _module_statements(tree: ast.Module) -> list[ast.stmt]:
    """The statements that run at module level, those inside ``if``, ``try`` and ``with`` blocks included."""
    out: list[ast.stmt] = []
    todo: list[ast.stmt] = list(tree.body)
    while todo:
        node = todo.pop(0)
        out.append(node)
        if isinstance(node, (ast.If, ast.Try, ast.With)):
            for block in ("body", "orelse", "finalbody"):
                todo.extend(getattr(node, block, []))
            for handler in getattr(node, "handlers", []):
                todo.extend(handler.body)
    return out


def _reexports_in(source: str, module: str) -> set[str]:
    """``module: name`` for every name that ``source`` (a plain module) re-exports: a name in its
    ``__all__`` that it binds only by an import, or a name it imports at module level (``from x
    import name``) and never uses, in code or in a string annotation."""
    tree = _parse(source)
    imported: dict[str, ast.stmt] = {}
    defined: set[str] = set()
    listed: list[str] = []
    for node in _module_statements(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            imported.update({a.asname or a.name.split(".")[0]: node for a in node.names})
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            defined.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                names = {n.id for n in ast.walk(target) if isinstance(n, ast.Name)}
                defined |= names
                if "__all__" in names and node.value is not None:
                    listed += [c.value for c in ast.walk(node.value) if isinstance(c, ast.Constant)
                               and isinstance(c.value, str)]
    used = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and not isinstance(n.ctx, ast.Store)}
    for const in ast.walk(tree):  # "Problem" in a string annotation is a use
        if isinstance(const, ast.Constant) and isinstance(const.value, str):
            try:
                used |= {n.id for n in ast.walk(_parse(const.value, "eval")) if isinstance(n, ast.Name)}
            except SyntaxError:
                pass
    out = {f"{module}: {name}" for name in listed if name in imported and name not in defined}
    out |= {f"{module}: {name}" for name, node in imported.items()
            if isinstance(node, ast.ImportFrom) and node.module != "__future__" and name not in used | defined}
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
    """Numerics (the simulation included) never import the experiments, plotting, the CLI or the
    benchmark; the benchmark never imports the experiments."""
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
    # The benchmarks time the loop through netfeat.simulation, never through the experiments layer.
    for p in (PACKAGE / "bench").rglob("*.py"):
        bad = sorted(m for m in _imports(p) if m.startswith("netfeat.experiments"))
        assert not bad, f"{_module_name(p)} imports {bad}"


#: The studies of ``netfeat.experiments``: each is a sub-package, never a family of prefixed modules.
STUDIES = ("casestudy", "sweep", "stereo", "vio")


def _study_prefixed(names: list[str], studies: tuple[str, ...] = STUDIES) -> list[str]:
    """The module names among ``names`` spelled with a study's prefix (``sweep_table``, ``stereo_metrics``)."""
    return sorted(n for n in names if any(n.startswith(f"{s}_") for s in studies))


def test_experiments_holds_studies_as_subpackages():
    """experiments/ holds one sub-package per study (compute, summary, writer, markdown); no ``sweep_*`` or
    ``stereo_*`` module at its top, and no study's markdown computed by another study's compute module."""
    top = PACKAGE / "experiments"
    modules = [p.stem for p in top.glob("*.py")]
    assert not _study_prefixed(modules), f"study modules at experiments/'s top (move them into the study's package): {_study_prefixed(modules)}"
    assert all((top / s / "__init__.py").is_file() for s in STUDIES)
    # The run report renders from the case study's markdown module, never from compute modules.
    compute = {f"netfeat.experiments.casestudy.{m}" for m in ("nonlinear", "decentralized", "claims", "run")}
    assert not _imports(top / "casestudy" / "report.py") & compute
    # The detector itself can fail: planted prefixed names are found, a shared module is not.
    assert _study_prefixed(["sweep_table", "stereo_metrics", "executor", "vio_study"]) == [
        "stereo_metrics", "sweep_table", "vio_study"]


def test_import_netfeat_loads_the_core_only():
    code = ("import netfeat, sys; print([m for m in sys.modules "
            "if m.startswith(('netfeat.experiments', 'sqlite3', 'matplotlib'))])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_no_module_over_450_lines():
    # Code lines: docstrings are documentation (numpydoc sections on every public name), not size.
    long = {str(p.relative_to(SRC)): n for p in PACKAGE.rglob("*.py") if (n := _code_lines(p.read_text())) > 450}
    assert not long, long
    # The measure can fail: 451 code lines are long whatever their docstring, 10 code lines are not.
    assert _code_lines('"""Doc.\n\nMore."""\n' + "x = 1\n" * 451) == 451
    assert _code_lines('"""Doc."""\n' + "def f():\n    \"\"\"A\n    b.\n    \"\"\"\n    return 1\n" * 2) == 4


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
    # A docstring is not counted: a def and a return under a 90-line docstring are 2 lines.
    doc = "\n".join(["    text"] * 88)
    assert _function_lengths(f'def g():\n    """Summary.\n{doc}\n    """\n    return 1\n', "m") == {"m:g": 2}


def test_no_private_name_imported_across_files():
    modules = set(_package_modules())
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


def test_no_reexport_from_a_plain_module():
    """Only a package's ``__init__`` gathers names from other modules; a plain module exports what it defines."""
    found: set[str] = set()
    for p in PACKAGE.rglob("*.py"):
        if p.name != "__init__.py":
            found |= _reexports_in(p.read_text(), _module_name(p))
    new = sorted(found - REEXPORTS)
    assert not new, f"names re-exported from plain modules (import them from where they are defined): {new}"
    stale = sorted(REEXPORTS - found)
    assert not stale, f"no longer re-exported: remove from REEXPORTS: {stale}"
    # The detector itself can fail: a listed import and an unused one are found; a name defined here, a
    # used import, one used in a string annotation and ``from __future__`` are not.
    planted = ("from __future__ import annotations\nfrom .bins import HIST_BINS, pi_histogram\n"
               "from .base import Selection\nfrom .problem import Problem\nfrom .x import spare  # noqa: F401\n"
               "__all__ = ['HIST_BINS', 'plot']\n\ndef plot(p: 'Problem'):\n    return pi_histogram(p), Selection\n")
    assert _reexports_in(planted, "netfeat.plotting.m") == {"netfeat.plotting.m: HIST_BINS", "netfeat.plotting.m: spare"}


@pytest.mark.slow  # ruff's F rules (test_ruff_clean, fast tier) are pyflakes' checks; this runs pyflakes itself
@pytest.mark.skipif(importlib.util.find_spec("pyflakes") is None, reason="pyflakes is not installed")
def test_pyflakes_clean():
    r = subprocess.run([sys.executable, "-m", "pyflakes", str(SRC), str(TESTS)], capture_output=True, text=True)
    assert r.returncode == 0 and not r.stdout.strip(), r.stdout + r.stderr


def _ruff() -> list[str] | None:
    """How to run ruff here: the module, else the executable beside this Python (or on the PATH); None without one."""
    if importlib.util.find_spec("ruff") is not None:
        return [sys.executable, "-m", "ruff"]
    exe = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")
    return [exe] if exe else None


@pytest.mark.skipif(_ruff() is None, reason="ruff is not installed")
def test_ruff_clean():
    """``ruff check`` with the pyflakes (F) and isort (I) rules of pyproject.toml's [tool.ruff] on src and tests
    (fix with ``ruff check --fix src tests``)."""
    cmd = _ruff()
    assert cmd is not None
    root = SRC.parent
    r = subprocess.run([*cmd, "check", "--no-cache", "--output-format", "concise", "src", "tests"], capture_output=True,
                       text=True, cwd=root, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    # The check itself can fail: an unsorted import block and an unused import are found, with the same settings.
    planted = "import sys\nimport os\n\nfrom netfeat import errors\n\nprint(sys)\n"
    r = subprocess.run([*cmd, "check", "--no-cache", "--output-format", "concise", "--stdin-filename",
                        "src/netfeat/planted.py", "-"], input=planted, capture_output=True, text=True, cwd=root,
                       timeout=120)
    assert r.returncode == 1 and "I001" in r.stdout and "F401" in r.stdout, r.stdout + r.stderr


@pytest.mark.slow
@pytest.mark.typecheck
@pytest.mark.skipif(importlib.util.find_spec("mypy") is None, reason="mypy is not installed")
def test_mypy_clean():
    root = SRC.parent
    r = subprocess.run([sys.executable, "-m", "mypy", "src"], capture_output=True, text=True, cwd=root, timeout=400)
    errors = [line for line in r.stdout.splitlines() if ": error:" in line]
    unexpected = [e for e in errors if not e.startswith(MYPY_PENDING)]
    assert not unexpected, "\n".join(unexpected)
    assert "error" not in r.stderr.lower(), r.stderr
