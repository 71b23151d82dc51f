"""Exact input-output linearization of the slice-motor bearing, derived with sympy.

For each axis the output is the rotor position. Differentiating along the model
(``magbearing.plants.bsm.model``):

    x'   = v_x
    x''  = a_x(i_x, x, y, phi)             (no input: relative degree > 2)
    x''' = L_f a_x + (k_i / (m L)) u_x      (the input appears: relative degree 3)

so ``u_x = alpha_x(state) + beta * nu_x`` with ``alpha_x = -L_f a_x / (dx'''/du_x)`` and
``beta = 1 / (dx'''/du_x) = m L / k_i`` turns each axis into the chain x''' = nu. The
expressions here are produced symbolically from the plant's own functions (the same
Python code the simulation runs), never typed in; they are emitted as C into the generated
controller step (``plants.bsm.codegen``) and as Python functions for the readable twin.
"""

from __future__ import annotations

import functools
from types import SimpleNamespace

PARAM_NAMES = ("mass", "k_s", "c_s", "k_i", "R", "L")
STATE_ARGS = ("i_x", "i_y", "x", "y", "phi", "v_x", "v_y", "omega")


@functools.lru_cache(maxsize=1)
def derive_bsm_linearization() -> dict:
    """Symbolic acceleration, linearizing feedback and input gain of both axes.

    Returns a dict of sympy expressions: ``a_x, a_y`` (m/s^2, the measured-state
    acceleration without disturbance), ``alpha_x, alpha_y`` (V) and ``beta`` (V s^3/m), and
    the symbols used.
    """
    import sympy as sp

    from magbearing.plants.bsm.model import bearing_acceleration, bearing_current_rates

    pars = sp.symbols(PARAM_NAMES, positive=True)
    p = SimpleNamespace(**dict(zip(PARAM_NAMES, pars)))
    i_x, i_y, x, y, phi, v_x, v_y, omega = sp.symbols(STATE_ARGS, real=True)
    u_x, u_y = sp.symbols("u_x u_y", real=True)

    a_x, a_y = bearing_acceleration(p, i_x, i_y, x, y, phi, lib=sp)
    di_x, di_y = bearing_current_rates(p, i_x, i_y, v_x, v_y, u_x, u_y)
    rates = {i_x: di_x, i_y: di_y, x: v_x, y: v_y, phi: omega}

    def along(expr):
        return sum(sp.diff(expr, var) * rate for var, rate in rates.items())

    out = {"symbols": {"params": pars, "state": (i_x, i_y, x, y, phi, v_x, v_y, omega)}}
    for name, acc, u in (("x", a_x, u_x), ("y", a_y, u_y)):
        if any(sp.diff(acc, s) != 0 for s in (u_x, u_y)):
            raise AssertionError("relative degree below 3")
        jerk = sp.expand(along(acc))
        gain = sp.factor(sp.diff(jerk, u))
        other = u_y if u is u_x else u_x
        if sp.diff(jerk, other) != 0:
            raise AssertionError("axes are not decoupled")
        drift = sp.expand(jerk.subs({u_x: 0, u_y: 0}))
        out[f"a_{name}"] = acc
        out[f"alpha_{name}"] = sp.expand(-drift / gain)
        out[f"beta_{name}"] = sp.factor(1 / gain)
    if sp.expand(out["beta_x"] - out["beta_y"]) != 0:
        raise AssertionError("input gains differ between axes")
    out["beta"] = out["beta_x"]
    return out


@functools.lru_cache(maxsize=1)
def python_linearization():
    """Readable twin: (accel, alpha) Python functions made from the same expressions.

    ``accel(p, i_x, i_y, x, y, phi) -> (a_x, a_y)`` and
    ``alpha(p, i_x, i_y, x, y, phi, v_x, v_y, omega) -> (alpha_x, alpha_y, beta)`` with
    ``p`` any object with the attributes mass, k_s, c_s, k_i, R, L.
    """
    import sympy as sp

    d = derive_bsm_linearization()
    pars = d["symbols"]["params"]
    st = d["symbols"]["state"]
    f_acc = sp.lambdify((*pars, *st[:5]), (d["a_x"], d["a_y"]), modules="math")
    f_alpha = sp.lambdify((*pars, *st), (d["alpha_x"], d["alpha_y"], d["beta"]), modules="math")

    def values(p):
        return [getattr(p, n) for n in PARAM_NAMES]

    def accel(p, i_x, i_y, x, y, phi):
        return f_acc(*values(p), i_x, i_y, x, y, phi)

    def alpha(p, i_x, i_y, x, y, phi, v_x, v_y, omega):
        return f_alpha(*values(p), i_x, i_y, x, y, phi, v_x, v_y, omega)

    return accel, alpha
