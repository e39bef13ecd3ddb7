"""Resolve a Python cross-reference to a re-exported name at the module that defines it.

netfeat documents every object once, in the module that defines it (``netfeat.problem.Problem``),
while docstrings and the package listings name it where users import it (``netfeat.Problem``,
or ``Problem`` inside a module that imports it). On a missing ``py`` reference this extension
imports the name the reference means (in the module the reference was written in, its parent
packages, or as written), and if that object is documented under another name, links there.
A name that imports nothing, or an object that is not documented, still fails the build.
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Any



def _lookup(path: str) -> tuple[bool, Any]:
    """Import ``a.b.c`` as an attribute path; ``(found, object)``."""
    parts = path.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj: Any = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for attr in parts[cut:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return False, None
        return True, obj
    return False, None


def _candidates(target: str, modname: str | None, clsname: str | None) -> list[str]:
    target = target.lstrip(".~")
    out = []
    if modname:
        pieces = modname.split(".")
        for cut in range(len(pieces), 0, -1):
            base = ".".join(pieces[:cut])
            if clsname:
                out.append(f"{base}.{clsname}.{target}")
            out.append(f"{base}.{target}")
    out.append(target)
    return out


def _documented(env: Any, short: str) -> list[tuple[str, str]]:
    """``(full name, object type)`` of every documented Python object whose name ends in ``short``."""
    objects = env.get_domain("py").objects
    return [(name, entry.objtype) for name, entry in objects.items()
            if name == short or name.endswith("." + short)]


def missing_reference(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"]
    short = target.lstrip(".~").rsplit(".", 1)[-1]
    documented = _documented(env, short)
    if not documented:
        return None
    for cand in _candidates(target, node.get("py:module"), node.get("py:class")):
        found, obj = _lookup(cand)
        if not found:
            continue
        for name, _objtype in documented:
            ok, other = _lookup(name)
            if ok and other is obj:
                ref = _resolve(app, env, node, contnode, name)
                if ref is not None:
                    return ref
        return None
    if len(documented) == 1 and "." not in target.lstrip(".~"):
        # A summary line shown out of its module (an autosummary table): the one object of that name.
        return _resolve(app, env, node, contnode, documented[0][0])
    return None


def _resolve(app: Any, env: Any, node: Any, contnode: Any, name: str) -> Any:
    ref = env.get_domain("py").resolve_any_xref(env, node["refdoc"], app.builder, name, _plain_node(node, name),
                                                  contnode)
    return ref[0][1] if ref else None


def _plain_node(node: Any, name: str) -> Any:
    new = node.deepcopy()
    new["reftarget"] = name
    new["refspecific"] = False
    return new


def _private(modname: str) -> bool:
    return any(part.startswith("_") and not part.startswith("__") for part in modname.split("."))


def adopt_private_definitions(package: str = "netfeat") -> dict[str, str]:
    """Document what a private module defines under the public module that re-exports it.

    ``netfeat.measures`` re-exports ``logdet`` from ``netfeat._measure_values``; for the build, the
    function's ``__module__`` becomes ``netfeat.measures`` so that autodoc documents it there. Of
    several public modules re-exporting one object, one other than the root package and listing it in ``__all__``
    wins, then one in
    the private module's package, then the shortest name. Returns ``{object name: new module}``.
    """
    root = importlib.import_module(package)
    public = [package]
    for info in pkgutil.walk_packages(root.__path__, package + "."):
        if not _private(info.name) and not info.name.endswith("__main__"):
            public.append(info.name)
    owners: dict[int, tuple[Any, str, tuple[bool, bool, bool, int]]] = {}
    for modname in public:
        module = importlib.import_module(modname)
        for name, obj in vars(module).items():
            home = getattr(obj, "__module__", None)
            if name.startswith("_") or not isinstance(home, str) or not home.startswith(package + "."):
                continue
            if not _private(home) or getattr(obj, "__name__", None) != name:
                continue
            rank = (modname == package, name not in getattr(module, "__all__", ()), modname.rsplit(".", 1)[0] != home.rsplit(".", 1)[0],
                    len(modname))
            best = owners.get(id(obj))
            if best is None or rank < best[2]:
                owners[id(obj)] = (obj, modname, rank)
    moved = {}
    for obj, modname, _rank in owners.values():
        moved[f"{obj.__module__}.{obj.__name__}"] = modname
        obj.__module__ = modname
    return moved


def setup(app: Any) -> dict[str, Any]:
    adopt_private_definitions()
    app.connect("missing-reference", missing_reference)
    return {"parallel_read_safe": True, "parallel_write_safe": True}


