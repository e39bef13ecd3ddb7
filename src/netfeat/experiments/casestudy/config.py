"""Run configuration of the case study, read from and written to TOML.

A config file has two tables::

    [scenario]          # any field of netfeat.scenarios.paper.PaperScenario
    robots = 10
    beta = 1.0          # the beta at which the methods are compared
    seed = 0            # first seed; trial seeds are seed, seed + 1, ...

    [run]
    methods = ["leverage", "greedy", "uniform"]
    betas = [0.0, 1.0, 2.0, 5.0]      # connectivity study
    connectivity_method = "leverage"
    corollary = true                  # leverage and uniform also at the smallest and largest beta
    seeds = 3
    planned_every = 10                # measures of the planned window every 10 steps
    workers = 2                       # processes
    worlds = ["linear/filter", "nonlinear/isam2"]  # extra "world/estimator" comparisons, same seeds

Unknown keys, wrong types and out-of-range values raise :class:`~netfeat.errors.ConfigError`
naming the key.  :func:`dump_config` writes every parameter, so a run's ``config.toml``
reproduces it exactly.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from typing import Any

from ...errors import ConfigError, InputError
from ...scenarios.paper import PaperScenario
from ...validation import check_int
from ..configfile import read_toml, typed_value

__all__ = ["RunConfig", "load_config", "dump_config", "config_from_dict", "QUICK_SCENARIO",
           "QUICK_RUN"]

#: The reduced configuration of ``netfeat run --quick`` (and of the CI tests): 6 robots,
#: horizon 10, 40 steps; about 40 candidates per step and a budget of 6.
QUICK_SCENARIO = {"robots": 6, "horizon": 10, "steps": 40, "landmarks": 160, "budget": 6}
QUICK_RUN = {"seeds": 2, "planned_every": 5}


@dataclass(frozen=True)
class RunConfig:
    """What ``netfeat run`` does (see module docstring).

    Parameters
    ----------
    scenario : PaperScenario
        The scenario every trial starts from (``[scenario]`` of the TOML file).
    methods : tuple of str
        The selectors compared at the comparison beta.
    betas : tuple of float
        The connectivity decays run with ``connectivity_method``.
    connectivity_method : str
        The selector of the connectivity figure and the histogram.
    corollary : bool
        Also run leverage and uniform at the smallest and the largest of ``betas`` (the corollary
        of Theorem 3; ``summary.json``'s ``claims.uniform_corollary``).
    seeds : int
        Seeds per (method, beta).
    planned_every : int
        Evaluate the planned window's measures every that many steps (0: never).
    workers : int
        Worker processes.
    worlds : tuple of str
        Extra ``"world/estimator"`` combinations run on the same seeds (empty: none).
    """

    scenario: PaperScenario = field(default_factory=PaperScenario)
    methods: tuple[str, ...] = ("leverage", "greedy", "uniform")
    betas: tuple[float, ...] = (0.0, 1.0, 2.0, 5.0)
    connectivity_method: str = "leverage"
    #: Also run leverage and uniform at the smallest and the largest beta of ``betas``, to test the
    #: paper's corollary of Theorem 3 (on a strongly connected team uniform sampling does as well as
    #: leverage sampling); the verdict is ``summary.json``'s ``claims.uniform_corollary``.
    corollary: bool = True
    seeds: int = 3
    planned_every: int = 10
    workers: int = 2
    #: Extra ``"world/estimator"`` combinations run on the same seeds (the methods at the comparison
    #: beta, the connectivity method at ``betas``); ``summary.json``'s ``worlds`` compares them with
    #: ``scenario.world/estimator``.  Empty (the default): only the scenario's own world and estimator.
    worlds: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        from ...selection import SELECTORS

        if not self.methods:
            raise ConfigError("The 'run.methods' list must not be empty.")
        for m in list(self.methods) + [self.connectivity_method]:
            if not isinstance(m, str) or m not in SELECTORS:  # a list entry is unhashable: check the type first
                raise ConfigError(f"Unknown method '{m}' in 'run.methods'/'run.connectivity_method'; choose from {', '.join(SELECTORS)}.")
        if not self.betas:
            raise ConfigError("The 'run.betas' list must not be empty.")
        for b in self.betas:
            if isinstance(b, bool) or not isinstance(b, (int, float)) or b < 0:
                raise ConfigError(f"Every value of 'run.betas' must be a number >= 0; got {b!r}.")
        if not isinstance(self.corollary, bool):
            raise ConfigError(f"'run.corollary' must be true or false; got {self.corollary!r}.")
        for name, low in (("seeds", 1), ("planned_every", 0), ("workers", 1)):
            try:
                check_int(getattr(self, name), f"run.{name}", low=low)
            except InputError as exc:
                raise ConfigError(str(exc)) from None
        _check_worlds(self.worlds)
        self._check_selector_options()

    def _check_selector_options(self) -> None:
        """Each of ``scenario.selector_options`` applies to one of the run's methods, with a value it takes."""
        from ...selection import SELECTORS, selector_options, selectors_taking

        if not self.scenario.selector_options:
            return
        methods = list(dict.fromkeys([*self.methods, self.connectivity_method]))
        for name, _ in self.scenario.selector_options:
            if not any(name in selector_options(SELECTORS[m]) for m in methods):
                raise ConfigError(f"'scenario.selector_options.{name}' applies to {', '.join(selectors_taking(name))}, "
                                  f"not to the run's methods ({', '.join(methods)}).")
        for m in methods:
            self.scenario.replace(method=m)  # each method's values, checked by its selector (one-line ConfigError)

    def trials(self) -> list[PaperScenario]:
        """Every trial: each method at ``scenario.beta``, and the connectivity method at each beta, per seed.

        With ``corollary_betas``, leverage and uniform also run at each of those betas.  A trial
        named twice (the same method, beta and seed) is kept once.

        Returns
        -------
        list of PaperScenario
            The trials of the comparison world (``world_label``), seed by seed, in that order.
        """
        out, seen = [], set()
        for s in range(self.seeds):
            seed = self.scenario.seed + s
            combos = [(m, float(self.scenario.beta)) for m in self.methods]
            combos += [(self.connectivity_method, float(b)) for b in self.betas]
            combos += [(m, b) for b in self.corollary_betas for m in ("leverage", "uniform")]
            for m, b in combos:
                if (m, b, seed) not in seen:
                    seen.add((m, b, seed))
                    out.append(self.scenario.replace(method=m, beta=b, seed=seed))
        return out

    @property
    def world_label(self) -> str:
        """``"world/estimator"`` of ``scenario``."""
        return f"{self.scenario.world}/{self.scenario.estimator}"

    def world_trials(self) -> list[PaperScenario]:
        """The extra trials of ``worlds`` (those other than ``world_label``): per seed, each method at
        ``scenario.beta`` and the connectivity method at each beta.

        Returns
        -------
        list of PaperScenario
            World by world, then seed by seed, each with that world's ``world`` and ``estimator``;
            empty when ``worlds`` names only the comparison world.
        """
        out, seen = [], set()
        for label in self.worlds:
            if label == self.world_label:
                continue
            w, e = label.split("/")
            for s in range(self.seeds):
                seed = self.scenario.seed + s
                combos = [(m, float(self.scenario.beta)) for m in self.methods]
                combos += [(self.connectivity_method, float(b)) for b in self.betas]
                for m, b in combos:
                    if (label, m, b, seed) not in seen:
                        seen.add((label, m, b, seed))
                        out.append(self.scenario.replace(world=w, estimator=e, method=m, beta=b, seed=seed))
        return out

    @property
    def corollary_betas(self) -> tuple[float, ...]:
        """``(min(betas), max(betas))`` when the corollary is tested, else ``()``."""
        lo, hi = min(float(b) for b in self.betas), max(float(b) for b in self.betas)
        return (lo, hi) if self.corollary and lo < hi else ()

    def to_dict(self) -> dict[str, Any]:
        """The configuration as the tables of a TOML file (what :func:`dump_config` writes).

        Returns
        -------
        dict of str to dict
            ``{"scenario": {...}, "run": {...}}``: every scenario field, and the run's own
            parameters; :func:`load_config` reads that file back to an equal configuration.
        """
        return {
            "scenario": self.scenario.to_dict(),
            "run": {
                "methods": list(self.methods),
                "betas": [float(b) for b in self.betas],
                "connectivity_method": self.connectivity_method,
                "corollary": self.corollary,
                "seeds": self.seeds,
                "planned_every": self.planned_every,
                "workers": self.workers,
                "worlds": list(self.worlds),
            },
        }


def _check_worlds(worlds: Any) -> None:
    """Refuse a ``run.worlds`` entry that is not ``"world/estimator"``, a repeat, or iSAM2 without gtsam."""
    from ...estimation.registry import ESTIMATORS
    from ...scenarios.paper import WORLDS

    for label in worlds:
        parts = label.split("/") if isinstance(label, str) else []
        if len(parts) != 2 or parts[0] not in WORLDS or parts[1] not in ESTIMATORS:
            raise ConfigError(f"Every value of 'run.worlds' must be \"world/estimator\" with world one of "
                              f"{', '.join(WORLDS)} and estimator one of {', '.join(ESTIMATORS)}; got {label!r}.")
    if len(set(worlds)) != len(worlds):
        raise ConfigError(f"'run.worlds' lists a combination twice: {list(worlds)!r}.")
    if any(ESTIMATORS[label.split("/")[1]].needs_gtsam for label in worlds):
        from ...estimation.gtsam_support import require_gtsam

        require_gtsam()  # the one-line ConfigError naming the extra to install


def config_from_dict(data: dict[str, Any], base: RunConfig | None = None) -> RunConfig:
    """A :class:`RunConfig` from a parsed TOML document (``{"scenario": {...}, "run": {...}}``)."""
    base = base or RunConfig()
    unknown = set(data) - {"scenario", "run"}
    if unknown:
        raise ConfigError(f"Unknown table(s) in the config: {', '.join(sorted(unknown))} (expected [scenario] and [run]).")
    sc_data = data.get("scenario", {}) or {}
    run_data = data.get("run", {}) or {}
    if not isinstance(sc_data, dict) or not isinstance(run_data, dict):
        raise ConfigError("[scenario] and [run] must be TOML tables.")
    fields = {f.name: getattr(base.scenario, f.name) for f in dataclasses.fields(PaperScenario)}
    for k in sc_data:
        if k not in fields:
            raise ConfigError(f"Unknown key 'scenario.{k}'; valid keys: {', '.join(fields)}.")
    changes = {k: typed_value(f"scenario.{k}", v, fields[k]) for k, v in sc_data.items()}
    scenario = base.scenario.replace(**changes)
    run_fields = {f.name for f in dataclasses.fields(RunConfig)} - {"scenario"}
    for k in run_data:
        if k not in run_fields:
            raise ConfigError(f"Unknown key 'run.{k}'; valid keys: {', '.join(sorted(run_fields))}.")
    kw: dict[str, Any] = {}
    for k, v in run_data.items():
        if k in ("methods", "betas", "worlds"):
            if not isinstance(v, list):
                raise ConfigError(f"'run.{k}' must be a list; got {v!r}.")
            kw[k] = tuple(v)
        else:
            kw[k] = typed_value(f"run.{k}", v, getattr(base, k))
    return dataclasses.replace(base, scenario=scenario, **kw)


def load_config(path: str | os.PathLike | None, quick: bool = False) -> RunConfig:
    """Read a TOML config (or the defaults when ``path`` is None); ``quick`` starts from the quick preset.

    Parameters
    ----------
    path : str or os.PathLike or None
        The TOML file; None for the defaults.
    quick : bool
        Start from the quick preset (``netfeat run --quick``).

    Returns
    -------
    RunConfig
        The validated config.

    Raises
    ------
    ConfigError
        For an unknown key, a bad value or an unreadable file.
    """
    base = RunConfig()
    if quick:
        base = dataclasses.replace(base, scenario=base.scenario.replace(**QUICK_SCENARIO),
                                   seeds=QUICK_RUN["seeds"], planned_every=QUICK_RUN["planned_every"])
    if path is None:
        return base
    return config_from_dict(read_toml(path, "Config file"), base)


def dump_config(config: RunConfig) -> str:
    """TOML text with every parameter of ``config``."""
    import tomli_w

    return "# netfeat run configuration: `netfeat run --config config.toml` reproduces this run.\n" + tomli_w.dumps(config.to_dict())
