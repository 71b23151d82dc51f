"""Discrete loop analysis of the EMS wheel: the plant seen by the PID (sampled refresh,
plain ZOH, nominal-gap law), margins (python-control against an independent computation;
not applicable for unstable loops), closed-loop poles against the simulated nonlinear loop,
the paper's gains, the tuner."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from magbearing.synthesis.pid import PIDGains, pid_tf_coeffs
from magbearing.synthesis.place import DesignError
from magbearing.plants.ems_wheel.controller import (EMSControllerForm, EMSControllerState,
                                                   EMSControllerTwin)
from magbearing.plants.ems_wheel.loops import (analyze, closed_loop_poles, loop_models,
                                              loop_report, loop_transfer_function,
                                              margins_control, margins_dense, tune_loops,
                                              verdict)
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


def _loops(delay=False, amplifier="lag", **kw):
    return loop_models(P, Z_REF, ts=TS, delay=delay, amplifier=amplifier, **kw)


def test_plant_seen_by_the_pid_has_the_closed_form():
    """Ideal amplifier: P(z) = (cosh(w0 Ts) - 1)(z + 1) / (K (z - 1)(z - cosh(w0 Ts)))."""
    for loop in _loops(amplifier="ideal").values():
        c = math.cosh(loop.omega0 * TS)
        w = np.geomspace(0.1, 3000.0, 50)
        z = np.exp(1j * w * TS)
        want = (c - 1) * (z + 1) / (loop.stiffness * (z - 1) * (z - c))
        assert_allclose(loop.response(w), want, rtol=1e-9)


@pytest.mark.parametrize("model", ["sampled", "plain_zoh", "nominal_gap"])
@pytest.mark.parametrize("delay", [False, True])
@pytest.mark.parametrize("amplifier", ["ideal", "lag"])
def test_control_margins_agree_with_the_dense_grid(delay, amplifier, model):
    kw = ({"force_law": "nominal_gap", "nominal_gap": 8e-4} if model == "nominal_gap"
          else {"model": model})
    loops = _loops(delay, amplifier, **kw)
    tuned = {n: t.gains for n, t in tune_loops(_loops(delay, amplifier), phase_margin_deg=20.0,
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


def _form(gains, *, derivative="measurement", force_law="measured_gap", nominal_gap=0.0):
    n = ("z", "phi", "theta")
    return EMSControllerForm(
        ts=TS, mass=P.mass, gravity=P.gravity, k_mag=P.k_mag, magnet_radius=P.magnet_radius,
        sensor_offset=P.sensor_offset, gap_rest=P.gap_rest, sensor_gap_rest=P.sensor_gap_rest,
        current_limit=P.current_limit, ref=(Z_REF, 0.0, 0.0), ramp_time=0.0,
        kp=tuple(gains[k].kp for k in n), ki=tuple(gains[k].ki for k in n),
        kd=tuple(gains[k].kd for k in n), tf=tuple(gains[k].tf for k in n),
        derivative_on_measurement=derivative == "measurement", anti_windup="none",
        force_law=force_law, nominal_gap=nominal_gap)


def _sample_map(form, inputs, delay, v, substeps):
    """One sample of the simulated loop from the reduced state v (deviations); with the
    nominal-gap law the z integral holds, at the equilibrium, the force m g (l0^2/l_n^2 - 1)
    that corrects the law's wrong gap."""
    """One sample of the simulated loop from the reduced state v (deviations)."""
    lag = inputs.lag
    nxp = 10 if lag else 6
    lev = levitation_point(P, Z_REF)
    x = levitated_state(inputs, Z_REF)
    x[:nxp] += v[:nxp]
    ctrl = EMSControllerTwin(form)
    i0 = np.zeros(3)
    if form.force_law == "nominal_gap":
        i0[0] = P.weight * (lev.gap ** 2 / form.nominal_gap ** 2 - 1.0) / form.ki[0]
    state = EMSControllerState(
        started=True, integ=tuple(float(a) for a in v[nxp:nxp + 3] + i0),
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
    out = [x[:nxp] - x0[:nxp], np.array(state.integ) - i0, state.dfilt,
           np.array(state.xprev) + np.array([Z_REF, 0, 0])]
    if delay:
        out.append(u - lev.current)
    return np.concatenate(out)


@pytest.mark.parametrize("delay,amplifier,law,nominal_gap", [
    (False, "ideal", "measured_gap", None), (False, "lag", "measured_gap", None),
    (True, "lag", "measured_gap", None), (False, "lag", "nominal_gap", 5e-4),
    (True, "ideal", "nominal_gap", 8e-4)])
def test_analysis_poles_are_the_poles_of_the_simulated_loop(delay, amplifier, law, nominal_gap):
    """Eigenvalues of the one-sample map of the nonlinear plant under the controller twin
    (finite differences at the levitation point) = the union of the three loops' poles,
    plus the modes of the current combination [1, -1, 1, -1], which makes no wrench. The
    nominal-gap law (at the levitation gap 0.5 mm and at the rest gap 0.8 mm, loop gain
    (l_n / l0)^2 = 2.56) is modelled as exactly as the measured-gap law."""
    tuned_on = _loops(delay, amplifier)
    gains = {n: t.gains for n, t in tune_loops(tuned_on, phase_margin_deg=30.0,
                                                 gain_margin_db=6.0).items()}
    gains["z"] = PAPER["z"]
    loops = _loops(delay, amplifier, force_law=law, nominal_gap=nominal_gap)
    form = _form(gains, force_law=law, nominal_gap=nominal_gap or 0.0)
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


# ----------------------------------------------------------------------------- other models
MODEL_RTOL = 1e-9           # state-space response vs the closed forms


def test_plain_zoh_and_nominal_gap_plants_have_their_closed_forms():
    """Ideal amplifier. Plain ZOH (law continuous, stiffness cancelled between samples):
    the ZOH of 1/(M s^2), Ts^2 (z + 1) / (2 M (z - 1)^2). Nominal-gap law (stiffness not
    cancelled, gain g): the ZOH of g / (M s^2 - K), g (c - 1)(z + 1) / (K (z^2 - 2 c z + 1)),
    c = cosh(w0 Ts) (partial fractions of 1/(M s (s^2 - w0^2)))."""
    w = np.geomspace(0.1, 3000.0, 50)
    z = np.exp(1j * w * TS)
    for loop in _loops(amplifier="ideal", model="plain_zoh").values():
        want = TS ** 2 * (z + 1) / (2 * loop.inertia * (z - 1) ** 2)
        assert_allclose(loop.response(w), want, rtol=MODEL_RTOL)
    for ln in (5e-4, 8e-4):
        for loop in _loops(amplifier="ideal", force_law="nominal_gap", nominal_gap=ln).values():
            g = (ln / 5e-4) ** 2
            c = math.cosh(loop.omega0 * TS)
            want = g * (c - 1) * (z + 1) / (loop.stiffness * (z * z - 2 * c * z + 1))
            assert loop.force_gain == pytest.approx(g, rel=1e-15)
            assert_allclose(loop.response(w), want, rtol=MODEL_RTOL)
            # the plain ZOH of the nominal-gap law is the same model
            plain = _loops(amplifier="ideal", force_law="nominal_gap", nominal_gap=ln,
                           model="plain_zoh")[loop.name]
            assert_allclose(plain.response(w), want, rtol=MODEL_RTOL)


def test_plain_zoh_gives_the_paper_tilt_loop_0_9_deg_the_sampled_model_none():
    """Paper tilt gains, ideal amplifier: the plain ZOH model (double integrator) has a
    phase margin of 0.87 deg (bisection on the closed forms of C(z) and of the ZOH of
    1/(I s^2)); the sampled model, where the force law is refreshed only at the samples,
    is unstable (max |z| > 1), so the plain ZOH overstates the loop."""
    g = PAPER["phi"]
    plain = _loops(amplifier="ideal", model="plain_zoh")["phi"]

    def L(w):
        z = complex(math.cos(w * TS), math.sin(w * TS))
        C = g.kp + g.ki * TS * z / (z - 1) + g.kd * (z - 1) / (TS * z)
        return C * TS ** 2 * (z + 1) / (2 * P.inertia * (z - 1) ** 2)

    lo, hi = 50.0, 300.0            # |L(lo)| > 1 > |L(hi)|
    assert abs(L(lo)) > 1 > abs(L(hi))
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if abs(L(mid)) > 1 else (lo, mid)
    pm = math.degrees(math.atan2(L(lo).imag, L(lo).real)) + 180.0
    m = margins_control(plain, g)
    assert m.phase_margin_deg == pytest.approx(pm, abs=1e-6)
    assert margins_dense(plain, g).phase_margin_deg == pytest.approx(pm, abs=PM_TOL_DEG)
    assert pm == pytest.approx(0.866, abs=0.001) and m.stable
    assert not margins_control(_loops(amplifier="ideal")["phi"], g).stable
    # with the 1 kHz amplifier even the plain ZOH model is unstable
    assert not margins_control(_loops(model="plain_zoh")["phi"], g).stable


def test_nominal_gap_law_makes_the_tuned_loops_unstable():
    """The force law at the nominal (levitation) gap leaves K uncompensated: with the gains
    tuned for the measured-gap law, g K_P < K (Routh on M s^3 + g K_D s^2 + (g K_P - K) s +
    g K_I, filter and amplifier aside) and the continuous loop (PID with its filter, 1 kHz
    amplifier) has a growing pole; the discrete analysis agrees (|z| > 1, growth within
    GROWTH_RTOL of the continuous one)."""
    GROWTH_RTOL = 0.1
    tuned = {n: t.gains for n, t in tune_loops(_loops(), phase_margin_deg=45.0,
                                                 gain_margin_db=6.0).items()}
    wa = P.amp_omega
    for name, loop in _loops(force_law="nominal_gap").items():
        g = tuned[name]
        M, K = loop.inertia, loop.stiffness
        assert loop.force_gain == 1.0 and g.kp - K < 0
        den = np.polymul(np.polymul([M, 0.0, -K], [1.0, 0.0]), np.polymul([g.tf, 1.0],
                                                                          [1.0 / wa, 1.0]))
        num = np.polyadd(np.polyadd(np.polymul([g.kp, 0.0], [g.tf, 1.0]),
                                    np.polymul([g.ki], [g.tf, 1.0])), [g.kd, 0.0, 0.0])
        growth = max(np.roots(np.polyadd(den, num)).real)
        m = margins_dense(loop, g)
        assert verdict(m) == "unstable" and growth > 0
        assert math.log(m.max_pole_modulus) / TS == pytest.approx(growth, rel=GROWTH_RTOL)
        rep = loop_report(loop, g, m)
        assert rep["damping_budget"]["kp_min_K_over_force_gain"] == pytest.approx(K)
        assert rep["phase_margin_deg"] is None
    # the measured-gap law with the same gains is stable
    assert all(margins_dense(lp, tuned[n]).stable for n, lp in _loops().items())


def test_unstable_loop_margins_are_not_applicable_and_json_is_strict():
    """An unstable loop has no margins: null, and margins_note gives the reason and the
    largest |z|; nothing in the report is infinite (strict JSON)."""
    import json

    loops = _loops()
    rep = analyze(loops, PAPER | {"theta": PAPER["phi"]})
    phi = rep["phi"]
    assert phi["verdict"] == "unstable"
    for key in ("phase_margin_deg", "gain_margin_db", "gain_margin_hz", "gain_margin_lower_db",
                "gain_margin_lower_hz", "phase_margin_deg_dense_grid"):
        assert phi[key] is None, key
    rho = np.abs(closed_loop_poles(loops["phi"], PAPER["phi"])).max()
    assert phi["margins_note"].startswith(
        f"not applicable: the closed loop is unstable (largest |z| = {rho:.6g})")
    assert rho == pytest.approx(1.01349, abs=1e-5)
    z = rep["z"]
    assert z["verdict"] == "stable" and z["margins_note"] is None
    assert z["phase_margin_deg"] == pytest.approx(62.74, abs=0.01)
    json.loads(json.dumps(rep, allow_nan=False),
               parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))
    assert "inf" not in json.dumps(rep).replace("infinite", "")
