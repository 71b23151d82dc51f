"""Host time per step of generated controllers.

Also the EMS-wheel PID with allocation and force-to-current law (ems_levitation).

The slice-motor internal-model regulator for n = 1, 2, 4 and 6 harmonics (both axes,
scheduled tables, linearizing feedback, drive) and the baseline controller are generated
from the shipped Fig. 6 scenario with the harmonic set changed, compiled with
``gcc -O3 -march=native``, and stepped a million times by a small C driver with slowly
varying inputs (precomputed, outside the timing); the driver reports the median of 7
timed repetitions. The last line is a
JSON object {"ns_per_step": {case: ns}}.

Run: .venv/bin/python bench/controller_step.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from importlib import resources
from pathlib import Path

from magbearing.codegen.sil import write_sources
from magbearing.run import build_case, generate_code
from magbearing.scenario import load_scenario_text

DRIVER = r"""
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "NAME.h"
#define M 4096
static NAME_inputs tab[M];
static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y); }
int main(void) {
    NAME_state st; NAME_outputs out; double times[7], sink = 0;
    long n, N = 1000000; int r, j;
    for (n = 0; n < M; n++) {
        FILL
    }
    NAME_init(&st);
    for (r = 0; r < 7; r++) {
        struct timespec a, b;
        clock_gettime(CLOCK_MONOTONIC, &a);
        for (n = 0; n < N; n++) {
            NAME_step(&st, &tab[n & (M - 1)], &out);
            sink += OUT;
        }
        clock_gettime(CLOCK_MONOTONIC, &b);
        times[r] = ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / N;
    }
    qsort(times, 7, sizeof(double), cmp);
    printf("%.3f %g\n", times[3], sink);
    return 0;
}
"""




BSM_FILL = """double t = n * 1e-4;
        tab[n].i_x = 0.1 * sin(3.0 * t); tab[n].i_y = 0.1 * cos(3.0 * t); tab[n].i_m = 1.0;
        tab[n].x = 1e-6 * sin(314.0 * t); tab[n].y = 1e-6 * cos(314.0 * t);
        tab[n].phi = fmod(314.0 * t, 6.283185307179586);
        tab[n].omega = 314.0 + 40.0 * sin(7.5 * t); tab[n].omega_ref = 314.0;
        tab[n].omega_ref_dot = 0; (void)j;"""
EMS_FILL = "for (j = 0; j < 4; j++) tab[n].gap[j] = 0.5e-3 + 2e-6 * sin(0.01 * n + j);"


def time_step(case, name: str, fill: str = BSM_FILL, out: str = "out.u_x") -> float:
    code = generate_code(case, name=name, precision="double")
    driver = DRIVER.replace("FILL", fill).replace("OUT", out)
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        write_sources(code, d)
        (d / "driver.c").write_text(driver.replace("NAME", name))
        exe = d / "bench"
        subprocess.run(["gcc", "-O3", "-march=native", "-std=gnu99", "-I", str(d),
                        str(d / f"{name}.c"), str(d / "driver.c"), "-o", str(exe), "-lm"],
                       check=True)
        out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout
    return float(out.split()[0])


def main() -> None:
    fig6 = resources.files("magbearing").joinpath("scenarios", "bsm_fig6.toml").read_text()
    cases = {}
    for n in (1, 2, 4, 6):
        text = fig6.replace("harmonics = [1, 2, 3, 4]", f"harmonics = {list(range(1, n + 1))}")
        cases[f"bsm_im_n{n}"] = build_case(load_scenario_text(text))
    cases["bsm_baseline"] = build_case(load_scenario_text(
        fig6.replace('type = "internal_model"', 'type = "baseline"')))
    result = {}
    for label, case in cases.items():
        result[label] = time_step(case, "c" + label.replace("_", ""))
    ems = resources.files("magbearing").joinpath("scenarios", "ems_levitation.toml").read_text()
    result["ems_pid"] = time_step(build_case(load_scenario_text(ems)), "cems", EMS_FILL,
                                  "out.current[0]")
    for label, ns in result.items():
        print(f"{label:14s} {ns:8.1f} ns per step", file=sys.stderr)
    print(json.dumps({"ns_per_step": result, "note": "median of 7 x 1e6 steps over 4096 "
                      "precomputed input vectors, gcc -O3 -march=native"}))


if __name__ == "__main__":
    main()
