"""``netfeat-problem-v3`` pieces free of the file API: the feature keys of the factors and
memory-mapped .npz members (:mod:`netfeat.io` writes and reads the files; docs/formats.md).

A block ``H^f`` (``s_f x s_f``, PSD) is stored as ``G_f`` (``r_f x s_f``) with ``H^f = G_f^T G_f``
when ``r_f < s_f`` and the factor reproduces the block to ``netfeat._lowrank.FACTOR_EXACT_RTOL``: vision
blocks of ``n_f`` observations have rank ``2 n_f - 3`` against ``s_f = 3 n_f``.  Such blocks are
PSD by construction, so the loader checks only the layout of them, and keeps them as factors
(:class:`~netfeat._lowrank.BlockFactors`): whole blocks are built only when a consumer asks.
"""

from __future__ import annotations

import struct
import zipfile
from pathlib import Path
from typing import Literal

import numpy as np

from .._lowrank import BlockFactors, factor_blocks
from ..errors import ProblemFileError
from ..features import FeatureSet

__all__ = ["V3_FEATURE_KEYS", "factor_arrays",
           "factors_from_arrays", "mapped_members"]

#: The keys of :class:`~netfeat._lowrank.BlockFactors`' arrays, in its order.
V3_FEATURE_KEYS = ("feature_factor_rows", "feature_factor_ptr", "feature_factor", "feature_block_ptr", "feature_block")


def factor_arrays(fs: FeatureSet) -> dict[str, np.ndarray]:
    """The v3 feature keys of ``fs``: its factors as they are, or factors of its blocks where smaller and exact."""
    fac = fs.factors if fs.factors is not None else factor_blocks(fs.sizes, fs.block_ptr, fs.block)
    return dict(zip(V3_FEATURE_KEYS, (fac.rows, fac.ptr, fac.data, fac.whole_ptr, fac.whole)))


def factors_from_arrays(arrays: dict) -> BlockFactors:
    """The :class:`~netfeat._lowrank.BlockFactors` of the v3 feature keys (arrays shared, not checked)."""
    return BlockFactors(*(arrays[k] for k in V3_FEATURE_KEYS))


def mapped_members(path: Path) -> dict[str, np.ndarray]:
    """Every ``.npy`` member of an uncompressed .npz, memory-mapped (read-only) where it is large."""
    out: dict[str, np.ndarray] = {}
    size = path.stat().st_size
    with zipfile.ZipFile(path) as z, open(path, "rb") as fh:
        for info in z.infolist():
            name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
            if info.compress_type != zipfile.ZIP_STORED:
                raise ProblemFileError(f"'{path}': member '{name}' is compressed; netfeat-problem-v3 members are stored.")
            fh.seek(info.header_offset)
            head = fh.read(30)
            if len(head) < 30 or head[:4] != b"PK\x03\x04":
                raise ProblemFileError(f"'{path}': member '{name}' has no local header; the file is truncated or corrupt.")
            nlen, elen = struct.unpack("<HH", head[26:30])
            fh.seek(info.header_offset + 30 + nlen + elen)
            try:
                version = np.lib.format.read_magic(fh)
                shape, fortran, dtype = (np.lib.format.read_array_header_1_0(fh) if version == (1, 0)
                                         else np.lib.format.read_array_header_2_0(fh))
            except ValueError as exc:
                raise ProblemFileError(f"'{path}': array '{name}' is unreadable ({exc}).") from None
            if dtype.hasobject:
                raise ProblemFileError(f"'{path}': array '{name}' holds Python objects; it is not a netfeat problem file.")
            offset, nbytes = fh.tell(), int(np.prod(shape)) * dtype.itemsize
            if offset + nbytes > size:
                raise ProblemFileError(f"'{path}': array '{name}' runs past the end of the file; it is truncated.")
            order: Literal["C", "F"] = "F" if fortran else "C"
            if nbytes < 1 << 20:  # small: read; large: mapped
                out[name] = np.frombuffer(fh.read(nbytes), dtype=dtype).reshape(tuple(shape), order=order)
            else:
                out[name] = np.memmap(str(path), dtype=dtype, mode="r", offset=offset, shape=tuple(shape), order=order)
    return out
