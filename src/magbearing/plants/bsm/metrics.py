"""Metrics of a run: peak and RMS of positions after the settle time, currents, voltages."""

from __future__ import annotations

import numpy as np

from magbearing.sim.result import SimResult


def _peak_rms(v: np.ndarray) -> dict:
    if v.size == 0:
        return {"peak": None, "rms": None}
    return {"peak": float(np.max(np.abs(v))), "rms": float(np.sqrt(np.mean(v * v)))}


def bsm_metrics(result: SimResult, settle_time: float) -> dict:
    """Summary numbers of a slice-motor run (SI units; keys say the unit)."""
    t = result.t
    after = t >= settle_time
    x, y = result.states["x"], result.states["y"]
    r = np.hypot(x, y)
    out = {
        "settle_time_s": settle_time,
        "samples_after_settle": int(after.sum()),
        "position_x_m": _peak_rms(x[after]),
        "position_y_m": _peak_rms(y[after]),
        "radial_m": _peak_rms(r[after]),
        "measured_position_x_m": _peak_rms(result.measured["x"][after]),
        "measured_position_y_m": _peak_rms(result.measured["y"][after]),
        "peak_coil_current_A": {n: float(np.max(np.abs(result.states[n]))) if t.size else None
                                for n in ("i_x", "i_y", "i_m")},
        "peak_voltage_V": {n: float(np.max(np.abs(result.applied[n]))) if t.size else None
                           for n in result.applied.names},
        "peak_radial_m": float(np.max(r)) if t.size else None,
        "final_speed_rad_s": float(result.states["omega"][-1]) if t.size else None,
    }
    return out
