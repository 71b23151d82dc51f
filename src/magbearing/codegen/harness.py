"""Checks of generated code: strict compilation, closed-loop comparison with the built-in
controller, and the size on a Cortex-M4F target when its cross compiler is installed."""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from magbearing._core.build import BuildError, compile_shared
from magbearing.codegen.sil import STRICT_FLAGS, write_sources

FLOAT_RELATIVE_BOUND = 1e-4    # float vs built-in double loop, max over positions and currents
ARM_FLAGS = ("-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-mthumb", "-O2",
             "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")


def strict_compile(code, *, extra=()) -> None:
    """Compile the generated C as an object with -std=c99 -Wall -Wextra -Werror -pedantic."""
    with tempfile.TemporaryDirectory() as tmp:
        sources = write_sources(code, Path(tmp))
        for src in sources:
            cmd = ["gcc", *STRICT_FLAGS, *extra, "-c", str(src), "-o", str(src.with_suffix(".o"))]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                raise BuildError(f"generated code does not compile strictly: "
                                 f"{proc.stderr.strip()[:1500]}")


def closed_loop_deviation(reference, other) -> float:
    """Max over every plant state of |a - b| / max|a| between two runs (each state relative
    to its own peak over the reference run)."""
    names = reference.states.names
    worst = 0.0
    m = min(reference.t.size, other.t.size)
    for n in names:
        a, b = reference.states[n][:m], other.states[n][:m]
        scale = float(np.max(np.abs(a))) or 1.0
        worst = max(worst, float(np.max(np.abs(a - b))) / scale)
    return worst


def ideal_converters(case):
    """The case with noise-free sensors and ideal ADC/DAC (saturation kept): a comparison of
    float and double code then measures the arithmetic, not 1-LSB decisions of a converter
    that a rounding difference can flip."""
    from dataclasses import replace

    from magbearing.sim.blocks import ActuatorChannel, SensorChannel

    setup = case.setup
    sensors = tuple(SensorChannel(0.0, 0, s.lo, s.hi) for s in setup.sensors)
    actuators = tuple(ActuatorChannel(a.lo, a.hi, 0) for a in setup.actuators)
    return replace(case, setup=replace(setup, sensors=sensors, actuators=actuators))


def arm_sizes(code) -> dict | None:
    """.text/.data/.bss of the generated C for Cortex-M4F, or None without the toolchain."""
    cc = shutil.which("arm-none-eabi-gcc")
    size = shutil.which("arm-none-eabi-size")
    if cc is None or size is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        src = [s for s in write_sources(code, Path(tmp)) if s.name == f"{code.name}.c"][0]
        obj = src.with_suffix(".o")
        proc = subprocess.run([cc, *ARM_FLAGS, "-c", str(src), "-o", str(obj)],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"Cortex-M4 build failed: {proc.stderr.strip()[:800]}")
        out = subprocess.run([size, str(obj)], capture_output=True, text=True).stdout.split("\n")
        text, data, bss = (int(v) for v in out[1].split()[:3])
        return {"text": text, "data": data, "bss": bss}


__all__ = ["FLOAT_RELATIVE_BOUND", "arm_sizes", "closed_loop_deviation", "compile_shared",
           "ideal_converters", "strict_compile"]
