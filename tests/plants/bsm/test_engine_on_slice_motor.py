"""The engine contract on a compiled kit plant with a closed form: the bearingless slice
motor at rest (omega = 0, phi = 0, drive voltage 0), where the bearing axes are linear,

    L i' = u - R i - k_i v,   m v' = k_i i + k_s (1 +- c_s) r,

on both engines: RK4 order and the solve_ivp oracle (clause 5), touchdown time from the
cosh solution (clause 6). The generic clauses are in tests/unit/test_engine_contract.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from engine_loop import (ENGINES, IntegrationCase, check_rk4_order_and_oracle,
                         held_input_solution, run)
from magbearing.plants.bsm.model import BSMPlantInputs, bsm_plant_model
from magbearing.plants.bsm.params import default_bsm_params
from magbearing.sim.plant import PlantModel


def bsm_at_rest(**overrides) -> PlantModel:
    return bsm_plant_model(BSMPlantInputs(default_bsm_params(**overrides)))


def bsm_at_rest_matrices(p) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the slice motor linearized exactly at omega = 0, phi = 0, i_m = 0, u_m = 0.

    State [i_x, i_y, i_m, x, y, phi, v_x, v_y, omega]; with omega = 0 and i_m = u_m = 0
    the drive states stay 0 (the load term omega|omega| vanishes identically), phi stays
    0, and cos 2phi = 1, sin 2phi = 0 make the bearing part linear.
    """
    A = np.zeros((9, 9))
    B = np.zeros((9, 3))
    for ax, (i, r, v) in enumerate(((0, 3, 6), (1, 4, 7))):
        stiff = p.k_s * (1 + p.c_s if ax == 0 else 1 - p.c_s)
        A[i, i], A[i, v], B[i, ax] = -p.R / p.L, -p.k_i / p.L, 1 / p.L
        A[r, v] = 1.0
        A[v, i], A[v, r] = p.k_i / p.mass, stiff / p.mass
    A[2, 2], A[2, 8], B[2, 2] = -p.R_A / p.L_A, -p.k_emf / p.L_A, 1 / p.L_A
    A[5, 8] = 1.0
    A[8, 2] = p.k_torque / p.inertia
    return A, B


def bsm_at_rest_case() -> IntegrationCase:
    """The slice motor at rest, coils driven by held voltages; exact solution by expm."""
    plant = bsm_at_rest()
    A, B = bsm_at_rest_matrices(plant.params.params)
    x0 = (0.0, 0.0, 0.0, 1e-4, -5e-5, 0.0, 0.0, 0.0, 0.0)
    u = (0.3, -0.2, 0.0)
    # 4 ms: before touchdown (about 5.7 ms), radial position stays below the clearance
    return IntegrationCase(plant, x0, u, ts=2e-4, t_end=4e-3,
                           exact=lambda t: held_input_solution(A, B, u, np.array(x0), t))


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("case", [bsm_at_rest_case], ids=["bsm_at_rest"])
def test_clause5_rk4_order_and_solve_ivp_oracle(engine, case):
    """``substeps`` RK4 steps of Ts/substeps: 4th order; solve_ivp: the tight oracle."""
    check_rk4_order_and_oracle(case(), engine)


@pytest.mark.parametrize("engine", ENGINES)
def test_clause6_touchdown_time_from_cosh(engine):
    """Slice motor at rest, no current: x = x0 cosh(w t), w = sqrt(k_s/m); touchdown at
    x = clearance, T = acosh(clearance/x0)/w.

    With c_s = 0 the axes decouple, y stays 0. The coil current is driven only by the
    back-EMF, |i| <= k_i max|v| / R, so its force k_i i <= k_i^2 * 0.16 m/s / 1.5 ohm
    ~ 1e-13 N against k_s x >= 1 N: a relative 1e-13, negligible. RK4 with w h = 0.008
    errs by ~(w h)^4 w T / 120 ~ 1e-10 in relative x, i.e. ~1e-13 s in time.
    What remains is the linear interpolation of the concave g = c - x0 cosh(w t) over
    the step [t_a, t_a + h] holding T: the chord lies below g, so the interpolated time
    is early, by at most h^2 max|g''| / (8 min|g'|) = h^2 w cosh(w(T+h)) / (8 sinh(w(T-h)))
    (2.6e-8 s here), and it is the root of the chord of the exact g over that step.
    """
    p = default_bsm_params(c_s=0.0, k_i=1e-6)
    ts, substeps, x0 = 1e-4, 4, 1e-4
    w, h = math.sqrt(p.k_s / p.mass), ts / substeps
    T = math.acosh(p.clearance / x0) / w
    interp_bound = h**2 * w * math.cosh(w * (T + h)) / (8 * math.sinh(w * (T - h)))
    numeric_tol = 1e-11                                   # s, RK4 and back-EMF, with margin
    res = run(bsm_at_rest(c_s=0.0, k_i=1e-6), None, engine, ts=ts, t_end=0.02,
              x0=[0, 0, 0, x0, 0, 0, 0, 0, 0], substeps=substeps, controller_on=False,
              u_init=[0.0, 0.0, 0.0])
    assert res.status == "touchdown"
    assert "touchdown" in res.message
    assert T - interp_bound - numeric_tol <= res.t_end <= T + numeric_tol, (res.t_end, T)
    t_a = math.floor(T / h) * h                           # T / h = 289.97: not at a boundary

    def g(t):
        return p.clearance - x0 * math.cosh(w * t)

    t_chord = t_a + h * g(t_a) / (g(t_a) - g(t_a + h))
    assert abs(res.t_end - t_chord) < numeric_tol, (res.t_end, t_chord)
    assert res.t[-1] <= res.t_end < res.t[-1] + ts
