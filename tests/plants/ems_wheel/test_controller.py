"""The EMS controller step: the generated C step (double) and the Python twin agree for
every option; the twin's explicit state; the force-to-current law (measured and nominal
gap); counters (shifted, NNLS, infeasible); anti-windup; derivative options and start;
setpoint ramp."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from magbearing.codegen.sil import SILLibrary
from magbearing.plants.ems_wheel.allocation import NNLS, SHIFTED, wrench
from magbearing.plants.ems_wheel.controller import (EMSControllerForm, EMSControllerState,
                                                   EMSControllerTwin)
from magbearing.plants.ems_wheel.model import EMSPlantInputs, output
from magbearing.plants.ems_wheel.params import default_ems_params

P = default_ems_params()
INPUTS = EMSPlantInputs(P, "lag")
TS = 1e-3
C_RTOL, C_ATOL = 1e-12, 1e-15      # generated double step vs twin (currents, A)


def _form(**kw):
    base = dict(ts=TS, mass=P.mass, gravity=P.gravity, k_mag=P.k_mag,
                magnet_radius=P.magnet_radius, sensor_offset=P.sensor_offset,
                gap_rest=P.gap_rest, sensor_gap_rest=P.sensor_gap_rest,
                current_limit=P.current_limit, ref=(3e-4, 1e-4, -2e-4), ramp_time=0.0,
                kp=(2.4e4, 29.0, 29.0), ki=(4.4e5, 540.0, 540.0), kd=(320.0, 0.39, 0.39),
                tf=(3e-4, 3e-4, 3e-4))
    base.update(kw)
    return EMSControllerForm(**base)


def _gaps(rng, n, big=False):
    """Sensor readings of a wandering rotor; ``big``: large tilts that saturate."""
    z = 3e-4 + np.cumsum(rng.normal(size=n)) * (2e-5 if big else 2e-6)
    a = np.cumsum(rng.normal(size=(n, 2)), axis=0) * (1e-3 if big else 2e-5)
    return [output(0.0, [min(max(zz, -1e-5), 7e-4), p, t], None, INPUTS)
            for zz, (p, t) in zip(z, a)]


OPTIONS = list(itertools.product(("none", "clamp", "back_calculation"), (True, False),
                                 (0.0, 0.05), (False, True), ("measured_gap", "nominal_gap"),
                                 ("first_reading", "zero")))
L0 = P.gap_rest - 3e-4      # m, the gap at the reference


@pytest.mark.parametrize("aw,on_meas,ramp,big,law,start", OPTIONS)
def test_generated_c_step_equals_python_twin(aw, on_meas, ramp, big, law, start):
    form = _form(anti_windup=aw, derivative_on_measurement=on_meas, ramp_time=ramp,
                 tf=(0.0, 3e-4, 0.0) if big else (3e-4, 3e-4, 3e-4), force_law=law,
                 nominal_gap=L0 if law == "nominal_gap" else 0.0, derivative_start=start)
    # the code the compiled engine runs for this form (GeneratedController without code)
    lib = SILLibrary(form.c_source(name="mb_builtin", precision="double", fold=False))
    c_state, config = lib.new_instance(form.sil_config())
    twin = EMSControllerTwin(form)
    state = twin.init()
    rng = np.random.default_rng(11)
    faults = exact_shifts = 0
    for k, y in enumerate(_gaps(rng, 300, big)):
        u, flags = lib.step(c_state, config, k * TS, y, 4)
        up, state, fault = twin.step(k * TS, y, state)
        assert list(u) == pytest.approx(list(up), rel=C_RTOL, abs=C_ATOL)
        assert bool(flags) == bool(fault)
        faults += int(bool(flags))
        exact_shifts += int(state.last_case == SHIFTED and not fault)
    counts = twin.counters(state)
    assert lib.counters(c_state, form.counter_names) == counts
    assert counts["samples"] == 300
    assert counts["infeasible"] == faults              # the steps whose wrench was not made
    if big:
        assert counts["shifted"] + counts["nnls"] > 0 and faults > 0


def test_step_does_not_change_the_state_it_is_given():
    twin = EMSControllerTwin(_form(ramp_time=0.05))
    rng = np.random.default_rng(4)
    ys = _gaps(rng, 20, big=True)
    state = twin.init()
    assert isinstance(state, EMSControllerState) and not state.started
    for k, y in enumerate(ys[:10]):
        _, state, _ = twin.step(k * TS, y, state)
    snapshot = replace(state, counts=dict(state.counts))
    first = twin.step(10 * TS, ys[10], state)
    again = twin.step(10 * TS, ys[10], state)
    assert state == snapshot
    assert list(first[0]) == list(again[0]) and first[1:] == again[1:]
    assert first[1].counts["samples"] == state.counts["samples"] + 1


def test_currents_produce_the_allocated_forces_at_the_measured_gaps():
    form = _form()
    twin = EMSControllerTwin(form)
    y = output(0.0, [2.9e-4, 3e-4, -4e-4], None, INPUTS)
    i, state, _ = twin.step(0.0, y, twin.init())
    z, phi, th = twin.pose(y)
    assert (z, phi, th) == pytest.approx((2.9e-4, 3e-4, -4e-4), rel=1e-12)
    W, L = P.magnet_radius, P.gap_rest
    gaps = [L - z + W * th, L - z - W * phi, L - z - W * th, L - z + W * phi]   # eq. (7)
    f = [P.k_mag * v * v / g ** 2 for v, g in zip(i, gaps)]
    assert_allclose(f, state.force, rtol=1e-12)
    want = [state.u_dem[0] + P.weight, state.u_dem[1], state.u_dem[2]]
    assert_allclose(wrench(f, W), want, rtol=1e-12, atol=1e-12)


def test_clamp_stops_integration_while_saturated():
    # the rotor held far below the reference: the demand exceeds the current limit
    y = output(0.0, [-1e-5, 0.0, 0.0], None, INPUTS)
    res = {}
    for aw in ("none", "clamp", "back_calculation"):
        twin = EMSControllerTwin(_form(anti_windup=aw, ref=(3e-4, 0.0, 0.0),
                                       kp=(5e5, 29.0, 29.0)))
        state = twin.init()
        for k in range(200):
            _, state, fault = twin.step(k * TS, y, state)
            assert fault == 1                                   # a current is limited
        res[aw] = (state.integ[0], state.u_dem[0] - state.u_ach[0])
        assert twin.counters(state)["clipped"] == 200
    e = 3e-4 + 1e-5
    assert res["none"][0] == pytest.approx(200 * TS * e)
    assert res["clamp"][0] == pytest.approx(TS * e)             # only the first sample
    # back-calculation settles where integ' = e - excess / (K_I T_t) = 0
    assert res["back_calculation"][1] == pytest.approx(4.4e5 * 0.01 * e, rel=0.05)
    assert res["back_calculation"][1] < res["clamp"][1] < res["none"][1]


def test_derivative_on_measurement_has_no_setpoint_kick_and_ramp_reaches_the_reference():
    y = output(0.0, [3e-4, 0.0, 0.0], None, INPUTS)
    out = {}
    for d in (True, False):
        twin = EMSControllerTwin(_form(derivative_on_measurement=d, ramp_time=0.01,
                                       ref=(3e-4, 0.0, 0.0)))
        state = twin.init()
        for k in range(3):
            _, state, _ = twin.step(k * TS, y, state)
        out[d] = state.dfilt[0]
    assert out[True] == 0.0 and out[False] > 0.0      # the ramp moves e, not y
    twin = EMSControllerTwin(_form(ramp_time=0.01, ref=(3e-4, 0.0, 0.0), ki=(0.0, 0.0, 0.0)))
    _, state, _ = twin.step(0.02, y, twin.init())
    assert state.u_dem[0] == pytest.approx(0.0, abs=1e-9)   # at the reference after the ramp


def test_infeasible_counts_nnls_or_limited_steps_not_exact_shifts():
    """A null-space shift is exact and feasible (not counted infeasible); NNLS (no exact
    nonnegative allocation) and a limited current are, a step with both once. The rotor is
    level at 0.3 mm and the tilt references are 1e-4 and -2e-4 rad, so the P-only PID asks
    T_x = 1e-4 kp_phi, T_y = -2e-4 kp_theta on b_1 = m g + kp_z e_z. (13) has a negative
    force iff max(|T_x|, |T_y|) > b_1 W / 2; an exact nonnegative allocation exists iff
    |T_x| + |T_y| <= b_1 W (b_1 W = 0.490 N m at b_1 = m g)."""
    W, y = P.magnet_radius, output(0.0, [3e-4, 0.0, 0.0], None, INPUTS)
    cases = {"plain": ((0.0, 1.0, 1.0), 3e-4), "shifted": ((0.0, 0.0, 1500.0), 3e-4),
             "nnls": ((0.0, 3000.0, 1500.0), 3e-4), "limited": ((1e6, 0.0, 0.0), 7e-4),
             "nnls_and_limited": ((1e6, 1e5, 1e5), 7e-4)}
    got = {}
    for label, (kp, z_ref) in cases.items():
        twin = EMSControllerTwin(_form(kp=kp, ki=(0.0, 0.0, 0.0), kd=(0.0, 0.0, 0.0),
                                       ref=(z_ref, 1e-4, -2e-4)))
        _, state, fault = twin.step(0.0, y, twin.init())
        b = (state.u_dem[0] + P.weight, state.u_dem[1], state.u_dem[2])
        negative = max(abs(b[1]), abs(b[2])) > b[0] * W / 2          # (13) pushes somewhere
        exact = abs(b[1]) + abs(b[2]) <= b[0] * W                     # nonnegative exists
        got[label] = (negative, exact, state.last_case, fault, dict(state.counts))
    assert got["plain"][:4] == (False, True, 0, 0)
    assert got["shifted"][:4] == (True, True, SHIFTED, 0)
    assert got["nnls"][:4] == (True, False, NNLS, 1)
    assert got["limited"][:4] == (False, True, 0, 1)
    assert got["nnls_and_limited"][1:4] == (False, NNLS, 1)
    expect = {"plain": (0, 0, 0, 0), "shifted": (1, 0, 0, 0), "nnls": (0, 1, 0, 1),
              "limited": (0, 0, 1, 1), "nnls_and_limited": (0, 1, 1, 1)}
    for label, want in expect.items():
        c = got[label][4]
        assert (c["shifted"], c["nnls"], c["clipped"], c["infeasible"]) == want, label


def test_nominal_gap_law_ignores_the_measured_gaps():
    """force_law = "nominal_gap": i = l_n sqrt(f / k_mag) with one fixed l_n for all four
    magnets, whatever the measured pose (the negative stiffness stays uncompensated)."""
    ln = 6.5e-4
    y = output(0.0, [2.9e-4, 3e-4, -4e-4], None, INPUTS)
    for law in ("measured_gap", "nominal_gap"):
        twin = EMSControllerTwin(_form(force_law=law, nominal_gap=ln if law == "nominal_gap"
                                       else 0.0))
        i, state, _ = twin.step(0.0, y, twin.init())
        z, phi, th = twin.pose(y)
        W, L = P.magnet_radius, P.gap_rest
        gaps = ([ln] * 4 if law == "nominal_gap" else
                [L - z + W * th, L - z - W * phi, L - z - W * th, L - z + W * phi])
        assert_allclose(i, [g * np.sqrt(f / P.k_mag) for g, f in zip(gaps, state.force)],
                        rtol=1e-14)
    with pytest.raises(ValueError, match="controller.nominal_gap: 0.0 is out of range"):
        _form(force_law="nominal_gap", nominal_gap=0.0)


@pytest.mark.parametrize("on_meas", [False, True])
def test_derivative_start_zero_gives_the_kick_of_eq_24(on_meas):
    """x_-1 = 0: the first derivative is x_0 / (T_f + Ts), u_0 gets K_D x_0 / (T_f + Ts);
    "first_reading": no kick (d_0 = 0)."""
    y = output(0.0, [0.0, 2e-4, -1e-4], None, INPUTS)         # rotor at rest, tilted
    ref = (3e-4, 0.0, 0.0)
    out = {}
    for start in ("first_reading", "zero"):
        twin = EMSControllerTwin(_form(derivative_start=start, ref=ref,
                                       derivative_on_measurement=on_meas))
        _, state, _ = twin.step(0.0, y, twin.init())
        out[start] = state
    meas = EMSControllerTwin(_form()).pose(y)
    for j in range(3):
        x0 = -meas[j] if on_meas else ref[j] - meas[j]
        c = 3e-4 + TS
        assert out["first_reading"].dfilt[j] == 0.0
        assert out["zero"].dfilt[j] == pytest.approx(x0 / c, rel=1e-14)
        kick = out["zero"].u_dem[j] - out["first_reading"].u_dem[j]
        assert kick == pytest.approx(_form().kd[j] * x0 / c, rel=1e-9)
    if not on_meas:      # the z reference step: K_D z_ref / (T_f + Ts) = 320 * 3e-4 / 1.3e-3 N
        assert out["zero"].u_dem[0] - out["first_reading"].u_dem[0] == pytest.approx(
            320.0 * 3e-4 / 1.3e-3, rel=1e-6)
