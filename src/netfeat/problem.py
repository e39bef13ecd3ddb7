"""The selection problem: prior information plus candidate features (equation infor_mat_update_feature).

A :class:`Problem` is data.  Selectors act on it and return a
:class:`~netfeat.selection.Selection`.  ``prior`` is the information matrix
``H_tilde = H_bar + blkdiag(L (x) I_3)`` (eq. inform_matrix_update_rel_meas);
``H(Phi) = H_tilde + sum_{f in Phi} H^f``.
"""

from __future__ import annotations

import copy
from dataclasses import InitVar, dataclass, field, replace
from functools import cached_property
from typing import Any, cast

import numpy as np
import scipy.sparse as sp

from .errors import InputError
from .features import FeatureSet
from .validation import SYM_RTOL, check_array, check_positive_definite, check_sparse_matrix, check_symmetric

__all__ = ["Problem", "check_problem"]


def _dense(a):
    # No dtype here: check_array converts and refuses text and complex values with an InputError
    # (np.asarray(..., dtype=float) raised a bare ValueError for "abc" and dropped imaginary parts).
    return a.toarray() if sp.issparse(a) else a


def _own_dense(value, name: str, shape: tuple[int, ...] | None = None, copy: bool = True) -> np.ndarray:
    """A checked float64 copy of a dense matrix: the Problem never shares an array with its caller
    (unless ``copy`` is False: an array made for it)."""
    a = check_array(value, name, ndim=2, shape=shape)
    return a.copy() if copy and isinstance(value, np.ndarray) and np.may_share_memory(a, value) else a


def _check_sparse_prior(prior, name: str, validate: bool) -> sp.csr_matrix:
    """A sparse prior as a canonical float64 CSR copy, checked like a dense one."""
    A = check_sparse_matrix(prior, name)  # structure first: scipy trusts it blindly
    if A.shape[0] != A.shape[1]:
        raise InputError(f"'{name}' must be square; got shape {A.shape} instead.")
    if validate:
        scale = float(np.max(np.abs(A.data))) if A.nnz else 0.0
        asym = abs(A - A.T)
        if asym.nnz and float(asym.max()) > SYM_RTOL * max(scale, np.finfo(float).tiny):
            raise InputError(f"'{name}' is not symmetric (max |A - A^T| = {float(asym.max()):.3g}).")
        from .sparse import assemble

        assemble(A, None).factor(name)  # raises NotPositiveDefiniteError
    return A


def _check_part(value, name: str, shape: tuple[int, int], copy: bool = True):
    """``dynamics`` or ``network``: a checked copy of the prior's shape, sparse kept sparse."""
    if not sp.issparse(value):
        return _own_dense(_dense(value), name, shape=shape, copy=copy)
    if tuple(value.shape) != shape:
        raise InputError(f"'{name}' must have shape {shape}; got {tuple(value.shape)} instead.")
    return check_sparse_matrix(value, name)


@dataclass(frozen=True, eq=False)
class Problem:
    """A feature-selection problem.

    Parameters
    ----------
    prior : (n, n) float array or scipy.sparse matrix
        Information matrix ``H_tilde`` without any feature (positive definite).  A sparse
        prior is kept sparse (CSR, :attr:`is_sparse`) and validated the same way (symmetry,
        positive definiteness by a sparse Cholesky); a dense one is kept dense.
    features : FeatureSet
        The candidates ``Theta`` with their ``H^f``.
    dynamics, network : (n, n) arrays, optional
        The two parts of the prior, ``H_bar`` and the Laplacian term, when known.
    scene : dict, optional
        Scene arrays the matrices were built from (see :mod:`netfeat.io` for keys).
    rejected : dict[int, str], optional
        Landmarks left out of ``features`` and why.
    validate : bool
        Check symmetry and positive definiteness of ``prior`` (default True).
    copy : bool
        Copy dense matrices that share memory with the caller's (default True), so that changing
        them later leaves the Problem as it was; False keeps them (for arrays made for it, as
        :meth:`~netfeat.Scene.build_problem` does).  They are checked either way.

    Examples
    --------
    >>> import numpy as np
    >>> from netfeat import FeatureSet, Problem
    >>> fs = FeatureSet.from_blocks(2, [np.array([0, 1])], [np.array([[1.0, -1.0], [-1.0, 1.0]])])
    >>> p = Problem(np.eye(2), fs)
    >>> p.information([0])
    array([[ 2., -1.],
           [-1.,  2.]])
    """

    prior: np.ndarray | sp.csr_matrix
    features: FeatureSet
    dynamics: np.ndarray | sp.csr_matrix | None = None
    network: np.ndarray | sp.csr_matrix | None = None
    scene: dict[str, Any] | None = None
    rejected: dict[int, str] = field(default_factory=dict)
    validate: bool = field(default=True, repr=False)
    copy: InitVar[bool] = True

    def __post_init__(self, copy: bool = True) -> None:
        if not isinstance(self.features, FeatureSet):
            raise InputError(f"'features' must be a FeatureSet; got {type(self.features).__name__}.")
        if sp.issparse(self.prior):
            shape = tuple(self.prior.shape)  # checked before any (n + 1,) array of a wrong n is made
            if len(shape) != 2 or shape[0] != shape[1]:
                raise InputError(f"'prior' must be square; got shape {shape} instead.")
            if shape[0] != self.features.n:
                self._dimension_error(shape[0])
            prior = _check_sparse_prior(self.prior, "prior", self.validate)
        else:
            prior = check_array(_dense(self.prior), "prior", ndim=2)
            if prior.shape[0] != prior.shape[1]:
                raise InputError(f"'prior' must be square; got shape {prior.shape} instead.")
            if self.validate:
                prior = check_symmetric(prior, "prior")  # a new array
                check_positive_definite(prior, "prior")
            elif copy and isinstance(self.prior, np.ndarray) and np.may_share_memory(prior, self.prior):
                prior = prior.copy()  # never share the caller's array
        object.__setattr__(self, "prior", prior)
        if self.features.n != prior.shape[0]:
            self._dimension_error(prior.shape[0])
        for name in ("dynamics", "network"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, _check_part(v, name, prior.shape, copy))

    def _dimension_error(self, n: int):
        raise InputError(
            f"The features live in dimension {self.features.n} but the prior is {n} x "
            f"{n}; both must use n = 3 N (M + 1)."
        )

    @property
    def n(self) -> int:
        """State dimension."""
        return self.prior.shape[0]

    @cached_property
    def ordering(self):
        """The :class:`~netfeat.sparse.BandOrdering` of ``H(Theta)`` that the sparse and sketch solvers use.

        Computed once per problem (a problem is immutable): scores, measures and certificates reuse it.
        """
        from .sparse import band_ordering

        positions = (self.scene or {}).get("positions")
        robots = None if positions is None else int(np.shape(positions)[1])
        return band_ordering(sp.csr_matrix(self.prior), self.features, robots=robots)

    @property
    def is_sparse(self) -> bool:
        """True when :attr:`prior` is a scipy.sparse CSR matrix."""
        return sp.issparse(self.prior)

    @property
    def dense_prior(self) -> np.ndarray:
        """``H_tilde`` as a dense (n, n) array (a copy when the prior is sparse)."""
        return cast(sp.csr_matrix, self.prior).toarray() if sp.issparse(self.prior) else self.prior

    @property
    def m(self) -> int:
        """Number of candidate features ``|Theta|``."""
        return len(self.features)

    def information(self, selected=None, weights=None) -> np.ndarray:
        """``H(Phi) = H_tilde + sum_{f in Phi} c_f H^f`` (equation infor_mat_update_feature), dense (n, n).

        ``selected=None`` means all candidates (``H(Theta)``, eq. max_info_mat).  ``weights``
        (one per selected entry) are optional multipliers, e.g. Spielman-Srivastava weights.

        Parameters
        ----------
        selected : (k,) int array, optional
            Positions of the chosen candidates; None for all of them.
        weights : (k,) float array, optional
            Multiplier ``c_f`` of each entry of ``selected`` (default 1).

        Returns
        -------
        (n, n) float array
            ``H(Phi)``.
        """
        selected, weights = self._check_selection(selected, weights)
        if sp.issparse(self.prior):
            return self.features.add_to(cast(sp.csr_matrix, self.prior).toarray(), selected, weights)
        return self.prior + self.features.sum(selected, weights)

    def information_sparse(self, selected=None, weights=None) -> sp.csr_matrix:
        """``H(Phi)`` (equation infor_mat_update_feature) as a sparse (n, n) CSR matrix, never dense.

        Parameters
        ----------
        selected : (k,) int array, optional
            Positions of the chosen candidates; None for all of them.
        weights : (k,) float array, optional
            Multiplier ``c_f`` of each entry of ``selected`` (default 1).

        Returns
        -------
        (n, n) scipy.sparse.csr_matrix
            ``H(Phi)``.
        """
        selected, weights = self._check_selection(selected, weights)
        return sp.csr_matrix(self.prior) + self.features.sum_sparse(selected, weights)

    def _check_selection(self, selected, weights):
        """``selected`` as 1-D int64 positions in ``[0, m)`` and ``weights`` as one finite float each."""
        if selected is None:
            return None, weights
        selected = check_array(selected, "selected", ndim=1, dtype=np.int64)
        if selected.size and (selected.min() < 0 or selected.max() >= self.m):
            raise InputError(f"Selected positions must lie in [0, {self.m - 1}].")
        if weights is not None:
            weights = check_array(weights, "weights", shape=(len(selected),))
        return selected, weights

    def with_features(self, features: FeatureSet) -> "Problem":
        """The same prior with other candidates (the matrices are shared with ``self``, not copied).

        Parameters
        ----------
        features : FeatureSet
            The new candidates, on the same ``n`` states.

        Returns
        -------
        Problem
            The new problem.
        """
        if not isinstance(features, FeatureSet):
            raise InputError(f"'features' must be a FeatureSet; got {type(features).__name__}.")
        if features.n != self.n:
            raise InputError(f"The features live in dimension {features.n} but the prior is {self.n} x {self.n}.")
        new = copy.copy(self)
        object.__setattr__(new, "features", features)
        return new

    def with_prior(self, prior, network=None) -> "Problem":
        """The same candidates with another prior (e.g. another network term).

        Parameters
        ----------
        prior : (n, n) float array or scipy.sparse matrix
            The new ``H_tilde``.
        network : (n, n) float array or scipy.sparse matrix, optional
            Its network (Laplacian) part, when known; None forgets the old one.

        Returns
        -------
        Problem
            The new problem.
        """
        return replace(self, prior=prior, network=network, validate=True)


def check_problem(value: Any, where: str) -> Problem:
    """``value`` if it is a :class:`Problem`, else one :class:`InputError` naming ``where`` and the type.

    Every public function that takes a problem starts here, so ``leverage_scores("abc")`` is an
    ``InputError``, not an ``AttributeError`` from deep inside.

    Parameters
    ----------
    value : object
        What the caller passed.
    where : str
        The caller's name, for the message.

    Returns
    -------
    Problem
        ``value``.

    Raises
    ------
    InputError
        When ``value`` is not a :class:`Problem`.
    """
    if not isinstance(value, Problem):
        raise InputError(f"{where} needs a netfeat.Problem; got {type(value).__name__} instead. Build one with "
                         "Problem(prior, features), random_problem(...) or load_problem(path).")
    return value
