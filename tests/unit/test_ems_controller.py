"""The EMS controller step: C and Python twins agree for every option; the force-to-current
law; counters; anti-windup; derivative options; setpoint ramp."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from numpy.testing import assert_allclose

from magbearing.plants.ems_wheel.controller import EMSController, EMSControllerForm, EMSControllerTwin
from magbearing.plants.ems_wheel.allocation import wrench
from magbearing.plants.ems_wheel.params import default_ems_params
from magbearing.plants.ems_wheel.model import EMSPlantInputs, output

P = default_ems_params()
INPUTS = EMSPlantInputs(P, "lag")
TS = 1e-3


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


@pytest.fixture(scope="module")
def core():
    from magbearing._core.build import load_core

    return load_core()


OPTIONS = list(itertools.product(("none", "clamp", "back_calculation"), (True, False),
                                 (0.0, 0.05), (False, True)))


@pytest.mark.parametrize("aw,on_meas,ramp,big", OPTIONS)
def test_c_step_equals_python_twin(core, aw, on_meas, ramp, big):
    ffi, lib = core
    form = _form(anti_windup=aw, derivative_on_measurement=on_meas, ramp_time=ramp,
                 tf=(0.0, 3e-4, 0.0) if big else (3e-4, 3e-4, 3e-4))
    ctl = EMSController(form)
    c, keep = ctl.c_binding(ffi, lib)
    twin = EMSControllerTwin(form)
    rng = np.random.default_rng(11)
    u = ffi.new("double[4]")
    faults = 0
    for k, y in enumerate(_gaps(rng, 300, big)):
        fault = c.step(c.state, c.config, k * TS, ffi.new("double[4]", list(y)), u)
        up = twin.step(k * TS, y)
        assert list(u) == pytest.approx(list(up), rel=1e-12, abs=1e-15)
        assert bool(fault) == twin.fault
        faults += int(fault)
    assert ctl.c_counters() == twin.counters
    if big:
        assert twin.counters["shifted"] + twin.counters["nnls"] > 0 and faults > 0
    del keep


def test_currents_produce_the_allocated_forces_at_the_measured_gaps():
    form = _form()
    twin = EMSControllerTwin(form)
    y = output(0.0, [2.9e-4, 3e-4, -4e-4], None, INPUTS)
    i = twin.step(0.0, y)
    z, phi, th = twin.pose(y)
    assert (z, phi, th) == pytest.approx((2.9e-4, 3e-4, -4e-4), rel=1e-12)
    W, L = P.magnet_radius, P.gap_rest
    gaps = [L - z + W * th, L - z - W * phi, L - z - W * th, L - z + W * phi]   # eq. (7)
    f = [P.k_mag * v * v / g ** 2 for v, g in zip(i, gaps)]
    assert_allclose(f, twin.force, rtol=1e-12)
    want = [twin.u_dem[0] + P.weight, twin.u_dem[1], twin.u_dem[2]]
    assert_allclose(wrench(f, W), want, rtol=1e-12, atol=1e-12)


def test_clamp_stops_integration_while_saturated():
    # the rotor held far below the reference: the demand exceeds the current limit
    y = output(0.0, [-1e-5, 0.0, 0.0], None, INPUTS)
    res = {}
    for aw in ("none", "clamp", "back_calculation"):
        twin = EMSControllerTwin(_form(anti_windup=aw, ref=(3e-4, 0.0, 0.0),
                                       kp=(5e5, 29.0, 29.0)))
        for k in range(200):
            twin.step(k * TS, y)
        res[aw] = (twin.integ[0], twin.u_dem[0] - twin.u_ach[0])
        assert twin.counters["clipped"] == 200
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
        for k in range(3):
            twin.step(k * TS, y)
        out[d] = twin.dfilt[0]
    assert out[True] == 0.0 and out[False] > 0.0      # the ramp moves e, not y
    twin = EMSControllerTwin(_form(ramp_time=0.01, ref=(3e-4, 0.0, 0.0), ki=(0.0, 0.0, 0.0)))
    twin.step(0.02, y)
    assert twin.u_dem[0] == pytest.approx(0.0, abs=1e-9)   # at the reference after the ramp
