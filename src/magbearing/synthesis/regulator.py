"""Output regulation: the regulator (Francis) equations and the harmonic exosystem.

Regulator equations for x' = A x + B u + P w, e = C x + Q w, w' = S w (or their discrete
form x+ = A x + B u + P w, w+ = S w, which have the same algebra):

    Pi S = A Pi + B Gamma + P,     0 = C Pi + Q.

Vectorized (column-major vec), the unknowns vec(Pi), vec(Gamma) solve

    [ S^T (x) I_n - I_s (x) A    -I_s (x) B ] [vec Pi   ]   [ vec P  ]
    [ I_s (x) C                    0        ] [vec Gamma] = [-vec Q  ].

A solution exists for every P, Q exactly when no eigenvalue of S is a transmission zero
of (A, B, C) (Hautus); at such a resonance the linear system is singular and the solver
refuses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from magbearing.synthesis.place import DesignError


@dataclass(frozen=True)
class RegulatorSolution:
    Pi: np.ndarray
    Gamma: np.ndarray
    relative_residual: float


def solve_regulator_equations(A, B, C, P, Q, S, *, rtol: float = 1e-10) -> RegulatorSolution:
    """Solve Pi S = A Pi + B Gamma + P, 0 = C Pi + Q; refuse when no solution exists."""
    A, B, C, P, Q, S = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, P, Q, S))
    n, m, p, s = A.shape[0], B.shape[1], C.shape[0], S.shape[0]
    if B.shape[0] != n or C.shape[1] != n or P.shape != (n, s) or Q.shape != (p, s):
        raise DesignError("regulator equations: inconsistent matrix sizes")
    # time scaling (multiply the first equation by tau) for conditioning: same Pi, Gamma
    tau = 1.0 / max(np.abs(np.linalg.eigvals(S)).max(), np.linalg.norm(A, 2), 1e-300)
    tau = tau if np.isfinite(tau) and tau > 0 else 1.0
    In, Is = np.eye(n), np.eye(s)
    top = tau * np.hstack([np.kron(S.T, In) - np.kron(Is, A), -np.kron(Is, B)])
    bottom = np.hstack([np.kron(Is, C), np.zeros((p * s, m * s))])
    M = np.vstack([top, bottom])
    rhs = np.concatenate([tau * P.ravel(order="F"), -Q.ravel(order="F")])
    sv = np.linalg.svd(M, compute_uv=False)
    if M.shape[0] > M.shape[1] or sv[-1] <= 1e-12 * sv[0]:
        # not uniquely solvable: try least squares and accept only an exact solution
        sol, *_ = np.linalg.lstsq(M, rhs, rcond=None)
    else:
        sol = np.linalg.solve(M, rhs)
    Pi = sol[:n * s].reshape((n, s), order="F")
    Gam = sol[n * s:].reshape((m, s), order="F")
    r1 = Pi @ S - A @ Pi - B @ Gam - P
    r2 = C @ Pi + Q
    # relative to the largest term of the equations (a backward error)
    scale = max(np.linalg.norm(Pi @ S), np.linalg.norm(A @ Pi), np.linalg.norm(B @ Gam),
                np.linalg.norm(P), np.linalg.norm(Q), 1e-300)
    res = float(np.sqrt(np.linalg.norm(r1) ** 2 + np.linalg.norm(r2) ** 2) / scale)
    if not res < rtol:
        raise DesignError(
            "regulator equations: no solution (an exosystem frequency coincides with a "
            f"transmission zero of the plant; relative residual {res:.2e})")
    return RegulatorSolution(Pi=Pi, Gamma=Gam, relative_residual=res)


def harmonic_exosystem(omega: float, harmonics, *, constant: bool = True) -> np.ndarray:
    """S(omega): one 2x2 block k omega [[0, -1], [1, 0]] per harmonic k, then a zero (the
    constant mode) when ``constant``. State order per block: (w_c, w_s) with
    w_c' = -k omega w_s, w_s' = k omega w_c, as in the paper's (15)."""
    ks = list(harmonics)
    s = 2 * len(ks) + (1 if constant else 0)
    S = np.zeros((s, s))
    for j, k in enumerate(ks):
        S[2 * j, 2 * j + 1] = -k * omega
        S[2 * j + 1, 2 * j] = k * omega
    return S


def check_harmonics(harmonics, *, where: str = "controller.harmonics") -> tuple[int, ...]:
    ks = tuple(int(k) for k in harmonics)
    if not 1 <= len(ks) <= 8:
        raise DesignError(f"{where}: {list(ks)}; allowed: 1 to 8 harmonics")
    if len(set(ks)) != len(ks):
        raise DesignError(f"{where}: {list(ks)} lists a harmonic twice; allowed: distinct integers")
    if any(k < 1 or k > 32 for k in ks):
        raise DesignError(f"{where}: {list(ks)}; allowed: integers 1 to 32")
    return ks
