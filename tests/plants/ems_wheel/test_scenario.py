"""EMS scenario schema: shipped files load and round-trip; bad input gives one line naming
the field (ScenarioError / ParameterError / DesignError)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import pytest

from magbearing.synthesis.place import DesignError
from magbearing.params.base import ParameterError
from magbearing.plants.ems_wheel.scenario import EMSScenario
from magbearing.run import build_case
from magbearing.scenario import ScenarioError, dump_scenario, load_scenario, load_scenario_text

SCEN = Path(str(resources.files("magbearing").joinpath("scenarios")))
LEV = (SCEN / "ems_levitation.toml").read_text()
PAPER = (SCEN / "ems_paper_gains.toml").read_text()


@pytest.mark.parametrize("name", ["ems_levitation", "ems_paper_gains"])
def test_shipped_scenarios_load_and_round_trip(name):
    sc = load_scenario(SCEN / f"{name}.toml")
    assert isinstance(sc, EMSScenario) and sc.name == name
    assert load_scenario_text(dump_scenario(sc)) == sc
    assert sc.controller.sample_time == 1e-3 and sc.t_end == 30.0
    assert sc.push[0].t_start == 20.0 and sc.push[0].shape == "half_sine"


def test_paper_scenario_has_the_printed_gains():
    c = load_scenario_text(PAPER).controller
    assert c.gains == "explicit"
    assert c.kp == (1000.0, 20.0, 20.0) and c.ki == (5000.0, 8.33, 8.33)
    assert c.kd == (100.0, 0.013, 0.013)
    assert c.derivative == "error" and c.anti_windup == "none" and not c.require_stable


def test_minimal_scenario_uses_defaults_and_round_trips():
    sc = load_scenario_text('name = "m"\nt_end = 0.5\n[plant]\nmodel = "ems_wheel"\n')
    assert sc.controller.gains == "tuned" and sc.controller.tuning is None
    assert sc.sensors.gap.adc_bits == 12 and sc.actuators.dac_bits == 12
    assert load_scenario_text(dump_scenario(sc)) == sc


def _sub(text, old, new):
    assert old in text, old
    return text.replace(old, new, 1)


BAD = [
    (LEV + "\n[plant.overrides]\ngap_rest = -1e-4\n", ScenarioError,
     "plant.overrides.gap_rest: -0.0001 is out of range"),
    (LEV + "\n[plant.overrides]\ncover_clearance = 9e-4\n", ScenarioError,
     "plant.overrides.cover_clearance"),
    (_sub(LEV, "range = 2e-3 ", "range = 5e-4 "), ScenarioError,
     "sensors.gap.range: 0.0005 is smaller than the gap"),
    (_sub(LEV, "sample_time = 1e-3 ", "sample_time = 0.0 "), ScenarioError,
     "controller.sample_time: 0.0 is out of range"),
    (_sub(LEV, "substeps = 20 ", "substeps = 4 "), ScenarioError, "simulation.substeps: 4"),
    (_sub(LEV, 'gains = "tuned"', 'gains = "tuned"\nkp = [1.0, 2.0, 3.0]'), ScenarioError,
     "controller.kp"),
    (_sub(PAPER, "kd = [100.0, 0.013, 0.013]", "kd = [100.0, -0.013, 0.013]"), ScenarioError,
     "controller.kd"),
    (_sub(PAPER, "kd = [100.0, 0.013, 0.013]", ""), ScenarioError, "controller.kd: None is "
     "missing"),
    (_sub(LEV, "z_ref = 3e-4 ", "z_ref = 7e-4 "), ScenarioError, "controller.z_ref"),
    (_sub(LEV, "x = 0.03 ", "x = 0.08 "), ScenarioError, "push[0].x"),
    (_sub(LEV, 'derivative = "measurement"', 'derivatve = "measurement"'), ScenarioError,
     "did you mean 'derivative'"),
    (_sub(LEV, "[controller.tuning]", "[controller.tunning]"), ScenarioError,
     "controller.tunning: unknown key; did you mean 'tuning'"),
    (_sub(LEV, 'anti_windup = "clamp"', 'anti_windup = "clamp"\nnominal_gap = 5e-4'),
     ScenarioError, "controller.nominal_gap: 0.0005 is given with force_law = 'measured_gap'"),
    (_sub(LEV, 'anti_windup = "clamp"',
          'anti_windup = "clamp"\nforce_law = "nominal_gap"\nnominal_gap = 1e-3'),
     ScenarioError, "controller.nominal_gap: 0.001 is out of range; allowed: a number > 0 and "
     "<= plant gap_rest = 0.0008 [m]"),
    (_sub(LEV, 'anti_windup = "clamp"', 'anti_windup = "clamp"\nforce_law = "fixed"'),
     ScenarioError, "controller.force_law"),
    (_sub(LEV, 'anti_windup = "clamp"', 'anti_windup = "clamp"\nderivative_start = "none"'),
     ScenarioError, "controller.derivative_start"),
    (_sub(LEV, 'anti_windup = "clamp"', 'anti_windup = "clamp"\nloop_model = "zoh"'),
     ScenarioError, "controller.loop_model"),
    (_sub(LEV, 'anti_windup = "clamp"', 'anti_windup = "clamp"\nphi_ref = 0.0025'),
     ScenarioError, "controller.phi_ref: 0.0025 puts the rim on a stop; allowed: a tilt with "
     "sqrt(phi_ref^2 + theta_ref^2) < min(z_ref, cover_clearance - z_ref) / contact_radius = "
     "0.0020944 [rad]"),
    (LEV + "\n[plant.overrides]\ncontact_radius = 0.08\n", ScenarioError,
     "plant.overrides.contact_radius: 0.08 is out of range; allowed: a finite number > 0 and "
     "<= rotor_radius = 0.07 [m]"),
]


@pytest.mark.parametrize("text,exc,needle", BAD)
def test_bad_input_is_one_line_naming_the_field(text, exc, needle):
    with pytest.raises(exc) as info:
        load_scenario_text(text)
    msg = str(info.value)
    assert needle in msg and "\n" not in msg, msg


def test_params_refuse_a_bad_value_directly():
    from magbearing.plants.ems_wheel.params import default_ems_params

    with pytest.raises(ParameterError, match="plant.gap_rest"):
        default_ems_params(gap_rest=-1e-4)


def test_unstable_gains_are_refused_when_required_stable():
    sc = load_scenario_text(_sub(PAPER, "require_stable = false ", "require_stable = true "))
    with pytest.raises(DesignError) as info:
        build_case(sc)
    msg = str(info.value)
    assert msg.startswith("controller.gains: the phi loop is unstable") and "\n" not in msg


def test_nominal_gap_law_with_the_tuned_gains_is_refused_when_required_stable():
    """The tuned gains of ems_levitation under the nominal-gap law: the z loop is unstable
    (the negative stiffness is not compensated), so the design is refused."""
    from magbearing.plants.ems_wheel.loops import LOOPS

    case = build_case(load_scenario_text(LEV))
    text = _sub(LEV, 'gains = "tuned"', 'gains = "explicit"\nforce_law = "nominal_gap"\n' +
                "\n".join(f"{k} = [{', '.join(repr(float(getattr(case.gains[n], k))) for n in LOOPS)}]"
                          for k in ("kp", "ki", "kd")) +
                f"\nderivative_filter_time = {case.gains['z'].tf!r}")
    text = text[:text.index("[controller.tuning]")] + text[text.index("# A hand pressing"):]
    with pytest.raises(DesignError) as info:
        build_case(load_scenario_text(text))
    msg = str(info.value)
    assert msg.startswith("controller.gains: the z loop is unstable") and "nominal_gap law" in msg
    assert "\n" not in msg


def test_unreachable_tuning_target_is_a_design_error():
    sc = load_scenario_text(_sub(LEV, "phase_margin_deg = 45.0 ", "phase_margin_deg = 80.0 "))
    with pytest.raises(DesignError, match="controller.tuning.phase_margin_deg: 80 deg"):
        build_case(sc)
