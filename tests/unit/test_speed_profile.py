"""The one speed-profile implementation (controllers.speed_profile): closed forms, the
derivative, the range, and its C emitter, compiled and compared value by value."""

from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest
from numpy.testing import assert_allclose

from magbearing.controllers.speed_profile import SpeedProfile, c_speed_reference

HEARTBEAT = SpeedProfile("heartbeat", (2500 * 2 * math.pi / 60, 2 * math.pi * 7.0, 1.3))
RAMP = SpeedProfile("ramp", (120.0, 380.0, 0.2, 0.6))
CONSTANT = SpeedProfile("constant", (314.0,))
TIMES = (0.0, 0.01, 0.2, 0.37, 0.4, 0.6, 0.61, 1.0, 2.7, 10.0)


def test_heartbeat_closed_form_and_derivative():
    w_mean, dw, f = HEARTBEAT.values
    for t in TIMES:
        w, wdot = HEARTBEAT.omega_and_rate(t)
        assert_allclose(w, w_mean + dw * np.sin(2 * np.pi * f * t), rtol=1e-15)
        h = 1e-6
        numeric = (HEARTBEAT.omega(t + h) - HEARTBEAT.omega(t - h)) / (2 * h)
        assert_allclose(wdot, numeric, rtol=1e-6, atol=1e-6 * abs(dw) * 2 * np.pi * f)
    assert HEARTBEAT.range() == (w_mean - dw, w_mean + dw)


def test_ramp_before_during_after():
    slope = (380.0 - 120.0) / 0.4
    assert RAMP.omega_and_rate(0.1) == (120.0, 0.0)
    assert RAMP.omega_and_rate(0.7) == (380.0, 0.0)
    w, wdot = RAMP.omega_and_rate(0.4)
    assert_allclose(w, 250.0, rtol=1e-15)
    assert wdot == pytest.approx(slope, rel=1e-15)
    assert RAMP.range() == (120.0, 380.0)
    assert CONSTANT.omega_and_rate(3.0) == (314.0, 0.0)


def test_bad_profile_is_refused():
    with pytest.raises(ValueError, match="speed.profile"):
        SpeedProfile("sine", (1.0,))
    with pytest.raises(ValueError, match="4 values"):
        SpeedProfile("ramp", (1.0, 2.0))


def test_c_emitter_computes_the_same_numbers(tmp_path):
    """The emitted C function, compiled with -ffp-contract=off, returns bit for bit what
    the Python implementation returns (the generated controllers' speed command)."""
    profiles = (HEARTBEAT, RAMP, CONSTANT)
    rows = []
    for prof in profiles:
        vals = ", ".join(repr(v) for v in prof.c_values()[1:])
        for t in TIMES:
            rows.append(f"    {{ {prof.code}, {{ {vals} }}, {t!r} }},")
    src = tmp_path / "prof.c"
    src.write_text("#include <math.h>\n#include <stdio.h>\n" + c_speed_reference("ref") + """
struct row { int code; double v[4]; double t; };
static const struct row rows[] = {
""" + "\n".join(rows) + """
};
int main(void)
{
    unsigned i;
    for (i = 0; i < sizeof(rows) / sizeof(rows[0]); i++) {
        double wd, w = ref(rows[i].code, rows[i].v, rows[i].t, &wd);
        printf("%a %a\\n", w, wd);
    }
    return 0;
}
""")
    exe = tmp_path / "prof"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2",
                    "-ffp-contract=off", str(src), "-o", str(exe), "-lm"], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    got = [float.fromhex(v) for v in out]
    want = [v for prof in profiles for t in TIMES for v in prof.omega_and_rate(t)]
    assert got == want
