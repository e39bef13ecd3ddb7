"""The selector contract and the :class:`Selection` result."""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal, Protocol, overload, runtime_checkable

import numpy as np

from ..errors import InputError, NotPositiveDefiniteError
from ..measures import all_measures
from ..problem import Problem, check_problem
from ..scores import certificate
from ..validation import check_int, check_option_value

__all__ = ["Selection", "Selector", "SelectorOption", "check_budget", "TIE_RTOL", "pick_best", "Timer",
           "declared_options"]

#: Gains within ``TIE_RTOL * |best|`` of the best are ties, broken by the lowest position.
#: Rounding of the low-rank updates is about 1e-13 relative, so true ties (duplicated
#: features) are never split by noise, while distinct gains differ by far more.
TIE_RTOL = 1e-10


def pick_best(gains: np.ndarray, positions: np.ndarray) -> int:
    """Index into ``positions`` of the best gain; ties (see :data:`TIE_RTOL`) go to the lowest position.

    Raises InputError when a gain is not finite (NaN or inf: the problem's scale overflows float64).

    Parameters
    ----------
    gains : (c,) float array
        Gains of the candidates at ``positions``.
    positions : (c,) int array
        Their positions in the problem's candidates.

    Returns
    -------
    int
        Index into ``positions`` (and ``gains``) of the pick.

    Raises
    ------
    InputError
        When a gain is not finite.
    """
    if not np.all(np.isfinite(gains)):
        bad = int(np.count_nonzero(~np.isfinite(gains)))
        raise InputError(f"{bad} candidate gain(s) are not finite (NaN or inf): the problem's scale overflows "
                         "float64. Rescale the prior and the H^f (e.g. divide by their largest entry).")
    best = float(np.max(gains))
    tie = gains >= best - TIE_RTOL * max(abs(best), np.finfo(float).tiny)
    cand = np.flatnonzero(tie)
    return int(cand[np.argmin(positions[cand])])


def linalg_refused(select):
    """Decorator of a selector's ``select``: a factorization that fails on the problem's numbers
    (blocks near 1e300 overflow float64) raises :class:`NotPositiveDefiniteError`, not LinAlgError.

    numpy's floating-point warnings are silenced inside: at such scales they come before the one
    clean error (non-finite gains are refused by :func:`pick_best`, failed factorizations here)."""

    @functools.wraps(select)
    def wrapper(self, problem, *args, **kwargs):
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                return select(self, problem, *args, **kwargs)
        except np.linalg.LinAlgError as exc:
            raise NotPositiveDefiniteError(
                f"{getattr(self, 'name', 'the selector')}: a factorization of H(Phi) failed ({exc}); the matrices are not "
                "positive definite in float64 at this scale. Rescale the prior and the H^f (e.g. divide by their largest entry)."
            ) from None

    return wrapper


@overload
def check_budget(budget: int | None, problem: Problem, allow_none: Literal[False] = False) -> int: ...
@overload
def check_budget(budget: int | None, problem: Problem, allow_none: bool) -> int | None: ...
def check_budget(budget: int | None, problem: Problem, allow_none: bool = False) -> int | None:
    """Validate a budget ``k`` in ``[1, m]`` (and that ``problem`` is a :class:`Problem`: every selector starts here).

    Parameters
    ----------
    budget : int or None
        ``k``.
    problem : Problem
        The problem it is for (``m`` candidates).
    allow_none : bool
        Accept ``None`` (a sampler with a number of draws instead).

    Returns
    -------
    int or None
        ``budget`` as an int.

    Raises
    ------
    InputError
        When ``budget`` is not an integer in ``[1, m]`` or ``problem`` is not a :class:`Problem`.
    """
    check_problem(problem, "select")
    if budget is None:
        if allow_none:
            return None
        raise InputError("A budget (number of features to select) is required.")
    if problem.m == 0:
        raise InputError("The problem has no candidate features to select from.")
    try:
        k = check_int(budget, "budget", low=1, high=problem.m)
    except InputError:
        raise InputError(
            f"The 'budget' must be an int in the range [1, {problem.m}] (the number of candidates); "
            f"got {budget!r} instead."
        ) from None
    fs = problem.features
    usable = int(np.count_nonzero((fs.weights > 0) & (fs.sizes > 0)))  # p_f > 0 and a non-empty support
    if k > usable:
        raise InputError(
            f"The 'budget' ({k}) is larger than the {usable} usable candidates: {problem.m - usable} of the "
            f"{problem.m} have survival probability p_f = 0 or no support, and add no information. Lower the budget."
        )
    return k


@dataclass(frozen=True, eq=False)
class Selection:
    """Result of a selector.

    Parameters
    ----------
    method : str
        Registry name of the selector.
    selected : (k,) int array
        Chosen positions in the problem's candidates, in pick order.
    problem : Problem
        The problem; used to evaluate :attr:`measures` and :attr:`certificate` on demand.
    gains : (k,) float array or None
        Gain of each pick under the greedy objective (None for samplers).
    seconds : float
        Wall time of the selection itself.
    draws : int or None
        Number of random draws made by a sampler.
    weights : (k,) float array or None
        Multipliers of each chosen ``H^f`` in ``H(Phi)`` (Spielman-Srivastava reweighting), or None.
    params : dict
        Parameters of the selector.
    scores : (m,) float array or None
        Leverage scores ``r_f`` of all candidates when the selector computed them.

    Attributes
    ----------
    ids : (k,) int array
        User-facing ids of the chosen features (``problem.features.ids[selected]``).
    """

    method: str
    selected: np.ndarray
    problem: Problem = field(repr=False)
    gains: np.ndarray | None = None
    seconds: float = 0.0
    draws: int | None = None
    weights: np.ndarray | None = None
    params: dict[str, Any] = field(default_factory=dict)
    scores: np.ndarray | None = field(default=None, repr=False)

    @property
    def ids(self) -> np.ndarray:
        """User-facing ids of the chosen features (``problem.features.ids[selected]``), (k,)."""
        ids = self.problem.features.ids
        assert ids is not None  # FeatureSet always sets ids
        return ids[self.selected]

    def information(self) -> np.ndarray:
        """``H(Phi)`` of this selection, dense (n, n).

        Returns
        -------
        (n, n) float array
            ``H(Phi)``, with the selection's weights.
        """
        return self.problem.information(self.selected, self.weights)

    @cached_property
    def measures(self) -> dict[str, float]:
        """``{"logdet", "trace_inverse", "spectral"}`` of ``H(Phi)`` (computed on first access).

        A problem with a sparse prior is measured from a sparse factorization of ``H(Phi)``
        (:func:`~netfeat.measures.sparse.sparse_measures`), never a dense matrix.
        """
        if self.problem.is_sparse:
            from ..measures.sparse import sparse_measures

            return sparse_measures(self._sparse_information, self.problem.ordering)
        return all_measures(self.information())

    @cached_property
    def _sparse_information(self):
        """``H(Phi)`` as CSR, built once for :attr:`measures` and :attr:`certificate` of a sparse problem."""
        return self.problem.information_sparse(self.selected, self.weights)

    @cached_property
    def certificate(self) -> float:
        """``lambda_min(H(Theta)^-1/2 H(Phi) H(Theta)^-1/2)`` (computed on first access)."""
        if self.problem.is_sparse:
            return certificate(self.problem, self.selected, self.weights, selected_information=self._sparse_information)
        return certificate(self.problem, self.selected, self.weights)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: ``selected``, ``ids``, ``gains``, ``measures``, ``certificate``, timing.

        Returns
        -------
        dict
            The summary, JSON types only.
        """
        return {
            "method": self.method,
            "params": self.params,
            "selected": [int(f) for f in self.selected],
            "ids": [int(f) for f in self.ids],
            "gains": None if self.gains is None else [float(g) for g in self.gains],
            "draws": self.draws,
            "weights": None if self.weights is None else [float(w) for w in self.weights],
            "measures": self.measures,
            "certificate": self.certificate,
            "seconds": self.seconds,
        }


@runtime_checkable
class Selector(Protocol):
    """A feature selector: ``select(problem, budget, rng)`` returns a :class:`Selection`."""

    name: str

    def select(self, problem: Problem, budget: int | None = None, rng=None) -> Selection:
        """Choose at most ``budget`` candidates of ``problem``.

        Parameters
        ----------
        problem : Problem
            The candidates and the prior.
        budget : int, optional
            ``k``; a sampler given a number of draws may take None.
        rng : None, int or numpy.random.Generator
            The selector's randomness.

        Returns
        -------
        Selection
            The picks and what the selector recorded.
        """
        ...


#: Kinds of a :class:`SelectorOption`'s value.
OPTION_KINDS = ("int", "float", "bool", "choice")


@dataclass(frozen=True)
class SelectorOption:
    """One declared option of a selector: its name, kind, default, meaning and bounds.

    A selector class declares its options as ``options = (SelectorOption(...), ...)`` beside its
    ``name``; its constructor takes each as a keyword parameter of the same name and default, and
    validates it (a one-line :class:`~netfeat.errors.InputError`; :meth:`check` does that for a new
    selector).  The declaration is what the command line (a flag ``--name`` and
    ``--selector-option name=V``), ``netfeat select --help``, the case study's
    ``[scenario] selector_options`` and :func:`selector_options` read.

    Parameters
    ----------
    name : str
        The constructor's keyword (``draws``); the flag is ``--draws`` (``_`` spelled ``-``).
    kind : {"int", "float", "bool", "choice"}
        The value's type; ``"choice"`` is one of ``choices``.
    default : object
        The constructor's default.
    doc : str
        The meaning, one line (listed by ``netfeat select --help``).
    low, high : float, optional
        Bounds of a number (inclusive unless ``low_open`` / ``high_open``).
    low_open, high_open : bool
        Strict bounds.
    choices : tuple of str
        The values of a ``"choice"``.
    none : bool
        None is allowed (``doc`` says what it stands for).
    auto : str, optional
        A choice that lets the selector decide (the solver's ``"auto"``): on the command line it is
        the same as leaving the option out, for every method.
    """

    name: str
    kind: str
    default: Any
    doc: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()
    none: bool = False
    auto: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in OPTION_KINDS:
            raise ValueError(f"SelectorOption {self.name!r}: kind must be one of {', '.join(OPTION_KINDS)}; got {self.kind!r}")

    @property
    def flag(self) -> str:
        """The command-line flag, ``--`` and the name with ``-`` for ``_`` (``--sketch-size``)."""
        return "--" + self.name.replace("_", "-")

    def check(self, value: Any) -> Any:
        """``value`` validated against the declaration (a selector's constructor may call this).

        Parameters
        ----------
        value : object
            A value of the option.

        Returns
        -------
        object
            ``value`` as an int, float, bool or str (or None where allowed).

        Raises
        ------
        InputError
            One line naming the option: a wrong type, out of bounds, not one of the choices.
        """
        return check_option_value(value, self.name, self.kind, low=self.low, high=self.high, low_open=self.low_open,
                                  high_open=self.high_open, choices=self.choices, none=self.none)

    def line(self) -> str:
        """``name (kind, default V): meaning``, for listings.

        Returns
        -------
        str
            One line.
        """
        kind = "one of " + "|".join(self.choices) if self.kind == "choice" else self.kind
        if self.low is not None or self.high is not None:
            show = (lambda v: str(int(v))) if self.kind == "int" else (lambda v: f"{v:g}")
            lo = "-inf" if self.low is None else show(self.low)
            hi = "inf" if self.high is None else show(self.high)
            kind += f" in {'(' if self.low_open else '['}{lo}, {hi}{')' if self.high_open or self.high is None else ']'}"
        return f"{self.name} ({kind}{' or none' if self.none else ''}, default {self.default!r}): {self.doc}"


def declared_options(selector: "type | Selector") -> tuple[SelectorOption, ...]:
    """The options a selector class declares (its ``options``; none for an object that declares none).

    Parameters
    ----------
    selector : type or Selector
        A selector class or instance.

    Returns
    -------
    tuple of SelectorOption
        In declaration order.
    """
    return _declaration(selector) or ()


def _declaration(selector: "type | Selector") -> tuple[SelectorOption, ...] | None:
    """The class's ``options`` (its own or inherited) when each is a SelectorOption, else None."""
    cls = selector if isinstance(selector, type) else type(selector)
    options = getattr(cls, "options", None)
    if isinstance(options, tuple) and all(isinstance(o, SelectorOption) for o in options):
        return options
    return None


def selector_options(selector: "type | Selector") -> frozenset[str]:
    """The names of the options a selector takes: those its class declares (:class:`SelectorOption`).

    Callers ask this instead of branching on method names (the CLI passes ``--draws`` only to
    a selector that takes ``draws``).  A class that declares none (a Python user's own selector
    object) is read from its constructor's keyword parameters.

    Parameters
    ----------
    selector : type or Selector
        A selector class or instance.

    Returns
    -------
    frozenset of str
        The option names.

    Examples
    --------
    >>> from netfeat.selection import Greedy, LeverageSampler
    >>> sorted(selector_options(LeverageSampler)), sorted(selector_options(Greedy()))
    (['draws', 'reweight', 'sketch_size', 'solver'], ['measure'])
    """
    import inspect

    declared = _declaration(selector)
    if declared is not None:
        return frozenset(o.name for o in declared)
    cls = selector if isinstance(selector, type) else type(selector)
    params = inspect.signature(cls).parameters.values()  # the constructor's, without self
    return frozenset(p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY))


def select_accepts(selector: "Selector", name: str) -> bool:
    """Whether ``selector.select`` takes the keyword ``name`` (e.g. the samplers' ``keys``).

    Parameters
    ----------
    selector : Selector
        A selector object.
    name : str
        A keyword name.

    Returns
    -------
    bool
        True when ``selector.select`` takes ``name`` (or ``**kwargs``).
    """
    import inspect

    return name in inspect.signature(selector.select).parameters


class Timer:
    """Wall-clock seconds of a ``with`` block (``time.perf_counter``): ``with Timer() as t: ...; t.seconds``."""

    def __enter__(self):
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.seconds = time.perf_counter() - self.t0
