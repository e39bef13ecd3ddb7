"""What every kernel module shares: its cached ``numba.njit`` (:class:`Jit`), the FMA intrinsic
(:func:`fma`, :func:`dot3`) and the index cast (:func:`as_index`)."""

from __future__ import annotations

from typing import Any, Callable

import llvmlite.ir as llvm_ir
import numba
import numpy as np
from numba.core import cgutils, types
from numba.extending import intrinsic

__all__ = ["Jit", "fma", "dot3", "as_index"]


class Jit:
    """A kernel module's decorator: ``numba.njit(cache=True, nogil=True, error_model="numpy")``.

    ``contract``: also ``fastmath={"contract"}`` (a multiply and an add may fuse into one FMA);
    modules whose sums must follow numpy's roundings leave it off.  Where numba finds no writable
    cache folder the kernel compiles without a cache and :attr:`cached` turns False (then every
    process compiles it again).
    """

    def __init__(self, contract: bool = False):
        self.options: dict[str, Any] = {"nogil": True, "error_model": "numpy"}
        if contract:
            self.options["fastmath"] = {"contract"}
        self.cached = True

    def __call__(self, fn: Callable) -> Any:
        try:
            return numba.njit(cache=True, **self.options)(fn)
        except RuntimeError:  # numba: "cannot cache function ...: no locator available"
            self.cached = False
            return numba.njit(cache=False, **self.options)(fn)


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
