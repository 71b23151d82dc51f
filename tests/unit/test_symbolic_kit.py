"""The kits made from descriptions: the registered kit ``symbolic`` (the description a
scenario names, relative to the scenario file) and ``build_kit`` (a kit of one
description); scenario errors naming the key; the sampled-loop check against
python-control; zero steady-state error of the PID loop with integral action."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from magbearing.scenario import ScenarioError, dump_scenario, load_scenario, load_scenario_text
from magbearing.symbolic import build_kit, load_description
from magbearing.symbolic.kit import EXAMPLES, KIT

EXAMPLE = Path(__file__).resolve().parents[2] / "src" / "magbearing" / "symbolic" / "examples" \
    / "shaft_end.py"
POLE_ATOL = 1e-9          # sampled-loop poles against python-control's closed loop
STEADY_FRACTION = 1e-3    # final error of a setpoint step with integral action, of the step


def _scenario_text(description: str, extra: str = "") -> str:
    return (f'name = "t"\nt_end = 0.02\n[plant]\nmodel = "symbolic"\n'
            f'description = "{description}"\n' + extra)


def test_description_path_is_relative_to_the_scenario_file(tmp_path, monkeypatch):
    (tmp_path / "machines").mkdir()
    shutil.copy(EXAMPLE, tmp_path / "machines" / "my_shaft.py")
    (tmp_path / "runs").mkdir()
    path = tmp_path / "runs" / "s.toml"
    path.write_text(_scenario_text("../machines/my_shaft.py"))
    monkeypatch.chdir(tmp_path / "machines")          # not the scenario's folder
    sc = load_scenario(path)
    assert sc.plant.description == str((tmp_path / "machines" / "my_shaft.py").resolve())
    assert sc.machine().name == "shaft_end"
    again = load_scenario_text(dump_scenario(sc))      # the dump names the file absolutely
    assert again == sc


def test_scenario_errors_name_the_key():
    mod = "magbearing.symbolic.examples.shaft_end"
    cases = {
        '[plant.overrides]\nm = 200.0\n':
            "plant.overrides.m: 200.0 is out of range; allowed: a finite number >= 0.01 and "
            "<= 100 [kg]",
        '[[sensor]]\noutput = "gapp"\n':
            "sensor[0].output: 'gapp' is not an output of 'shaft_end'; allowed: one of "
            "'position', 'current'",
        '[[actuator]]\ninput = "i_ref"\ndac_bits = 1\n':
            "actuator[0].dac_bits: 1 is out of range; allowed: 0 (ideal) or an integer 2..24 [bit]",
        '[initial.states]\nq = 1.0\n':
            "initial.states.q: 'q' is not a state of 'shaft_end'; allowed: one of 'x', 'v', 'i_c'",
        '[[setpoint.step]]\ntime = 0.01\noutput = "current"\nvalue = 0.1\n':
            "setpoint.step[0].output: 'current' is not the output of a loop of 'shaft_end'; "
            "allowed: one of 'position'",
        '[controller]\ntype = "off"\n[[setpoint.step]]\ntime = 0.01\noutput = "position"\n'
        'value = 0.0\n':
            "setpoint.step[0]: 'position' is given with controller.type = 'off'; allowed: no "
            "setpoint steps, or controller.type = 'pid'",
    }
    for extra, msg in cases.items():
        with pytest.raises(ScenarioError) as info:
            load_scenario_text(_scenario_text(mod, extra))
        assert str(info.value) == msg
    with pytest.raises(ScenarioError) as info:
        load_scenario_text(_scenario_text("no_such_file.py"))
    assert str(info.value).startswith("plant.description: description file '")
    assert str(info.value).endswith("no_such_file.py' not found")


def _case(text: str):
    sc = load_scenario_text(text)
    return KIT, KIT.build_case(sc)


def test_sampled_loop_poles_equal_python_control():
    import control

    kit, case = _case(EXAMPLES["release"])
    lp = case.loops[0]
    plant = case.plant.linearize(np.array(case.x_op), np.array(case.u_op))
    g = control.c2d(control.ss2tf(plant[lp.output, lp.input]), case.timing.ts, "zoh")
    num, den = case.form.transfer_function(0)
    c = control.tf(num, den, case.timing.ts)
    ref = control.feedback(g * c, 1).poles()           # u = -C(z) y at a constant setpoint
    ours = np.array([complex(a, b) for a, b in case.closed_loop["poles_z"]])
    for p in ref:
        assert np.min(np.abs(ours - p)) <= POLE_ATOL * max(1.0, abs(p)), (p, ours)
    assert case.closed_loop["max_pole_modulus"] == pytest.approx(np.max(np.abs(ref)), abs=1e-9)
    assert case.closed_loop["stable"] and np.max(np.abs(ref)) < 1.0


def test_integral_action_removes_the_steady_state_error():
    text = EXAMPLES["step"].replace("t_end = 0.02", "t_end = 0.4")
    kit, case = _case(text)
    run = kit.run_case(case)
    summary = kit.summarize(case, run)
    assert summary["status"] == "completed" and summary["metrics"]["levitated_at_end"]
    loop = summary["metrics"]["loops"]["position"]
    assert loop["final_setpoint"] == 5e-5
    assert abs(loop["final_error"]) <= STEADY_FRACTION * 5e-5


def test_build_kit_makes_a_kit_of_one_description():
    from magbearing.kit import PlantKit

    d = load_description("magbearing.symbolic.examples.shaft_end")
    kit = build_kit(d, model="my_shaft")
    assert isinstance(kit, PlantKit) and kit.model == "my_shaft"
    (label, text), = kit.example_scenarios().items()
    sc = kit.scenario_type.model_validate(__import__("tomllib").loads(text))
    assert sc.plant.model == "my_shaft" and sc.machine() is d
    case = kit.build_case(sc)
    run = kit.run_case(case, engine="python")
    s = kit.summarize(case, run)
    assert s["status"] == "completed" and s["metrics"]["levitated_at_end"]
    # held at the operating point: the state stays there to the rounding of the force law
    assert_allclose(run.result.states.data[-1], case.x_op, atol=1e-9)
    assert [w[:40] for w in kit.check(case)] == ["the slowest closed-loop mode decays with"]


def test_build_kit_hooks():
    d = load_description("magbearing.symbolic.examples.shaft_end")
    kit = build_kit(d, model="hooked",
                    summary=lambda case, run: {"samples_twice": 2 * run.result.t.size},
                    check=lambda case: ["a kit's own warning"], controller=lambda *a: None)
    (_, text), = kit.example_scenarios().items()
    sc = kit.scenario_type.model_validate(__import__("tomllib").loads(text))
    case = kit.build_case(sc)
    assert case.controller is None and case.closed_loop is None
    run = kit.run_case(case)
    assert kit.summarize(case, run)["kit"] == {"samples_twice": 2 * run.result.t.size}
    assert kit.check(case)[-1] == "a kit's own warning"


def test_check_warns_of_a_run_shorter_than_the_loop_settles():
    kit, case = _case(EXAMPLES["step"])
    warnings = kit.check(case)
    assert len(warnings) == 1 and warnings[0].startswith(
        "the slowest closed-loop mode decays with a time constant of")


def test_a_study_finds_the_description_beside_its_scenario(tmp_path, monkeypatch):
    from magbearing.cli import main

    (tmp_path / "case").mkdir()
    shutil.copy(EXAMPLE, tmp_path / "case" / "my_shaft.py")
    (tmp_path / "case" / "s.toml").write_text(
        _scenario_text("my_shaft.py").replace("t_end = 0.02", "t_end = 0.005"))
    (tmp_path / "study.toml").write_text(
        'name = "gains"\n[analysis]\nt_start = 0.0\nt_end = 0.005\n'
        '[[run]]\nlabel = "as described"\nscenario = "case/s.toml"\n'
        '[[run]]\nlabel = "less damping"\nscenario = "case/s.toml"\n'
        '[[run.overrides.controller.loop]]\noutput = "position"\nkd = 20.0\n')
    monkeypatch.chdir(tmp_path / "case")
    assert main(["compare", str(tmp_path / "study.toml"), "--out", str(tmp_path / "out")]) == 0
    rows = __import__("json").loads((tmp_path / "out" / "comparison.json").read_text())
    assert [r["status"] for r in rows] == ["completed", "completed"]
    assert rows[0]["plant"] == "symbolic" and "rms_error_position" in rows[0]


def test_design_to_control_names_the_signals():
    import magbearing as mb

    sc = load_scenario_text(EXAMPLES["release"])
    systems = mb.design(sc).to_control()
    assert list(systems["plant"].input_labels) == ["i_ref"]
    assert list(systems["plant"].output_labels) == ["position", "current"]
    assert max(abs(systems["loop"].poles())) < 1.0


def test_design_section_sets_the_bias_and_the_check_but_not_the_plant():
    text = EXAMPLES["release"] + '\n[design]\noverrides = { m = 2.0 }\n'
    kit, case = _case(text)
    p = case.plant.parameter_values()
    assert p["m"] == 1.5                                          # the simulated plant
    held = lambda m: m * p["grav"] * p["g0"] ** 2 / (4 * p["k"] * p["i0"])   # noqa: E731
    assert case.loops[0].bias == pytest.approx(held(2.0), rel=1e-12)        # designed on 2 kg
    assert case.x0[2] == pytest.approx(held(1.5), rel=1e-12)                # starts at 1.5 kg's
    other = KIT.build_case(load_scenario_text(EXAMPLES["release"]))
    assert case.closed_loop["max_pole_modulus"] != other.closed_loop["max_pole_modulus"]
    with pytest.raises(ScenarioError) as info:
        load_scenario_text(EXAMPLES["release"] + '\n[design]\nparameter_set = "x"\n')
    assert str(info.value) == ("design.parameter_set: 'x' is not a parameter set of this "
                               "machine; allowed: 'description' (the description's values), "
                               "or leave it out")
