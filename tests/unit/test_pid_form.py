"""The generic PID form (magbearing.controllers.pid): its twin against the closed-form
discrete transfer function and against scipy's filter of the polynomials, the clamping
anti-windup, the fault behaviour, and the generated C against the twin step by step."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.signal import lfilter

from magbearing.codegen.harness import strict_compile
from magbearing.codegen.render import GeneratedCode, render_markdown
from magbearing.codegen.sil import SILLibrary
from magbearing.controllers.pid import (FAULT_NONFINITE_INPUT, FAULT_NONFINITE_STEP,
                                        PIDChannel, PIDForm)
from magbearing.synthesis.pid import PIDGains, pid_tf_coeffs

TS = 5e-4                      # s
TF_RTOL = 1e-12                # twin vs closed form, relative to the largest response value
LFILTER_RTOL = 1e-11           # twin vs lfilter over 400 samples of two different recursions
DOUBLE_FS = 1e-12              # generated double (folded) vs twin, relative to hi - lo
FLOAT_SAFETY = 4.0             # margin over the first-order rounding bound of float code
UNIT_ROUNDOFF_FLOAT = 2.0 ** -24


def _linear_form(kp=-1163.0, ki=-23260.0, kd=-7.25, tf=5e-4, bias=0.5):
    """One channel with limits far away: the linear step."""
    ch = PIDChannel(0, 0, setpoint=0.0, kp=kp, ki=ki, kd=kd, tf=tf, bias=bias,
                    lo=-1e9, hi=1e9)
    return PIDForm(ts=TS, channels=(ch,), nu=1, ny=1)


def _run_twin(form, ys, ts=None):
    twin = form.twin()
    state = twin.init()
    out, flags = [], []
    for k, y in enumerate(ys):
        u, state, f = twin.step(k * (ts or form.ts), np.atleast_1d(y), state)
        out.append(u)
        flags.append(f)
    return np.array(out), flags, state


@pytest.mark.parametrize("tf", [0.0, 5e-4, 3e-3])
def test_impulse_response_is_the_closed_form(tf):
    """y = 0 at k = 0 (starts the filter), then a unit impulse at k = 1: u - bias is
    -h[n - 1], h the impulse response of C(z) = kp + ki Ts z/(z-1) + kd (z-1)/((tf+Ts)z-tf):
    h[0] = kp + ki Ts + kd/(tf+Ts), h[n] = ki Ts + kd a^(n-1) (a-1)/(tf+Ts), a = tf/(tf+Ts)."""
    kp, ki, kd, bias = -1163.0, -23260.0, -7.25, 0.5
    form = _linear_form(kp, ki, kd, tf, bias)
    n = 60
    ys = np.zeros(n + 1)
    ys[1] = 1.0
    u, flags, _ = _run_twin(form, ys)
    den = tf + TS
    a = tf / den
    h = np.array([kp + ki * TS + kd / den] + [ki * TS + kd * a ** (m - 1) * (a - 1.0) / den
                                              for m in range(1, n)])
    got = -(u[1:, 0] - bias)
    assert flags == [0] * (n + 1)
    assert u[0, 0] == bias
    assert np.max(np.abs(got - h)) <= TF_RTOL * np.max(np.abs(h))


def test_random_input_response_is_lfilter_of_the_polynomials():
    """A random measurement sequence through the twin equals scipy's lfilter of -C(z), the
    polynomials from magbearing.synthesis.pid (written independently of the step)."""
    kp, ki, kd, tf, bias = 3.0, 40.0, 0.02, 2e-3, 0.0
    form = _linear_form(kp, ki, kd, tf, bias)
    rng = np.random.default_rng(5)
    ys = np.concatenate([[0.0], rng.standard_normal(400)])
    u, _, _ = _run_twin(form, ys)
    num, den = pid_tf_coeffs(PIDGains(kp, ki, kd, tf), TS)
    ref = -lfilter(num, den, ys)
    np.testing.assert_allclose(form.transfer_function()[0], num, rtol=1e-15)
    assert np.max(np.abs(u[:, 0] - ref)) <= LFILTER_RTOL * np.max(np.abs(ref))


def test_setpoint_step_has_no_derivative_kick():
    """A setpoint step of 1 at t_s with y = 0: u - bias = kp + ki Ts (k - k_s + 1) from the
    step on (P and I only, the derivative acts on the measurement)."""
    kp, ki, kd = 2.0, 10.0, 5.0
    ks = 10
    ch = PIDChannel(0, 0, setpoint=0.0, kp=kp, ki=ki, kd=kd, tf=1e-3, lo=-1e9, hi=1e9,
                    profile=((ks * TS, 0.0), (ks * TS, 1.0)))
    form = PIDForm(ts=TS, channels=(ch,), nu=1, ny=1)
    u, _, _ = _run_twin(form, np.zeros(30))
    k = np.arange(30)
    expected = np.where(k >= ks, kp + ki * TS * (k - ks + 1), 0.0)
    np.testing.assert_allclose(u[:, 0], expected, rtol=1e-13, atol=1e-15)


def test_setpoint_profile_is_piecewise_linear():
    ch = PIDChannel(0, 0, setpoint=1.0, kp=1.0, ki=0.0, kd=0.0,
                    profile=((0.2, 3.0), (0.5, 3.0), (0.5, -1.0)))
    assert ch.setpoint_at(-1.0) == 1.0
    assert ch.setpoint_at(0.1) == pytest.approx(2.0, rel=1e-15)
    assert ch.setpoint_at(0.2) == 3.0 and ch.setpoint_at(0.4999) == 3.0
    assert ch.setpoint_at(0.5) == -1.0 and ch.setpoint_at(7.0) == -1.0


def test_anti_windup_holds_the_integral_while_pushing_further():
    """e = 1 with kp e above hi: the integral stays 0 (the closed form of clamping); when the
    error reverses, the integral moves at once by Ts e. Without clamping (limits far away)
    it would have grown by Ts per sample."""
    kp, ki, hi = 10.0, 100.0, 5.0
    ch = PIDChannel(0, 0, setpoint=1.0, kp=kp, ki=ki, kd=0.0, lo=-20.0, hi=hi)
    form = PIDForm(ts=TS, channels=(ch,), nu=1, ny=1)
    twin = form.twin()
    s = twin.init()
    for k in range(50):
        u, s, f = twin.step(k * TS, [0.0], s)
        assert u[0] == hi and s.integ[0] == 0.0 and f == 0
    assert twin.counters(s) == {"samples": 50, "saturated": 50, "rejected": 0}
    u, s, _ = twin.step(50 * TS, [2.0], s)          # e = -1: not pushing further
    assert s.integ[0] == -TS
    assert u[0] == pytest.approx(-kp + ki * (-TS), rel=1e-15)
    free = dataclasses.replace(form, channels=(dataclasses.replace(ch, lo=-1e9, hi=1e9),))
    _, _, s_free = _run_twin(free, np.zeros(50))
    assert s_free.integ[0] == pytest.approx(50 * TS, rel=1e-12)


def test_nonfinite_reading_holds_the_last_output_and_keeps_the_state():
    form = _linear_form(kp=2.0, ki=1.0, kd=0.1, tf=1e-3, bias=0.3)
    twin = form.twin()
    s0 = twin.init()
    u, s0b, f = twin.step(0.0, [math.nan], s0)
    assert f == FAULT_NONFINITE_INPUT and u[0] == 0.3 and s0b.rejected == 1
    u1, s1, _ = twin.step(0.0, [0.01], s0)
    again, s1_copy, _ = twin.step(0.0, [0.01], s0)          # the given state is not changed
    assert np.array_equal(u1, again) and s1 == s1_copy
    u2, s2, f2 = twin.step(TS, [math.inf], s1)
    assert f2 == FAULT_NONFINITE_INPUT and np.array_equal(u2, u1)
    assert (s2.integ, s2.dfilt, s2.xprev) == (s1.integ, s1.dfilt, s1.xprev)
    huge = _linear_form(kp=1e300, ki=0.0, kd=0.0, tf=0.0, bias=0.0)
    t = huge.twin()
    u3, _, f3 = t.step(0.0, [-1e10], t.init())          # kp e overflows to inf
    assert f3 == FAULT_NONFINITE_STEP and u3[0] == 0.0


def test_form_and_twin_implement_the_kit_protocols():
    from magbearing.kit import ControllerForm, DiscreteController

    form = _linear_form()
    assert isinstance(form, ControllerForm) and isinstance(form.twin(), DiscreteController)
    assert form.twin().c_binding(None, None) is None and form.twin().ts == TS
    assert form.counter_names == ("samples", "saturated", "rejected")


def test_form_refuses_bad_channels():
    ch = PIDChannel(0, 0, setpoint=0.0, kp=1.0, ki=0.0, kd=0.0)
    with pytest.raises(ValueError, match="same command"):
        PIDForm(ts=TS, channels=(ch, ch), nu=1, ny=1)
    with pytest.raises(ValueError, match="finite"):
        PIDForm(ts=TS, channels=(dataclasses.replace(ch, hi=math.inf),), nu=1, ny=1)
    with pytest.raises(ValueError, match="y_index"):
        PIDForm(ts=TS, channels=(dataclasses.replace(ch, y_index=3),), nu=1, ny=2)
    with pytest.raises(ValueError, match="breakpoint"):
        PIDForm(ts=TS, channels=(dataclasses.replace(ch, profile=((0.2, 1.0), (0.1, 0.0))),),
                nu=1, ny=1)


# ----------------------------------------------------------------------------- generated C
def _two_channel_form(lo=0.0, hi=2.0):
    """A levitation-like channel with a ramp and a step of its setpoint, and a second one
    reading y[1] into u[2] (u[1] unwritten)."""
    a = PIDChannel(0, 0, setpoint=1e-2, kp=-1163.0, ki=-23260.0, kd=-7.25, tf=5e-4,
                   bias=0.508, lo=lo, hi=hi,
                   profile=((0.05, 4e-3), (0.1, 4e-3), (0.1, 4.5e-3)))
    b = PIDChannel(1, 2, setpoint=0.2, kp=3.0, ki=40.0, kd=0.02, tf=0.0, bias=-0.1,
                   lo=-5.0 if lo == 0.0 else -50.0, hi=5.0 if hi == 2.0 else 50.0)
    return PIDForm(ts=TS, channels=(a, b), nu=3, ny=2)


def _inputs(rng, n, *, faults=True):
    y0 = 4e-3 + np.cumsum(rng.standard_normal(n)) * 5e-5 + 5e-3 * (np.arange(n) < n // 8)
    y1 = 0.2 + 0.05 * np.cumsum(rng.standard_normal(n))
    ys = np.column_stack([y0, y1])
    if faults:
        ys[17, 0], ys[18, 1], ys[40, 0] = math.nan, math.inf, -math.inf
    return ys


def _compare(form, code, ys):
    sil = SILLibrary(code)
    st, cfg = sil.new_instance(form.sil_config())
    twin = form.twin()
    s = twin.init()
    u_t, u_c = [], []
    for k, y in enumerate(ys):
        u1, s, f1 = twin.step(k * form.ts, y, s)
        u2, f2 = sil.step(st, cfg, k * form.ts, y, form.nu)
        assert f1 == f2, f"fault word at sample {k}"
        u_t.append(u1)
        u_c.append(u2)
    assert sil.counters(st, form.counter_names) == twin.counters(s)
    return np.array(u_t), np.array(u_c)


def test_named_constants_double_rounds_exactly_as_the_twin():
    form = _two_channel_form()
    u_t, u_c = _compare(form, form.c_source(name="pidn", precision="double", fold=False),
                        _inputs(np.random.default_rng(1), 600))
    assert np.array_equal(u_t, u_c)
    assert np.any(u_t[:, 0] == 2.0) and np.any(u_t[:, 0] == 0.0)   # both limits were hit


def test_folded_double_matches_the_twin_to_1e12_of_full_scale():
    form = _two_channel_form()
    u_t, u_c = _compare(form, form.c_source(name="pidf", precision="double", fold=True),
                        _inputs(np.random.default_rng(2), 600))
    for ch in form.channels:
        fs = ch.hi - ch.lo
        assert np.max(np.abs(u_t[:, ch.u_index] - u_c[:, ch.u_index])) <= DOUBLE_FS * fs
    assert np.all(u_c[:, 1] == 0.0)


@pytest.mark.parametrize("fold", [False, True])
def test_float_code_within_the_rounding_bound(fold):
    """Float code against the double twin, limits not reached (a rounding difference at a
    limit could flip the anti-windup decision, a discrete effect this bound does not cover).
    First-order bound per channel, u_f = 2^-24: inputs and constants round by u_f, each
    operation adds u_f of its result; over n samples the integral collects n of them and
    the derivative filter amplifies its per-sample error by 1/(1 - a) = (tf + Ts)/Ts:
    B = u_f [4 |kp| (Y + R) + n (4 |ki| Ts (Y + R) + I) + 4 |kd| Y / Ts
             + 2 D (tf + Ts)/Ts + 3 (|bias| + P + I + D)],
    Y, R: largest |y|, |r|; P, I, D: largest |term| of the twin's run."""
    form = _two_channel_form(lo=-1e3, hi=1e3)
    ys = _inputs(np.random.default_rng(3), 600, faults=False)
    u_t, u_c = _compare(form, form.c_source(name="pidfl", precision="float", fold=fold), ys)
    twin = form.twin()
    s = twin.init()
    terms = {j: [] for j in range(2)}
    for k, y in enumerate(ys):
        s_prev = s
        _, s, _ = twin.step(k * TS, y, s)
        for j, ch in enumerate(form.channels):
            e = ch.setpoint_at(k * TS) - y[ch.y_index]
            terms[j].append((abs(ch.kp * e), abs(ch.ki * s.integ[j]), abs(ch.kd * s.dfilt[j])))
        assert s_prev.samples + 1 == s.samples
    n = len(ys)
    for j, ch in enumerate(form.channels):
        y_max = float(np.max(np.abs(ys[:, ch.y_index])))
        r_max = max(abs(ch.setpoint), *(abs(r) for _, r in ch.profile)) if ch.profile \
            else abs(ch.setpoint)
        p_max, i_max, d_max = np.max(np.array(terms[j]), axis=0)
        bound = FLOAT_SAFETY * UNIT_ROUNDOFF_FLOAT * (
            4 * abs(ch.kp) * (y_max + r_max) + n * (4 * abs(ch.ki) * TS * (y_max + r_max) + i_max)
            + 4 * abs(ch.kd) * y_max / TS + 2 * d_max * (ch.tf + TS) / TS
            + 3 * (abs(ch.bias) + p_max + i_max + d_max))
        err = float(np.max(np.abs(u_t[:, ch.u_index] - u_c[:, ch.u_index])))
        assert err <= bound, f"channel {j}: {err:.3g} > {bound:.3g}"
        assert bound <= 1e-3 * (p_max + i_max + d_max + abs(ch.bias))   # the bound says something
        assert err > 0.0                                                 # float did round


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("fold", [False, True])
def test_generated_code_compiles_strictly(precision, fold):
    form = _two_channel_form()
    code = form.c_source(name="pidstrict", precision=precision, fold=fold)
    strict_compile(code)
    with_sil = GeneratedCode(code.name, code.precision,
                             {**code.files, "pidstrict_sil.c": code.sil_source}, "", code.info)
    strict_compile(with_sil)
    text = code.files["pidstrict.c"]
    assert "malloc" not in text and "static const" in text
    assert ("pidstrict_kp" in text) != fold


def test_markdown_renders_with_the_context():
    form = _two_channel_form()
    code = form.c_source(name="pidmd", precision="float", fold=True)
    md = render_markdown(code, accuracy="## Checked\n\nok", target_sizes="## Target\n\nnone")
    assert code.info["template_package"] == "magbearing.controllers"
    assert "# pidmd:" in md and "| 1 | y[1] | u[2] |" in md and "## Checked" in md
