"""The sampled-data timing contract of ``magbearing.sim.engine``, one test per clause.

Every clause that concerns both engines is checked on ``engine="compiled"`` (the C core,
``_core/engine.c``) and ``engine="python"`` (the readable twin), with expected values
from closed forms, never from an engine.

Plants and controllers made for the tests reach the compiled engine through cffi
callbacks: ``c_binding`` fills ``mb_plant`` / ``mb_controller`` with C function pointers
that call the same Python functions the Python engine calls. So the C loop (sampling,
hold, delay, saturation, DAC/ADC, RK4, event, divergence) runs around a plant whose
solution is known exactly. The bearingless slice motor (the one C plant of the core) is
used where it has a closed form: rotor at rest (omega = 0, phi = 0, drive voltage 0),
where the bearing axes are linear,

    L i' = u - R i - k_i v,   m v' = k_i i + k_s (1 +- c_s) r.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pytest
from scipy.linalg import expm

from magbearing.plants.bsm.params import default_bsm_params
from magbearing.plants.bsm.model import BSMPlantInputs, bsm_plant_model
from magbearing.sim.plant import PlantModel
from magbearing.sim.blocks import ActuatorChannel, SensorChannel
from magbearing.sim.engine import LoopSetup, Timing, simulate

ENGINES = ("compiled", "python")

# ---- tolerances ------------------------------------------------------------------------
ROUNDING_ATOL = 1e-13       # sums of a few dozen O(1) floating-point steps (values <= ~10)
LINEAR_EVENT_TOL = 1e-12    # s, linear interpolation is exact for a linear crossing
RK4_ORDER_RANGE = (3.8, 4.2)
RK4_RTOL = 1e-9             # RK4 at the fine substep count vs the closed form (scaled)
SOLVE_IVP_RTOL = 1e-10      # DOP853 at rtol 1e-13 vs the closed form (scaled)
NOISE_SIGMAS = 5.0          # statistical checks at 5 standard errors (false alarm ~1e-6)


# ---- test plants and controllers ---------------------------------------------------------
CALLBACK_ERRORS: list[BaseException] = []


def _on_callback_error(exc_type, exc_value, tb):
    """cffi swallows exceptions in callbacks (returning 0); keep them for ``run``."""
    CALLBACK_ERRORS.append(exc_value)


def make_plant(name: str, nx: int, nu: int, ny: int, rhs: Callable, output: Callable,
               event: Callable | None = None, event_name: str = "event") -> PlantModel:
    """A PlantModel from Python functions, bound to the compiled engine by callbacks."""

    def c_binding(ffi, lib, p):
        def c_rhs(t, x, u, _p, dx):
            for i, v in enumerate(rhs(t, ffi.unpack(x, nx), ffi.unpack(u, nu), p)):
                dx[i] = v

        def c_output(t, x, u, _p, y):
            for i, v in enumerate(output(t, ffi.unpack(x, nx), ffi.unpack(u, nu), p)):
                y[i] = v

        def c_event(t, x, _p):
            return event(t, ffi.unpack(x, nx), p)

        keep = [ffi.callback("mb_rhs_fn", c_rhs, onerror=_on_callback_error),
                ffi.callback("mb_output_fn", c_output, onerror=_on_callback_error)]
        c_plant = ffi.new("mb_plant *")
        c_plant.nx, c_plant.nu, c_plant.ny = nx, nu, ny
        c_plant.rhs, c_plant.output = keep
        if event is not None:
            keep.append(ffi.callback("mb_event_fn", c_event, onerror=_on_callback_error))
            c_plant.event = keep[-1]
        return c_plant, keep

    return PlantModel(
        name=name,
        state_names=tuple(f"x{i}" for i in range(nx)), state_units=("1",) * nx,
        input_names=tuple(f"u{i}" for i in range(nu)), input_units=("1",) * nu,
        output_names=tuple(f"y{i}" for i in range(ny)), output_units=("1",) * ny,
        rhs=rhs, output=output, event=event, params=None, c_binding=c_binding,
        event_name=event_name)


def clock_plant(event_time: float | None = None) -> PlantModel:
    """x' = 1 (x = t from x0 = 0); y = [x, u]; optional event g = T - x (crosses at T)."""
    event = None if event_time is None else (lambda t, x, p: event_time - x[0])
    return make_plant("clock", 1, 1, 2, rhs=lambda t, x, u, p: [1.0],
                      output=lambda t, x, u, p: [x[0], u[0]], event=event,
                      event_name="crossing")


def integrator_plant(n: int) -> PlantModel:
    """x' = u (n channels), y = x: x(t_k+1) - x(t_k) is the integral of the held input."""
    return make_plant("integrator", n, n, n, rhs=lambda t, x, u, p: list(u),
                      output=lambda t, x, u, p: list(x))


def silent_plant(ny: int) -> PlantModel:
    """x' = 0 and all outputs 0: what the sensors report is noise and ADC alone."""
    return make_plant("silent", 1, 1, ny, rhs=lambda t, x, u, p: [0.0],
                      output=lambda t, x, u, p: [0.0] * ny)


def ideal_sensors(n: int) -> tuple[SensorChannel, ...]:
    return (SensorChannel(),) * n


def ideal_actuators(n: int) -> tuple[ActuatorChannel, ...]:
    return (ActuatorChannel(),) * n


class ScriptedController:
    """Outputs row k of ``commands`` at its k-th call and records (t, y) of every call.

    Explicit-state protocol (``kit.DiscreteController``): the state is the call count;
    ``c_binding`` gives the compiled engine a C step that calls ``step``.
    """

    ts = 0.0

    def __init__(self, commands, ny: int):
        self.commands = np.atleast_2d(np.asarray(commands, float))
        self.ny = ny
        self.calls: list[tuple[float, np.ndarray]] = []

    def init(self) -> int:
        self.calls = []
        return 0

    def step(self, t, y, state):
        self.calls.append((float(t), np.array(y, float)))
        return self.commands[state], state + 1, 0

    def counters(self, state) -> dict:
        return {"steps": state}

    def c_binding(self, ffi, lib):
        from magbearing.kit import ControllerBinding

        box = [self.init()]

        def c_step(state, config, t, y, u):
            out, box[0], flags = self.step(t, ffi.unpack(y, self.ny), box[0])
            for i, v in enumerate(out):
                u[i] = v
            return flags

        cb = ffi.callback("mb_step_fn", c_step, onerror=_on_callback_error)
        ctrl = ffi.new("mb_controller *")
        ctrl.step = cb
        return ControllerBinding(descriptor=ctrl, keepalive=cb,
                                 counters=lambda: self.counters(box[0]))


def run(plant: PlantModel, controller, engine: str, *, ts: float, t_end: float, x0,
        substeps: int = 4, delay: bool = False, integrator: str = "rk4", sensors=None,
        actuators=None, seed: int = 0, controller_on: bool = True, u_init=None):
    """One simulate() call with ideal sensors/actuators unless given."""
    timing = Timing(ts=ts, t_end=t_end, substeps=substeps, delay=delay, integrator=integrator)
    setup = LoopSetup(sensors=sensors or ideal_sensors(plant.ny),
                      actuators=actuators or ideal_actuators(plant.nu), seed=seed,
                      controller_on=controller_on, u_init=u_init)
    CALLBACK_ERRORS.clear()
    result = simulate(plant, controller, timing, setup, x0, engine=engine)
    assert not CALLBACK_ERRORS, f"exception in a cffi callback: {CALLBACK_ERRORS[0]!r}"
    if integrator == "rk4":
        assert result.info["engine"] == engine
    return result


# ---- the slice motor at rest ---------------------------------------------------------------
def bsm_at_rest(**overrides) -> PlantModel:
    return bsm_plant_model(BSMPlantInputs(default_bsm_params(**overrides)))


def bsm_at_rest_matrices(p) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the slice motor linearized exactly at omega = 0, phi = 0, i_m = 0, u_m = 0.

    State [i_x, i_y, i_m, x, y, phi, v_x, v_y, omega]; with omega = 0 and i_m = u_m = 0
    the drive states stay 0 (the load term omega|omega| vanishes identically), phi stays
    0, and cos 2phi = 1, sin 2phi = 0 make the bearing part linear.
    """
    A = np.zeros((9, 9))
    B = np.zeros((9, 3))
    for ax, (i, r, v) in enumerate(((0, 3, 6), (1, 4, 7))):
        stiff = p.k_s * (1 + p.c_s if ax == 0 else 1 - p.c_s)
        A[i, i], A[i, v], B[i, ax] = -p.R / p.L, -p.k_i / p.L, 1 / p.L
        A[r, v] = 1.0
        A[v, i], A[v, r] = p.k_i / p.mass, stiff / p.mass
    A[2, 2], A[2, 8], B[2, 2] = -p.R_A / p.L_A, -p.k_emf / p.L_A, 1 / p.L_A
    A[5, 8] = 1.0
    A[8, 2] = p.k_torque / p.inertia
    return A, B


def held_input_solution(A, B, u, x0, t: np.ndarray) -> np.ndarray:
    """x(t) of x' = A x + B u with u constant: exp of the augmented matrix [[A, Bu], [0, 0]]."""
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = A, B @ np.asarray(u, float)
    z0 = np.append(x0, 1.0)
    return np.array([(expm(M * tk) @ z0)[:n] for tk in t])


def scaled_error(X: np.ndarray, X_exact: np.ndarray) -> float:
    """Max error, each state scaled by its largest exact magnitude (zero states: absolute)."""
    scale = np.abs(X_exact).max(axis=0)
    scale[scale == 0] = 1.0
    return float(np.max(np.abs(X - X_exact) / scale))


# ---- clause 1 ----------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("ts, t_end, n_expected", [
    (0.1, 1.0, 10),
    (0.1, 0.3, 3),          # 0.3 / 0.1 = 2.9999999999999996: rounded, not truncated
    (0.1, 1.04, 10),        # t_end between samples: nearest sample count
    (0.1, 1.06, 11),        # ... rounded up: the run covers [0, 1.1] beyond t_end
    (0.125, 0.125, 1),
    (1e-4, 0.0123, 123),
])
def test_clause1_sample_instants(engine, ts, t_end, n_expected):
    """t_k = k Ts, k = 0 .. N-1, N = round(t_end / Ts); the run covers [0, N Ts]."""
    assert n_expected == round(t_end / ts)
    ctrl = ScriptedController(np.zeros((n_expected, 1)), ny=2)
    res = run(clock_plant(), ctrl, engine, ts=ts, t_end=t_end, x0=[0.0])

    t_k = np.arange(n_expected) * ts
    assert res.status == "completed"
    assert res.t.shape == (n_expected,)
    np.testing.assert_array_equal(res.t, t_k)
    np.testing.assert_array_equal([t for t, _ in ctrl.calls], t_k)   # the controller's clock
    assert res.t_end == n_expected * ts
    # the state x = t of the clock plant is logged at the same instants
    np.testing.assert_allclose(res.states["x0"], t_k, rtol=0, atol=ROUNDING_ATOL)


# ---- clause 2 ----------------------------------------------------------------------------
def _sensors_read_plant_at_t_k(engine):
    """y_k = output(t_k, x(t_k), u_held): the clock plant reports y = [x, u] = [t, u]."""
    for delay in (False, True):
        n, ts, u_init = 12, 0.01, -7.0
        commands = 1.0 + np.arange(n)               # u_k = k + 1
        ctrl = ScriptedController(commands[:, None], ny=2)
        res = run(clock_plant(), ctrl, engine, ts=ts, t_end=n * ts, x0=[0.0], delay=delay,
                  u_init=[u_init])
        t_k = np.arange(n) * ts
        seen = np.array([y for _, y in ctrl.calls])
        np.testing.assert_array_equal(seen, res.measured.data)   # logged = what it read
        # x(t_k) = t_k: read at t_k, not at t_k+1 nor a substep earlier (h = 2.5e-3)
        np.testing.assert_allclose(seen[:, 0], t_k, rtol=0, atol=ROUNDING_ATOL)
        # u_held is the input held just before t_k: u_init, then u_k-1 (delay: u_k-2)
        lag = 2 if delay else 1
        expected_u = np.concatenate([[u_init] * lag, commands[:n - lag]])
        np.testing.assert_array_equal(seen[:, 1], expected_u)


def _sensor_noise_is_seeded_gaussian_per_channel(engine):
    """noise n_k: seeded, Gaussian with each channel's std, independent per channel."""
    n, std = 20_000, np.array([0.5, 2.0, 0.0])
    sensors = tuple(SensorChannel(noise_std=s) for s in std)

    def noise(seed, samples=n):
        return run(silent_plant(3), None, engine, ts=1e-3, t_end=samples * 1e-3, x0=[0.0],
                   substeps=1, sensors=sensors, seed=seed, controller_on=False).measured.data

    a = noise(seed=11)
    np.testing.assert_array_equal(a, noise(seed=11))            # same seed: same noise
    b = noise(seed=12)
    assert np.mean(a[:, :2] == b[:, :2]) < 1e-3                 # another seed: other noise
    # drawn once for the whole run: a shorter run sees the first samples of the same draw
    np.testing.assert_array_equal(noise(seed=11, samples=500), a[:500])

    np.testing.assert_array_equal(a[:, 2], 0.0)                 # std 0: no noise
    for j in (0, 1):
        e = a[:, j]
        assert abs(e.mean()) < NOISE_SIGMAS * std[j] / math.sqrt(n)
        assert abs(e.std() / std[j] - 1) < NOISE_SIGMAS / math.sqrt(2 * n)
        for k_sigma, p_gauss in ((1, 0.682689), (2, 0.954500)):   # Gaussian, not uniform
            frac = np.mean(np.abs(e) < k_sigma * std[j])
            assert abs(frac - p_gauss) < NOISE_SIGMAS * math.sqrt(p_gauss * (1 - p_gauss) / n)
    r = np.corrcoef(a[:, 0], a[:, 1])[0, 1]                     # drawn per channel
    assert abs(r) < NOISE_SIGMAS / math.sqrt(n)


def _adc_quantizes_to_the_code_grid_and_clamps(engine):
    """ADC of 3 bits over [0, 1): codes m/8, m = 0 .. 7; below range 0, above 7/8."""
    ts, n, q = 0.01, 160, 1 / 8
    adc = SensorChannel(adc_bits=3, lo=0.0, hi=1.0)
    x0 = -0.3        # x(t_k) = -0.3 + 0.01 k runs over [-0.3, 1.29]; at least 0.0025 from
    #                  any half-code boundary (m + 1/2)/8, so rounding cannot flip a code
    res = run(clock_plant(), None, engine, ts=ts, t_end=n * ts, x0=[x0],
              sensors=(adc, SensorChannel()), controller_on=False, u_init=[0.0])
    x_k = x0 + np.arange(n) * ts
    codes = np.clip(np.floor(x_k / q + 0.5), 0, 7)
    np.testing.assert_allclose(res.measured["y0"], codes * q, rtol=0, atol=ROUNDING_ATOL)
    assert res.measured["y0"].min() == 0.0 and res.measured["y0"].max() == 7 * q  # clamped
    # noise is added before the ADC: noisy readings are still on the code grid
    noisy = run(clock_plant(), None, engine, ts=ts, t_end=n * ts, x0=[x0],
                sensors=(SensorChannel(0.05, 3, 0.0, 1.0), SensorChannel()), seed=3,
                controller_on=False, u_init=[0.0]).measured["y0"]
    assert np.any(noisy != res.measured["y0"])
    np.testing.assert_allclose(noisy / q, np.round(noisy / q), rtol=0, atol=ROUNDING_ATOL)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("aspect", [_sensors_read_plant_at_t_k,
                                    _sensor_noise_is_seeded_gaussian_per_channel,
                                    _adc_quantizes_to_the_code_grid_and_clamps],
                         ids=["reads_x_at_t_k", "noise", "adc"])
def test_clause2_sensors(engine, aspect):
    """y_k = ADC(output(t_k, x(t_k), u_held) + n_k), n_k seeded Gaussian."""
    aspect(engine)


# ---- clause 3 ----------------------------------------------------------------------------
NAN, INF = math.nan, math.inf
RAW = [0.3, 5.0, -5.0, NAN, 0.61, -0.99, 0.124, 0.126, INF, -INF]
# channel 0: saturation to [-1, 1], then a 3-bit DAC over [-1, 1): codes -1 + m/4
DAC = [0.25, 0.75, -1.0, 0.0, 0.5, -1.0, 0.0, 0.25, 0.75, -1.0]
# channel 1: saturation to [-2, 0.5] only
SAT = [0.3, 0.5, -2.0, 0.0, 0.5, -0.99, 0.124, 0.126, 0.5, -2.0]
# channel 2: ideal (no limits): only the NaN is replaced (no infinite input here)
RAW_IDEAL = [0.3, 5.0, -5.0, NAN, 0.61, -0.99, 0.124, 0.126, 8.0, -8.0]
IDEAL = [0.3, 5.0, -5.0, 0.0, 0.61, -0.99, 0.124, 0.126, 8.0, -8.0]


@pytest.mark.parametrize("engine", ENGINES)
def test_clause3_command_saturated_then_dac_quantized_nan_to_zero(engine):
    """u_k = DAC(saturate(command)); a NaN command becomes 0; the plant gets that u_k."""
    n, ts = len(RAW), 0.01
    actuators = (ActuatorChannel(-1.0, 1.0, dac_bits=3), ActuatorChannel(-2.0, 0.5),
                 ActuatorChannel())
    ctrl = ScriptedController(np.column_stack([RAW, RAW, RAW_IDEAL]), ny=3)
    res = run(integrator_plant(3), ctrl, engine, ts=ts, t_end=n * ts, x0=[0.0] * 3,
              actuators=actuators)
    expected = np.column_stack([DAC, SAT, IDEAL])
    np.testing.assert_array_equal(res.commands.data, expected)
    np.testing.assert_array_equal(res.applied.data, expected)
    # the plant integrates the processed command (x' = u), not the raw one
    np.testing.assert_allclose(np.diff(res.states.data, axis=0), ts * expected[:-1],
                               rtol=0, atol=ROUNDING_ATOL)


# ---- clause 4 ----------------------------------------------------------------------------
class RecordingIntegrator:
    """x' = u (one channel) that records every (t, u) the engine evaluates the rhs at."""

    def __init__(self):
        self.calls: list[tuple[float, float]] = []
        self.plant = make_plant("integrator", 1, 1, 1, rhs=self._rhs,
                                output=lambda t, x, u, p: [x[0]])

    def _rhs(self, t, x, u, p):
        self.calls.append((float(t), float(u[0])))
        return [u[0]]


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("delay", [False, True], ids=["no_delay", "one_sample_delay"])
def test_clause4_zero_order_hold_and_delay(engine, delay):
    """u_k held on [t_k, t_k+1); with delay on [t_k+1, t_k+2) and u_init on [t_0, t_1)."""
    n, ts, substeps, u_init = 16, 0.01, 4, 0.75
    commands = np.cos(1.7 * np.arange(n)) + 0.1 * np.arange(n)
    plant = RecordingIntegrator()
    ctrl = ScriptedController(commands[:, None], ny=1)
    res = run(plant.plant, ctrl, engine, ts=ts, t_end=n * ts, x0=[0.0], substeps=substeps,
              delay=delay, u_init=[u_init])

    held = np.concatenate([[u_init], commands[:-1]]) if delay else commands
    np.testing.assert_array_equal(res.commands["u0"], commands)
    np.testing.assert_array_equal(res.applied["u0"], held)
    # x' = u: each interval adds exactly Ts times the input held on it
    np.testing.assert_allclose(np.diff(res.states["x0"]), ts * held[:-1], rtol=0,
                               atol=ROUNDING_ATOL)
    # every rhs evaluation in [t_k, t_k+1] (4 RK4 stages per substep) sees the held u_k
    calls = np.array(plant.calls).reshape(n, 4 * substeps, 2)
    t_k = np.arange(n) * ts
    assert np.all(calls[:, :, 0] >= t_k[:, None] - ROUNDING_ATOL)
    assert np.all(calls[:, :, 0] <= t_k[:, None] + ts + ROUNDING_ATOL)
    np.testing.assert_array_equal(calls[:, :, 1], np.repeat(held[:, None], 4 * substeps, 1))


# ---- clause 5 ----------------------------------------------------------------------------
@dataclass(frozen=True)
class IntegrationCase:
    """A plant under a held input (controller off) with its exact solution."""

    plant: PlantModel
    x0: tuple[float, ...]
    u_init: tuple[float, ...]
    ts: float
    t_end: float
    exact: Callable[[np.ndarray], np.ndarray]     # t_k -> x(t_k), shape (N, nx)


def forced_decay_case() -> IntegrationCase:
    """x' = -x + cos t + u, u = 0.5 held: x = u + (cos t + sin t)/2 + (x0 - u - 1/2) e^-t.

    Time-varying, so the RK4 stage times matter as well as the stage states.
    """
    x0, u = 2.0, 0.5
    plant = make_plant("forced_decay", 1, 1, 1,
                       rhs=lambda t, x, uu, p: [-x[0] + math.cos(t) + uu[0]],
                       output=lambda t, x, uu, p: [x[0]])

    def exact(t):
        return (u + (np.cos(t) + np.sin(t)) / 2 + (x0 - u - 0.5) * np.exp(-t))[:, None]

    return IntegrationCase(plant, (x0,), (u,), ts=0.5, t_end=3.0, exact=exact)


def bsm_at_rest_case() -> IntegrationCase:
    """The slice motor at rest, coils driven by held voltages; exact solution by expm."""
    plant = bsm_at_rest()
    A, B = bsm_at_rest_matrices(plant.params.params)
    x0 = (0.0, 0.0, 0.0, 1e-4, -5e-5, 0.0, 0.0, 0.0, 0.0)
    u = (0.3, -0.2, 0.0)
    # 4 ms: before touchdown (about 5.7 ms), radial position stays below the clearance
    return IntegrationCase(plant, x0, u, ts=2e-4, t_end=4e-3,
                           exact=lambda t: held_input_solution(A, B, u, np.array(x0), t))


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("case", [forced_decay_case, bsm_at_rest_case],
                         ids=["forced_decay", "bsm_at_rest"])
def test_clause5_rk4_order_and_solve_ivp_oracle(engine, case):
    """``substeps`` RK4 steps of Ts/substeps: 4th order; solve_ivp: the tight oracle."""
    c = case()

    def error(substeps, integrator="rk4"):
        res = run(c.plant, None, engine, ts=c.ts, t_end=c.t_end, x0=c.x0, substeps=substeps,
                  integrator=integrator, controller_on=False, u_init=c.u_init)
        assert res.status == "completed"
        return scaled_error(res.states.data, c.exact(res.t)), res

    err4, _ = error(4)
    err8, _ = error(8)
    order = math.log2(err4 / err8)
    assert RK4_ORDER_RANGE[0] < order < RK4_ORDER_RANGE[1], (err4, err8, order)
    assert error(64)[0] < RK4_RTOL
    err_ivp, res_ivp = error(1, integrator="solve_ivp")
    assert err_ivp < SOLVE_IVP_RTOL
    assert res_ivp.info["engine"] == "python"      # solve_ivp: Python engine only


# ---- clause 6 ----------------------------------------------------------------------------
def _linear_crossing_is_interpolated_exactly(engine):
    """x' = 1, g = T - x: linear in each step, so the interpolated time is T itself."""
    ts, substeps = 0.01, 4
    T = 0.0537                                       # T / h = 21.48: inside a substep
    res = run(clock_plant(event_time=T), None, engine, ts=ts, t_end=0.1, x0=[0.0],
              substeps=substeps, controller_on=False, u_init=[0.0])
    assert res.status == "touchdown"
    assert "crossing" in res.message
    assert abs(res.t_end - T) < LINEAR_EVENT_TOL
    # the run stops in the interval [t_5, t_6): samples t_0 .. t_5 are logged
    np.testing.assert_array_equal(res.t, np.arange(math.floor(T / ts) + 1) * ts)


def _bsm_touchdown_time_from_cosh(engine):
    """Slice motor at rest, no current: x = x0 cosh(w t), w = sqrt(k_s/m); touchdown at
    x = clearance, T = acosh(clearance/x0)/w.

    With c_s = 0 the axes decouple, y stays 0. The coil current is driven only by the
    back-EMF, |i| <= k_i max|v| / R, so its force k_i i <= k_i^2 * 0.16 m/s / 1.5 ohm
    ~ 1e-13 N against k_s x >= 1 N: a relative 1e-13, negligible. RK4 with w h = 0.008
    errs by ~(w h)^4 w T / 120 ~ 1e-10 in relative x, i.e. ~1e-13 s in time.
    What remains is the linear interpolation of the concave g = c - x0 cosh(w t) over
    the step [t_a, t_a + h] holding T: the chord lies below g, so the interpolated time
    is early, by at most h^2 max|g''| / (8 min|g'|) = h^2 w cosh(w(T+h)) / (8 sinh(w(T-h)))
    (2.6e-8 s here), and it is the root of the chord of the exact g over that step.
    """
    p = default_bsm_params(c_s=0.0, k_i=1e-6)
    ts, substeps, x0 = 1e-4, 4, 1e-4
    w, h = math.sqrt(p.k_s / p.mass), ts / substeps
    T = math.acosh(p.clearance / x0) / w
    interp_bound = h**2 * w * math.cosh(w * (T + h)) / (8 * math.sinh(w * (T - h)))
    numeric_tol = 1e-11                                   # s, RK4 and back-EMF, with margin
    res = run(bsm_at_rest(c_s=0.0, k_i=1e-6), None, engine, ts=ts, t_end=0.02,
              x0=[0, 0, 0, x0, 0, 0, 0, 0, 0], substeps=substeps, controller_on=False,
              u_init=[0.0, 0.0, 0.0])
    assert res.status == "touchdown"
    assert "touchdown" in res.message
    assert T - interp_bound - numeric_tol <= res.t_end <= T + numeric_tol, (res.t_end, T)
    t_a = math.floor(T / h) * h                           # T / h = 289.97: not at a boundary

    def g(t):
        return p.clearance - x0 * math.cosh(w * t)

    t_chord = t_a + h * g(t_a) / (g(t_a) - g(t_a + h))
    assert abs(res.t_end - t_chord) < numeric_tol, (res.t_end, t_chord)
    assert res.t[-1] <= res.t_end < res.t[-1] + ts


def _blow_up_is_diverged(engine):
    """x' = x^2, x0 = 1: x = 1/(1 - t) blows up at t = 1. Fixed-step RK4 lags the true
    solution (finite before t = 1) and overflows a few steps after (3 steps here)."""
    ts, substeps = 0.05, 4
    h = ts / substeps
    plant = make_plant("blow_up", 1, 1, 1, rhs=lambda t, x, u, p: [x[0] * x[0]],
                       output=lambda t, x, u, p: [x[0]])
    with np.errstate(over="ignore", invalid="ignore"):
        res = run(plant, None, engine, ts=ts, t_end=2.0, x0=[1.0], substeps=substeps,
                  controller_on=False, u_init=[0.0])
    assert res.status == "diverged"
    assert 1.0 < res.t_end <= 1.0 + 4 * h
    assert np.all(np.isfinite(res.states.data))      # logged states are the finite ones


def _nan_rhs_is_diverged_at_the_end_of_its_step(engine):
    """rhs NaN from t_nan on: the RK4 step holding t_nan (a stage at t >= t_nan) gives a
    NaN state; the run stops 'diverged' at the end of that step, ceil(t_nan/h) h."""
    ts, substeps, t_nan = 0.01, 4, 0.0437
    h = ts / substeps
    plant = make_plant("nan_rhs", 1, 1, 1,
                       rhs=lambda t, x, u, p: [1.0 if t < t_nan else math.nan],
                       output=lambda t, x, u, p: [x[0]])
    res = run(plant, None, engine, ts=ts, t_end=0.1, x0=[0.0], substeps=substeps,
              controller_on=False, u_init=[0.0])
    assert res.status == "diverged"
    assert abs(res.t_end - math.ceil(t_nan / h) * h) < LINEAR_EVENT_TOL
    assert "non-finite" in res.message


def _blow_up_with_solve_ivp_is_diverged(engine):
    """The same blow-up under integrator="solve_ivp" (Python engine only)."""
    ts = 0.05
    plant = make_plant("blow_up", 1, 1, 1, rhs=lambda t, x, u, p: [x[0] * x[0]],
                       output=lambda t, x, u, p: [x[0]])
    with np.errstate(over="ignore", invalid="ignore"):
        res = run(plant, None, engine, ts=ts, t_end=2.0, x0=[1.0], integrator="solve_ivp",
                  controller_on=False, u_init=[0.0])
    assert res.status == "diverged", (res.status, res.states.data[-3:, 0])
    assert 1.0 - ts < res.t_end <= 1.0 + ts


# solve_ivp giving up at the singularity (sol.success false) must count as divergence.


@pytest.mark.parametrize("engine, case", [
    *[pytest.param(engine, case, id=f"{name}-{engine}") for name, case in (
        ("linear_crossing", _linear_crossing_is_interpolated_exactly),
        ("bsm_touchdown", _bsm_touchdown_time_from_cosh),
        ("blow_up", _blow_up_is_diverged),
        ("nan_rhs", _nan_rhs_is_diverged_at_the_end_of_its_step)) for engine in ENGINES],
    pytest.param("python", _blow_up_with_solve_ivp_is_diverged, id="blow_up_solve_ivp-python"),
])
def test_clause6_event_and_divergence_stop_the_run(engine, case):
    """g <= 0 after an RK4 step: 'touchdown' at the linearly interpolated time;
    a non-finite state: 'diverged'."""
    case(engine)


# ---- clause 7 ----------------------------------------------------------------------------
class SpyController:
    """Counts every use; a switched-off controller must never be used."""

    def __init__(self):
        self.used: list[str] = []

    ts = 0.01

    def init(self):
        self.used.append("init")

    def step(self, t, y, state):
        self.used.append("step")
        return [99.0, 99.0], state, 0

    def counters(self, state):
        self.used.append("counters")
        return {}

    def c_binding(self, ffi, lib):
        self.used.append("c_binding")
        raise AssertionError("c_binding of a switched-off controller")


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("delay", [False, True], ids=["no_delay", "one_sample_delay"])
def test_clause7_controller_off_holds_u_init(engine, delay):
    """controller_on=False: the input stays at u_init and the controller is never called."""
    n, ts, u_init, x0 = 10, 0.01, np.array([0.4, -1.5]), np.array([1.0, 2.0])
    spy = SpyController()
    res = run(integrator_plant(2), spy, engine, ts=ts, t_end=n * ts, x0=x0, delay=delay,
              controller_on=False, u_init=tuple(u_init))
    assert spy.used == []
    np.testing.assert_array_equal(res.applied.data, np.tile(u_init, (n, 1)))
    np.testing.assert_array_equal(res.commands.data, np.tile(u_init, (n, 1)))
    t_k = np.arange(n) * ts
    np.testing.assert_allclose(res.states.data, x0 + t_k[:, None] * u_init, rtol=0,
                               atol=ROUNDING_ATOL)
