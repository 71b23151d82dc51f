"""The plant built from a description (``magbearing.symbolic.build_plant``): the operating
point and the linearization against closed forms, the Jacobians against finite differences
and against sympy evaluated at 50 digits, the linearization against python-control, the
Python and C twins, and the C cache by content hash."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from numpy.testing import assert_allclose

from magbearing._core.build import load_core
from magbearing.symbolic import Description, build_plant, load_description

SHAFT = "magbearing.symbolic.examples.shaft_end"
SLICE = Path(__file__).resolve().parents[1] / "plants" / "bsm" / "slice_motor_description.py"
OP_RTOL = 1e-12           # operating point and Jacobian at it against the closed forms
FD_RTOL = 1e-6            # Jacobians against central differences (step 1e-6 of the scale)
MP_RTOL = 1e-13           # generated Jacobians against sympy at 50 digits
TWIN_RTOL = 1e-13         # Python against C
PC_RTOL = 1e-4            # python-control's forward-difference linearization


@pytest.fixture(scope="module")
def shaft():
    return build_plant(load_description(SHAFT))


def _shaft_points(n: int, seed: int):
    """States on both sides of a coil switching off (|i_c| > i0) and inputs in range."""
    rng = np.random.default_rng(seed)
    X = np.column_stack([rng.uniform(-2.4e-4, 2.4e-4, n), rng.uniform(-0.5, 0.5, n),
                         rng.uniform(-1.8, 1.8, n)])
    U = rng.uniform(-2.0, 2.0, (n, 1))
    return X, U


def test_operating_point_and_linearization_match_the_closed_forms(shaft):
    p = shaft.parameter_values()
    x0, u0 = shaft.operating_point()
    # force balance at x = 0: 4 k i0 i_c / g0^2 = m g (both coils conduct: |i_c| < i0)
    ic = p["m"] * p["grav"] * p["g0"] ** 2 / (4 * p["k"] * p["i0"])
    assert_allclose(x0, [0.0, 0.0, ic], rtol=OP_RTOL, atol=0.0)
    assert_allclose(u0, [ic], rtol=OP_RTOL)
    A, B, C, D = shaft.jacobians(0.0, x0, u0)
    k_s = 4 * p["k"] * (p["i0"] ** 2 + ic ** 2) / p["g0"] ** 3      # N/m
    k_i = 4 * p["k"] * p["i0"] / p["g0"] ** 2                       # N/A
    assert_allclose(A, [[0, 1, 0], [k_s / p["m"], 0, k_i / p["m"]], [0, 0, -p["w_a"]]],
                    rtol=OP_RTOL, atol=0.0)
    assert_allclose(B, [[0], [0], [p["w_a"]]], rtol=OP_RTOL, atol=0.0)
    assert_allclose(C, [[1, 0, 0], [0, 0, 1]], atol=0.0)
    assert_allclose(D, [[0], [0]], atol=0.0)


def _central(f, z: np.ndarray, scale: np.ndarray) -> np.ndarray:
    cols = []
    for j in range(z.size):
        h = 1e-6 * scale[j]
        e = np.zeros(z.size)
        e[j] = h
        cols.append((f(z + e) - f(z - e)) / (2 * h))
    return np.column_stack(cols)


def test_jacobians_equal_central_differences(shaft):
    X, U = _shaft_points(30, 1)
    xs, us = np.array([2.5e-4, 0.5, 2.0]), np.array([2.0])
    p = shaft.params
    for x, u in zip(X, U):
        A, B, C, D = shaft.jacobians(0.0, x, u)
        for got, fn, z, sc in ((A, lambda z: shaft.rhs(0.0, z, u, p), x, xs),
                               (B, lambda z: shaft.rhs(0.0, x, z, p), u, us),
                               (C, lambda z: shaft.output(0.0, z, u, p), x, xs),
                               (D, lambda z: shaft.output(0.0, x, z, p), u, us)):
            ref = _central(fn, z, sc)
            tol = FD_RTOL * (np.max(np.abs(ref)) or 1.0)
            assert np.max(np.abs(got - ref)) <= tol


@pytest.mark.parametrize("source", [SHAFT, str(SLICE)], ids=["shaft_end", "slice_motor"])
def test_jacobians_equal_sympy_at_50_digits(source):
    d = load_description(source)
    plant = build_plant(d)
    rng = np.random.default_rng(7)
    f = sp.Matrix([d.rhs_of[n] for n in d.state_names])
    g = sp.Matrix([o.expr for o in d.outputs])
    xs = [q.symbol for q in d.states]
    us = [q.symbol for q in d.inputs]
    psub = {q.symbol: sp.Float(v, 50) for q, v in zip(d.parameters, plant.params)}
    for _ in range(3):
        x = rng.uniform(-1.0, 1.0, len(xs)) * (2e-4 if "shaft" in source else 1.0)
        if "shaft" in source:
            x[2] *= 1e4                                   # currents of +-1 A
        u = rng.uniform(-1.5, 1.5, len(us))
        t = float(rng.uniform(0.0, 0.4))
        sub = dict(psub)
        sub.update({s: sp.Float(float(v), 50) for s, v in zip(xs, x)})
        sub.update({s: sp.Float(float(v), 50) for s, v in zip(us, u)})
        sub[d.time] = sp.Float(t, 50)
        got = plant.jacobians(t, x, u)
        for m, (expr, syms) in zip(got, ((f, xs), (f, us), (g, xs), (g, us))):
            jac = expr.jacobian(syms).replace(     # d floor(.) = 0 almost everywhere
                lambda e: isinstance(e, sp.Subs) and e.expr.has(sp.floor), lambda e: 0)
            ref = np.array(jac.evalf(50, subs=sub).tolist(), dtype=float)
            scale = np.maximum(np.max(np.abs(ref), axis=1, keepdims=True), 1e-300)
            assert np.all(np.abs(m - ref) <= MP_RTOL * scale), (m, ref)


def test_linearization_matches_python_control(shaft):
    import control

    x0, u0 = shaft.operating_point()
    lin = shaft.linearize()
    assert list(lin.state_labels) == ["x", "v", "i_c"]
    assert list(lin.input_labels) == ["i_ref"] and list(lin.output_labels) == ["position",
                                                                                "current"]
    p = shaft.params
    nl = control.nlsys(lambda t, x, u, params: shaft.rhs(t, x, u, p),
                       lambda t, x, u, params: shaft.output(t, x, u, p),
                       states=3, inputs=1, outputs=2, name="shaft_fd")
    ref = control.linearize(nl, x0, u0, eps=1e-9)
    for got, want in ((lin.A, ref.A), (lin.B, ref.B), (lin.C, ref.C), (lin.D, ref.D)):
        assert_allclose(got, want, rtol=PC_RTOL, atol=PC_RTOL * (np.max(np.abs(want)) or 1.0))
    # the open-loop poles: +-sqrt(k_s / m) and the amplifier
    assert_allclose(sorted(np.linalg.eigvals(lin.A).real),
                    sorted(np.linalg.eigvals(ref.A).real), rtol=PC_RTOL)


def test_python_and_c_twins_agree_on_every_branch(shaft):
    ffi, lib = load_core()
    desc, keep = shaft.c_binding(ffi, lib, shaft.params)
    X, U = _shaft_points(200, 3)
    assert np.any(np.abs(X[:, 2]) > 1.0), "points with one coil off"
    p = shaft.params
    for x, u in zip(X, U):
        xb, ub = ffi.new("double[]", list(x)), ffi.new("double[]", list(u))
        dx, y = ffi.new("double[]", 3), ffi.new("double[]", 2)
        desc.rhs(0.0, xb, ub, desc.params, dx)
        desc.output(0.0, xb, ub, desc.params, y)
        assert_allclose(list(dx), shaft.rhs(0.0, x, u, p), rtol=TWIN_RTOL, atol=1e-300)
        assert_allclose(list(y), shaft.output(0.0, x, u, p), rtol=TWIN_RTOL, atol=0.0)
        assert desc.event(0.0, xb, desc.params) == pytest.approx(shaft.event(0.0, x, p),
                                                                 rel=TWIN_RTOL, abs=1e-300)
        for a, b in zip(shaft.c_jacobians(0.0, x, u), shaft.jacobians(0.0, x, u)):
            assert_allclose(a, b, rtol=TWIN_RTOL, atol=1e-300)
    del keep


def test_a_division_by_zero_is_not_finite_in_both(shaft):
    ffi, lib = load_core()
    desc, keep = shaft.c_binding(ffi, lib, shaft.params)
    x = np.array([shaft.parameter_values()["g0"], 0.0, 0.0])     # on the top pole face
    dx = ffi.new("double[]", 3)
    desc.rhs(0.0, ffi.new("double[]", list(x)), ffi.new("double[]", [0.0]), desc.params, dx)
    assert not math.isfinite(dx[1])
    assert not np.all(np.isfinite(shaft.rhs(0.0, x, [0.0], shaft.params)))
    del keep


def _ball(gain: float) -> Description:
    d = Description("cache_probe", title="a ball whose force constant is printed")
    m = d.parameter("m", unit="kg", value=0.05, low=1e-3, high=1.0)
    z = d.state("z", unit="m")
    w = d.state("w", unit="m/s")
    i = d.input("i", unit="A", low=0.0, high=3.0)
    d.rhs(z, w)
    d.rhs(w, 9.81 - gain * i ** 2 / (m * (0.004 - z) ** 2))
    d.output("gap", 0.004 - z, unit="m")
    return d


def test_c_is_cached_by_content_hash(tmp_path, monkeypatch):
    from magbearing._core import build
    from magbearing.symbolic import plant as plant_module

    monkeypatch.setenv("MAGBEARING_CACHE", str(tmp_path))
    calls = []
    real = build.compile_shared
    monkeypatch.setattr(build, "compile_shared", lambda *a, **k: (calls.append(a), real(*a, **k)))

    def fresh_build(gain):
        build.load_kit_library.cache_clear()          # as in a new process
        plant_module._ARTIFACTS.clear()
        p = build_plant(_ball(gain))
        p.c_library()
        return p

    a = fresh_build(2.5e-5)
    assert len(calls) == 1
    folders = sorted(tmp_path.iterdir())
    b = fresh_build(2.5e-5)                            # same content: the library is reused
    assert len(calls) == 1 and sorted(tmp_path.iterdir()) == folders
    assert b.c_source == a.c_source
    c = fresh_build(2.6e-5)                            # a changed expression rebuilds
    assert len(calls) == 2 and len(list(tmp_path.iterdir())) == len(folders) + 1
    assert "2.6e-05" in c.c_source and "2.5e-05" not in c.c_source
    build.load_kit_library.cache_clear()
    plant_module._ARTIFACTS.clear()


def test_the_contract_example_as_written():
    """The description of the builder's contract, verbatim: it builds, and its operating
    point is the closed form i = 0.004 sqrt(9.81 m / k)."""
    d = Description("levitated_ball", title="Ball under one electromagnet")
    m = d.parameter("m", unit="kg", value=0.05, low=1e-3, high=10.0, note="assumed: ...")
    k = d.parameter("k", unit="N m^2/A^2", value=2.5e-5, low=0.0, high=1.0, note="...")
    z = d.state("z", unit="m", initial=0.0, doc="gap change, down positive")
    w = d.state("w", unit="m/s", initial=0.0)
    i = d.input("i", unit="A", low=0.0, high=3.0)
    t = d.time
    d.rhs(z, w)
    d.rhs(w, 9.81 - k * i**2 / (m * (0.004 - z)**2))
    d.output("gap", 0.004 - z, unit="m", low=0.0, high=0.008)
    d.event("backup bearing contact", 0.0035 - z, status="touchdown")
    d.operating_point(states={z: 0.0, w: 0.0}, inputs={i: None})
    assert t.name == "t" and t.is_real
    plant = build_plant(d, {"m": 0.08})
    x0, u0 = plant.operating_point()
    assert_allclose(u0, [0.004 * math.sqrt(9.81 * 0.08 / 2.5e-5)], rtol=OP_RTOL)
    assert plant.event_status == "touchdown" and plant.event_name == "backup bearing contact"
    assert plant.event(0.0, x0, plant.params) == pytest.approx(0.0035)
    assert plant.params.dtype == np.float64 and list(plant.params) == [0.08, 2.5e-5]
    assert plant.parameter_values() == {"m": 0.08, "k": 2.5e-5}
