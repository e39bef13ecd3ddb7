"""What every kernel module shares: its cached ``numba.njit`` (:class:`Jit`), the FMA intrinsic
(:func:`fma`, :func:`dot3`) and the index cast (:func:`as_index`)."""

from __future__ import annotations

from typing import Any, Callable

import llvmlite.ir as llvm_ir
import numba
import numpy as np
from numba.core import cgutils, types
from numba.extending import intrinsic

__all__ = ["Jit", "guard_cache", "fma", "dot3", "as_index"]


class Jit:
    """A kernel module's decorator: ``numba.njit(cache=True, nogil=True, error_model="numpy")``.

    ``contract``: also ``fastmath={"contract"}`` (a multiply and an add may fuse into one FMA);
    modules whose sums must follow numpy's roundings leave it off.  ``reassoc``: sums may also be
    reordered (vectorised), for kernels whose results are only checked to a tolerance.  Where numba finds no writable
    cache folder the kernel compiles without a cache and :attr:`cached` turns False (then every
    process compiles it again).
    """

    def __init__(self, contract: bool = False, reassoc: bool = False):
        self.options: dict[str, Any] = {"nogil": True, "error_model": "numpy"}
        if contract or reassoc:
            self.options["fastmath"] = {"contract"} | ({"reassoc"} if reassoc else set())
        self.cached = True

    def __call__(self, fn: Callable) -> Any:
        try:
            dispatcher = numba.njit(cache=True, **self.options)(fn)
        except RuntimeError:  # numba: "cannot cache function ...: no locator available"
            self.cached = False
            return numba.njit(cache=False, **self.options)(fn)
        guard_cache(dispatcher)
        return dispatcher


#: Cache folders whose write failed in this process (said once each on stderr).
_UNWRITABLE: set[str] = set()


def guard_cache(dispatcher: Any) -> None:
    """Make a cached dispatcher's disk cache unable to fail a call.

    A damaged cache (an index that does not parse, an empty or truncated data file, a file of
    another numba) made every later call raise until the cache was deleted: a failed load now
    empties that function's index and compiles.  A failed write (a full disk, a folder that went
    read-only) says once on stderr which file could not be written, and the kernel runs compiled in
    memory.
    """
    cache = getattr(dispatcher, "_cache", None)
    if cache is None or not hasattr(cache, "load_overload") or not hasattr(cache, "save_overload"):
        return
    load, save = cache.load_overload, cache.save_overload

    def safe_load(*args: Any, **kwargs: Any) -> Any:
        try:
            return load(*args, **kwargs)
        except Exception:  # noqa: BLE001 - any damage (ValueError, EOFError, UnpicklingError, ...) means: compile
            try:
                cache.flush()  # an empty index: the fresh compile is saved over the damage
            except OSError:
                pass
            return None

    def safe_save(*args: Any, **kwargs: Any) -> None:
        try:
            save(*args, **kwargs)
        except OSError as exc:
            where = exc.filename or getattr(cache, "_cache_path", "the numba cache folder")
            if str(where) not in _UNWRITABLE:
                _UNWRITABLE.add(str(where))
                import sys

                print(f"netfeat: cannot write the compiled-kernel cache file {where}: {exc.strerror or exc}; the "
                      "kernels run compiled in memory (the next run compiles them again).", file=sys.stderr)

    cache.load_overload, cache.save_overload = safe_load, safe_save


_jit = Jit()


@intrinsic
def fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (LLVM's ``llvm.fma``): the step of BLAS's FMA micro-kernels."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = llvm_ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, llvm_ir.FunctionType(d, [d, d, d]), "llvm.fma.f64")
        return builder.call(fn, args)

    return sig, codegen


@_jit
def dot3(a0, a1, a2, b0, b1, b2):
    """``a . b`` of 3-vectors as an FMA ``dgemm`` kernel forms it: ``fma(a2, b2, fma(a1, b1, a0 b0))``."""
    return fma(a2, b2, fma(a1, b1, a0 * b0))


@_jit
def as_index(i):
    """An index as ``uint64``: numba then skips the negative-index wraparound (supports are checked
    to lie in ``[0, n)``), which about a quarter of the scatter's and gather's time went to."""
    return np.uint64(i)
