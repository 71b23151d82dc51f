"""Discrete controller = state feedback + reduced-order (current) observer.

Design model z_{k+1} = Phi z_k + Gamma nu_k, partitioned into states read by the sensors
(``measured``), states the controller itself knows exactly (``memory``: the previous input
when a computation delay is modelled, updated as mem+ = nu) and states to estimate
(``unmeasured``). With M = measured + memory and the estimate z_u^ = q + G y_M, the
observer error obeys e+ = (Phi_uu - G Phi_Mu) e, and the controller is the state-space
system (inputs y_m, outputs [nu, selected estimates])

    xi = [q; mem],  xi+ = Ac xi + Bc y_m,  [nu; z_u^(sel)] = Cc xi + Dc y_m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from magbearing.design.place import DesignError, place


@dataclass(frozen=True)
class ObserverControllerMatrices:
    """State-space matrices of the combined state-feedback and reduced-observer controller."""

    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray
    G: np.ndarray                 # observer gain (unmeasured x (measured + memory))
    observer_achieved: np.ndarray  # eig(Phi_uu - G Phi_Mu)


def observer_gain(Phi, measured, memory, unmeasured, poles_z, *, what="observer_poles"):
    """G placing eig(Phi_uu - G Phi_Mu) at ``poles_z``; returns (G, achieved)."""
    M = list(measured) + list(memory)
    Phi_uu = Phi[np.ix_(unmeasured, unmeasured)]
    Phi_Mu = Phi[np.ix_(M, unmeasured)]
    pl = place(Phi_uu.T, Phi_Mu.T, poles_z, what=what)
    return pl.K.T, pl.achieved


def observer_controller(Phi, Gamma, K, G, measured, memory, unmeasured, estimate_out):
    """Assemble the controller matrices; K follows nu = K z (closed loop Phi + Gamma K).

    ``estimate_out`` lists the indices (into z) of the unmeasured states to output.
    """
    Phi = np.asarray(Phi, float)
    Gamma = np.asarray(Gamma, float).reshape(-1, 1)
    K = np.asarray(K, float).reshape(1, -1)
    meas, mem, unm = list(measured), list(memory), list(unmeasured)
    M = meas + mem
    nm, nk, nu_ = len(meas), len(mem), len(unm)
    if nk > 1:
        raise DesignError("observer partition: at most one memory state (one-sample delay)")
    if sorted(M + unm) != list(range(Phi.shape[0])):
        raise DesignError("observer partition: measured, memory and unmeasured must cover the state")
    F = Phi[np.ix_(unm, unm)] - G @ Phi[np.ix_(M, unm)]
    E = Phi[np.ix_(unm, M)] - G @ Phi[np.ix_(M, M)]
    H = Gamma[unm] - G @ Gamma[M]
    Ku, KM = K[:, unm], K[:, M]
    Dnu = KM + Ku @ G                           # nu = Ku q + Dnu y_M
    Bq = F @ G + E + H @ Dnu                    # q+ = (F + H Ku) q + Bq y_M
    nxi = nu_ + nk
    Ac = np.zeros((nxi, nxi))
    Bc = np.zeros((nxi, nm))
    Ac[:nu_, :nu_] = F + H @ Ku
    Ac[:nu_, nu_:] = Bq[:, nm:]
    Bc[:nu_, :] = Bq[:, :nm]
    Ac[nu_:, :nu_] = np.repeat(Ku, nk, axis=0)
    Ac[nu_:, nu_:] = np.repeat(Dnu[:, nm:], nk, axis=0)
    Bc[nu_:, :] = np.repeat(Dnu[:, :nm], nk, axis=0)
    sel = [unm.index(i) for i in estimate_out]
    Cc = np.zeros((1 + len(sel), nxi))
    Dc = np.zeros((1 + len(sel), nm))
    Cc[0, :nu_] = Ku
    Cc[0, nu_:] = Dnu[:, nm:]
    Dc[0] = Dnu[:, :nm]
    for r, j in enumerate(sel, start=1):
        Cc[r, j] = 1.0
        Cc[r, nu_:] = G[j, nm:]
        Dc[r] = G[j, :nm]
    achieved = np.linalg.eigvals(F)
    return ObserverControllerMatrices(Ac=Ac, Bc=Bc, Cc=Cc, Dc=Dc, G=G, observer_achieved=achieved)
