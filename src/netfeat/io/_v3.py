"""``netfeat-problem-v3`` pieces free of the file API: the feature keys of the factors and
the one reader of the .npz members (:mod:`netfeat.io` writes and reads the files; docs/formats.md).

A block ``H^f`` (``s_f x s_f``, PSD) is stored as ``G_f`` (``r_f x s_f``) with ``H^f = G_f^T G_f``
when ``r_f < s_f`` and the factor reproduces the block to ``netfeat.features._lowrank.FACTOR_EXACT_RTOL``: vision
blocks of ``n_f`` observations have rank ``2 n_f - 3`` against ``s_f = 3 n_f``.  Such blocks are
PSD by construction, so the loader checks only the layout of them, and keeps them as factors
(:class:`~netfeat.features._lowrank.BlockFactors`): whole blocks are built only when a consumer asks.
"""

from __future__ import annotations

import math
import os
import struct
import zipfile
from pathlib import Path
from typing import Literal

import numpy as np

from ..errors import ProblemFileError
from ..features import BlockFactors, FeatureSet, factor_blocks

__all__ = ["V3_FEATURE_KEYS", "factor_arrays",
           "factors_from_arrays", "read_members", "MAP_MIN_BYTES"]

#: Members of at least this many bytes are memory-mapped by ``read_members(path, mmap=True)``
#: (1 MiB: below it a read costs less than the mapping's page faults).
MAP_MIN_BYTES = 1 << 20

#: The keys of :class:`~netfeat.features._lowrank.BlockFactors`' arrays, in its order.
V3_FEATURE_KEYS = ("feature_factor_rows", "feature_factor_ptr", "feature_factor", "feature_block_ptr", "feature_block")


def factor_arrays(fs: FeatureSet) -> dict[str, np.ndarray]:
    """The v3 feature keys of ``fs``: its factors as they are, or factors of its blocks where smaller and exact."""
    fac = fs.factors if fs.factors is not None else factor_blocks(fs.sizes, fs.block_ptr, fs.block)
    return dict(zip(V3_FEATURE_KEYS, (fac.rows, fac.ptr, fac.data, fac.whole_ptr, fac.whole)))


def factors_from_arrays(arrays: dict) -> BlockFactors:
    """The :class:`~netfeat.features._lowrank.BlockFactors` of the v3 feature keys (arrays shared, not checked)."""
    return BlockFactors(*(arrays[k] for k in V3_FEATURE_KEYS))


def read_members(path: Path, mmap: bool = False) -> dict[str, np.ndarray]:
    """Every ``.npy`` member of an uncompressed .npz, each read through :func:`_member` (bounded and checked).

    By default every member is read into memory, so a loaded problem never depends on the file
    again.  ``mmap=True`` maps members of 1 MiB or more read-only instead: faster and lighter, but
    the caller must keep the file whole while the problem lives (truncating a mapped file kills
    the process with SIGBUS when a mapped page is next touched; no check can prevent that).
    """
    out: dict[str, np.ndarray] = {}
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size  # of this open file: the central directory and members are its own
        with zipfile.ZipFile(fh) as z:
            for info in z.infolist():
                name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
                out[name] = _member(fh, info, size, str(path), name, mmap)
    return out


def _member(fh, info: zipfile.ZipInfo, size: int, path: str, name: str, mmap: bool) -> np.ndarray:
    """One member: its local header, its .npy header (validated) and exactly the bytes the zip says it holds."""
    where = f"'{path}': array '{name}'"
    if info.compress_type != zipfile.ZIP_STORED:
        raise ProblemFileError(f"{where} is compressed; netfeat-problem-v3 members are stored.")
    fh.seek(info.header_offset)
    head = fh.read(30)  # the zip local file header: 30 bytes, then the name and the extra field
    if len(head) < 30 or head[:4] != b"PK\x03\x04":
        raise ProblemFileError(f"{where} has no local header; the file is truncated or corrupt.")
    nlen, elen = struct.unpack("<HH", head[26:30])
    start = info.header_offset + 30 + nlen + elen
    if info.file_size != info.compress_size or start + info.file_size > size:
        raise ProblemFileError(f"{where} runs past the end of the file; it is truncated.")
    fh.seek(start)
    shape, order, dtype, nbytes = _npy_header(fh, where)
    offset = fh.tell()
    if offset - start + nbytes != info.file_size:
        raise ProblemFileError(
            f"{where}: its header declares shape {shape} of {dtype} ({nbytes} bytes), but the member holds "
            f"{info.file_size - (offset - start)} bytes of data; the file is corrupt.")
    if mmap and nbytes >= MAP_MIN_BYTES:
        return np.memmap(fh.name, dtype=dtype, mode="r", offset=offset, shape=shape, order=order)
    buf = bytearray(nbytes)
    if fh.readinto(buf) != nbytes:
        raise ProblemFileError(f"{where} runs past the end of the file; it is truncated.")
    return np.frombuffer(buf, dtype=dtype).reshape(shape, order=order)


def _npy_header(fh, where: str) -> tuple[tuple[int, ...], Literal["C", "F"], np.dtype, int]:
    """``(shape, order, dtype, nbytes)`` of the .npy header at ``fh``, refused unless a plain array's.

    ``nbytes`` is counted in Python integers, so a shape such as ``(2**32, 2**32)`` cannot wrap
    to 0 as an int64 product does.
    """
    fmt = np.lib.format
    try:
        version = fmt.read_magic(fh)
        if version not in ((1, 0), (2, 0)):
            raise ValueError(f"format version {version[0]}.{version[1]}")
        read = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
        shape, fortran, dtype = read(fh)
    except (ValueError, SyntaxError, TypeError, EOFError, OverflowError) as exc:
        raise ProblemFileError(f"{where} is unreadable ({exc}).") from None
    if dtype.hasobject:
        raise ProblemFileError(f"{where} holds Python objects; it is not a netfeat problem file.")
    if dtype.fields is not None or dtype.subdtype is not None:
        raise ProblemFileError(f"{where} has the compound dtype {dtype}; members are arrays of plain numbers.")
    if any(d < 0 for d in shape):
        raise ProblemFileError(f"{where} has the negative shape {shape}; the file is corrupt.")
    return tuple(shape), ("F" if fortran else "C"), dtype, math.prod(shape) * dtype.itemsize
