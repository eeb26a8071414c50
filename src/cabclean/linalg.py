"""Products of small matrices and vectors for the kernels, written as loops (issue 14).

In a kernel, Numba hands ``A @ B`` to BLAS. At the control step's sizes (3, 6, an arm's 6 or 7
joints) the call costs more than the product itself: a 6 x 6 by 6 x 6 product takes about
150 ns through BLAS and 30 ns as a loop, and a step makes some thirty of them. The kernels of
the control step use these; code outside the kernels keeps ``@``. Each takes any layout (a
column, a transposed view: ``mat_vec(R_0a.T, v)`` is ``R_0a^T v``, a vector in frame a's
axes), so no operand needs a contiguous copy first.
"""

from __future__ import annotations

import numpy as np

from cabclean.jit import kernel


@kernel(inline=True)
def dot(a: np.ndarray, b: np.ndarray) -> float:
    """``a . b`` of two vectors of one length."""
    total = 0.0
    for k in range(a.shape[0]):
        total += a[k] * b[k]
    return total


@kernel(inline=True)
def mat_vec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``A x`` for ``A`` (m, n) and ``x`` (n,)."""
    m, n = A.shape
    y = np.empty(m)
    for i in range(m):
        total = 0.0
        for k in range(n):
            total += A[i, k] * x[k]
        y[i] = total
    return y


@kernel(inline=True)
def mat_mat(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A B`` for ``A`` (m, l) and ``B`` (l, n)."""
    m, l_ = A.shape
    n = B.shape[1]
    C = np.zeros((m, n))
    for i in range(m):
        for k in range(l_):
            a = A[i, k]
            for j in range(n):
                C[i, j] += a * B[k, j]
    return C
