"""Open-loop replay: the sensor signals recorded in a simulation of the scenario fed to the
target step one sample at a time, compared with the host build of the same generated code
(bit for bit) and with the simulated controller (within the bound of NAME.md), and the
cost of every step on the target."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Cortex-M4 cycles per instruction assumed for the estimate, and the bracket around it.
# Source: ARM Cortex-M4 Technical Reference Manual (ARM DDI 0439B), sections 3.3 and 7.2.3:
# ALU, multiply, FPU add/multiply 1 cycle; loads and stores 2 (back-to-back loads N + 1);
# taken branches 1 + P (P = 1 to 3, pipeline refill); VDIV/VSQRT 14. For compiled control
# code with about a third memory accesses and a tenth taken branches that is about 1.5,
# with zero-wait-state memory (code from SRAM or a flash accelerator hit); flash wait
# states and bus contention come on top.
CPI_ASSUMED = 1.5
CPI_BRACKET = (1.0, 2.0)
EMULATOR_NOTE = ("An emulator counts instructions, not cycles: it has no pipeline, no wait "
                 "states, no caches and no bus contention. Cycles are estimated as "
                 f"instructions x CPI with CPI = {CPI_ASSUMED} assumed (bracket "
                 f"{CPI_BRACKET[0]:g} to {CPI_BRACKET[1]:g}; source: ARM Cortex-M4 TRM, "
                 "instruction timings of sections 3.3 and 7.2.3, zero-wait-state memory).")


@dataclass
class ReplayResult:
    U: np.ndarray             # (n, nu) outputs of the target
    flags: np.ndarray         # (n,) the adapter's step return
    fault: np.ndarray         # (n,) fault words
    instructions: np.ndarray  # (n,) instructions inside NAME_step (0 where not measured)
    harness_instructions: np.ndarray
    stack_bytes: int


def replay(target, values, t, Y, *, measure: bool = True) -> ReplayResult:
    """Run the inputs (t[k], Y[k]) through ``target`` (an emulator or the host build)."""
    n = len(t)
    target.init(values)
    U, flags, fault = [], np.zeros(n, int), np.zeros(n, int)
    ins, hins = np.zeros(n, int), np.zeros(n, int)
    stack = 0
    for k in range(n):
        u, flags[k], fault[k], cost = target.step(float(t[k]), Y[k])
        U.append(u)
        if cost is not None and measure:
            ins[k], hins[k] = cost.instructions, cost.harness_instructions
            stack = max(stack, cost.stack_bytes)
    return ReplayResult(np.array(U), flags, fault, ins, hins, stack)


def bit_differences(a: ReplayResult, U, flags, fault) -> int:
    """Samples where the outputs (as 64-bit patterns), the flags or the fault words differ."""
    du = np.any(np.ascontiguousarray(a.U).view(np.uint64)
                != np.ascontiguousarray(U, dtype=float).view(np.uint64), axis=1)
    return int(np.sum(du | (a.flags != np.asarray(flags)) | (a.fault != np.asarray(fault))))


def relative_deviation(U, V) -> tuple[float, np.ndarray]:
    """max over channels of |U - V| / max|V| (each channel relative to its own peak over the
    replay), and that per sample."""
    U, V = np.asarray(U, float), np.asarray(V, float)
    scale = np.max(np.abs(V), axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    per = np.max(np.abs(U - V) / scale, axis=1)
    return float(np.max(per)) if per.size else 0.0, per


def simulated_controller_outputs(form, t, Y, nu: int) -> np.ndarray:
    """The simulation's own controller (the built-in compiled step, which reproduces the
    readable twin) over the same inputs."""
    from magbearing.codegen.sil import GeneratedController

    sil = GeneratedController(form).library()
    state, config = sil.new_instance(form.sil_config())
    return np.array([sil.step(state, config, float(tk), yk, nu)[0] for tk, yk in zip(t, Y)])


def cost_summary(instructions: np.ndarray, ts: float, clock_hz: float) -> dict:
    """min / median / max instructions per step, the estimated cycles and the fraction of
    the sample period at ``clock_hz``."""
    ins = np.asarray(instructions)
    ins = ins[ins > 0]
    if ins.size == 0:
        return {}
    stats = {"min": int(ins.min()), "median": float(np.median(ins)), "max": int(ins.max())}
    budget = clock_hz * ts
    return {
        "instructions": stats,
        "period_cycles_at_clock": budget,
        "cpi_assumed": CPI_ASSUMED,
        "cycles_estimate_max": stats["max"] * CPI_ASSUMED,
        "fraction_of_period_max": {"cpi_assumed": stats["max"] * CPI_ASSUMED / budget,
                                   f"cpi_{CPI_BRACKET[0]:g}": stats["max"] * CPI_BRACKET[0] / budget,
                                   f"cpi_{CPI_BRACKET[1]:g}": stats["max"] * CPI_BRACKET[1] / budget},
        "fits_in_period_at_cpi_assumed": bool(stats["max"] * CPI_ASSUMED <= budget),
    }
