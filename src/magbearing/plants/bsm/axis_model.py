"""Discrete design model of one slice-motor axis under the held linearizing feedback.

In continuous time the linearizing feedback turns each axis into the chain of
integrators z = [position, acceleration, velocity], z''' = nu (the paper's (9)). A DSP holds
the voltage u_k = alpha(x_k) + beta nu_k over a sample, so the sampled plant is not the
sampled chain: R i and the back-EMF change during the hold. The exact sampled model of one
axis, at c_s = 0 where the axes decouple exactly (the c_s part of the hold error is orders
of magnitude smaller), is obtained by discretizing the physical axis

    L i' = u - R i - k_i v,  p' = v,  m v' = k_i i + k_s p + m (P w),  w' = S w

with the held input u = R i + beta nu~ (the velocity part of alpha, alpha_v v^, is moved
into the input: nu~ = nu + (alpha_v / beta) v^ with alpha_v = k_i - L k_s / k_i), then
transforming to z = T x, a = (k_i i + k_s p) / m. The controller designs nu~ and outputs
nu = nu~ - (alpha_v / beta) v^, which is exactly what the compiled step combines with the
full alpha. Without parameters the ideal sampled chain is returned (the paper's model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from magbearing.plants.bsm.params import BSMParams

CHAIN_A = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
CHAIN_B = np.array([[0.0], [1.0], [0.0]])
CHAIN_C = np.array([[1.0, 0.0, 0.0]])
POSITION, ACCELERATION, VELOCITY = 0, 1, 2


@dataclass(frozen=True)
class PhysicalAxis:
    """One bearing axis at c_s = 0 in x = [i (A), position (m), velocity (m/s)], voltage
    input u (V): x' = A x + B u; ``T`` maps x to the design coordinates [p, a, v] with
    a = (k_i i + k_s p) / m; u = R i + alpha_v v^ + beta nu is the linearizing feedback."""

    A: np.ndarray
    B: np.ndarray
    T: np.ndarray
    beta: float          # V s^3/m
    alpha_v: float       # V s/m
    R: float             # ohm


def physical_axis(p: BSMParams) -> PhysicalAxis:
    return PhysicalAxis(
        A=np.array([[-p.R / p.L, 0.0, -p.k_i / p.L], [0.0, 0.0, 1.0],
                    [p.k_i / p.mass, p.k_s / p.mass, 0.0]]),
        B=np.array([[1.0 / p.L], [0.0], [0.0]]),
        T=np.array([[0.0, 1.0, 0.0], [p.k_i / p.mass, p.k_s / p.mass, 0.0], [0.0, 0.0, 1.0]]),
        beta=p.mass * p.L / p.k_i, alpha_v=p.k_i - p.L * p.k_s / p.k_i, R=p.R)


@dataclass(frozen=True)
class AxisModel:
    """z+ = Phi z + Gam nu~ + Pd w, w+ = Sd w; nu = nu~ - nu_offset @ z^."""

    Phi: np.ndarray
    Gam: np.ndarray
    Pd: np.ndarray
    Sd: np.ndarray
    nu_offset: np.ndarray      # (1, 3), acts on the estimate [p, a, v]
    exact_hold: bool
    Phi_open: np.ndarray       # Phi without the held current feedback (for a delayed input)
    held_feedback: np.ndarray  # (1, 3): held input / beta = held_feedback z + nu~


def axis_model(ts: float, S: np.ndarray | None = None, params: BSMParams | None = None
               ) -> AxisModel:
    """The discrete axis model with the exosystem S (s x s; None: no disturbance model)."""
    S = np.zeros((0, 0)) if S is None else np.asarray(S, float)
    s = S.shape[0]
    if params is None:
        A, B = CHAIN_A, CHAIN_B
        P = np.zeros((3, s))
        P[VELOCITY, :] = 1.0
        T = np.eye(3)
        fb = np.zeros((1, 3))
        beta, alpha_v = 1.0, 0.0
    else:
        ax = physical_axis(params)
        A, B, T, beta, alpha_v = ax.A, ax.B, ax.T, ax.beta, ax.alpha_v
        P = np.zeros((3, s))
        P[2, :] = 1.0
        fb = np.array([[ax.R, 0.0, 0.0]])          # the held part of alpha that uses i
    n = 3 + s + 1
    M = np.zeros((n, n))
    M[:3, :3], M[:3, 3:3 + s], M[3:3 + s, 3:3 + s], M[:3, -1:] = A, P, S, B
    E = expm(M * ts)
    Phi_x = E[:3, :3] + E[:3, -1:] @ fb
    Gam_x = E[:3, -1:] * beta
    Tinv = np.linalg.inv(T)
    nu_offset = np.zeros((1, 3))
    nu_offset[0, VELOCITY] = alpha_v / beta
    return AxisModel(Phi=T @ Phi_x @ Tinv, Gam=T @ Gam_x, Pd=T @ E[:3, 3:3 + s],
                     Sd=E[3:3 + s, 3:3 + s], nu_offset=nu_offset, exact_hold=params is not None,
                     Phi_open=T @ E[:3, :3] @ Tinv, held_feedback=fb @ Tinv / beta)


def delayed(model: AxisModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Phi, Gam, Pd) of the model with a one-sample computation delay: the state gains
    the held input m (nu units), z+ = Phi_open z + Gam m + Pd w, m+ = held_feedback z + nu~."""
    s = model.Pd.shape[1]
    Phi = np.block([[model.Phi_open, model.Gam], [model.held_feedback, np.zeros((1, 1))]])
    Gam = np.array([[0.0], [0.0], [0.0], [1.0]])
    Pd = np.vstack([model.Pd, np.zeros((1, s))])
    return Phi, Gam, Pd
