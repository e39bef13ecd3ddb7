"""The one record walk (netfeat._records): dataclass records to JSON objects and back."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from netfeat._records import OMIT_NONE, JsonRecord, record_from_dict, record_to_dict
from netfeat.stats import Interval


@dataclass(frozen=True)
class Leaf(JsonRecord):
    JSON_PROPERTIES = ("twice",)

    x: float
    pair: tuple[float, float]
    later: int | None = field(default=None, metadata=OMIT_NONE)

    @property
    def twice(self) -> float:
        return 2 * self.x


@dataclass(frozen=True)
class Custom:
    """A record with its own JSON form, kept when nested."""

    v: int

    def to_dict(self):
        return {"value": self.v}

    @classmethod
    def from_dict(cls, d):
        return cls(d["value"])


@dataclass(frozen=True)
class Tree(JsonRecord):
    name: str
    leaves: dict[str, Leaf]
    rows: list[Leaf]
    seeds: tuple[int, ...]
    interval: Interval
    custom: Custom
    maybe: Leaf | None = None


def _tree() -> Tree:
    return Tree("t", {"a": Leaf(1.5, (0.0, 1.0), 3)}, [Leaf(-2.0, (1.0, 2.0))], (0, 1, 2),
                Interval(1, 2.0, math.nan, math.nan, math.nan), Custom(7))


def test_a_record_is_written_field_by_field_and_read_back_equal():
    t = _tree()
    d = json.loads(json.dumps(t.to_dict(), allow_nan=False))
    assert list(d) == ["name", "leaves", "rows", "seeds", "interval", "custom", "maybe"]  # declaration order
    assert d["leaves"]["a"] == {"x": 1.5, "pair": [0.0, 1.0], "later": 3, "twice": 3.0}  # then the properties
    assert d["rows"][0] == {"x": -2.0, "pair": [1.0, 2.0], "twice": -4.0}  # an omitted None: no key
    assert d["seeds"] == [0, 1, 2] and d["maybe"] is None and d["custom"] == {"value": 7}
    assert d["interval"] == {"n": 1, "mean": 2.0, "sd": None, "low": None, "high": None}  # the one interval shape
    back = Tree.from_dict(d)
    assert back.leaves == t.leaves and back.rows == t.rows and back.seeds == (0, 1, 2) and back.custom == Custom(7)
    assert isinstance(back.leaves["a"].pair, tuple) and math.isnan(back.interval.low)


def test_older_files_lack_keys_and_carry_extra_ones():
    leaf = record_from_dict(Leaf, {"x": 1.0, "pair": [0.0, 1.0], "twice": 2.0, "gone": "a key of an older writer"})
    assert leaf == Leaf(1.0, (0.0, 1.0)) and leaf.later is None
    assert record_to_dict(Leaf(np.float64(0.5), (np.float64(1.0), 2.0))) == {"x": 0.5, "pair": [1.0, 2.0], "twice": 1.0}
    d = record_to_dict(Leaf(np.float64(0.5), (np.float64(1.0), 2.0), np.int64(3)))  # numpy scalars as Python numbers
    assert type(d["x"]) is float and type(d["pair"][0]) is float and type(d["later"]) is int
    json.dumps(d)
