"""Sensor and actuator faults (``magbearing.sim.faults``, ``_core/engine.c``).

Per fault class: (1) an independent expectation on a plant with a closed form (a clock
x' = 1 read as y = [x, u], or integrators x' = u), on both engines, and (2) the compiled
engine and the Python twin on one closed loop with noise, ADC, saturation and DAC, bit for
bit in the readings, commands and applied inputs (the same IEEE operations in the same
order) and within ROUNDING_ATOL in the states. Expected values are written from the
definition of each fault, never taken from an engine.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from engine_loop import (ENGINES, NOISE_SIGMAS, ROUNDING_ATOL, _on_callback_error,
                         clock_plant, integrator_plant, make_plant)
from magbearing.sim.blocks import ActuatorChannel, SensorChannel, quantize
from magbearing.sim.engine import LoopSetup, Timing, simulate
from magbearing.sim.faults import FaultError, resolve_faults

TS = 0.01


def fault(kind, channel, t_start=0.0, t_end=math.inf, **kw):
    """A fault entry as the scenario gives it (the engine reads attributes only)."""
    return SimpleNamespace(kind=kind, channel=channel, t_start=t_start, t_end=t_end, **kw)


def run(plant, controller, engine, faults, *, n, sensors=None, actuators=None, u_init=None,
        controller_on=None, delay=False, seed=0):
    timing = Timing(ts=TS, t_end=n * TS, substeps=4, delay=delay)
    setup = LoopSetup(sensors=sensors or (SensorChannel(),) * plant.ny,
                      actuators=actuators or (ActuatorChannel(),) * plant.nu, seed=seed,
                      controller_on=controller is not None if controller_on is None
                      else controller_on, u_init=u_init, faults=tuple(faults))
    return simulate(plant, controller, timing, setup, np.zeros(plant.nx), engine=engine)


class Linear:
    """u = bias - K y (explicit state: the step count), with a C step by cffi callback."""

    ts = TS

    def __init__(self, K, bias):
        self.K, self.bias = np.atleast_2d(np.asarray(K, float)), np.asarray(bias, float)

    def init(self):
        return 0

    def step(self, t, y, state):
        return self.bias - self.K @ np.asarray(y, float), state + 1, 0

    def counters(self, state):
        return {"steps": state}

    def c_binding(self, ffi, lib):
        """A C step calling ``step`` (the same Python function in both engines)."""
        from magbearing.kit import ControllerBinding

        ny, nu = self.K.shape[1], self.K.shape[0]

        def c_step(state, config, t, y, u):
            u[0:nu] = [float(v) for v in self.step(t, ffi.unpack(y, ny), 0)[0]]
            return 0

        cb = ffi.callback("mb_step_fn", c_step, onerror=_on_callback_error)
        return ControllerBinding(descriptor=ffi.new("mb_controller *", {"step": cb}),
                                 keepalive=cb, counters=dict)


class Scripted(Linear):
    """Row k of ``commands`` at its k-th call, whatever it reads."""

    def __init__(self, commands):
        self.commands = np.asarray(commands, float)
        self.K = np.zeros((self.commands.shape[1], 1))

    def step(self, t, y, state):
        return self.commands[int(round(t / TS))], state + 1, 0


def readings(engine, faults, n=20, **kw):
    """The clock plant under no controller: y[:, 0] = t_k unless a fault changes it."""
    return run(clock_plant(), None, engine, faults, n=n, u_init=(0.25,), **kw)


T_K = np.arange(20) * TS


# ---- sensor faults against their definitions -----------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
def test_dropout_reads_the_value_inside_the_window_only(engine):
    res = readings(engine, [fault("dropout", "y0", 0.05, 0.1, value=-3.0)])
    y = res.measured.data[:, 0]
    inside = (T_K >= 0.05 - 1e-12) & (T_K < 0.1 - 1e-12)
    assert inside.sum() == 5
    np.testing.assert_array_equal(y[inside], -3.0)
    np.testing.assert_allclose(y[~inside], T_K[~inside], rtol=0, atol=ROUNDING_ATOL)
    np.testing.assert_array_equal(res.measured.data[:, 1], 0.25)        # other channel


@pytest.mark.parametrize("engine", ENGINES)
def test_dropout_value_goes_through_the_adc(engine):
    adc = SensorChannel(adc_bits=4, lo=-1.0, hi=1.0)
    res = readings(engine, [fault("dropout", "y0", 0.0, 0.05, value=0.3)], sensors=(adc, adc))
    assert res.measured.data[0, 0] == quantize(0.3, 4, -1.0, 1.0) == 0.25


@pytest.mark.parametrize("engine", ENGINES)
def test_stuck_holds_the_last_good_reading(engine):
    """During the window the reading is constant and equal to the last reading before it;
    afterwards the sensor reads the plant again."""
    res = readings(engine, [fault("stuck", "y0", 0.07, 0.12)])
    y = res.measured.data[:, 0]
    np.testing.assert_array_equal(y[7:12], y[6])
    np.testing.assert_allclose(y[6], 0.06, rtol=0, atol=ROUNDING_ATOL)
    np.testing.assert_allclose(y[12:], T_K[12:], rtol=0, atol=ROUNDING_ATOL)


@pytest.mark.parametrize("engine", ENGINES)
def test_stuck_from_the_start_holds_the_first_reading(engine):
    res = readings(engine, [fault("stuck", "y0", 0.0, 0.05)])
    np.testing.assert_array_equal(res.measured.data[:5, 0], 0.0)


@pytest.mark.parametrize("engine", ENGINES)
def test_bias_step_and_gain(engine):
    res = readings(engine, [fault("bias", "y0", 0.1, bias=0.5),
                            fault("gain", "y1", 0.0, 0.1, gain=-2.0)])
    y = res.measured.data
    np.testing.assert_allclose(y[:10, 0], T_K[:10], rtol=0, atol=ROUNDING_ATOL)
    np.testing.assert_allclose(y[10:, 0], T_K[10:] + 0.5, rtol=0, atol=ROUNDING_ATOL)
    np.testing.assert_array_equal(y[:10, 1], -0.5)
    np.testing.assert_array_equal(y[10:, 1], 0.25)


@pytest.mark.parametrize("engine", ENGINES)
def test_spikes_by_period_and_by_times(engine):
    res = readings(engine, [fault("spikes", "y0", 0.02, 0.15, amplitude=7.0, period=0.05),
                            fault("spikes", "y1", 0.0, amplitude=-1.0, times=(0.031, 0.12))])
    extra0 = res.measured.data[:, 0] - T_K
    extra1 = res.measured.data[:, 1] - 0.25
    want0 = np.zeros(20)
    want0[[2, 7, 12]] = 7.0                 # 0.02, 0.07, 0.12; 0.17 is past t_end
    want1 = np.zeros(20)
    want1[[4, 12]] = -1.0                   # first samples at or after 0.031 and 0.12
    np.testing.assert_allclose(extra0, want0, rtol=0, atol=ROUNDING_ATOL)
    np.testing.assert_array_equal(extra1, want1)


@pytest.mark.parametrize("engine", ENGINES)
def test_noise_burst_is_seeded_white_noise_of_its_std(engine):
    n, std = 4000, 0.2
    plant = make_plant("zero", 1, 1, 1, rhs=lambda t, x, u, p: [0.0],
                       output=lambda t, x, u, p: [0.0])
    burst = [fault("noise_burst", "y0", 10.0, 30.0, std=std, seed=5)]
    y = run(plant, None, engine, burst, n=n, u_init=(0.0,)).measured.data[:, 0]
    assert np.all(y[:1000] == 0.0) and np.all(y[3000:] == 0.0)
    w = y[1000:3000]
    m = w.size
    assert abs(w.mean()) < NOISE_SIGMAS * std / math.sqrt(m)
    assert abs(w.std() - std) < NOISE_SIGMAS * std / math.sqrt(2 * m)
    assert abs(np.corrcoef(w[:-1], w[1:])[0, 1]) < NOISE_SIGMAS / math.sqrt(m)
    again = run(plant, None, engine, burst, n=n, u_init=(0.0,)).measured.data[:, 0]
    np.testing.assert_array_equal(again, y)
    other = [fault("noise_burst", "y0", 10.0, 30.0, std=std, seed=6)]
    assert not np.array_equal(run(plant, None, engine, other, n=n,
                                  u_init=(0.0,)).measured.data[:, 0], y)


@pytest.mark.parametrize("engine", ENGINES)
def test_delay_reads_the_value_of_d_samples_earlier(engine):
    res = readings(engine, [fault("delay", "y0", 0.05, 0.15, delay=0.03)])
    y = res.measured.data[:, 0]
    k = np.arange(20)
    want = np.where((k >= 5) & (k < 15), T_K[np.maximum(k - 3, 0)], T_K)
    np.testing.assert_allclose(y, want, rtol=0, atol=ROUNDING_ATOL)


@pytest.mark.parametrize("engine", ENGINES)
def test_delay_from_the_start_reads_the_first_sample(engine):
    y = readings(engine, [fault("delay", "y0", 0.0, delay=0.04)]).measured.data[:, 0]
    np.testing.assert_allclose(y[:5], 0.0, rtol=0, atol=ROUNDING_ATOL)
    np.testing.assert_allclose(y[4:], T_K[:16], rtol=0, atol=ROUNDING_ATOL)


# ---- actuator faults against their definitions ------------------------------------------------
def _integrators(engine, faults, commands, limit=math.inf, **kw):
    acts = (ActuatorChannel(-limit, limit),) * 2
    return run(integrator_plant(2), Scripted(commands), engine, faults, n=len(commands),
               actuators=acts, **kw)


@pytest.mark.parametrize("engine", ENGINES)
def test_voltage_sag_scales_the_limits_of_the_applied_input(engine):
    cmd = np.tile([3.0, -3.0], (20, 1))
    res = _integrators(engine, [fault("voltage_sag", "u0", 0.05, 0.1, fraction=0.5),
                                fault("voltage_sag", "u1", 0.05, 0.1, fraction=0.25)], cmd,
                       limit=2.0)
    inside = np.zeros(20, bool)
    inside[5:10] = True
    np.testing.assert_array_equal(res.commands.data, np.tile([2.0, -2.0], (20, 1)))
    np.testing.assert_array_equal(res.applied.data[inside], np.tile([1.0, -0.5], (5, 1)))
    np.testing.assert_array_equal(res.applied.data[~inside], np.tile([2.0, -2.0], (15, 1)))
    # the plant integrates what is applied: x0(t_20) = 0.01 (15 * 2 + 5 * 1)
    x_end = res.states.data[-1] + TS * res.applied.data[-1]
    np.testing.assert_allclose(x_end, [TS * 35.0, -TS * 32.5], rtol=0, atol=ROUNDING_ATOL)


@pytest.mark.parametrize("engine", ENGINES)
def test_gain_drop_and_coil_open(engine):
    cmd = np.tile([1.0, 1.0], (20, 1))
    res = _integrators(engine, [fault("gain_drop", "u0", 0.1, gain=0.3),
                                fault("coil_open", "u1", 0.05, 0.15)], cmd)
    ua = res.applied.data
    np.testing.assert_array_equal(ua[:10, 0], 1.0)
    np.testing.assert_array_equal(ua[10:, 0], 0.3)
    np.testing.assert_array_equal(ua[5:15, 1], 0.0)
    np.testing.assert_array_equal(ua[np.r_[0:5, 15:20], 1], 1.0)
    x1 = res.states.data[:, 1]
    np.testing.assert_array_equal(x1[5:16], x1[5])                 # no input, no motion
    np.testing.assert_array_equal(res.commands.data, cmd)           # the command is unchanged


@pytest.mark.parametrize("engine", ENGINES)
def test_actuator_fault_acts_on_the_held_input_with_the_computation_delay(engine):
    cmd = np.column_stack([np.arange(20.0), np.zeros(20)])
    res = _integrators(engine, [fault("coil_open", "u0", 0.05, 0.1)], cmd, delay=True,
                       u_init=(0.0, 0.0))
    want = np.concatenate([[0.0], np.arange(19.0)])                 # held one sample
    want[5:10] = 0.0
    np.testing.assert_array_equal(res.applied.data[:, 0], want)


@pytest.mark.parametrize("engine", ENGINES)
def test_sensors_read_the_faulted_input(engine):
    """The clock's second output reads the input applied to the plant (clause 2)."""
    res = run(clock_plant(), Scripted(np.full((20, 1), 0.8)), engine,
              [fault("gain_drop", "u0", 0.05, 0.1, gain=0.5)], n=20)
    y1 = res.measured.data[:, 1]
    np.testing.assert_array_equal(y1[6:11], 0.4)       # input of [t_5, t_10) read at t_6..t_10
    np.testing.assert_array_equal(y1[11:], 0.8)


# ---- the compiled engine against the Python twin -----------------------------------------------
def _oscillators():
    """Two damped oscillators x'' = -4 x - 0.4 x' + u, read as positions."""
    def rhs(t, x, u, p):
        return [x[1], -4.0 * x[0] - 0.4 * x[1] + u[0], x[3], -4.0 * x[2] - 0.4 * x[3] + u[1]]
    return make_plant("oscillators", 4, 2, 2, rhs=rhs,
                      output=lambda t, x, u, p: [x[0], x[2]])


ALL_CLASSES = {
    "dropout": [fault("dropout", "y0", 0.3, 0.6, value=0.1)],
    "stuck": [fault("stuck", "y1", 0.25, 0.7)],
    "bias": [fault("bias", "y0", 0.4, bias=-0.05)],
    "gain": [fault("gain", "y1", 0.2, 0.8, gain=0.6)],
    "spikes": [fault("spikes", "y0", 0.1, amplitude=0.3, period=0.07),
               fault("spikes", "y1", 0.0, amplitude=-0.2, times=(0.33, 0.5))],
    "noise_burst": [fault("noise_burst", "y0", 0.3, 0.5, std=0.02, seed=3)],
    "delay": [fault("delay", "y1", 0.2, 0.9, delay=0.05)],
    "voltage_sag": [fault("voltage_sag", "u0", 0.1, 0.6, fraction=0.4)],
    "gain_drop": [fault("gain_drop", "u1", 0.3, gain=0.2)],
    "coil_open": [fault("coil_open", "u0", 0.45, 0.55)],
}
ALL_CLASSES["all_at_once"] = [f for k, v in ALL_CLASSES.items() if k != "all_at_once"
                              for f in v]


@pytest.mark.parametrize("delay", [False, True], ids=["no_delay", "delay"])
@pytest.mark.parametrize("name", sorted(ALL_CLASSES))
def test_compiled_engine_agrees_with_the_python_twin(name, delay):
    plant = _oscillators()
    ctrl = Linear([[3.0, 0.5], [-0.5, 3.0]], [1.0, -0.6])
    sensors = (SensorChannel(noise_std=1e-3, adc_bits=12, lo=-2.0, hi=2.0),) * 2
    actuators = (ActuatorChannel(-1.5, 1.5, dac_bits=10),) * 2
    got = {e: run(plant, ctrl, e, ALL_CLASSES[name], n=100, sensors=sensors,
                  actuators=actuators, delay=delay, seed=11) for e in ENGINES}
    c, py = got["compiled"], got["python"]
    assert c.status == py.status == "completed"
    np.testing.assert_array_equal(c.measured.data, py.measured.data)
    np.testing.assert_array_equal(c.commands.data, py.commands.data)
    np.testing.assert_array_equal(c.applied.data, py.applied.data)
    np.testing.assert_allclose(c.states.data, py.states.data, rtol=0, atol=ROUNDING_ATOL)
    clean = run(plant, ctrl, "compiled", [], n=100, sensors=sensors, actuators=actuators,
                delay=delay, seed=11)
    assert not np.array_equal(clean.measured.data, c.measured.data)   # the fault did act


def test_chunked_compiled_run_keeps_the_fault_memory():
    """The compiled loop runs in chunks with progress reports; the delay line and the held
    value of a stuck sensor carry over from one chunk to the next."""
    plant = _oscillators()
    ctrl = Linear([[3.0, 0.5], [-0.5, 3.0]], [1.0, -0.6])
    faults = ALL_CLASSES["delay"] + ALL_CLASSES["stuck"]
    timing = Timing(ts=TS, t_end=1.0)
    setup = LoopSetup(sensors=(SensorChannel(),) * 2, actuators=(ActuatorChannel(),) * 2,
                      faults=tuple(faults))
    whole = simulate(plant, ctrl, timing, setup, np.zeros(4))
    chunked = simulate(plant, ctrl, timing, setup, np.zeros(4), progress=lambda f: None)
    np.testing.assert_array_equal(whole.measured.data, chunked.measured.data)


def test_no_fault_is_the_same_run_as_before():
    """An empty fault list leaves the loop as it was (the fault-free path of the C loop)."""
    plant = _oscillators()
    ctrl = Linear([[3.0, 0.5], [-0.5, 3.0]], [1.0, -0.6])
    a = run(plant, ctrl, "compiled", [], n=50)
    b = run(plant, ctrl, "compiled", [fault("bias", "y0", 5.0, bias=1.0)], n=50)  # after t_end
    np.testing.assert_array_equal(a.states.data, b.states.data)
    np.testing.assert_array_equal(a.applied.data, b.applied.data)


# ---- resolution errors -----------------------------------------------------------------
def test_unknown_channel_and_too_short_delay_are_refused():
    plant = clock_plant()
    with pytest.raises(FaultError, match=r"faults\[0\]\.channel: 'u0' is not an output"):
        resolve_faults([fault("bias", "u0", bias=1.0)], plant, TS, 10)
    with pytest.raises(FaultError, match=r"faults\[1\]\.channel: 'y0' is not an input"):
        resolve_faults([fault("stuck", "y0"), fault("coil_open", "y0")], plant, TS, 10)
    with pytest.raises(FaultError, match=r"faults\[0\]\.delay: .* half a sample"):
        resolve_faults([fault("delay", "y0", delay=0.004)], plant, TS, 10)


def test_spikes_with_a_period_below_the_sample_time_hit_every_sample():
    """A period shorter than a sample is a spike at every sample of the window (and does
    not enumerate 1e12 spike times)."""
    rows = resolve_faults([fault("spikes", "y0", 0.05, 0.1, amplitude=2.0, period=1e-12)],
                          clock_plant(), TS, 20)
    np.testing.assert_array_equal(rows[0].series, np.full(5, 2.0))
