"""The AMB rotor's controller form: its linear map against the closed forms of the PID and
the notch, the cross-feedback, the internal model's zero synchronous error, faults."""

import dataclasses
import functools
import math

import numpy as np
import pytest

from magbearing.controllers.pid import PIDForm
from magbearing.controllers.speed_profile import SpeedProfile
from magbearing.plants.amb_rotor import design, linear
from magbearing.plants.amb_rotor.controller import Biquad, linear_controller
from magbearing.plants.amb_rotor.params import default_params

TS = 1e-4
TUNING = design.Tuning(frequency=377.0, damping=0.5, integral_time=0.05, filter_ratio=5.0,
                       axial_frequency=314.0)
MAP_RTOL = 1e-7          # central differences of an affine map: rounding only


def _form(kind="decentralized", notches=(), speed=0.0):
    return design.make_form(default_params(), kind=kind, tuning=TUNING, ts=TS, notches=notches,
                            speed=SpeedProfile("constant", (speed,)), current_limit=3.0,
                            current_limit_axial=3.0)


def _response(form, speed, f_hz):
    Ac, Bc, Cc, Dc = linear_controller(form, speed, im_on=False)
    z = np.exp(2j * math.pi * f_hz * TS)
    return Cc @ np.linalg.solve(z * np.eye(Ac.shape[0]) - Ac, Bc) + Dc


@pytest.mark.parametrize("f_hz", [3.0, 60.0, 700.0])
def test_decentralized_map_is_the_discrete_pid_of_each_axis(f_hz):
    """u = -C(z) y per axis with C(z) of ``PIDForm.transfer_function`` (its own closed form)."""
    form = _form()
    K = _response(form, 0.0, f_hz)
    z = np.exp(2j * math.pi * f_hz * TS)
    for j, ch in enumerate(form.channels):
        num, den = PIDForm(ts=TS, channels=(dataclasses.replace(ch, y_index=0, u_index=0),),
                           nu=1, ny=1).transfer_function()
        assert K[j, j] == pytest.approx(-np.polyval(num, z) / np.polyval(den, z), rel=MAP_RTOL)
    off = K - np.diag(np.diag(K))
    assert np.max(np.abs(off)) <= 1e-9 * np.max(np.abs(K))


def test_notch_multiplies_every_output_by_its_biquad():
    f0 = 250.0
    notch = (f0, 40.0, 0.0)
    plain, notched = _form(), _form(notches=(notch,))
    bq = Biquad.notch(*notch, TS)
    for f in (100.0, 240.0, f0):
        z = np.exp(2j * math.pi * f * TS)
        ref = _response(plain, 0.0, f)
        np.testing.assert_allclose(_response(notched, 0.0, f), ref * bq.response(z),
                                   rtol=1e-6, atol=MAP_RTOL * 1e-2 * np.max(np.abs(ref)))
    assert abs(bq.response(np.exp(2j * math.pi * f0 * TS))) < 1e-9


def test_centralized_cross_feedback_grows_with_the_measured_speed():
    """v_theta += Omega gyro[2][3] d_psi: the map's column of the psi channel's filtered
    derivative changes by Omega gyro[2][3] a_psi mix_out[o][2] on output o (a = T_f / (T_f
    + Ts)), and nothing of it exists in the decentralized design."""
    form = _form("centralized")
    _, _, C0, _ = linear_controller(form, 0.0, im_on=False)
    _, _, C1, _ = linear_controller(form, 500.0, im_on=False)
    ch = form.channels[3]
    a = ch.tf / (ch.tf + TS)
    col = 5 + 3                                   # state order: integ, dfilt, xprev
    expected = [500.0 * form.gyro[2][3] * a * form.mix_out[o][2] for o in range(5)]
    np.testing.assert_allclose((C1 - C0)[:, col], expected, rtol=1e-6,
                               atol=1e-9 * np.max(np.abs(C0)))
    assert form.gyro[2][3] != 0.0 and any(abs(e) > 0 for e in expected)
    decentral = _form()
    _, _, Cd0, _ = linear_controller(decentral, 0.0, im_on=False)
    _, _, Cd1, _ = linear_controller(decentral, 1000.0, im_on=False)
    np.testing.assert_array_equal(Cd0, Cd1)


@functools.lru_cache(maxsize=1)
def _plant_and_op():
    from magbearing.plants.amb_rotor.case import plant_for

    pl = plant_for(())
    return (pl, *(np.asarray(v, float) for v in pl.operating_point()))


def test_internal_model_cancels_the_synchronous_response_between_table_points():
    pl, x0, u0 = _plant_and_op()
    p = default_params()
    ur = design.UnbalanceRejection(harmonics=(1,), rate=30.0, speed_min=300.0, speed_max=1100.0,
                                   points=5)
    form = design.with_unbalance_rejection(pl, x0, u0, _form(), ur, delay=True, im_start=0.0)
    w = 777.0                                   # between the table's points 700 and 900
    off = linear.closed_loop(linear.plant_matrices(pl, x0, u0, w), form, delay=True,
                             im_on=False)
    on = linear.closed_loop(linear.plant_matrices(pl, x0, u0, w), form, delay=True, im_on=True)
    assert linear.max_pole_modulus(on) < 1.0
    a_off = np.abs(linear.unbalance_response(off, p, w))[:4]
    a_on = np.abs(linear.unbalance_response(on, p, w))[:4]
    assert np.all(a_off > 1e-7)
    assert np.all(a_on <= 1e-9 * a_off)
    # the slowest pole with the model on is its designed decay, mu / 2 per sample
    lam = np.abs(np.linalg.eigvals(on.A))
    assert np.max(lam) == pytest.approx(1.0 - form.im.mu / 2.0, rel=2e-3)


def test_nonfinite_reading_holds_the_last_output():
    form = _form()
    twin = form.twin()
    s0 = twin.init()
    u1, s1, f1 = twin.step(0.0, [1e-6, 0, 0, 0, 0, 0], s0)
    assert f1 == 0
    u2, s2, f2 = twin.step(TS, [math.nan, 0, 0, 0, 0, 0], s1)
    assert f2 == 1 and np.array_equal(u2, u1) and s2.integ == s1.integ
    assert twin.counters(s2)["rejected"] == 1


def test_a_set_of_harmonics_cancels_each_of_them():
    """Harmonics (1, 2): the response to a forcing at 2 x speed vanishes too; with (1,)
    alone it does not."""
    pl, x0, u0 = _plant_and_op()
    p = default_params()
    w = 650.0
    out = {}
    for hs in ((1,), (1, 2)):
        ur = design.UnbalanceRejection(harmonics=hs, rate=30.0, speed_min=300.0,
                                       speed_max=1100.0, points=4)
        form = design.with_unbalance_rejection(pl, x0, u0, _form(), ur, delay=True,
                                               im_start=0.0)
        on = linear.closed_loop(linear.plant_matrices(pl, x0, u0, w), form, delay=True,
                                im_on=True)
        assert linear.max_pole_modulus(on) < 1.0
        out[hs] = np.abs(linear.unbalance_response(on, p, w, order=2))[:4]
    assert np.all(out[(1,)] > 1e-8)
    assert np.all(out[(1, 2)] <= 1e-9 * out[(1,)])
