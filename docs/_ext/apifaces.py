"""The public faces of netfeat whose docstrings numpydoc validates in the docs build.

A face is the ``__all__`` of ``netfeat`` itself, of every public package (``netfeat.selection``,
``netfeat.selection.decentralized``, ``netfeat.experiments.stereo``, ...) and of every public module
directly under ``netfeat`` (``netfeat.stats``, ``netfeat.scores``, ...): the names a user imports.
Every class a face exports brings its public methods and properties, its own and those it inherits
from netfeat classes.  The list is read from the code on every build, so a new package, a new public
name or a new method is checked without touching this file. ``tests/test_docstrings.py`` runs the same checks without Sphinx.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from typing import Any

#: numpydoc's checks that fail the build on a face (numpydoc.validate.ERROR_MSGS):
#: GL08 no docstring; PR01 a parameter not documented; PR02 a documented parameter that does not
#: exist; PR03 parameters documented out of order; PR04 a parameter without a type (the shape of an
#: array goes there); PR07 a parameter without a description; RT01 no Returns section; RT03 a
#: return value without a description; SS02 a summary that does not start with a capital letter.
CHECKS = frozenset({"GL08", "PR01", "PR02", "PR03", "PR04", "PR07", "RT01", "RT03", "SS02"})


def _private(modname: str) -> bool:
    return any(part.startswith("_") and not part.startswith("__") for part in modname.split("."))


def face_modules(package: str = "netfeat") -> list[str]:
    """The modules whose ``__all__`` is a face: the package, its public packages, its top-level modules.

    Parameters
    ----------
    package : str
        The root package.

    Returns
    -------
    list of str
        Module names, the root first.
    """
    root = importlib.import_module(package)
    out = [package]
    for info in pkgutil.walk_packages(root.__path__, package + "."):
        if _private(info.name) or info.name.endswith("__main__"):
            continue
        if info.ispkg or info.name.count(".") == package.count(".") + 1:
            out.append(info.name)
    return out


def _is_protocol(obj: Any) -> bool:
    # typing sets ``_is_protocol`` on a Protocol class itself, not on the classes implementing it.
    return inspect.isclass(obj) and bool(obj.__dict__.get("_is_protocol", False))


def _members(cls: type) -> dict[str, Any]:
    """The public methods (plain, class and static) and properties of ``cls``, by documented name.

    A member ``cls`` itself defines is named under ``cls``; one it inherits from a netfeat class
    is named under the class that defines it (``netfeat.measures.CovarianceObjective.gains``), so
    a private base's public methods are checked too, once. Members of classes outside netfeat
    (``object``, ``typing.Protocol``, ``enum.Enum``) are not checked.
    """
    out: dict[str, Any] = {}
    for owner in cls.__mro__:
        if not str(getattr(owner, "__module__", "")).startswith("netfeat"):
            continue
        for name, member in vars(owner).items():
            if name.startswith("_"):
                continue
            if isinstance(member, (classmethod, staticmethod)):
                member = member.__func__
            if inspect.isfunction(member) or isinstance(member, property):
                out.setdefault(name, (f"{owner.__module__}.{owner.__qualname__}.{name}", member))
    return dict(out.values())


def face_objects(package: str = "netfeat") -> dict[str, Any]:
    """Every function and class named in a face, and every public method of such a class.

    Protocol classes are left out: a contract has no constructor parameters to document (its
    methods are). Constants (``SELECTORS``) have no numpydoc sections. Each class of a face
    brings its public methods and properties, its own and those it inherits from netfeat classes.

    Parameters
    ----------
    package : str
        The root package.

    Returns
    -------
    dict of str to object
        ``{"module.qualname": object}``, with ``module`` the object's ``__module__`` (after
        ``reexports.adopt_private_definitions`` has moved private definitions to their public face).
    """
    objects: dict[str, Any] = {}
    for modname in face_modules(package):
        module = importlib.import_module(modname)
        for name in getattr(module, "__all__", ()):
            if name.startswith("__"):
                continue
            obj = getattr(module, name)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)):
                continue
            qualified = f"{obj.__module__}.{obj.__qualname__}"
            if not _is_protocol(obj):
                objects[qualified] = obj
            if inspect.isclass(obj):
                objects.update(_members(obj))
    return objects


def exclude_all_but(names: list[str] | set[str]) -> str:
    """A ``numpydoc_validation_exclude`` pattern that matches every object name except ``names``.

    Parameters
    ----------
    names : list or set of str
        The fully qualified names to validate.

    Returns
    -------
    str
        A regular expression (numpydoc searches it in each documented name).
    """
    alternatives = "|".join(re.escape(name) for name in sorted(names))
    return rf"^(?!(?:{alternatives})$)"
