"""``[[faults]]`` and ``[design]`` in scenario files: strict schema with one-line errors,
channels checked against the kit's signals when the case is built, round trip through the
TOML writer, and faults on a real kit (the slice motor's measured speed and a coil)
through both engines."""

from __future__ import annotations

import math

import numpy as np
import pytest

import magbearing as mb
from magbearing.run import build_case, run_case
from magbearing.scenario import ScenarioError, dump_scenario, load_scenario_text

DEMO = "scenarios/demo.toml"


@pytest.fixture(scope="module")
def demo():
    return mb.load_scenario(DEMO).replace("t_end", 0.03, "simulation.settle_time", 0.01)


@pytest.mark.parametrize("entry, message", [
    ({"kind": "stuk", "channel": "x"}, "faults[0].kind: 'stuk' is not a known kind"),
    ({"channel": "x"}, "faults[0].kind: missing"),
    ({"kind": "bias", "channel": "x"}, "faults[0].bias: missing"),
    ({"kind": "bias", "channel": "x", "bias": "1"}, "faults[0].bias: '1' is not"),
    ({"kind": "bias", "channel": "x", "bias": math.nan}, "faults[0].bias: nan"),
    ({"kind": "dropout", "channel": "x", "t_start": 0.2, "t_end": 0.1},
     "faults[0].t_end: 0.1 is out of range; allowed: a number > t_start = 0.2"),
    ({"kind": "spikes", "channel": "x", "amplitude": 1.0}, "faults[0].period: None and times"),
    ({"kind": "spikes", "channel": "x", "amplitude": 1.0, "period": 0.1, "times": [0.1]},
     "are both given"),
    ({"kind": "spikes", "channel": "x", "amplitude": 1.0, "t_end": 0.1, "times": [0.2]},
     "faults[0].times: 0.2 is outside the window"),
    ({"kind": "gain_drop", "channel": "u_x", "gain": 1.5}, "faults[0].gain: 1.5 is out of range"),
    ({"kind": "voltage_sag", "channel": "u_x", "fraction": 0.0},
     "faults[0].fraction: 0.0 is out of range"),
    ({"kind": "noise_burst", "channel": "x", "std": -1.0}, "faults[0].std: -1.0 is out of range"),
    ({"kind": "delay", "channel": "x", "delay": 2.0}, "faults[0].delay: 2.0 is out of range"),
    ({"kind": "coil_open", "channel": "u_x", "gain": 0.5}, "faults[0].gain: unknown key"),
])
def test_bad_fault_entries_are_one_line_errors(demo, entry, message):
    with pytest.raises(ScenarioError) as err:
        demo.replace("faults", [entry])
    text = str(err.value)
    assert message in text and "\n" not in text, text


def test_too_many_faults_are_refused(demo):
    with pytest.raises(ScenarioError, match=r"^faults: .* has 65 entries; allowed: at most 64"):
        demo.replace("faults", [{"kind": "stuck", "channel": "x"}] * 65)


@pytest.mark.parametrize("entry, message", [
    ({"kind": "stuck", "channel": "u_x"},
     "faults[0].channel: 'u_x' is not one of the plant's outputs (a stuck fault acts on an "
     "output); allowed: one of 'i_x', 'i_y', 'i_m', 'x', 'y', 'phi', 'omega'"),
    ({"kind": "coil_open", "channel": "x"},
     "faults[0].channel: 'x' is not one of the plant's inputs"),
    ({"kind": "delay", "channel": "omega", "delay": 4e-5},
     "faults[0].delay: 4e-05 is shorter than half a sample"),
])
def test_channels_are_checked_against_the_kit_when_the_case_is_built(demo, entry, message):
    sc = demo.replace("faults", [entry])
    with pytest.raises(ScenarioError) as err:
        build_case(sc)
    assert str(err.value).startswith(message), str(err.value)


def test_faults_and_design_survive_the_toml_round_trip(demo):
    sc = demo.replace("faults", [{"kind": "spikes", "channel": "omega", "amplitude": 300.0,
                                  "times": [0.01, 0.02]},
                                 {"kind": "voltage_sag", "channel": "u_m", "fraction": 0.5,
                                  "t_start": 0.01, "t_end": 0.02}],
                      "design", {"overrides": {"k_i": 1.6}})
    again = load_scenario_text(dump_scenario(sc))
    assert again == sc
    assert again.faults[1].t_end == 0.02 and math.isinf(again.faults[0].t_end)
    assert again.design_params().k_i == 1.6 and again.params().k_i == sc.params().k_i != 1.6


def test_design_section_errors_name_the_key(demo):
    with pytest.raises(ScenarioError, match=r"^design\.overrides\.k_q: unknown key; did you "
                                            r"mean 'k_s'\?"):
        demo.replace("design", {"overrides": {"k_q": 1.0}})
    with pytest.raises(ScenarioError, match=r"^design\.overrides\.k_i: 0\.0 is out of range"):
        demo.replace("design", {"overrides": {"k_i": 0.0}})
    with pytest.raises(ScenarioError, match=r"^design\.parameter_set=nope: unknown parameter "
                                            r"set"):
        demo.replace("design", {"parameter_set": "nope"})


# ---- on the slice motor -------------------------------------------------------------------
@pytest.fixture(scope="module")
def speed_faulted(demo):
    """The demo with a delayed speed reading and a sagging drive amplifier, both engines."""
    sc = demo.replace("faults", [
        {"kind": "delay", "channel": "omega", "delay": 5e-4, "t_start": 0.01, "t_end": 0.02},
        {"kind": "spikes", "channel": "omega", "amplitude": 250.0, "times": [0.022]},
        {"kind": "voltage_sag", "channel": "u_x", "fraction": 0.01, "t_start": 0.005,
         "t_end": 0.015},
        {"kind": "stuck", "channel": "x", "t_start": 0.025, "t_end": 0.027}])
    case = build_case(sc)
    return {e: run_case(case, engine=e).result for e in ("compiled", "python")}, sc


def test_speed_delay_reads_the_speed_of_five_samples_earlier(speed_faulted):
    """The measured speed equals the true (noise-free, ideal-ADC demo: quantized) speed of
    5 samples (0.5 ms) earlier inside the window; a glitch adds its amplitude once."""
    runs, sc = speed_faulted
    res = runs["compiled"]
    omega_true = res.states["omega"]
    meas = res.measured["omega"]
    ts = sc.controller.sample_time
    k = np.arange(meas.size)
    inside = (k >= round(0.01 / ts)) & (k < round(0.02 / ts))
    s = sc.sensors.speed
    from magbearing.sim.blocks import quantize

    want = np.array([quantize(w, s.adc_bits, -s.range, s.range) for w in omega_true])
    np.testing.assert_array_equal(meas[inside], want[np.nonzero(inside)[0] - 5])
    glitch = round(0.022 / ts)
    assert meas[glitch] == quantize(omega_true[glitch] + 250.0, s.adc_bits, -s.range, s.range)
    stuck = slice(round(0.025 / ts), round(0.027 / ts))
    assert np.all(res.measured["x"][stuck] == res.measured["x"][stuck.start - 1])


def test_voltage_sag_limits_the_applied_bearing_voltage(speed_faulted):
    runs, sc = speed_faulted
    res = runs["compiled"]
    ts = sc.controller.sample_time
    limit = 0.01 * sc.actuators.voltage_limit
    win = slice(round(0.005 / ts), round(0.015 / ts))
    assert np.max(np.abs(res.applied["u_x"][win])) <= limit
    assert np.max(np.abs(res.commands["u_x"][win])) > limit       # the controller asked more


def test_faults_on_the_slice_motor_agree_between_the_engines(speed_faulted):
    """The compiled loop and the Python twin with the kit's compiled plant and generated
    controller against its Python plant and twin: within the kit conformance tolerance."""
    runs, _ = speed_faulted
    c, p = runs["compiled"], runs["python"]
    assert c.status == p.status == "completed"
    for sig in ("states", "measured", "commands", "applied"):
        a, b = getattr(c, sig).data, getattr(p, sig).data
        scale = np.maximum(np.abs(b).max(axis=0), 1e-300)
        assert np.max(np.abs(a - b) / scale) < 1e-9, sig


# ---- every registered kit ---------------------------------------------------------------
def _kit_examples():
    from magbearing.kit import kits

    return [(m, label) for m, kit in sorted(kits().items())
            for label in sorted(kit.example_scenarios())[:1]]


@pytest.mark.parametrize("model, label", _kit_examples())
def test_every_kit_passes_the_faults_to_the_engine(model, label):
    """A kit that dropped ``[[faults]]`` would simulate a fault-free run silently."""
    from magbearing.kit import kit_for

    kit = kit_for(model)
    sc = load_scenario_text(kit.example_scenarios()[label])
    plant = build_case(sc).plant
    faulted = sc.replace("faults", [{"kind": "stuck", "channel": plant.output_names[0],
                                     "t_start": 0.0}])
    case = build_case(faulted)
    assert tuple(case.setup.faults) == faulted.faults
