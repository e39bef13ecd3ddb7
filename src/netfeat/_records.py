"""One walk between dataclass records and JSON objects, instead of a hand-written ``to_dict``/``from_dict`` each.

A record is a dataclass whose fields hold JSON values, lists, tuples, dicts with string keys, other
records and :class:`~netfeat.stats.Interval` (the one interval shape, :meth:`~netfeat.stats.Interval.to_json`).
:func:`record_to_dict` writes its fields in declaration order, then the names in its class's
``JSON_PROPERTIES`` (derived values a file states beside the fields, such as a verdict's flag);
:func:`record_from_dict` reads them back by the fields' type hints and ignores the rest (those
properties, keys of older files).  A field whose metadata holds :data:`OMIT_NONE` is left out while
it is None (keys that older files lack), and read back as its default.  A nested value whose class
has its own ``to_dict``/``from_dict`` goes through them, so a record with a hand-written JSON form
(a schema change, an older file's shape) can sit inside a generic one.

:class:`JsonRecord` gives a dataclass both methods.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, TypeVar

import numpy as np

from .stats import Interval

__all__ = ["JsonRecord", "record_to_dict", "record_from_dict", "to_json_value", "OMIT_NONE"]

#: Field metadata: leave the key out while the value is None (``field(default=None, metadata=OMIT_NONE)``).
OMIT_NONE = {"omit_none": True}

R = TypeVar("R")


def to_json_value(v: Any) -> Any:
    """``v`` as JSON: records through their ``to_dict``, intervals in the one shape, tuples as lists,
    numpy scalars as Python numbers; dict keys stay as they are (strings)."""
    if isinstance(v, Interval):
        return v.to_json()
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return v.to_dict() if hasattr(v, "to_dict") else record_to_dict(v)
    if isinstance(v, dict):
        return {k: to_json_value(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [to_json_value(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def record_to_dict(record: Any) -> dict[str, Any]:
    """The JSON object of a dataclass ``record``: its fields in order (see the module docstring), then
    its class's ``JSON_PROPERTIES``."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(record):
        v = getattr(record, f.name)
        if v is None and f.metadata.get("omit_none"):
            continue
        out[f.name] = to_json_value(v)
    for name in getattr(type(record), "JSON_PROPERTIES", ()):
        out[name] = to_json_value(getattr(record, name))
    return out


def _from_json_value(v: Any, hint: Any) -> Any:
    """``v`` read as the type ``hint`` names (the inverse of :func:`to_json_value`)."""
    if v is None:
        return None
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        kinds = [a for a in args if a is not type(None)]
        return _from_json_value(v, kinds[0]) if len(kinds) == 1 else v
    if hint is Interval:
        return Interval.from_json(v)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return hint.from_dict(v) if hasattr(hint, "from_dict") else record_from_dict(hint, v)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_from_json_value(x, args[0]) for x in v)
        return tuple(_from_json_value(x, a) for x, a in zip(v, args)) if args else tuple(v)
    if origin is list:
        return [_from_json_value(x, args[0]) for x in v] if args else list(v)
    if origin is dict:
        return {k: _from_json_value(x, args[1]) for k, x in v.items()} if args else dict(v)
    return v


def record_from_dict(cls: type[R], d: dict[str, Any]) -> R:
    """The ``cls`` record of the JSON object ``d`` (keys not among its fields are ignored; a missing
    key takes the field's default)."""
    hints = typing.get_type_hints(cls)
    kwargs = {f.name: _from_json_value(d[f.name], hints[f.name]) for f in dataclasses.fields(cls)  # type: ignore[arg-type]
              if f.name in d}
    return cls(**kwargs)


class JsonRecord:
    """A dataclass mixin: ``to_dict()`` is ``record_to_dict``, ``from_dict(d)`` ``record_from_dict`` (the generic record walk)."""

    def to_dict(self) -> dict[str, Any]:
        """The record's JSON object (fields in order, then ``JSON_PROPERTIES``)."""
        return record_to_dict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Any:
        """The record of a JSON object written by :meth:`to_dict` (or by an older netfeat)."""
        return record_from_dict(cls, d)
