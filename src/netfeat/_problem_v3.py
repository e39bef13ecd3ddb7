"""``netfeat-problem-v3`` pieces free of the file API: low-rank factors of the feature blocks and
memory-mapped .npz members (:mod:`netfeat.io` writes and reads the files; docs/formats.md).

A block ``H^f`` (``s_f x s_f``, PSD) is stored as ``G_f`` (``r_f x s_f``) with ``H^f = G_f^T G_f``
when ``r_f < s_f`` and the factor reproduces the block to :data:`FACTOR_EXACT_RTOL`: vision
blocks of ``n_f`` observations have rank ``2 n_f - 3`` against ``s_f = 3 n_f``.  Such blocks are
PSD by construction, so the loader checks only the layout and symmetry for them.
"""

from __future__ import annotations

import struct
import zipfile
from pathlib import Path
from typing import Literal

import numpy as np

from ._linalg import blas_threads
from .errors import ProblemFileError
from .features import FeatureSet

__all__ = ["FACTOR_FORMAT_VERSION", "FACTOR_RTOL", "FACTOR_EXACT_RTOL", "V3_FEATURE_KEYS", "factor_arrays",
           "blocks_from_factors", "mapped_members"]

#: ``netfeat-problem-v3``: each feature's block as a factor ``G_f`` (``H^f = G_f^T G_f``) where that
#: is smaller and exact; members stored uncompressed and memory-mapped on load (docs/formats.md).
FACTOR_FORMAT_VERSION = 3
#: Eigenvalues of a block at most this fraction of its largest are left out of its factor: the
#: rounding of exact zeros (a vision block of ``n_f`` observations has rank ``2 n_f - 3``).
FACTOR_RTOL = 1e-13
#: A factor is written only when ``G_f^T G_f`` reproduces the block to this fraction of its largest
#: entry; otherwise the block is written whole (and PSD-checked on load).
FACTOR_EXACT_RTOL = 1e-12
V3_FEATURE_KEYS = ("feature_factor_rows", "feature_factor_ptr", "feature_factor", "feature_block_ptr", "feature_block")


def _gram(G: np.ndarray) -> np.ndarray:
    """``G^T G`` of a stack (g, r, s), made exactly symmetric: (g, s, s)."""
    B = np.matmul(np.swapaxes(G, 1, 2), G)
    return 0.5 * (B + np.swapaxes(B, 1, 2))


def factor_arrays(fs: FeatureSet) -> dict[str, np.ndarray]:
    """The v3 feature keys of ``fs``: factors where smaller and exact, whole blocks elsewhere."""
    m, s_of = len(fs), fs.sizes
    rows = np.full(m, -1, dtype=np.int64)
    factors: list[np.ndarray] = [np.zeros(0)] * m
    whole: list[np.ndarray] = [np.zeros(0)] * m
    for s in np.unique(s_of[s_of > 0]).tolist():
        pos = np.flatnonzero(s_of == s)
        raw = fs.block[fs.block_ptr[pos][:, None] + np.arange(s * s)[None, :]].reshape(-1, s, s)
        with blas_threads(1):
            w, Q = np.linalg.eigh(raw)
        for i, f in enumerate(pos.tolist()):
            keep = w[i] > FACTOR_RTOL * max(float(w[i, -1]), 0.0)
            G = (Q[i][:, keep] * np.sqrt(w[i][keep])).T  # (r, s)
            err = np.max(np.abs(_gram(G[None])[0] - raw[i]))
            if G.shape[0] < s and err <= FACTOR_EXACT_RTOL * max(float(np.max(np.abs(raw[i]))), np.finfo(float).tiny):
                rows[f], factors[f] = G.shape[0], np.ascontiguousarray(G).ravel()
            else:
                whole[f] = raw[i].ravel()
    ptr = lambda parts: np.concatenate([[0], np.cumsum([len(p) for p in parts])]).astype(np.int64)  # noqa: E731
    return {"feature_factor_rows": rows, "feature_factor_ptr": ptr(factors), "feature_factor": np.concatenate(factors),
            "feature_block_ptr": ptr(whole), "feature_block": np.concatenate(whole)}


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


def blocks_from_factors(fs_ptr: np.ndarray, arrays: dict[str, np.ndarray], path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Whole blocks from the v3 feature keys: ``(block_ptr (m+1,), block (sum s_f^2,), whole (m,) bool)``.

    ``whole[f]`` says the block of ``f`` was stored whole (to be PSD-checked); the others are
    ``G_f^T G_f``, exactly symmetric.  Raises :class:`ProblemFileError` on an inconsistent layout.
    """
    rows, fptr, factor, bptr, block = (np.asarray(arrays[k]) for k in V3_FEATURE_KEYS)
    s = np.diff(fs_ptr)
    m = len(s)
    whole = rows < 0
    want_f = np.where(whole, 0, rows * s)
    want_b = np.where(whole, s * s, 0)
    for name, p, want, total in (("feature_factor_ptr", fptr, want_f, len(factor)), ("feature_block_ptr", bptr, want_b, len(block))):
        if rows.shape != (m,) or p.shape != (m + 1,) or p[0] != 0 or p[-1] != total or not np.array_equal(np.diff(p), want):
            raise ProblemFileError(
                f"'{path}': '{name}' must have m + 1 = {m + 1} entries from 0 to {total}, each feature's count "
                "matching 'feature_factor_rows' (r_f s_f entries for a factor, s_f^2 for a whole block).")
    out_ptr = np.concatenate([[0], np.cumsum(s * s)]).astype(np.int64)
    out = np.empty(int(out_ptr[-1]))
    for f in np.flatnonzero(whole).tolist():
        out[out_ptr[f]:out_ptr[f + 1]] = block[bptr[f]:bptr[f + 1]]
    fac = ~whole & (s > 0)
    for sz, r in set(zip(s[fac].tolist(), rows[fac].tolist())):
        pos = np.flatnonzero(fac & (s == sz) & (rows == r))
        G = factor[fptr[pos][:, None] + np.arange(r * sz)[None, :]].reshape(-1, r, sz)
        with blas_threads(1 if len(pos) * sz * sz < 1 << 22 else None):
            B = _gram(G)
        out[out_ptr[pos][:, None] + np.arange(sz * sz)[None, :]] = B.reshape(len(pos), -1)
    return out_ptr, out, whole
