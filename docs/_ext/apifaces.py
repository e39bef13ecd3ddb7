"""The public faces of netfeat whose docstrings numpydoc validates in the docs build.

A face is the ``__all__`` of ``netfeat`` itself, of every public package (``netfeat.selection``,
``netfeat.selection.decentralized``, ``netfeat.experiments.stereo``, ...) and of every public module
directly under ``netfeat`` (``netfeat.stats``, ``netfeat.scores``, ...): the names a user imports.
The list is read from the code on every build, so a new package or a new public name is checked
without touching this file. ``tests/test_docstrings.py`` runs the same checks without Sphinx.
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


#: Faces whose classes' public methods and properties are validated too: the root package's
#: (``Problem``, ``FeatureSet``, ``Scene``, ``Selection``, ``LeverageScores``, the ``Objective`` and
#: ``Selector`` contracts, ...), what ``import netfeat as nf`` gives.
METHOD_FACES = ("netfeat",)


def _members(cls: type) -> dict[str, Any]:
    """The public methods (plain, class and static) and properties that ``cls`` itself defines."""
    out: dict[str, Any] = {}
    for name, member in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(member, (classmethod, staticmethod)):
            member = member.__func__
        if inspect.isfunction(member) or isinstance(member, property):
            out[name] = member
    return out


def face_objects(package: str = "netfeat", method_faces: tuple[str, ...] = METHOD_FACES) -> dict[str, Any]:
    """Every function and class named in a face, by the name the docs build documents it under.

    Protocol classes are left out: a contract has no constructor parameters to document (its
    methods are). Constants (``SELECTORS``) have no numpydoc sections. The classes of the faces
    in ``method_faces`` bring their public methods and properties.

    Parameters
    ----------
    package : str
        The root package.
    method_faces : tuple of str
        The faces whose classes' methods are included.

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
            if inspect.isclass(obj) and modname in method_faces:
                for attr, member in _members(obj).items():
                    objects[f"{qualified}.{attr}"] = member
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
