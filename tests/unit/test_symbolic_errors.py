"""Errors in a description are one-line ``SymbolicError`` messages naming the symbol: each
case of the issue (unknown symbol, a state without rhs, unit missing, non-finite operating
point, value outside [low, high], a Jacobian singular where a design needs it) with its
exact text, and the same through the command line (exit 2, one line on stderr)."""

from __future__ import annotations

import math
import textwrap

import pytest
import sympy as sp

from magbearing.symbolic import Description, SymbolicError, build_plant, load_description

ALLOWED = ("allowed: the parameters, states and inputs declared on this description, "
           "and d.time")


def ball(*, rhs_w=None, op=True) -> tuple[Description, dict]:
    d = Description("levitated_ball", title="Ball under one electromagnet")
    s = {"m": d.parameter("m", unit="kg", value=0.05, low=1e-3, high=10.0),
         "k": d.parameter("k", unit="N m^2/A^2", value=2.5e-5, low=0.0, high=1.0)}
    s["z"] = d.state("z", unit="m")
    s["w"] = d.state("w", unit="m/s")
    s["i"] = d.input("i", unit="A", low=0.0, high=3.0)
    d.rhs(s["z"], s["w"])
    if rhs_w is not False:
        d.rhs(s["w"], rhs_w(s) if rhs_w else
              9.81 - s["k"] * s["i"] ** 2 / (s["m"] * (0.004 - s["z"]) ** 2))
    d.output("gap", 0.004 - s["z"], unit="m", low=0.0, high=0.008)
    if op:
        d.operating_point(states={s["z"]: 0.0, s["w"]: 0.0}, inputs={s["i"]: None})
    return d, s


def message(fn) -> str:
    with pytest.raises(SymbolicError) as info:
        fn()
    text = str(info.value)
    assert "\n" not in text
    return text


def test_unknown_symbol():
    q = sp.Symbol("q", real=True)
    d, _ = ball(rhs_w=lambda s: 9.81 - q * s["i"] ** 2)
    assert message(d.validate) == (f"levitated_ball: rhs of state 'w' uses the unknown symbol "
                                   f"'q'; {ALLOWED}")


def test_unknown_symbol_with_the_name_of_a_declared_one():
    d, _ = ball(rhs_w=lambda s: 9.81 - sp.Symbol("k") * s["i"] ** 2)   # not real=True
    assert message(d.validate) == (
        "levitated_ball: rhs of state 'w' uses the unknown symbol 'k'; it has the name of a "
        "declared symbol but not its assumptions: use the symbol the description returned; "
        + ALLOWED)


def test_unknown_symbol_in_an_output():
    d, _ = ball()
    d.output("speed", sp.Symbol("v", real=True), unit="m/s")
    assert message(d.validate).startswith("levitated_ball: output 'speed' uses the unknown "
                                          "symbol 'v';")


def test_state_without_rhs():
    d, _ = ball(rhs_w=False)
    assert message(d.validate) == "levitated_ball: state 'w' has no rhs; give d.rhs(w, ...)"
    with pytest.raises(SymbolicError):
        build_plant(d)


@pytest.mark.parametrize("kind", ["parameter", "state", "input", "output"])
def test_unit_missing(kind):
    d = Description("levitated_ball")
    call = {"parameter": lambda: d.parameter("m", value=1.0),
            "state": lambda: d.state("m"),
            "input": lambda: d.input("m", unit="  "),
            "output": lambda: d.output("m", sp.S.One)}[kind]
    assert message(call) == (f"levitated_ball: {kind} 'm' has no unit; give unit=\"...\" (SI; "
                             "\"1\" for a dimensionless value)")


def test_non_finite_operating_point_given():
    d, s = ball(op=False)
    assert message(lambda: d.operating_point(states={s["z"]: math.nan})) == (
        "levitated_ball: operating point: state 'z': nan is not finite")


def test_non_finite_operating_point_solved():
    # at z = 0.004 the force law divides by zero: no finite current holds the ball there
    d, s = ball(op=False)
    d.operating_point(states={s["z"]: 0.004, s["w"]: 0.0})
    assert message(lambda: build_plant(d).operating_point()) == (
        "levitated_ball: operating point: no finite solution for 'i' (the solve from the "
        "starting values diverged); give a guess= closer to it")


def test_operating_point_input_outside_its_range():
    d, s = ball(op=False)
    d.operating_point(states={s["z"]: -0.1, s["w"]: 0.0}, guess={s["i"]: 2.0})
    held = 0.104 * math.sqrt(9.81 * 0.05 / 2.5e-5)      # i = gap sqrt(m g / k), 14.6 A
    assert message(lambda: build_plant(d).operating_point()) == (
        f"levitated_ball: operating point: input 'i' = {held:.6g} A is outside its range "
        "[0, 3] A")


def test_value_outside_its_range():
    d = Description("levitated_ball")
    assert message(lambda: d.parameter("m", unit="kg", value=20, low=0.001, high=10)) == (
        "levitated_ball: parameter 'm' = 20 is outside [0.001, 10] kg")
    d, _ = ball()
    assert message(lambda: build_plant(d, {"m": 20.0})) == (
        "levitated_ball: parameter 'm' = 20 is outside [0.001, 10] kg")
    assert message(lambda: build_plant(d, {"mm": 1.0})) == (
        "levitated_ball: override 'mm' is not a parameter; did you mean 'm'? (allowed: m, k)")


def test_jacobian_singular_at_the_operating_point():
    d, s = ball()
    i2 = d.input("i2", unit="A", low=0.0, high=3.0)    # enters no equation
    d.operating_point(states={s["z"]: 0.0, s["w"]: 0.0}, inputs={s["i"]: None, i2: None})
    assert message(lambda: build_plant(d).operating_point()) == (
        "levitated_ball: operating point: the Jacobian of rhs = 0 with respect to 'i2' is "
        "singular ('i2' enters no equation); give 'i2' a value")


def test_jacobian_singular_where_a_loop_needs_it():
    from magbearing.symbolic.case import loop_specs, sampled_loop

    d, s = ball()
    i2 = d.input("i2", unit="A", low=0.0, high=3.0)
    d.operating_point(states={s["z"]: 0.0, s["w"]: 0.0}, inputs={s["i"]: None, i2: 1.0})
    d.loop(output="gap", input="i2", kp=-100.0)
    plant = build_plant(d)
    x0, u0 = plant.operating_point()

    class _Sc:                                       # what loop_specs reads of a scenario
        class controller:
            @staticmethod
            def override_of(name):
                return None

    loops = loop_specs(_Sc, d, plant.output(0.0, x0, u0, plant.params), u0)
    assert message(lambda: sampled_loop(plant, x0, u0, loops, 1e-4, False)) == (
        "levitated_ball: loop 'gap' -> 'i2': the Jacobian of 'gap' with respect to 'i2' is "
        "singular at the operating point (C (sI - A)^-1 B + D = 0: the input does not act on "
        "the output); the PID cannot hold it")


def test_other_description_errors_name_the_symbol():
    d, s = ball()
    assert message(lambda: d.state("z", unit="m")) == (
        "levitated_ball: state 'z': the name is already a state; names must be unique")
    assert message(lambda: d.state("2z", unit="m")) .startswith(
        "levitated_ball: state name '2z' is not a C identifier")
    assert message(lambda: d.parameter("t", unit="s", value=1.0)) == (
        "levitated_ball: parameter 't': the name is reserved (a C or Python keyword, or t, the "
        "time); choose another")
    d.event("magnet contact", 0.004 - s["z"] - s["i"])
    assert message(d.validate) == ("levitated_ball: event 'magnet contact' uses the input 'i'; "
                                   "allowed: states, parameters and t")
    d2, _ = ball(rhs_w=lambda s: sp.besselj(0, s["z"]))
    assert message(d2.validate).startswith("levitated_ball: rhs of state 'w' uses the function "
                                           "'besselj'; allowed: Piecewise, Max, Min, Abs")
    assert message(lambda: d.loop(output="gapp", input="i", kp=1.0)) == (
        "levitated_ball: loop 'gapp' -> 'i': 'gapp' is not an output of this description")


def test_description_files(tmp_path):
    bad = tmp_path / "broken.py"
    bad.write_text("import sympy as sp\nx = 1\ny = 1 / 0\n")
    assert message(lambda: load_description(bad)) == ("broken.py, line 3: ZeroDivisionError: "
                                                       "division by zero")
    none = tmp_path / "empty.py"
    none.write_text("d = 1\n")
    assert message(lambda: load_description(none)) == (
        "empty.py: no DESCRIPTION (a magbearing.symbolic.Description); end the file with "
        "DESCRIPTION = d")
    unit = tmp_path / "nounit.py"
    unit.write_text("from magbearing.symbolic import Description\nd = Description('m1')\n"
                    "d.parameter('mass', value=1.0)\n")
    assert message(lambda: load_description(unit)) == (
        "nounit.py: m1: parameter 'mass' has no unit; give unit=\"...\" (SI; \"1\" for a "
        "dimensionless value)")
    assert message(lambda: load_description(tmp_path / "missing.py")) == (
        f"description file {str(tmp_path / 'missing.py')!r} not found")
    assert message(lambda: load_description("no_such_module_xyz")).startswith(
        "description module 'no_such_module_xyz' not found")


def test_the_command_line_says_it_in_one_line(tmp_path, capsys):
    from magbearing.cli import main

    (tmp_path / "machine.py").write_text(textwrap.dedent('''
        import sympy as sp
        from magbearing.symbolic import Description
        d = Description("levitated_ball")
        z = d.state("z", unit="m")
        w = d.state("w", unit="m/s")
        i = d.input("i", unit="A", low=0.0, high=3.0)
        d.rhs(z, w)
        d.rhs(w, 9.81 - sp.Symbol("kk", real=True) * i ** 2)
        d.output("gap", 0.004 - z, unit="m")
        DESCRIPTION = d
    '''))
    (tmp_path / "run.toml").write_text('name = "x"\nt_end = 0.01\n[plant]\nmodel = "symbolic"\n'
                                       'description = "machine.py"\n[controller]\ntype = "off"\n')
    assert main(["check", str(tmp_path / "run.toml")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"error: plant.description: machine.py: levitated_ball: rhs of state 'w' uses "
                   f"the unknown symbol 'kk'; {ALLOWED}")
