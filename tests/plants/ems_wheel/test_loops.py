"""Discrete loop analysis of the EMS wheel: the plant seen by the PID, margins
(python-control against an independent computation), closed-loop poles against the
simulated nonlinear loop, the paper's gains, the tuner."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from magbearing.design.pid import PIDGains, pid_tf_coeffs
from magbearing.design.place import DesignError
from magbearing.plants.ems_wheel.controller import (EMSControllerForm, EMSControllerState,
                                                   EMSControllerTwin)
from magbearing.plants.ems_wheel.loops import (closed_loop_poles, loop_models,
                                              loop_transfer_function, margins_control,
                                              margins_dense, tune_loops, verdict)
from magbearing.plants.ems_wheel.model import (EMSPlantInputs, levitated_state,
                                              levitation_point, output, rhs)
from magbearing.plants.ems_wheel.params import default_ems_params

P = default_ems_params()
TS, Z_REF = 1e-3, 3e-4
PAPER = {"z": PIDGains(1000.0, 5000.0, 100.0), "phi": PIDGains(20.0, 8.33, 0.013),
         "theta": PIDGains(20.0, 8.33, 0.013)}
PM_TOL_DEG = 1e-3           # control.margin vs dense grid
GM_TOL_DB = 1e-3
POLE_TOL = 2e-6             # analysis poles vs eigenvalues of the simulated one-sample map


def _loops(delay=False, amplifier="lag"):
    return loop_models(P, Z_REF, ts=TS, delay=delay, amplifier=amplifier)


def test_plant_seen_by_the_pid_has_the_closed_form():
    """Ideal amplifier: P(z) = (cosh(w0 Ts) - 1)(z + 1) / (K (z - 1)(z - cosh(w0 Ts)))."""
    for loop in _loops(amplifier="ideal").values():
        c = math.cosh(loop.omega0 * TS)
        w = np.geomspace(0.1, 3000.0, 50)
        z = np.exp(1j * w * TS)
        want = (c - 1) * (z + 1) / (loop.stiffness * (z - 1) * (z - c))
        assert_allclose(loop.response(w), want, rtol=1e-9)


@pytest.mark.parametrize("delay", [False, True])
@pytest.mark.parametrize("amplifier", ["ideal", "lag"])
def test_control_margins_agree_with_the_dense_grid(delay, amplifier):
    loops = _loops(delay, amplifier)
    tuned = {n: t.gains for n, t in tune_loops(loops, phase_margin_deg=20.0,
                                                 gain_margin_db=3.0).items()}
    for gains in (PAPER, tuned):
        for name in ("z", "phi"):
            a = margins_control(loops[name], gains[name])
            b = margins_dense(loops[name], gains[name])
            assert a.phase_margin_deg == pytest.approx(b.phase_margin_deg, abs=PM_TOL_DEG)
            assert a.crossover_rad_s == pytest.approx(b.crossover_rad_s, rel=1e-6)
            for key in ("gain_margin_db", "gain_margin_lower_db"):
                va, vb = getattr(a, key), getattr(b, key)
                assert (va == vb) if math.isinf(vb) else va == pytest.approx(vb, abs=GM_TOL_DB)


def test_one_margin_by_hand_from_closed_forms():
    """Paper z loop, ideal amplifier: L = C(z) P(z) from the two closed forms, crossover by
    bisection on |L| = 1 -- no python-control, no state space."""
    loop = _loops(amplifier="ideal")["z"]
    g = PAPER["z"]
    c = math.cosh(loop.omega0 * TS)

    def L(w):
        z = complex(math.cos(w * TS), math.sin(w * TS))
        C = g.kp + g.ki * TS * z / (z - 1) + g.kd * (z - 1) / (TS * z)
        return C * (c - 1) * (z + 1) / (loop.stiffness * (z - 1) * (z - c))

    lo, hi = 50.0, 200.0            # |L(lo)| > 1 > |L(hi)| on this branch
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if abs(L(mid)) > 1 else (lo, mid)
    pm = math.degrees(math.atan2(L(lo).imag, L(lo).real)) + 180.0
    assert margins_control(loop, g).phase_margin_deg == pytest.approx(pm, abs=1e-6)
    assert pm == pytest.approx(67.28, abs=0.01)


def test_closed_loop_poles_agree_with_python_control():
    import control

    for delay in (False, True):
        loop = _loops(delay)["phi"]
        L = loop_transfer_function(loop, PAPER["phi"])
        cl = control.feedback(control.ss(L), 1).poles()
        mine = closed_loop_poles(loop, PAPER["phi"])
        mine = mine[np.abs(mine) > 1e-9]
        assert_allclose(np.sort_complex(cl[np.abs(cl) > 1e-9]), np.sort_complex(mine),
                        rtol=1e-6, atol=1e-9)


def test_pid_transfer_function_is_what_the_controller_runs():
    """The twin's PID output for an error sequence equals lfilter with C(z)."""
    from scipy.signal import lfilter

    g = PIDGains(23.0, 410.0, 0.31, 4e-4)
    form = _form({n: g for n in ("z", "phi", "theta")}, derivative="error")
    twin = EMSControllerTwin(form)
    state = twin.init()
    rng = np.random.default_rng(5)
    phi = rng.normal(size=300) * 1e-4
    e = []
    for k, v in enumerate(phi):
        y = output(0.0, [Z_REF, v, 0.0], None, EMSPlantInputs(P))
        _, state, _ = twin.step(k * TS, y, state)
        e.append(-v)
        if k == 0:
            u0 = state.u_dem[1]
    num, den = pid_tf_coeffs(g, TS)
    want = lfilter(num / den[0], den / den[0], e)
    # the twin starts with e_prev = e_0 (no derivative kick); lfilter with e_-1 = 0
    kick = g.kd * e[0] / (g.tf + TS)
    assert u0 == pytest.approx(want[0] - kick, rel=1e-12)
    y0 = output(0.0, [Z_REF, 0.0, 0.0], None, EMSPlantInputs(P))
    _, state, _ = twin.step(0.0, y0, twin.init())         # start from e = 0
    got = []
    for k, v in enumerate(phi):
        _, state, _ = twin.step((k + 1) * TS,
                                output(0.0, [Z_REF, v, 0.0], None, EMSPlantInputs(P)), state)
        got.append(state.u_dem[1])
    assert_allclose(got, want, rtol=1e-9, atol=1e-15)


def _form(gains, *, derivative="measurement"):
    n = ("z", "phi", "theta")
    return EMSControllerForm(
        ts=TS, mass=P.mass, gravity=P.gravity, k_mag=P.k_mag, magnet_radius=P.magnet_radius,
        sensor_offset=P.sensor_offset, gap_rest=P.gap_rest, sensor_gap_rest=P.sensor_gap_rest,
        current_limit=P.current_limit, ref=(Z_REF, 0.0, 0.0), ramp_time=0.0,
        kp=tuple(gains[k].kp for k in n), ki=tuple(gains[k].ki for k in n),
        kd=tuple(gains[k].kd for k in n), tf=tuple(gains[k].tf for k in n),
        derivative_on_measurement=derivative == "measurement", anti_windup="none")


def _sample_map(form, inputs, delay, v, substeps):
    """One sample of the simulated loop from the reduced state v (deviations)."""
    lag = inputs.lag
    nxp = 10 if lag else 6
    lev = levitation_point(P, Z_REF)
    x = levitated_state(inputs, Z_REF)
    x[:nxp] += v[:nxp]
    ctrl = EMSControllerTwin(form)
    state = EMSControllerState(
        started=True, integ=tuple(float(a) for a in v[nxp:nxp + 3]),
        dfilt=tuple(float(a) for a in v[nxp + 3:nxp + 6]),
        xprev=tuple(float(a) for a in -np.array([Z_REF, 0, 0]) + v[nxp + 6:nxp + 9]))
    u, state, _ = ctrl.step(1.0, output(0.0, x, None, inputs), state)
    u_app = u
    if delay:
        u_app = lev.current + v[nxp + 9:nxp + 13]
    h = TS / substeps
    for s in range(substeps):
        f = lambda xx: rhs(1.0, xx, u_app, inputs)  # noqa: E731
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    x0 = levitated_state(inputs, Z_REF)
    out = [x[:nxp] - x0[:nxp], state.integ, state.dfilt,
           np.array(state.xprev) + np.array([Z_REF, 0, 0])]
    if delay:
        out.append(u - lev.current)
    return np.concatenate(out)


@pytest.mark.parametrize("delay,amplifier", [(False, "ideal"), (False, "lag"), (True, "lag")])
def test_analysis_poles_are_the_poles_of_the_simulated_loop(delay, amplifier):
    """Eigenvalues of the one-sample map of the nonlinear plant under the controller twin
    (finite differences at the levitation point) = the union of the three loops' poles,
    plus the modes of the current combination [1, -1, 1, -1], which makes no wrench."""
    loops = _loops(delay, amplifier)
    gains = {n: t.gains for n, t in tune_loops(loops, phase_margin_deg=30.0,
                                                 gain_margin_db=6.0).items()}
    gains["z"] = PAPER["z"]
    form = _form(gains)
    inputs = EMSPlantInputs(P, amplifier)
    nxp = 10 if inputs.lag else 6
    n = nxp + 9 + (4 if delay else 0)
    scale = np.concatenate([[1e-9, 1e-8, 1e-8, 1e-6, 1e-5, 1e-5], [1e-6] * (nxp - 6),
                            [1e-12] * 3, [1e-6] * 3, [1e-9] * 3, [1e-6] * (n - nxp - 9)])
    J = np.zeros((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = scale[j]
        J[:, j] = (_sample_map(form, inputs, delay, e, 96)
                   - _sample_map(form, inputs, delay, -e, 96)) / (2 * scale[j])
    eig = list(np.linalg.eigvals(J))
    for name, loop in loops.items():
        for pole in closed_loop_poles(loop, gains[name]):
            j = int(np.argmin([abs(pole - v) for v in eig]))
            assert abs(pole - eig[j]) < POLE_TOL * max(1.0, abs(pole)), (name, pole, eig[j])
            eig.pop(j)
    # left: the null-space modes (amplifier state and delayed command), |z| <= e^{-w_a Ts}
    assert len(eig) == int(amplifier == "lag") + int(delay)
    assert all(abs(v) < 0.01 for v in eig)


def test_papers_tilt_loops_are_unstable_at_1khz_and_the_damping_budget_explains_it():
    for amplifier in ("ideal", "lag"):
        loops = _loops(amplifier=amplifier)
        assert verdict(margins_dense(loops["z"], PAPER["z"])) == "stable"
        m = margins_dense(loops["phi"], PAPER["phi"])
        assert verdict(m) == "unstable" and m.phase_margin_deg < 0
        loop = loops["phi"]
        assert PAPER["phi"].kd < loop.negative_damping < loop.kd_min_estimate(PAPER["phi"].kp)
        # with K_D a little above the estimated minimum the loop is stable, below it not
        kd_min = loop.kd_min_estimate(PAPER["phi"].kp)
        rho = [np.abs(closed_loop_poles(loop, PIDGains(20.0, 8.33, f * kd_min))).max()
               for f in (0.9, 1.15)]
        assert rho[0] > 1.0 > rho[1]


def test_tuned_loops_reach_the_margins_and_bad_targets_are_refused():
    loops = _loops()
    tuned = tune_loops(loops, phase_margin_deg=45.0, gain_margin_db=6.0)
    for name, t in tuned.items():
        m = margins_control(loops[name], t.gains)
        assert m.phase_margin_deg >= 45.0 and m.gain_margin_db >= 6.0
        assert m.gain_margin_lower_db <= -6.0 and verdict(m) == "stable"
    with pytest.raises(DesignError, match="controller.tuning.phase_margin_deg"):
        tune_loops(loops, phase_margin_deg=80.0, gain_margin_db=6.0)
    with pytest.raises(DesignError, match="controller.tuning.crossover_hz"):
        tune_loops(loops, phase_margin_deg=30.0, gain_margin_db=6.0, crossover_hz=600.0)
