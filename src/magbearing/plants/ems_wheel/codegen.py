"""C99 code of the EMS-wheel controller from its canonical form (``EMSControllerForm``),
through templates. The generated step follows the compiled built-in step operation by
operation, with the constants folded in."""

from __future__ import annotations

import ctypes

from magbearing.codegen.render import (PRECISIONS, GeneratedCode, c_literal, check_request,
                                      template_environment)
from magbearing.plants.ems_wheel.controller import ANTI_WINDUP, EMSControllerForm


def _state_bytes(precision: str) -> int:
    real = ctypes.c_double if precision == "double" else ctypes.c_float

    class Out(ctypes.Structure):
        _fields_ = [("current", real * 4), ("fault", ctypes.c_uint)]

    class State(ctypes.Structure):
        _fields_ = [("v", real * 15), ("sat", ctypes.c_int * 3), ("started", ctypes.c_int),
                    ("k", ctypes.c_ulong), ("counts", ctypes.c_ulong * 5), ("last", Out)]

    return ctypes.sizeof(State)


def _count_ops(source: str, start: str) -> dict:
    """Arithmetic operators written in the step function's source, each loop body counted
    once (the loops over the 3 axes and 4 magnets run it more often): a lower bound."""
    body = source[source.index(start):]
    return {"mul": body.count(" * "), "add": body.count(" + ") + body.count(" - ")
            + body.count("+= "), "div": body.count(" / ")}


def generate_ems(form: EMSControllerForm, *, name: str, precision: str = "double") -> GeneratedCode:
    check_request(name, precision)
    real, size = PRECISIONS[precision]

    def lit(v):
        return c_literal(v, precision)

    def triple(v):
        return ", ".join(lit(x) for x in v)

    ctx = {
        "name": name, "NAME": name.upper(), "scenario": form.source, "precision": precision,
        "real": real, "ts": f"{form.ts:g}", "ts_lit": lit(form.ts),
        "fabs": "fabsf" if precision == "float" else "fabs",
        "sqrt": "sqrtf" if precision == "float" else "sqrt",
        "ref": triple(form.ref), "kp": triple(form.kp), "ki": triple(form.ki),
        "kd": triple(form.kd), "tf": triple(form.tf),
        "sensor_gap_rest": lit(form.sensor_gap_rest), "gap_rest": lit(form.gap_rest),
        "w_s": lit(form.sensor_offset), "w_e": lit(form.magnet_radius),
        "mass": lit(form.mass), "gravity": lit(form.gravity), "k_mag": lit(form.k_mag),
        "gap_floor": lit(form.gap_floor), "current_limit": lit(form.current_limit),
        "current_limit_text": f"{form.current_limit:g}",
        "ramp_time": form.ramp_time, "ramp_time_lit": lit(form.ramp_time) if form.ramp_time > 0 else "",
        "ramp_time_text": f"{form.ramp_time:g}",
        "tracking_time": lit(form.tracking_time),
        "anti_windup": ANTI_WINDUP.index(form.anti_windup),
        "deriv_on_measurement": form.derivative_on_measurement,
        "state_bytes": _state_bytes(precision), "table_bytes": (12 * 3 + 14 + 42) * 4 + 15 * size,
        "ops": {"mul": 0, "add": 0, "div": 0},
        "accuracy": "", "target_sizes": "",
        # the built-in step's tolerance in double; in float the forces round at ~1e-7
        "sat_tol": "1e-9" if precision == "double" else "1e-5F",
    }
    env = template_environment("magbearing.plants.ems_wheel")
    files = {f"{name}.h": env.get_template("ems.h.j2").render(ctx),
             f"{name}.c": env.get_template("ems.c.j2").render(ctx)}
    ctx["ops"] = _count_ops(files[f"{name}.c"], f"void {name}_step(")
    info = {"precision": precision, "state_bytes": ctx["state_bytes"], "context": ctx,
            "md_template": "ems.md.j2", "template_package": "magbearing.plants.ems_wheel"}
    return GeneratedCode(name=name, precision=precision, files=files,
                         sil_source=env.get_template("ems_sil.c.j2").render(ctx), info=info)
