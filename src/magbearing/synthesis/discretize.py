"""Exact zero-order-hold discretization."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm


def zoh(A, B, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gamma) of x_{k+1} = Phi x_k + Gamma u_k for u held over [t_k, t_k + ts).

    Computed as the matrix exponential of the block matrix [[A, B], [0, 0]] * ts.
    """
    A = np.atleast_2d(np.asarray(A, float))
    B = np.asarray(B, float)
    B = B.reshape(A.shape[0], B.size // max(A.shape[0], 1))      # (n, 0) for no input
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * ts)
    return E[:n, :n], E[:n, n:]
