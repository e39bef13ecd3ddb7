"""The candidate features' information ``H^f``: how it is stored, and the numerics that need only the storage.

* :class:`FeatureSet` (``featureset``): every feature's block on its support, CSR-style, or as
  low-rank factors; the layout of the ``netfeat-problem-v1`` and ``-v3`` files.
* ``_lowrank``: blocks as factors ``H^f = G_f^T G_f`` (:class:`BlockFactors`), the groups the
  solvers stream (``FeatureGroup``, ``FactorGroup``) and the overflow bound
  (``INFORMATION_MAX``).
* ``_factor_form``: the blocks, diagonal and leverage scores of features in factor form
  (:class:`netfeat.scores.SchurFactors`, a stream frame's three pixel rows an observation).

Import from here; the modules' names are the package's business.
"""

from __future__ import annotations

from ._lowrank import FACTOR_EXACT_RTOL, FACTOR_RTOL, INFORMATION_MAX, BlockFactors, factor_blocks
from .featureset import FeatureSet

__all__ = ["FeatureSet", "BlockFactors", "factor_blocks", "FACTOR_RTOL", "FACTOR_EXACT_RTOL", "INFORMATION_MAX"]
