"""Fault-tolerant slice-motor controller: plausible bounds of every reading, the clamped
speed integral, the twin and the generated C agreeing on fault inputs, and recovery in
closed loop from every sensor-fault class within the time NAME.md states."""

import math
from importlib import resources

import numpy as np
import pytest
from cffi import FFI

from magbearing.codegen.harness import CorruptedMeasurement
from magbearing.codegen.sil import GeneratedController, SILLibrary, build_sil_library
from magbearing.plants.bsm import controller as ctl
from magbearing.plants.bsm.codegen import RECOVERY_TIME_S
from magbearing.run import build_case, generate_code, run_case
from magbearing.scenario import load_scenario
from magbearing.sim.engine import simulate

SCEN = resources.files("magbearing").joinpath("scenarios")
T_END = 0.2                    # s
WINDOW = (0.08, 0.1)           # s, the fault is active in [t0, t1)
RECOVERED = 0.1                # |r - r_fault_free| / clearance after the recovery time
TWIN_RTOL = 1e-9               # of the voltage limit (the double C folds constants)


@pytest.fixture(scope="module")
def case():
    return build_case(load_scenario(str(SCEN.joinpath("bsm_fig6.toml"))).replace(
        "window", [], "t_end", T_END))


def test_bounds_follow_the_scenario(case):
    f = case.design.form
    p = f.params
    b = f.plausible_bounds()
    assert b[:3] == (2 * f.voltage_limit / p.R, 2 * f.voltage_limit / p.R, 2 * f.voltage_limit / p.R_A)
    assert b[3] == b[4] == 2 * p.clearance
    # the angle: where one step of the number is 2 rad (no angle left in it)
    assert b[5] == 2.0 ** 53 and np.spacing(b[5]) == 2.0
    assert f.plausible_bounds("float")[5] == 2.0 ** 24 and np.spacing(np.float32(2.0 ** 24)) == 2.0
    assert b[6] == 2 * max(abs(f.omega_grid[-1]), *map(abs, f.speed_profile.range()))
    assert f.sigma_limit() * abs(f.k_drive[2]) == pytest.approx(f.voltage_limit, rel=1e-15)


@pytest.mark.parametrize("name", ["demo", "bsm_fig6", "bsm_fig7", "bsm_lvad"])
def test_nominal_runs_never_meet_a_bound(name):
    """The bounds and the clamp must not bind in the shipped scenarios."""
    case = build_case(load_scenario(str(SCEN.joinpath(f"{name}.toml"))))
    run = run_case(case, engine="compiled").result
    f = case.design.form
    Y = np.abs(run.measured.data)
    assert np.all(Y < np.array(f.plausible_bounds()) / 1.5)      # a margin of 1.5 at least
    twin = f.twin()
    st = twin.init()
    sig = 0.0
    for tk, yk in zip(run.t[::5], run.measured.data[::5]):     # every 5th sample: the twin is slow
        _u, st, _ = twin.step(tk, yk, st)
        sig = max(sig, abs(st.sigma))
        assert st.fault_word & ~ctl.FAULT_SPEED_CLAMPED == 0
    assert sig < f.sigma_limit()


def _faulty(case):
    run = run_case(case, engine="compiled").result
    Y = run.measured.data[:700].copy()
    Y[100:105, 3] = np.nan                    # position NaN
    Y[120:125, 0] = 1e30                      # absurd current (finite in float too)
    Y[140:150, 6] = 5e4                       # speed glitch beyond the bound
    Y[160:170, 4] = 5e-3                      # position beyond twice the clearance
    Y[180, 5] = np.inf                        # angle
    Y[200:700, 6] = 0.5 * Y[200:700, 6]       # speed plausible but wrong: integral clamp
    return run.t[:700], Y


@pytest.mark.parametrize("precision", ["double", "float"])
def test_twin_and_generated_code_agree_on_fault_inputs(case, precision):
    t, Y = _faulty(case)
    form = case.design.form
    code = generate_code(case, name="bt", precision=precision)
    lib = SILLibrary(code)
    ffi = FFI()
    ffi.cdef("unsigned int bt_sil_fault(const void *s); const char *bt_fault_reason(unsigned int);")
    c = ffi.dlopen(str(build_sil_library(code)))
    state, config = lib.new_instance(form.sil_config())
    twin = form.twin()
    st = twin.init()
    worst, seen = 0.0, 0
    for tk, yk in zip(t, Y):
        u_t, st, flags_t = twin.step(tk, yk, st)
        u_c, flags_c = lib.step(state, config, tk, yk, 3)
        word = int(c.bt_sil_fault(ffi.cast("void *", lib.address(state))))
        assert np.all(np.isfinite(u_c))
        worst = max(worst, float(np.max(np.abs(u_c - u_t))) / form.voltage_limit)
        if precision == "double":
            assert word & ~ctl.FAULT_OUTPUT_LIMITED == st.fault_word, tk
            assert flags_c == flags_t
        seen |= word
    assert worst <= (TWIN_RTOL if precision == "double" else 1e-3)
    for bit in (ctl.FAULT_NONFINITE_INPUT, ctl.FAULT_IMPLAUSIBLE_CURRENT,
                ctl.FAULT_IMPLAUSIBLE_POSITION, ctl.FAULT_IMPLAUSIBLE_SPEED,
                ctl.FAULT_INTEGRAL_CLAMPED):
        assert seen & bit, bit
        assert ffi.string(c.bt_fault_reason(bit)).decode() == ctl.FAULT_REASONS[bit]


# ------------------------------------------------------------------ closed loop
def _in_window(fn):
    def corrupt(t, y):
        return fn(t, y) if WINDOW[0] <= t < WINDOW[1] else y
    return corrupt


def _channel(k, how):
    held = {}

    def fn(t, y):
        held.setdefault("v", y[k])
        y[k] = how(t, y[k], held["v"])
        return y
    return fn


rng = np.random.default_rng(5)
FAULTS = {
    "position dropout to 0 m": (3, lambda t, v, v0: 0.0),
    "position stuck": (3, lambda t, v, v0: v0),
    "position bias step +50 um": (3, lambda t, v, v0: v + 5e-5),
    "position spikes +5 mm every 1 ms": (3, lambda t, v, v0: v + (5e-3 if round(t / 1e-4) % 10 == 0 else 0.0)),
    # inside the bounds noise cannot be told from motion: 10 um reaches 63 % of the
    # clearance and 20 um touches down (docs in NAME.md); 5 um is survived
    "position noise burst 5 um": (3, lambda t, v, v0: v + rng.normal(0.0, 5e-6)),
    "current absurd 1e300": (0, lambda t, v, v0: 1e300),
    "position NaN": (3, lambda t, v, v0: math.nan),
    "speed glitch to 10x": (6, lambda t, v, v0: 10.0 * v),
    "speed glitch to 0": (6, lambda t, v, v0: 0.0),
}


@pytest.fixture(scope="module")
def fault_free(case):
    return run_case(case, engine="compiled").result


@pytest.mark.parametrize("fault", list(FAULTS))
def test_loop_recovers_from_each_sensor_fault_within_the_stated_time(case, fault_free, fault):
    k, how = FAULTS[fault]
    code = generate_code(case, name="bl", precision="float")
    inner = GeneratedController(case.design.form, code)
    ctrl = CorruptedMeasurement(inner, _in_window(_channel(k, how)), case.plant.ny, case.plant.nu)
    res = simulate(case.plant, ctrl, case.timing, case.setup, case.x0, engine="compiled")
    assert not ctrl.errors
    assert res.status == "completed", res.message
    clearance = case.scenario.params().clearance
    dr = np.hypot(res.states["x"] - fault_free.states["x"], res.states["y"] - fault_free.states["y"])
    after = res.t >= WINDOW[1] + RECOVERY_TIME_S
    assert np.max(dr[after]) / clearance <= RECOVERED, (fault, np.max(dr[after]) / clearance)
