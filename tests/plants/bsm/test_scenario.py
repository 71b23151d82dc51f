"""Tests of the scenario schema, loader, error messages and TOML writer."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from magbearing.plants.bsm.params import DEFAULT_SET, BSMParams
from magbearing.plants.bsm.scenario import (BSMScenario as Scenario, ConstantSpeed,
                                            ControllerSpec, HeartbeatSpeed, RampSpeed)
from magbearing.scenario import ScenarioError, dump_scenario, load_scenario, load_scenario_text

DEMO = Path(__file__).resolve().parents[3] / "scenarios" / "demo.toml"

BASE = """\
name = "t"
t_end = 1.0

[speed]
profile = "constant"
rpm = 3000
"""

FULL = """\
name = "full"
description = "every section: \\"quoted\\", tab\\t, newline\\n, unicode \u00b5"
t_end = 2.5
seed = 7

[plant]
model = "bsm"
parameter_set = "huettner2005_assumed"

[plant.overrides]
mass = 0.12
c_s = 0.45
phases = 3

[speed]
profile = "heartbeat"
mean_rpm = 2400.0
swing_hz = 5.5
rate_hz = 1.25

[initial]
x = 1.5e-4
y = -2.25e-4
vx = 0.01
vy = -0.02
phi = 0.3

[[disturbance]]
location = "force"
harmonic = 1
amplitude = 0.05
phase_deg = 12.5
scaling = "speed_squared"
reference_rpm = 2400
t_on = 0.1
t_off = 1.7

[[disturbance]]
harmonic = 3
amplitude = 0.002

[controller]
type = "off"
sample_time = 5e-5
compute_delay = true
state_poles = [[-900, 100], [-1200, 0], [-900, -100]]
observer_poles = [[-5000.5, 0]]
drive_poles = [[-200, 0], [-180, 30], [-180, -30]]

[sensors.position]
noise_std = 2e-7
adc_bits = 12
range = 8e-4

[sensors.current]
noise_std = 0.002
adc_bits = 14
range = 5

[sensors.speed]
noise_std = 0.5
adc_bits = 16
range = 1000

[sensors.angle]
noise_std = 0.001
adc_bits = 10
range = 6.5

[actuators]
voltage_limit = 48
dac_bits = 12

[simulation]
integrator = "rk4"
substeps = 8
settle_time = 0.25
engine = "python"
"""


def error_of(text: str) -> str:
    """The message of the ScenarioError raised by loading ``text``; it must be one line."""
    with pytest.raises(ScenarioError) as info:
        load_scenario_text(text)
    msg = str(info.value)
    assert "\n" not in msg, msg
    return msg


def with_speed(table: str) -> str:
    return BASE.replace('profile = "constant"\nrpm = 3000\n', table)


# ----------------------------------------------------------------------------- loading
def test_demo_loads_with_expected_values():
    sc = load_scenario(DEMO)
    assert sc.name == "demo"
    assert sc.t_end == 0.2
    assert isinstance(sc.speed, ConstantSpeed) and sc.speed.rpm == 3000.0
    assert (sc.initial.x, sc.initial.y) == (2e-4, -1e-4)
    assert [(d.harmonic, d.amplitude, d.scaling) for d in sc.disturbance] == [
        (1, 0.05, "speed_squared"), (2, 0.01, "constant")]
    assert sc.disturbance[0].reference_rpm == 3000.0
    assert sc.controller.type == "baseline" and sc.controller.sample_time == 1e-4
    assert (sc.sensors.position.noise_std, sc.sensors.position.adc_bits,
            sc.sensors.position.range) == (1e-7, 16, 1e-3)
    assert (sc.sensors.current.noise_std, sc.sensors.current.adc_bits,
            sc.sensors.current.range) == (1e-3, 16, 10.0)
    assert isinstance(sc.plant.params(), BSMParams)
    assert sc.plant.parameter_set == DEFAULT_SET
    assert sc.initial_omega() == pytest.approx(3000 * 2 * math.pi / 60, rel=1e-15)


def test_defaults_and_pole_helpers():
    sc = load_scenario_text(BASE)
    assert sc.disturbance == ()
    assert sc.controller.state_poles_complex() == (-1000 + 0j, -700 + 700j, -700 - 700j)
    assert sc.controller.observer_poles_complex() == (-4000 + 0j,)
    assert sc.controller.drive_poles_complex() == (-150 + 0j, -150 + 150j, -150 - 150j)
    assert sc.simulation.substeps == 4 and sc.simulation.engine == "compiled"
    assert sc.sensors.angle.range == 4.0 and sc.actuators.voltage_limit == 24.0


def test_plant_overrides_reach_params():
    sc = load_scenario_text(FULL)
    p = sc.plant.params()
    assert (p.mass, p.c_s, p.phases) == (0.12, 0.45, 3)
    assert sc.params() is p


def test_scenario_is_frozen_and_hashable():
    sc = load_scenario(DEMO)
    with pytest.raises(Exception):
        sc.t_end = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        load_scenario_text(FULL).plant.overrides["mass"] = 1.0  # type: ignore[index]
    assert hash(sc) == hash(load_scenario(DEMO))
    assert hash(load_scenario_text(FULL)) == hash(load_scenario_text(FULL))


# ----------------------------------------------------------------------------- round trip
def test_round_trip_demo():
    sc = load_scenario(DEMO)
    assert load_scenario_text(dump_scenario(sc)) == sc


@pytest.mark.parametrize("speed", [
    'profile = "constant"\nrpm = 12345.678\n',
    'profile = "ramp"\nstart_rpm = 1000\nend_rpm = 3000.1\nramp_start = 0.1\nramp_end = 0.3\n',
])
def test_round_trip_full_and_every_speed_profile(speed):
    text = FULL.replace('profile = "heartbeat"\nmean_rpm = 2400.0\nswing_hz = 5.5\n'
                        'rate_hz = 1.25\n', speed)
    sc = load_scenario_text(text)
    dumped = dump_scenario(sc)
    back = load_scenario_text(dumped)
    assert back == sc
    assert dump_scenario(back) == dumped


def test_round_trip_full_heartbeat_keeps_exact_values():
    sc = load_scenario_text(FULL)
    back = load_scenario_text(dump_scenario(sc))
    assert back == sc
    assert isinstance(back.speed, HeartbeatSpeed)
    assert back.description == sc.description and "\u00b5" in back.description
    assert back.disturbance[1].t_off == math.inf
    assert back.controller.observer_poles == ((-5000.5, 0.0),)
    assert back.plant.params() == sc.plant.params()


def test_round_trip_awkward_floats():
    sc = load_scenario_text(BASE.replace("t_end = 1.0", "t_end = 0.30000000000000004")
                            + "[initial]\nx = 1.2345678901234567e-5\nphi = -1e-300\n")
    back = load_scenario_text(dump_scenario(sc))
    assert back.t_end == 0.30000000000000004
    assert back.initial.x == 1.2345678901234567e-5 and back.initial.phi == -1e-300


# ----------------------------------------------------------------------------- errors
@pytest.mark.parametrize("text, path, suggestion", [
    (BASE + "[controler]\nsample_time = 1e-4\n", "controler", "controller"),
    ("nmae = 'x'\n" + BASE, "nmae", "name"),
    (BASE + "[controller]\nsample_tme = 1e-4\n", "controller.sample_tme", "sample_time"),
    (BASE + "[sensors.position]\nnosie_std = 1e-7\n", "sensors.position.nosie_std", "noise_std"),
    (BASE + "[plant.overrides]\nmas = 0.1\n", "plant.overrides.mas", "mass"),
    (with_speed('profile = "ramp"\nstart_rpm = 1\nend_rpm = 2\nramp_start = 0\nramp_ned = 1\n'),
     "speed.ramp_ned", "ramp_end"),
    (BASE + "[[disturbance]]\nharmonic = 1\namplitude = 1\nphase_dg = 3\n",
     "disturbance[0].phase_dg", "phase_deg"),
])
def test_misspelled_key_names_path_and_suggests(text, path, suggestion):
    msg = error_of(text)
    assert msg.startswith(f"{path}: unknown key"), msg
    assert f"did you mean '{suggestion}'?" in msg


@pytest.mark.parametrize("text, expected", [
    (BASE + "[plant.overrides]\nmass = -0.1\n", ["plant.overrides.mass", "-0.1", "> 0"]),
    (BASE + "[plant.overrides]\nc_s = 1.0\n", ["plant.overrides.c_s", "1.0", "< 1"]),
    (BASE + "[plant]\nparameter_set = 'nope'\n", ["plant.parameter_set", "nope"]),
    (BASE + "[plant]\nmodel = 'amb'\n", ["plant.model", "'amb'", "'bsm'"]),
    (BASE + "[controller]\nsample_time = 0\n", ["controller.sample_time", "0", ">= 1e-06", "[s]"]),
    (BASE + "[controller]\nsample_time = 0.02\n", ["controller.sample_time", "<= 0.01"]),
    (BASE.replace("t_end = 1.0", 't_end = "abc"'), ["t_end", "'abc'", "not a number", "<= 3600"]),
    (BASE.replace("t_end = 1.0", "t_end = true"), ["t_end", "True", "not a number"]),
    (BASE + "[simulation]\nsubsteps = true\n", ["simulation.substeps", "not an integer"]),
    (BASE + "[simulation]\nsubsteps = 4.0\n", ["simulation.substeps", "not an integer"]),
    (BASE + "[controller]\ncompute_delay = 1\n", ["controller.compute_delay", "true or false"]),
    (with_speed('profile = "heartbeat"\nmean_rpm = 3000\nswing_hz = 50\nrate_hz = 1\n'),
     ["speed.swing_hz", "50", "mean_rpm/60"]),
    (with_speed('profile = "heartbeat"\nmean_rpm = 3000\nswing_hz = 5\nrate_hz = 11\n'),
     ["speed.rate_hz", "11", "<= 10"]),
    (with_speed('profile = "ramp"\nstart_rpm = 1\nend_rpm = 2\nramp_start = 1\nramp_end = 1\n'),
     ["speed.ramp_end", "ramp_start"]),
    (BASE + "[controller]\nstate_poles = [[-1000, 0], [-700, 700], [-700, 600]]\n",
     ["controller.state_poles", "conjugate"]),
    (BASE + "[controller]\ndrive_poles = [[-1, 0], [-2, 0], [3, 0]]\n",
     ["controller.drive_poles", "re < 0"]),
    (BASE + "[controller]\nobserver_poles = [[-1, 0], [-2, 0]]\n",
     ["controller.observer_poles", "exactly 1"]),
    (with_speed('profile = "sine"\nrpm = 3000\n'),
     ["speed.profile", "'sine'", "'constant'", "'heartbeat'", "'ramp'"]),
    (with_speed("rpm = 3000\n"), ["speed.profile", "missing"]),
    (BASE + "[[disturbance]]\nharmonic = 1\namplitude = 1\n[[disturbance]]\nharmonic = 33\n"
     "amplitude = 1\n", ["disturbance[1].harmonic", "33", "<= 32"]),
    (BASE + "[[disturbance]]\nharmonic = 1\namplitude = 1\nt_on = 0.5\nt_off = 0.2\n",
     ["disturbance[0].t_off", "t_on"]),
    (BASE + "[[disturbance]]\nharmonic = 1\namplitude = 1\nlocation = 'torque'\n",
     ["disturbance[0].location", "'force'", "'measurement'"]),
    (BASE + "[sensors.current]\nadc_bits = 1\n", ["sensors.current.adc_bits", "2..24"]),
    (BASE + "[sensors.position]\nrange = 1e-4\n", ["sensors.position.range", "clearance"]),
    (BASE + "[simulation]\nsettle_time = 1.0\n", ["simulation.settle_time", "t_end"]),
    (BASE + "[initial]\nx = 0.02\n", ["initial.x", "0.02", "<= 0.01", "[m]"]),
    (BASE + "[initial]\nphi = nan\n", ["initial.phi", "nan", "finite"]),
    (BASE.replace('name = "t"', 'name = ""'), ["name", "non-empty"]),
    (BASE.replace('name = "t"\n', ""), ["name", "missing"]),
    ('name = "t"\nt_end = 1.0\n', ["speed", "missing"]),
])
def test_bad_value_gives_one_line_error_naming_field(text, expected):
    msg = error_of(text)
    for part in expected:
        assert part in msg, (part, msg)
    assert msg.startswith(expected[0]), msg


def test_invalid_toml_syntax_names_line():
    msg = error_of(BASE + "[simulation\nsubsteps = 2\n")
    assert "line 7" in msg and "invalid TOML" in msg


def test_missing_file_is_one_line(tmp_path):
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path / "absent.toml")
    assert "absent.toml" in str(info.value) and "\n" not in str(info.value)


def test_file_syntax_error_names_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("name = 'x'\nt_end = = 1\n", encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert "bad.toml" in str(info.value) and "line 2" in str(info.value)


def test_scenario_error_is_value_error_and_direct_construction_converts():
    assert issubclass(ScenarioError, ValueError)
    with pytest.raises(ScenarioError, match=r"^controller\.sample_time: 0 is out of range"):
        ControllerSpec(sample_time=0)
    with pytest.raises(ScenarioError, match=r"^speed\.swing_hz"):
        HeartbeatSpeed(profile="heartbeat", mean_rpm=60.0, swing_hz=1.0, rate_hz=1.0)


# ----------------------------------------------------------------------------- speed profiles
# The profile itself (controllers.speed_profile, and its C emitter) is tested in
# tests/unit/test_speed_profile.py; here: the scenario sections make the right one.
def test_heartbeat_section_makes_the_closed_form_command():
    hb = HeartbeatSpeed(profile="heartbeat", mean_rpm=2500.0, swing_hz=7.0, rate_hz=1.3)
    cmd = hb.command()
    for t in (0.0, 0.01, 0.1234, 0.5, 1.0, 2.7, 10.0):
        w, wdot = cmd.omega_and_rate(t)
        assert_allclose(w, 2 * np.pi * (2500.0 / 60 + 7.0 * np.sin(2 * np.pi * 1.3 * t)),
                        rtol=1e-15)
        assert_allclose(wdot, 2 * np.pi * 7.0 * 2 * np.pi * 1.3 * np.cos(2 * np.pi * 1.3 * t),
                        rtol=1e-14, atol=1e-12)
    lo, hi = hb.omega_range()
    assert_allclose([lo, hi], [2 * np.pi * (2500 / 60 - 7), 2 * np.pi * (2500 / 60 + 7)],
                    rtol=1e-15)


def test_ramp_section_makes_the_closed_form_command():
    ramp = RampSpeed(profile="ramp", start_rpm=1200.0, end_rpm=3600.0, ramp_start=0.2,
                     ramp_end=0.6)
    k = 2 * np.pi / 60
    cmd = ramp.command()
    for t, w in ((0.0, 1200), (0.2, 1200), (0.4, 2400), (0.6, 3600), (5.0, 3600)):
        assert_allclose(cmd.omega(t), w * k, rtol=1e-12)
    slope = 2400 * k / 0.4
    assert [cmd.omega_and_rate(t)[1] for t in (0.1, 0.3, 0.59, 0.7)] == pytest.approx(
        [0, slope, slope, 0], rel=1e-12)
    assert ramp.omega_range() == pytest.approx((1200 * k, 3600 * k), rel=1e-15)


def test_constant_section_makes_the_constant_command():
    c = ConstantSpeed(profile="constant", rpm=6000.0)
    assert c.command().omega_and_rate(1.0) == (6000.0 * 2 * math.pi / 60, 0.0)
    assert c.omega_range() == (6000.0 * 2 * math.pi / 60,) * 2


def test_speed_squared_amplitude_scales_with_omega():
    sc = load_scenario(DEMO)
    unbalance = sc.disturbance[0]
    w_ref = 3000 * 2 * math.pi / 60
    assert_allclose(unbalance.amplitude_at(w_ref), 0.05, rtol=1e-15)
    assert_allclose(unbalance.amplitude_at(2 * w_ref), 0.2, rtol=1e-15)
    assert sc.disturbance[1].amplitude_at(2 * w_ref) == 0.01
    fx, fy = unbalance.vector(0.1, 0.25, w_ref)
    assert_allclose([fx, fy], [0.05 * math.cos(0.25), 0.05 * math.sin(0.25)], rtol=1e-15)


def test_scenario_model_is_the_loaded_type():
    assert isinstance(load_scenario(DEMO), Scenario)
