"""Window analysis: the onset transient apart from the steady numbers, the floor or the
convergence that limits them, harmonic amplitudes with a speed-dependent envelope (no leak
under a varying speed), and the constant disturbance (harmonic 0)."""

from __future__ import annotations

import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from magbearing.analysis.spectrum import angle_locked_amplitudes
from magbearing.run import build_case, run_case, summarize
from magbearing.scenario import ScenarioError, scenario_from_dict

SCEN = resources.files("magbearing").joinpath("scenarios")
FIG6 = tomllib.loads(SCEN.joinpath("bsm_fig6.toml").read_text())
FIG7 = tomllib.loads(SCEN.joinpath("bsm_fig7.toml").read_text())


def _run(data: dict) -> dict:
    case = build_case(scenario_from_dict(data))
    return summarize(case, run_case(case))


@pytest.fixture(scope="module")
def fig7():
    return {w["label"]: w for w in _run(FIG7)["windows"]}


def test_onset_transient_is_reported_apart_from_the_steady_numbers(fig7):
    """The current window starts at the disturbance's onset: its whole-window attenuation
    (21.8 dB) is the transient; after the measured settling it is 50 dB more, and the
    summary says that convergence, not a floor, limits it."""
    cur = fig7["current disturbance"]
    tr = cur["transient"]
    assert 0.02 < tr["settle_time_s"] < 0.07
    assert tr["steady_from_s"] == pytest.approx(cur["t_start"] + tr["settle_time_s"], rel=1e-12)
    assert "measured" in tr["rule"]
    assert cur["attenuation_db"] > cur["whole_window"]["attenuation_db"] + 40.0
    assert cur["limited_by"].startswith("convergence")
    assert tr["steady_trend_db"] < -3.0
    assert tr["peak_radial_m"] > math.hypot(cur["x_peak_m"], cur["y_peak_m"])


def test_current_and_force_windows_name_what_limits_each(fig7):
    """In this model the current disturbance is k_i times a force disturbance: the force
    window starts converged and sits at the rounding floor; each window says so."""
    force = fig7["force disturbance (as designed)"]
    assert force["limited_by"].startswith("the numerical floor")
    assert force["x_rms_m"] < 1e-12
    assert fig7["current disturbance"]["limited_by"] is not None


def test_a_given_settle_time_is_used_exactly():
    data = {**FIG7, "window": [{"t_start": 0.03, "t_end": 0.1, "label": "given",
                                "settle_time": 0.04}]}
    w = _run(data)["windows"][0]
    assert w["transient"]["settle_time_s"] == 0.04
    assert w["transient"]["rule"] == "given in the scenario"
    with pytest.raises(ScenarioError, match=r"^window\[0\]\.settle_time: 0\.07 is out of range"):
        scenario_from_dict({**FIG7, "window": [{"t_start": 0.03, "t_end": 0.1,
                                                 "settle_time": 0.07}]})


def test_measurement_floor_is_named_when_the_residual_is_at_the_sensor_resolution():
    """Position noise of 1e-7 m: a steady residual below 3 x that resolution is reported as
    limited by the sensor noise."""
    data = {**FIG7, "sensors": {**FIG7.get("sensors", {}),
                                "position": {"noise_std": 1e-7, "range": 1e-3}},
            "window": [{"t_start": 0.1, "t_end": 0.2, "label": "force"}]}
    w = _run(data)["windows"][0]
    assert w["measurement_floor"]["noise_std_m"] == 1e-7
    assert w["limited_by"].startswith("at the measurement floor")
    assert "sensor noise" in w["limited_by"]


def _heartbeat(T: float, t0: float = 0.2, ts: float = 1e-4):
    t = t0 + np.arange(0.0, T, ts)
    w = 2 * np.pi * (50 + 7 * np.sin(2 * np.pi * 1.2 * t))
    return t, w, np.cumsum(w) * ts


def test_envelope_fit_does_not_leak_a_modulated_harmonic_into_its_neighbours():
    """Harmonic 2 at 1 um growing with omega^2 under a heartbeat speed, harmonics 1 and 3
    at 1e-11 m: a constant-amplitude fit reports them ~100x too large (the leak), the
    envelope fit recovers them to 2 %."""
    t, w, phi = _heartbeat(0.4)
    a2 = 1e-6 * (w / w.mean()) ** 2
    x = a2 * np.cos(2 * phi + 0.3) + 1e-11 * np.cos(phi) + 1e-11 * np.sin(3 * phi)
    const = angle_locked_amplitudes(x, phi, [1, 2, 3], degree=0)
    env = angle_locked_amplitudes(x, phi, [1, 2, 3], envelope=w)
    assert const[1] > 50e-11 and const[3] > 50e-11
    np.testing.assert_allclose([env[1], env[3]], [1e-11, 1e-11], rtol=0.02)
    np.testing.assert_allclose(env[2], np.sqrt(np.mean(a2 ** 2)), rtol=1e-6)


def test_envelope_fit_equals_the_constant_fit_for_constant_amplitudes_and_short_windows():
    t, w, phi = _heartbeat(0.06)                   # 3.4 revolutions: constant amplitudes
    x = 2e-7 * np.cos(phi) + 5e-8 * np.sin(2 * phi + 1.0) + 3e-9
    env = angle_locked_amplitudes(x, phi, [0, 1, 2], envelope=w)
    const = angle_locked_amplitudes(x, phi, [0, 1, 2], degree=0)
    assert env == const
    np.testing.assert_allclose([env[0], env[1], env[2]], [3e-9, 2e-7, 5e-8], rtol=1e-9)


def test_leak_case_in_the_loop_internal_model_1_3_against_disturbances_1_2_3():
    """Internal model {1, 3}, force harmonics {1, 2, 3}, heartbeat speed: harmonic 2 is not
    rejected and its amplitude follows the speed. The steady attenuation of harmonics 1 and
    3 with the envelope fit exceeds the constant fit's by more than 15 dB (the leak)."""
    data = {**FIG6, "disturbance": [d for d in FIG6["disturbance"] if d["harmonic"] != 4],
            "controller": {**FIG6["controller"], "harmonics": [1, 3],
                           "regulator_off_time": math.inf},
            "window": [{"t_start": 0.2, "t_end": 0.45, "label": "leak"}], "t_end": 0.45}
    case = build_case(scenario_from_dict(data))
    run = run_case(case)
    w = summarize(case, run)["windows"][0]
    env = w["attenuation_db_per_harmonic_x"]
    res, ref = run.result, run.companions["reference"]
    sel = res.t >= w["transient"]["steady_from_s"]
    const = {k: 20 * math.log10(
        angle_locked_amplitudes(ref.states["x"][sel], ref.states["phi"][sel], [k], degree=0)[k]
        / angle_locked_amplitudes(res.states["x"][sel], res.states["phi"][sel], [k], degree=0)[k])
        for k in (1, 3)}
    assert env["1"] > const[1] + 15.0 and env["3"] > const[3] + 15.0
    assert env["2"] < 10.0                      # not in the internal model: hardly attenuated


def test_constant_disturbance_harmonic_0_is_accepted_and_rejected_by_the_constant_mode():
    """harmonic = 0 is a constant force along phase_deg; the internal model's constant mode
    removes it (amplitude of the constant component of x down by more than 60 dB against
    the internal model off)."""
    data = {**FIG7, "disturbance": [{"location": "force", "harmonic": 0, "amplitude": 0.2,
                                     "phase_deg": 30.0}],
            "window": [{"t_start": 0.15, "t_end": 0.3, "label": "constant force"}]}
    sc = scenario_from_dict(data)
    assert sc.disturbance[0].harmonic == 0
    fx, fy = sc.disturbance[0].vector(0.2, 1.234, 300.0)
    np.testing.assert_allclose([fx, fy], [0.2 * math.cos(math.radians(30)),
                                          0.2 * math.sin(math.radians(30))], rtol=1e-15)
    w = _run(data)["windows"][0]
    assert "0" in w["x_harmonic_amplitude_m"]
    assert w["attenuation_db_per_harmonic_x"]["0"] > 60.0
    ref_x0 = w["reference_internal_model_off"]["x_harmonic_amplitude_m"]["0"]
    assert ref_x0 > 1e-7                     # the force deflects the unregulated rotor
