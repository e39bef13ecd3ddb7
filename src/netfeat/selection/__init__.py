"""Selectors (optimizers) and their name registry.

``SELECTORS`` maps the CLI's ``--method`` names to classes; Python users may pass
any object with a ``select(problem, budget, rng)`` method instead.  Each class declares its
options (``options``, :class:`~netfeat.selection.base.SelectorOption`: name, kind, default,
bounds, meaning); the command line, ``netfeat select --help`` and the case study read them there,
so a new selector with one option is one class and one line of :data:`SELECTORS`.
"""

from __future__ import annotations

from typing import Any

from ..errors import InputError
from ..problem import Problem
from .base import (
    TIE_RTOL,
    Selection,
    Selector,
    SelectorOption,
    check_budget,
    declared_options,
    pick_best,
    select_accepts,
    selector_options,
)
from .decentralized import DecentralizedLeverage, DecentralizedSelection
from .greedy import Greedy, LazyGreedy, StochasticGreedy
from .sampling import LeverageSampler, UniformSampler, draw_distinct

__all__ = [
    "Selection", "Selector", "SELECTORS", "get_selector", "select",
    "LeverageSampler", "UniformSampler", "Greedy", "LazyGreedy", "StochasticGreedy",
    "TIE_RTOL", "check_budget", "pick_best", "draw_distinct", "selector_options", "select_accepts",
    "DecentralizedLeverage", "DecentralizedSelection",
    "SelectorOption", "declared_options", "selectors_taking", "describe_selectors",
]

#: Method name -> selector class.
SELECTORS: dict[str, type] = {
    "leverage": LeverageSampler,
    "uniform": UniformSampler,
    "greedy": Greedy,
    "lazy-greedy": LazyGreedy,
    "stochastic-greedy": StochasticGreedy,
    "decentralized-leverage": DecentralizedLeverage,
}


def get_selector(method: "str | Selector", **params: Any) -> Selector:
    """A selector from a registry name and its parameters, or an object passed through.

    Parameters
    ----------
    method : str or Selector
        A name of :data:`SELECTORS`, or an object with a ``select(problem, budget, rng)`` method
        (returned as is; ``params`` must then be empty).
    **params
        The selector's options (:func:`~netfeat.selection.base.selector_options`).

    Returns
    -------
    Selector
        The selector.

    Raises
    ------
    InputError
        For an unknown name, or an option the selector does not take.

    Examples
    --------
    >>> get_selector("greedy", measure="trace").objective.name
    'trace'
    """
    if isinstance(method, str):
        try:
            cls = SELECTORS[method]
        except KeyError:
            raise InputError(f"Unknown method '{method}'; choose one of: {', '.join(SELECTORS)}.") from None
        try:
            return cls(**params)
        except TypeError as exc:
            raise InputError(f"Bad parameters for method '{method}': {exc}") from None
    if params:
        raise InputError("Parameters can only be given with a method name, not with a selector object.")
    if not hasattr(method, "select"):
        raise InputError(f"method must be a name ({', '.join(SELECTORS)}) or a selector; got {type(method).__name__}.")
    return method


def select(problem: Problem, method: "str | Selector" = "leverage", budget: int | None = None, rng=None,
           **params: Any) -> Selection:
    """Select features: ``get_selector(method, **params).select(problem, budget, rng)``.

    Parameters
    ----------
    problem : Problem
        The candidates and the prior.
    method : str or Selector
        A name of :data:`SELECTORS` or a selector object.
    budget : int, optional
        ``k``, the number of features to choose (a sampler with ``draws`` may take None).
    rng : None, int or numpy.random.Generator
        Randomness of the samplers.
    **params
        The selector's options.

    Returns
    -------
    Selection
        The chosen features and what the selector recorded.

    Raises
    ------
    InputError
        For a bad method, option or budget.
    """
    return get_selector(method, **params).select(problem, budget, rng)


def selectors_taking(option: str) -> list[str]:
    """The names of :data:`SELECTORS` whose selector takes ``option``, in registry order.

    Parameters
    ----------
    option : str
        An option name (``draws``).

    Returns
    -------
    list of str
        Method names (empty when none takes it).

    Examples
    --------
    >>> selectors_taking("draws")
    ['leverage', 'uniform']
    """
    return [m for m, cls in SELECTORS.items() if option in selector_options(cls)]


def describe_selectors() -> list[str]:
    """One line per selector of :data:`SELECTORS` (its summary) and one per declared option.

    Returns
    -------
    list of str
        The listing of ``netfeat select --help`` (``name: summary``, then ``    option (kind, default): meaning``).
    """
    lines = []
    for name, cls in SELECTORS.items():
        summary = " ".join((cls.__doc__ or "").strip().split("\n\n")[0].split())
        for role in (":class:", ":data:", ":func:", ":mod:"):  # the listing is plain text
            summary = summary.replace(role, "")
        lines.append(f"{name}: {summary.replace('`~', '').replace('``', '').replace('`', '')}")
        lines += [f"    {o.line()}" for o in declared_options(cls)] or ["    (no options)"]
    return lines
