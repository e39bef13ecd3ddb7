"""A sweep's configuration: the TOML file, its checks, its trials and their stable ids.

A sweep file (TOML) names a base scenario, fixed overrides, lists of values and seeds::

    base = "paper"            # the only base scenario for now (PaperScenario defaults)
    seeds = 5                 # seeds scenario.seed, ..., scenario.seed + 4; or a list [0, 3, 7]

    [scenario]                # fixed overrides: any field of PaperScenario
    robots = 6
    steps = 40

    [grid]                    # lists of values: every combination x every seed is one trial
    method = ["leverage", "greedy", "uniform"]
    beta = [0.0, 1.0, 2.0]
    budget = [5, 10]

Unknown keys, wrong types, empty lists and repeated values raise
:class:`~netfeat.errors.ConfigError` naming the key, before anything runs.

Trials and their ids
--------------------
A trial is one :class:`~netfeat.scenarios.paper.PaperScenario` (its seed included).  Its id is
the first 16 hex digits of the sha256 of the canonical JSON (sorted keys) of the scenario's full
parameter dict (:func:`trial_params`: each value as its field's type), so the same parameters
always get the same id, whatever the order of the grid or where a parameter was written.  The
sweep's *config hash* is the sha256 of its sorted trial ids: two files that describe the same set
of trials are the same sweep.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass, field
from typing import Any

from ...errors import ConfigError, InputError
from ...scenarios.paper import PaperScenario
from ...validation import option_pairs
from ..configfile import read_toml, typed_value

__all__ = ["SweepConfig", "load_sweep", "sweep_from_dict", "as_sweep_config", "trial_id", "trial_params", "BASES",
           "SCENARIO_FIELDS", "SCENARIO_DEFAULTS", "canonical_json"]

#: Base scenarios a sweep can start from.
BASES = {"paper": PaperScenario}

#: The scenario's fields by name: the parameters a sweep may set (and the results table's columns).
SCENARIO_FIELDS = {f.name: f for f in dataclasses.fields(PaperScenario)}
#: The default scenario as a dict: each parameter's default value gives its type.
SCENARIO_DEFAULTS = dataclasses.asdict(PaperScenario())


def _json_safe(obj: Any) -> Any:
    """``obj`` with every infinite float as the string ``"inf"`` or ``"-inf"`` (JSON has no infinity)."""
    if isinstance(obj, float) and math.isinf(obj):
        return "inf" if obj > 0 else "-inf"
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    return obj


def canonical_json(obj: Any) -> str:
    """Canonical JSON (sorted keys, no spaces); an infinite value (``comm_range = inf``) is written as
    the string ``"inf"``.  Finite configs are written exactly as before, so their ids are unchanged."""
    return json.dumps(_json_safe(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def trial_params(sc: PaperScenario) -> dict[str, Any]:
    """All parameters of a trial, each as its field's type (``beta = 1`` becomes ``1.0``)."""
    return {k: float(v) if isinstance(SCENARIO_DEFAULTS[k], float) else v for k, v in sc.to_dict().items()}


def trial_id(sc: PaperScenario) -> str:
    """Stable id of a trial: 16 hex digits of sha256 of the canonical JSON of all its parameters.

    Examples
    --------
    >>> a = PaperScenario(beta=1, seed=3)
    >>> trial_id(a) == trial_id(PaperScenario(seed=3, beta=1.0)), len(trial_id(a))
    (True, 16)
    """
    return hashlib.sha256(canonical_json(trial_params(sc)).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class SweepConfig:
    """A sweep: the fixed scenario, the grid of values, and the seeds (see module docstring).

    Parameters
    ----------
    scenario : PaperScenario
        The base scenario with the ``[scenario]`` overrides.
    grid : tuple of (name, tuple of values)
        The varied parameters in file order, values coerced to the field's type.
    seeds : tuple of int
        The seeds of every grid cell.
    base : str
        The preset the scenario starts from (``"paper"``).
    """

    scenario: PaperScenario = field(default_factory=PaperScenario)
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    seeds: tuple[int, ...] = (0,)
    base: str = "paper"

    def trials(self) -> list[PaperScenario]:
        """Every trial, seeds outermost (so a partial sweep covers the whole grid early).

        Returns
        -------
        list of PaperScenario
            For each seed, the scenario at each point of the grid's product (in the grid's order).
        """
        names = [k for k, _ in self.grid]
        out = []
        for seed in self.seeds:
            for combo in itertools.product(*(v for _, v in self.grid)):
                out.append(self.scenario.replace(seed=seed, **dict(zip(names, combo))))
        return out

    @property
    def varied(self) -> tuple[str, ...]:
        """Names of the grid parameters (the seed excluded)."""
        return tuple(k for k, _ in self.grid)

    def config_hash(self) -> str:
        """The sha256 of the sorted trial ids: the identity of the sweep's result table.

        Returns
        -------
        str
            64 hex digits.
        """
        return hashlib.sha256("\n".join(sorted(trial_id(t) for t in self.trials())).encode()).hexdigest()

    def to_dict(self) -> dict[str, Any]:
        """The configuration as the result table stores it (and checks on reopening).

        Returns
        -------
        dict of str to object
            ``{"base", "seeds", "scenario", "grid"}``: the base scenario's name, the seeds, every
            scenario field and each grid axis's values.
        """
        return {"base": self.base, "seeds": list(self.seeds), "scenario": self.scenario.to_dict(),
                "grid": {k: list(v) for k, v in self.grid}}


def sweep_from_dict(data: dict[str, Any]) -> SweepConfig:
    """A :class:`SweepConfig` from a parsed sweep TOML document (see module docstring)."""
    if not isinstance(data, dict):
        raise ConfigError("A sweep config must be a TOML table.")
    allowed = {"base", "seeds", "scenario", "grid"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(f"Unknown key(s) in the sweep config: {', '.join(unknown)}; "
                          "expected base, seeds, [scenario] and [grid].")
    base = data.get("base", "paper")
    if base not in BASES:
        raise ConfigError(f"Unknown base scenario {base!r} in 'base'; available: {', '.join(BASES)}.")
    sc_data, grid_data = data.get("scenario", {}), data.get("grid", {})
    for name, table in (("scenario", sc_data), ("grid", grid_data)):
        if not isinstance(table, dict):
            raise ConfigError(f"'{name}' must be a TOML table ([{name}]); got {table!r}.")
    valid = ", ".join(SCENARIO_FIELDS)
    for prefix, table in (("scenario", sc_data), ("grid", grid_data)):
        for k in table:
            if k not in SCENARIO_FIELDS:
                raise ConfigError(f"Unknown parameter '{prefix}.{k}'; valid parameters: {valid}.")
    if "seed" in grid_data:
        raise ConfigError("'grid.seed' is not allowed: list the seeds in the top-level 'seeds' key.")
    both = sorted(set(sc_data) & set(grid_data))
    if both:
        raise ConfigError(f"Parameter(s) {', '.join(both)} appear in both [scenario] and [grid]; keep one.")
    scenario = BASES[base]().replace(**{k: typed_value(f"scenario.{k}", v, SCENARIO_DEFAULTS[k])
                                        for k, v in sc_data.items()})
    grid = []
    for k, values in grid_data.items():
        if not isinstance(values, list):
            raise ConfigError(f"'grid.{k}' must be a list of values, e.g. {k} = [{SCENARIO_DEFAULTS[k]!r}]; "
                              f"got {values!r}.")
        if not values:
            raise ConfigError(f"'grid.{k}' is an empty list; give at least one value (or remove the key).")
        typed = tuple(typed_value(f"grid.{k}[{i}]", v, SCENARIO_DEFAULTS[k]) for i, v in enumerate(values))
        if isinstance(SCENARIO_DEFAULTS[k], tuple):  # an options table (selector_options, ...): sorted pairs, hashable
            typed = tuple(option_pairs(v, f"grid.{k}[{i}]", scalar=True) for i, v in enumerate(typed))
        if len(set(typed)) != len(typed):
            raise ConfigError(f"'grid.{k}' lists a value more than once: {list(typed)}.")
        grid.append((k, typed))
    combos = 1
    for _, typed in grid:
        combos *= len(typed)
    seeds = _seeds(data.get("seeds", 1), scenario, "seed" in sc_data, combos)
    cfg = SweepConfig(scenario=scenario, grid=tuple(grid), seeds=seeds, base=base)
    cfg.trials()  # validates every combination (PaperScenario raises ConfigError naming the parameter)
    try:
        canonical_json(cfg.to_dict())  # what the table stores: checked before anything is written
    except ValueError as exc:
        raise ConfigError(f"The sweep config cannot be stored as JSON ({exc}); remove NaN values.") from None
    return cfg


#: Largest seed a results table can hold: SQLite INTEGER is a signed 64-bit integer.
MAX_SEED = 2**63 - 1
#: Memory per trial while a sweep is planned and run: planning measured about 0.3 KiB a trial
#: (tracemalloc, 10,000 seeds, CPython 3.11); running adds its future, id and table row, so 4 KiB
#: is an upper estimate used only to refuse a sweep too large to plan at all.
_TRIAL_BYTES = 4096


def _seeds(value: Any, scenario: PaperScenario, seed_given: bool, combos: int = 1) -> tuple[int, ...]:
    from ..._memory import check_fits

    if isinstance(value, list):
        if not value:
            raise ConfigError("'seeds' is an empty list; give at least one seed, or a count (seeds = 3).")
        if seed_given:
            raise ConfigError("'scenario.seed' (the first seed) and a list of 'seeds' exclude each other; keep one.")
        for s in value:
            if isinstance(s, bool) or not isinstance(s, int) or s < 0:
                raise ConfigError(f"Every value of 'seeds' must be an integer >= 0; got {s!r}.")
            if s > MAX_SEED:
                raise ConfigError(f"The seed {s} in 'seeds' does not fit the results table (at most 2**63 - 1).")
        if len(set(value)) != len(value):
            raise ConfigError(f"'seeds' lists a seed more than once: {value}.")
        return tuple(value)
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"'seeds' must be a count >= 1 or a list of seeds; got {value!r}.")
    if scenario.seed + value - 1 > MAX_SEED:
        raise ConfigError(f"'scenario.seed' = {scenario.seed} with seeds = {value} reaches seed {scenario.seed + value - 1}, "
                          "which does not fit the results table (at most 2**63 - 1); lower 'scenario.seed'.")
    check_fits(value * combos * _TRIAL_BYTES, f"A sweep of {value * combos} trials ({value} seeds x {combos} grid points)",
               "Lower 'seeds' or split the sweep.")
    return tuple(range(scenario.seed, scenario.seed + value))


def load_sweep(path: str | os.PathLike) -> SweepConfig:
    """Read and validate a sweep TOML file.

    Parameters
    ----------
    path : str or os.PathLike
        The TOML file.

    Returns
    -------
    SweepConfig
        The validated sweep.

    Raises
    ------
    ConfigError
        For an unknown key, a bad value or an unreadable file.
    """
    return sweep_from_dict(read_toml(path, "Sweep config"))


def as_sweep_config(config: SweepConfig | dict | str | os.PathLike) -> SweepConfig:
    if isinstance(config, SweepConfig):
        return config
    if isinstance(config, dict):
        return sweep_from_dict(config)
    if isinstance(config, (str, os.PathLike)):
        return load_sweep(config)
    raise InputError(f"config must be a SweepConfig, a dict or the path of a sweep TOML file; got {type(config).__name__}.")
