"""Sparse information matrices: the band ordering, the block-tridiagonal Cholesky, its selected inverse and a sketch.

* ``band``: :class:`BandOrdering` (reverse Cuthill-McKee on the (robot, step) graph),
  :class:`BlockTridiagonal` (the factor and the selected inverse), :func:`assemble`,
  :func:`band_ordering`, :func:`node_graph_from_features` and :func:`sketch_traces`;
* ``_bandindex``: flat positions of whole (robot, step) nodes in that storage (the fast paths).

The measures and the certificate of a sparse problem are :mod:`netfeat.measures.sparse`.
Import from here; the modules' names are the package's business.
"""

from __future__ import annotations

from .band import BandOrdering, BlockTridiagonal, assemble, band_ordering, node_graph_from_features, sketch_traces

__all__ = ["BandOrdering", "BlockTridiagonal", "band_ordering", "assemble", "node_graph_from_features", "sketch_traces"]
