"""Performance measures (Table I) and their low-rank gain oracles for greedy selection.

The paper's measures are monotonically decreasing maps of the information
matrix ``H`` (lower is better):

* variance of the error ``rho_v = Tr(H^-1)``                 -> :func:`trace_inverse`
* differential entropy ``rho_e = -log det H``                -> :func:`logdet` returns ``log det H``
* spectral variance ``rho_lambda = lambda_max(H^-1) = 1/lambda_min(H)`` -> :func:`spectral`

Table I prints ``lambda_min(H^-1)`` for the spectral measure; that is not decreasing in
``H`` as Theorem 1 requires and the covariance-ratio figure uses the spectral norm of the
covariance, so we implement ``lambda_max(H^-1)`` (docs/paper-notes.md, note 4).

Objectives
----------
An *objective* is the greedy side of a measure, with a three-method contract
(:class:`Objective`): ``initialize(problem)``, ``gains(candidates)`` (the improvement
each candidate would bring now, higher is better) and ``commit(f)``.  All three
implementations keep the covariance ``Sigma = H(Phi)^-1`` and update it with the
Woodbury identity after each pick,

    Sigma <- Sigma - Sigma[:, S] (I + B Sigma[S, S])^-1 B Sigma[S, :],

so that evaluating a candidate costs work on its ``s x s`` support only:

* log det:  ``gain_f = log det(I + Sigma_SS B_f)``  (matrix determinant lemma)
* trace:    ``gain_f = Tr((I + B_f Sigma_SS)^-1 B_f (Sigma^2)_SS)``  (Woodbury)
* spectral: ``gain_f = lambda_max(Sigma) - lambda_max(Sigma - Z K Z^T)`` in the eigenbasis of
  ``Sigma`` (``Z`` is n x s), found with a Lanczos solver whose products cost O(n s).

The package holds the measures (``_measure_values``), the covariance state the objectives share
(``_covariance``: :class:`CovarianceObjective`), the three objectives (``_objectives``) and their
small batched kernels with the bearing structure of vision blocks (``_greedy_kernels``); every
public name is imported from here.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import InputError
from ..problem import Problem
from . import _covariance
from ._covariance import CovarianceObjective
from ._measure_values import all_measures, logdet, spectral, trace_inverse
from ._objectives import LogDetObjective, SpectralObjective, TraceInverseObjective

__all__ = [
    "logdet",
    "trace_inverse",
    "spectral",
    "all_measures",
    "Objective",
    "LogDetObjective",
    "TraceInverseObjective",
    "SpectralObjective",
    "MEASURES",
    "GREEDY_MAX_N",
    "get_objective",
]


@runtime_checkable
class Objective(Protocol):
    """Greedy contract between a measure and a selector (see module docstring)."""

    name: str

    def initialize(self, problem: Problem) -> None:
        """Start from ``H = H_tilde`` (no feature chosen).

        Parameters
        ----------
        problem : Problem
            The problem whose candidates the gains are of.
        """

    def gains(self, candidates: np.ndarray) -> np.ndarray:
        """Improvement of the measure for each candidate position (higher is better).

        Parameters
        ----------
        candidates : (c,) int array
            Candidate positions.

        Returns
        -------
        (c,) float array
            The gain of adding each of them to the chosen set.
        """

    def commit(self, f: int) -> None:
        """Add feature ``f`` to the chosen set.

        Parameters
        ----------
        f : int
            The position of the chosen candidate.
        """


#: Greedy selectors keep the dense covariance ``Sigma`` (n x n) and downdate it at each pick
#: (``O(n^2 s)`` flops); above this n they are refused up front (at n = 12,000 ``Sigma`` alone is
#: 1.15 GB and a pick of a 135-state feature about 4e10 flops).  Defined, and read by
#: :meth:`CovarianceObjective.initialize`, in the package's private ``_covariance`` module.
GREEDY_MAX_N: int = _covariance.GREEDY_MAX_N

#: Measure name -> objective class; the CLI's ``--measure`` choices.
MEASURES: dict[str, type[CovarianceObjective]] = {
    "logdet": LogDetObjective,
    "trace": TraceInverseObjective,
    "spectral": SpectralObjective,
}


def get_objective(measure: "str | Objective") -> Objective:
    """An objective instance from a name in :data:`MEASURES` or an object following :class:`Objective`.

    Parameters
    ----------
    measure : str or Objective
        ``"logdet"``, ``"trace"`` or ``"spectral"`` (:data:`MEASURES`), or an objective object.

    Returns
    -------
    Objective
        A fresh objective (or ``measure`` itself).

    Raises
    ------
    InputError
        For an unknown name.
    """
    if isinstance(measure, str):
        try:
            return MEASURES[measure]()
        except KeyError:
            raise InputError(
                f"Unknown measure '{measure}'; choose one of: {', '.join(MEASURES)}."
            ) from None
    if isinstance(measure, Objective):
        return measure
    raise InputError(f"measure must be a name ({', '.join(MEASURES)}) or an Objective; got {type(measure).__name__}.")
