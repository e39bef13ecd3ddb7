"""A 3 x 3 symmetric eigen-solver in numba (cyclic Jacobi); its :data:`JIT` also compiles the greedy kernels.

:func:`eigh3` is ``np.linalg.eigh`` of a stack of symmetric 3 x 3 matrices: its eigenvalues equal
LAPACK's to about 1e-15 of the largest, in ascending order; its eigenvectors are orthonormal to
about 1e-15 and equal LAPACK's up to sign where their eigenvalue is well separated (where it is
not, any basis of the eigenspace is an answer, and LAPACK's and this one's differ).  About 0.1 to
0.2 us a matrix against about 1 us for numpy's batched ``eigh`` of 3 x 3 matrices.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import Jit

__all__ = ["JIT", "eigh3", "eigh3_into", "JACOBI_SWEEPS"]

JIT = Jit(contract=True)
#: Jacobi sweeps of :func:`eigh3` at most (a 3 x 3 matrix converges in 4 to 6).
JACOBI_SWEEPS = 30


@JIT
def eigh3_into(a, V, w):
    """Eigen-decomposition of the symmetric 3 x 3 ``a`` (overwritten) by cyclic Jacobi rotations.

    ``w`` (3,) gets the eigenvalues in ascending order and the columns of ``V`` (3, 3) the
    eigenvectors.  A rotation is skipped once its off-diagonal entry no longer changes the two
    diagonal entries it would mix (the stopping rule of Numerical Recipes' ``jacobi``).
    """
    for i in range(3):
        for j in range(3):
            V[i, j] = 1.0 if i == j else 0.0
    for _ in range(JACOBI_SWEEPS):
        if a[0, 1] == 0.0 and a[0, 2] == 0.0 and a[1, 2] == 0.0:
            break
        for p, q, r in ((0, 1, 2), (0, 2, 1), (1, 2, 0)):
            apq = a[p, q]
            if apq == 0.0:
                continue
            app, aqq = a[p, p], a[q, q]
            g = 100.0 * abs(apq)
            if abs(app) + g == abs(app) and abs(aqq) + g == abs(aqq):
                a[p, q] = a[q, p] = 0.0
                continue
            theta = (aqq - app) / (2.0 * apq)
            if abs(theta) > 1e150:
                t = 0.5 / theta
            else:
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
            c = 1.0 / math.sqrt(t * t + 1.0)
            s = t * c
            a[p, p] = app - t * apq
            a[q, q] = aqq + t * apq
            a[p, q] = a[q, p] = 0.0
            arp, arq = a[r, p], a[r, q]
            a[r, p] = a[p, r] = c * arp - s * arq
            a[r, q] = a[q, r] = s * arp + c * arq
            for i in range(3):
                vp, vq = V[i, p], V[i, q]
                V[i, p] = c * vp - s * vq
                V[i, q] = s * vp + c * vq
    # ascending order (a 3-element insertion sort of the columns)
    for i in range(3):
        w[i] = a[i, i]
    for i in range(1, 3):
        j = i
        while j > 0 and w[j - 1] > w[j]:
            w[j - 1], w[j] = w[j], w[j - 1]
            for k in range(3):
                V[k, j - 1], V[k, j] = V[k, j], V[k, j - 1]
            j -= 1


@JIT
def eigh3(A):
    """``np.linalg.eigh`` of a stack of symmetric 3 x 3 matrices (g, 3, 3): ``(w (g, 3), V (g, 3, 3))``."""
    g = A.shape[0]
    w = np.empty((g, 3))
    V = np.empty((g, 3, 3))
    a = np.empty((3, 3))
    for k in range(g):
        for i in range(3):
            for j in range(3):
                a[i, j] = A[k, i, j]
        eigh3_into(a, V[k], w[k])
    return w, V

