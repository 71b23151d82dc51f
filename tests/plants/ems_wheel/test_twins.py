"""EMS wheel: the compiled loop, its Python twin and a solve_ivp oracle agree."""

from __future__ import annotations

from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from magbearing.run import build_case, run_case, summarize
from magbearing.scenario import load_scenario_text

SCEN = Path(str(resources.files("magbearing").joinpath("scenarios")))
TWIN_RTOL = 1e-9            # compiled vs Python engine (same arithmetic up to rounding)
ORACLE_SMOOTH_ATOL_M = 1e-10   # RK4, 20 substeps at 1 kHz vs DOP853 (rtol 1e-13), levitated
ORACLE_CONTACT_ATOL_M = 3e-8   # the same from rest: the lift-off contact is not smooth
ORACLE_CONTACT_ATOL_A = 1e-4


def _text(name, **subs):
    text = (SCEN / f"{name}.toml").read_text()
    for old, new in subs.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


def _short(name, t_end="0.15", push_at="0.05", extra=None):
    subs = {"t_end = 30.0": f"t_end = {t_end}", "t_start = 20.0": f"t_start = {push_at}"}
    subs.update(extra or {})
    return load_scenario_text(_text(name, **subs))


def _compare(case):
    rc = run_case(case, engine="compiled").result
    rp = run_case(case, engine="python").result
    assert rc.info["engine"] == "compiled" and rp.info["engine"] == "python"
    assert rc.status == rp.status
    scale = np.abs(rp.states.data).max(axis=0) + 1e-30
    assert np.max(np.abs(rc.states.data - rp.states.data) / scale) < TWIN_RTOL
    np.testing.assert_allclose(rc.applied.data, rp.applied.data, rtol=0, atol=TWIN_RTOL * 3.0)
    cc = rc.info["controller_counters"]
    assert cc == rp.info["controller_counters"]
    assert cc["samples"] == rc.t.size
    assert rc.info["controller_faults"] == rp.info["controller_faults"]
    return rc, rp, cc


@pytest.mark.parametrize("name", ["ems_levitation", "ems_paper_gains"])
def test_compiled_equals_python_twin(name):
    _compare(build_case(_short(name)))


def test_compiled_equals_python_twin_through_saturation_and_every_option():
    """A strong off-centre push (NNLS allocation, current limit), delay, ideal amplifier,
    setpoint ramp, back-calculation, derivative on error: same path in C and Python."""
    sc = _short("ems_paper_gains", t_end="0.12", push_at="0.04", extra={
        "peak = -4.0 ": "peak = -60.0 ", "x = 0.03 ": "x = 0.065 ", "y = 0.02 ": "y = 0.0 ",
        "compute_delay = false": "compute_delay = true",
        'amplifier = "lag"': 'amplifier = "ideal"',
        "ramp_time = 0.0 ": "ramp_time = 0.02 ", 'anti_windup = "none"':
        'anti_windup = "back_calculation"',
        "kp = [1000.0, 20.0, 20.0]": "kp = [24000.0, 29.0, 29.0]",
        "ki = [5000.0, 8.33, 8.33]": "ki = [4.4e5, 540.0, 540.0]",
        "kd = [100.0, 0.013, 0.013]": "kd = [700.0, 0.9, 0.9]",
        "derivative_filter_time = 0.0 ": "derivative_filter_time = 3e-4 ",
        'amplifier = "ideal"': 'amplifier = "ideal"\n[plant.overrides]\ncurrent_limit = 1.2'})
    case = build_case(sc)
    rc, rp, cc = _compare(case)
    assert cc["nnls"] > 0 and cc["shifted"] > 0 and cc["clipped"] > 0
    assert rc.info["controller_faults"] > 0
    # infeasible = the steps the engine counted as faults (NNLS or limited), not the shifts
    from magbearing.kit import Run

    alloc = summarize(case, Run(result=rc))["allocation"]
    assert alloc["infeasible_samples"] == rc.info["controller_faults"] == cc["infeasible"]
    assert alloc["null_space_shift_samples"] == cc["shifted"]
    assert alloc["infeasible_samples"] < cc["shifted"] + cc["nnls"] + cc["clipped"]


def test_compiled_equals_python_twin_with_nominal_gap_law_and_zero_derivative_start():
    """The force law at a fixed gap and the derivative kick at t = 0: same path in C and
    Python (explicit gains stable under the nominal-gap law at 0.8 mm, gain 2.56)."""
    sc = _short("ems_paper_gains", t_end="0.12", push_at="0.04", extra={
        'derivative_start = "zero"': 'derivative_start = "zero"\nforce_law = "nominal_gap"\n'
                                     'nominal_gap = 8e-4',
        "kp = [1000.0, 20.0, 20.0]": "kp = [24000.0, 29.0, 29.0]",
        "ki = [5000.0, 8.33, 8.33]": "ki = [4.4e5, 540.0, 540.0]",
        "kd = [100.0, 0.013, 0.013]": "kd = [320.0, 0.39, 0.39]",
        "derivative_filter_time = 0.0 ": "derivative_filter_time = 3e-4 "})
    case = build_case(sc)
    assert case.form.force_law == "nominal_gap" and case.form.nominal_gap == 8e-4
    assert case.loops["z"].force_gain == pytest.approx(2.56, rel=1e-12)
    _compare(case)


@pytest.mark.parametrize("start,atol_m", [("levitated", ORACLE_SMOOTH_ATOL_M),
                                          ("rest", ORACLE_CONTACT_ATOL_M)])
def test_engine_agrees_with_solve_ivp_oracle(start, atol_m):
    """Ideal converters and no noise, so that the comparison measures integration only."""
    sc = _short("ems_levitation", t_end="0.06", push_at="0.02", extra={
        'start = "rest"': f'start = "{start}"', "noise_std = 5e-7": "noise_std = 0.0",
        "adc_bits = 12 ": "adc_bits = 0 ", "dac_bits = 12 ": "dac_bits = 0 "})
    case = build_case(sc)
    run = run_case(case, engine="compiled")
    rc = run.result
    ro = run_case(replace(case, timing=replace(case.timing, integrator="solve_ivp")),
                  engine="python").result
    d = np.abs(rc.states.data - ro.states.data)
    assert d[:, 0].max() < atol_m
    assert 0.07 * d[:, 1:3].max() < atol_m                 # tilt at the rotor radius
    assert d[:, 6:10].max() < (ORACLE_CONTACT_ATOL_A if start == "rest" else 1e-7)
    assert d.max() > 0                                      # really a different integration
    if start == "rest":
        assert summarize(case, run)["levitation"]["lifted_off"]


def test_divergence_bound_ends_both_engines_with_status_diverged():
    """The plant's event (|z|, or a tilt times the rotor radius, beyond DIVERGENCE_BOUND)
    stops the run with the plant's own status, in both engines and in the summary."""
    from magbearing.plants.ems_wheel.model import DIVERGENCE_BOUND

    case = build_case(_short("ems_levitation", t_end="0.05", push_at="0.02"))
    assert case.plant.event_status == "diverged"
    x0 = list(case.x0)
    x0[1] = 2.0 * DIVERGENCE_BOUND / case.scenario.params().rotor_radius    # phi [rad]
    assert case.plant.event(0.0, x0, case.plant.params) == pytest.approx(-1.0, rel=1e-12)
    for engine in ("compiled", "python"):
        run = run_case(replace(case, x0=tuple(x0)), engine=engine)
        r = run.result
        assert r.status == "diverged" and r.t_end == 0.0, (engine, r.status, r.message)
        assert r.message.startswith("divergence bound")
        s = summarize(case, run)
        assert s["status"] == s["engine_status"] == "diverged"
