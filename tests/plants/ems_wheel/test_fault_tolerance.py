"""Fault-tolerant EMS-wheel controller: plausibility of every gap reading, clamped
integrals, the twin and the generated C agreeing on fault inputs, and recovery in closed
loop from every sensor-fault class within the time NAME.md states."""

import math
from dataclasses import replace
from importlib import resources

import numpy as np
import pytest

from magbearing.codegen.harness import CorruptedMeasurement
from magbearing.codegen.sil import GeneratedController, SILLibrary
from magbearing.plants.ems_wheel import controller as ctl
from magbearing.plants.ems_wheel.codegen import RECOVERY_TIME_S
from magbearing.run import build_case, generate_code, run_case
from magbearing.scenario import load_scenario
from magbearing.sim.engine import simulate

SCEN = resources.files("magbearing").joinpath("scenarios")
T_END = 4.0                    # s
WINDOW = (1.5, 1.8)            # s, the fault is active in [t0, t1)
RECOVERED = 0.05               # |z - z_ref| / z_ref after the recovery time
TWIN_RTOL = 1e-12


@pytest.fixture(scope="module")
def case():
    return build_case(load_scenario(str(SCEN.joinpath("ems_levitation.toml"))).replace(
        "t_end", T_END))


def test_plausible_range_and_integral_bounds_follow_the_geometry(case):
    f = case.form
    lo, hi = f.gap_range()
    p = case.plant.params.params
    # the lower end halfway between the reading on the cover stop and at the magnets' faces
    on_stop, at_faces = p.sensor_gap_rest - p.cover_clearance, p.sensor_gap_rest - p.gap_rest
    assert lo == pytest.approx(0.5 * (on_stop + at_faces), rel=1e-14) and lo > 1e-4
    assert hi == f.sensor_gap_rest + f.gap_rest
    authority_z = 4 * f.k_mag * (f.current_limit / f.gap_rest) ** 2       # N at the rest gap
    assert math.isclose(f.integral_limits()[0] * f.ki[0], authority_z, rel_tol=1e-14)
    assert authority_z > 5 * f.mass * f.gravity     # the bound leaves room to levitate


def test_nominal_run_never_meets_a_limit(case):
    """The limits must not bind in the shipped scenario: no fault bit but the allocation's."""
    twin = case.form.twin()
    run = run_case(case, engine="compiled").result
    st = twin.init()
    seen = 0
    for tk, yk in zip(run.t, run.measured.data):
        _u, st, _flags = twin.step(tk, yk, st)
        seen |= st.fault_word
    assert seen & (ctl.FAULT_IMPLAUSIBLE_GAP | ctl.FAULT_INTEGRAL_CLAMPED
                   | ctl.FAULT_NONFINITE_INPUT) == 0


def _faulty_inputs(case):
    run = run_case(case, engine="compiled").result
    Y = run.measured.data[:600].copy()
    rng = np.random.default_rng(3)
    Y[100:110, 0] = np.nan
    Y[120:125, 1] = 1e300
    Y[130:140, 2] = 0.0                       # dropout to 0 m: the range's lower end
    Y[150, 3] = -np.inf
    Y[160:200, 0] += rng.normal(0, 5e-5, 40)  # noise burst inside the range
    Y[220:230, :] = 2e-3                      # all four beyond the range
    Y[300:600, :] = 1.55e-3                   # all four plausible but wrong: z far below
    return run.t[:600], Y


@pytest.mark.parametrize("anti_windup", ["clamp", "none"])
@pytest.mark.parametrize("precision", ["double", "float"])
def test_twin_and_generated_code_agree_on_fault_inputs(case, precision, anti_windup):
    """Open loop over recorded readings with NaN, infinite, absurd, dropped-out, noisy and
    persistently wrong values: the same outputs and fault words (double: to 1e-12 of the
    current limit and bit for bit in the words; float: within its bound). Without
    anti-windup the wrong readings drive the integral into its clamp."""
    t, Y = _faulty_inputs(case)
    form = replace(case.form, anti_windup=anti_windup)
    case = replace(case, form=form)
    code = form.c_source(name="ft", precision=precision)
    lib = SILLibrary(code)
    from cffi import FFI

    ffi = FFI()
    ffi.cdef("unsigned int ft_sil_fault(const void *s); const char *ft_fault_reason(unsigned int);")
    faults_c = ffi.dlopen(str(lib_path(code)))
    state, config = lib.new_instance([])
    twin = case.form.twin()
    st = twin.init()
    worst, words = 0.0, []
    for tk, yk in zip(t, Y):
        u_t, st, flags_t = twin.step(tk, yk, st)
        u_c, flags_c = lib.step(state, config, tk, yk, 4)
        word_c = int(faults_c.ft_sil_fault(ffi.cast("void *", lib.address(state))))
        assert np.all(np.isfinite(u_c))
        worst = max(worst, float(np.max(np.abs(u_c - u_t))) / case.form.current_limit)
        if precision == "double":
            assert (word_c, flags_c) == (st.fault_word, flags_t), tk
        words.append(word_c)
    assert worst <= (TWIN_RTOL if precision == "double" else 1e-4)
    seen = np.bitwise_or.reduce(words)
    want = [ctl.FAULT_NONFINITE_INPUT, ctl.FAULT_IMPLAUSIBLE_GAP]
    if anti_windup == "none":
        want.append(ctl.FAULT_INTEGRAL_CLAMPED)
    for bit in want:
        assert seen & bit
        text = ffi.string(faults_c.ft_fault_reason(bit)).decode()
        assert text == ctl.FAULT_REASONS[bit]
    assert ffi.string(faults_c.ft_fault_reason(1 << 20)).decode() == "unknown fault bit"


def lib_path(code):
    from magbearing.codegen.sil import build_sil_library

    return build_sil_library(code)


# ------------------------------------------------------------------ closed loop
def _window(fn):
    def corrupt(t, y, _state={}):
        if WINDOW[0] <= t < WINDOW[1]:
            return fn(t, y)
        return y
    return corrupt


def _stuck():
    held = {}

    def fn(t, y):
        held.setdefault("v", y[0])
        y[0] = held["v"]
        return y
    return fn


def _set(value):
    def fn(t, y):
        y[0] = value
        return y
    return fn


def _add(delta):
    def fn(t, y):
        y[0] += delta
        return y
    return fn


def _spikes(amplitude, every=10):
    def fn(t, y):
        if int(round(t / 1e-3)) % every == 0:
            y[0] += amplitude
        return y
    return fn


def _noise(sigma):
    rng = np.random.default_rng(11)

    def fn(t, y):
        return y + rng.normal(0.0, sigma, y.size)
    return fn


FAULTS = {
    "dropout to 0 m": lambda: _set(0.0),
    "stuck at last value": _stuck,
    "bias step +0.1 mm": lambda: _add(1e-4),
    "spikes +5 mm every 10 ms": lambda: _spikes(5e-3),
    "noise burst 50 um on every sensor": lambda: _noise(5e-5),
    "absurd finite 1e300": lambda: _set(1e300),
    "NaN": lambda: _set(math.nan),
}


@pytest.fixture(scope="module")
def reference(case):
    return run_case(case, engine="compiled").result


@pytest.mark.parametrize("fault", list(FAULTS))
def test_loop_recovers_from_each_sensor_fault_within_the_stated_time(case, reference, fault):
    code = generate_code(case, name="fl", precision="float")
    inner = GeneratedController(case.form, code)
    ctrl = CorruptedMeasurement(inner, _window(FAULTS[fault]()), case.plant.ny, case.plant.nu)
    res = simulate(case.plant, ctrl, case.timing, case.setup, case.x0, engine="compiled")
    assert not ctrl.errors
    assert res.status == "completed", res.message
    z_ref = case.form.ref[0]
    after = res.t >= WINDOW[1] + RECOVERY_TIME_S
    dev = np.max(np.abs(res.states["z"][after] - z_ref)) / z_ref
    assert dev <= RECOVERED, (fault, dev)
    # and the loop did see the fault: the run departs from the fault-free one in the window
    during = (res.t >= WINDOW[0]) & (res.t < WINDOW[1] + 0.05)
    assert np.max(np.abs(res.states["z"][during] - reference.states["z"][during])) > 0
