"""Force allocation of the EMS wheel: the wrench b = (f_z + m g, T_x, T_y) to four
attraction forces f >= 0 with A f = b (eqs. (8), (9) of Park et al.).

A = [[1, 1, 1, 1], [0, W, 0, -W], [-W, 0, W, 0]] has full row rank; A A^T =
diag(4, 2 W^2, 2 W^2), so the minimum-norm solution is ``A^T (A A^T)^-1 b``, the paper's
closed form (13) (the paper calls it "least squares"; it is the exact minimum-norm
solution). Its null space is spanned by n = [1, -1, 1, -1].

Magnets only pull. :func:`allocate` returns, in this order of preference:

0. the minimum-norm solution (13) when it is nonnegative;
1. else the nonnegative exact solution of least norm, f = f0 + a n with a the value
   nearest 0 in [max(-f0_1, -f0_3), min(f0_2, f0_4)] (f0 is orthogonal to n, so
   |f|^2 = |f0|^2 + 4 a^2); it exists iff b_1 >= (|T_x| + |T_y|) / W;
2. else the nonnegative least-squares solution of the scaled problem
   min |S (A f - b)|, S = diag(1, 1/W, 1/W) (torque errors weighed as forces at radius W),
   found exactly by enumerating the supports (the problem has 4 unknowns).

The C twin is ``NAME_allocate`` in ``templates/ems_alloc.c.inc.j2``, part of every generated EMS step.
"""

from __future__ import annotations

import itertools

import numpy as np

PLAIN, SHIFTED, NNLS = 0, 1, 2
NULL_VECTOR = (1.0, -1.0, 1.0, -1.0)
TIE = 1e-12        # relative tie tolerance of the NNLS residuals


def allocation_matrix(w_e: float) -> np.ndarray:
    """A of eq. (9) (magnets E1..E4 at (W,0), (0,W), (-W,0), (0,-W))."""
    return np.array([[1.0, 1.0, 1.0, 1.0], [0.0, w_e, 0.0, -w_e], [-w_e, 0.0, w_e, 0.0]])


def min_norm(b, w_e: float) -> list[float]:
    """Closed form (13): f = A^+ b."""
    b1, tx, ty = (float(v) for v in b)
    q = 0.25 * b1
    return [q - 0.5 * ty / w_e, q + 0.5 * tx / w_e, q + 0.5 * ty / w_e, q - 0.5 * tx / w_e]


def nonnegative_exists(b, w_e: float) -> bool:
    """A f = b has a solution f >= 0 iff b_1 >= (|T_x| + |T_y|) / W."""
    b1, tx, ty = (float(v) for v in b)
    return b1 >= (abs(tx) + abs(ty)) / w_e


def _nnls_scaled(bs: list[float]) -> list[float]:
    """min |A_s f - bs| over f >= 0, A_s = S A with columns [1,0,-1], [1,1,0], [1,0,1],
    [1,-1,0]: the best of the least-squares solutions on every support of size 1..3 that
    are nonnegative (the optimum has one of them as its support)."""
    cols = ((1.0, 0.0, -1.0), (1.0, 1.0, 0.0), (1.0, 0.0, 1.0), (1.0, -1.0, 0.0))
    best_f, best_r, best_n = [0.0] * 4, bs[0] * bs[0] + bs[1] * bs[1] + bs[2] * bs[2], 0.0
    for size in (1, 2, 3):
        for sup in itertools.combinations(range(4), size):
            # normal equations G c = h on the support
            G = [[sum(cols[a][r] * cols[c][r] for r in range(3)) for c in sup] for a in sup]
            h = [sum(cols[a][r] * bs[r] for r in range(3)) for a in sup]
            sol = _solve_small(G, h)
            if sol is None or min(sol) < 0.0:
                continue
            f = [0.0] * 4
            for a, v in zip(sup, sol):
                f[a] = v
            res = [bs[r] - sum(cols[j][r] * f[j] for j in range(4)) for r in range(3)]
            rr = res[0] * res[0] + res[1] * res[1] + res[2] * res[2]
            nn = f[0] * f[0] + f[1] * f[1] + f[2] * f[2] + f[3] * f[3]
            tol = TIE * best_r
            if rr < best_r - tol or (rr <= best_r + tol and nn < best_n):
                best_f, best_r, best_n = f, rr, nn
    return best_f


def _solve_small(G: list[list[float]], h: list[float]) -> list[float] | None:
    """Gaussian elimination with partial pivoting for n <= 3 (same steps as the C twin)."""
    n = len(h)
    a = [row[:] + [h[i]] for i, row in enumerate(G)]
    for c in range(n):
        piv = max(range(c, n), key=lambda r: abs(a[r][c]))
        if abs(a[piv][c]) < 1e-14:
            return None
        a[c], a[piv] = a[piv], a[c]
        for r in range(c + 1, n):
            m = a[r][c] / a[c][c]
            for k in range(c, n + 1):
                a[r][k] -= m * a[c][k]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        s = a[r][n]
        for k in range(r + 1, n):
            s -= a[r][k] * x[k]
        x[r] = s / a[r][r]
    return x


def allocate(b, w_e: float) -> tuple[list[float], int]:
    """Nonnegative forces for the wrench b and which case applied (PLAIN, SHIFTED, NNLS)."""
    f0 = min_norm(b, w_e)
    if min(f0) >= 0.0:
        return f0, PLAIN
    lo = max(-f0[0], -f0[2])
    hi = min(f0[1], f0[3])
    if lo <= hi:
        a = lo if lo > 0.0 else (hi if hi < 0.0 else 0.0)
        f = [f0[j] + a * NULL_VECTOR[j] for j in range(4)]
        return [v if v > 0.0 else 0.0 for v in f], SHIFTED
    b1, tx, ty = (float(v) for v in b)
    return _nnls_scaled([b1, tx / w_e, ty / w_e]), NNLS


def wrench(f, w_e: float) -> np.ndarray:
    """A f: (sum f, T_x, T_y) [N, N m, N m]."""
    return allocation_matrix(w_e) @ np.asarray(f, float)
