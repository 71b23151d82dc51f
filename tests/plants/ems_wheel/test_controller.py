"""The EMS controller step: the generated C step (double) and the Python twin agree for
every option; the twin's explicit state; the force-to-current law; counters; anti-windup;
derivative options; setpoint ramp."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from magbearing.codegen.sil import SILLibrary
from magbearing.plants.ems_wheel.allocation import wrench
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
                                 (0.0, 0.05), (False, True)))


@pytest.mark.parametrize("aw,on_meas,ramp,big", OPTIONS)
def test_generated_c_step_equals_python_twin(aw, on_meas, ramp, big):
    form = _form(anti_windup=aw, derivative_on_measurement=on_meas, ramp_time=ramp,
                 tf=(0.0, 3e-4, 0.0) if big else (3e-4, 3e-4, 3e-4))
    # the code the compiled engine runs for this form (GeneratedController without code)
    lib = SILLibrary(form.c_source(name="mb_builtin", precision="double", fold=False))
    c_state, config = lib.new_instance(form.sil_config())
    twin = EMSControllerTwin(form)
    state = twin.init()
    rng = np.random.default_rng(11)
    faults = 0
    for k, y in enumerate(_gaps(rng, 300, big)):
        u, flags = lib.step(c_state, config, k * TS, y, 4)
        up, state, fault = twin.step(k * TS, y, state)
        assert list(u) == pytest.approx(list(up), rel=C_RTOL, abs=C_ATOL)
        assert bool(flags) == bool(fault)
        faults += int(bool(flags))
    counts = twin.counters(state)
    assert lib.counters(c_state, form.counter_names) == counts
    assert counts["samples"] == 300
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
