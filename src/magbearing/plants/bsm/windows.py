"""Per-window analysis of a slice-motor run: peak, RMS, harmonic amplitudes, attenuation."""

from __future__ import annotations

import math

import numpy as np

from magbearing.analysis.spectrum import angle_locked_amplitudes
from magbearing.sim.result import SimResult


def _rms(v: np.ndarray) -> float:
    return float(np.sqrt(np.mean(v * v))) if v.size else float("nan")


def _stats(result: SimResult, t0: float, t1: float, harmonics) -> dict:
    t = result.t
    sel = (t >= t0) & (t < t1)
    x, y = result.states["x"][sel], result.states["y"][sel]
    phi = result.states["phi"][sel]
    return {
        "samples": int(sel.sum()),
        "x_peak_m": float(np.max(np.abs(x))) if x.size else float("nan"),
        "y_peak_m": float(np.max(np.abs(y))) if y.size else float("nan"),
        "x_rms_m": _rms(x), "y_rms_m": _rms(y),
        "x_measured_rms_m": _rms(result.measured["x"][sel]),
        "x_harmonic_amplitude_m": {str(k): a for k, a in
                                   angle_locked_amplitudes(x, phi, harmonics).items()},
    }


def bsm_window_summary(result: SimResult, reference: SimResult | None, t0: float, t1: float,
                       label: str, harmonics, disturbances, params=None) -> dict:
    """Summary of [t0, t1): what is active, how big x and y are (the true rotor position;
    the measured one differs under a measurement disturbance), and, with a reference run
    with the internal model off, the attenuation in dB of the RMS radial residual."""
    active = sorted({d.location for d in disturbances if d.t_on < t1 and d.t_off > t0})
    out = {"t_start": t0, "t_end": t1, "label": label, "disturbance_locations": active,
           **_stats(result, t0, t1, harmonics)}
    if params is not None:
        from magbearing.plants.bsm.power import bsm_coil_power

        pw = bsm_coil_power(result, params, t0, t1)
        out["coil_power"] = {"rms_current_A": {c: v["rms_A"] for c, v in pw["coils"].items()},
                             "copper_loss_W": {c: v["copper_loss_W"] for c, v in pw["coils"].items()},
                             "total_copper_loss_W": pw["total_copper_loss_W"],
                             "peak_voltage_V": pw["peak_voltage_V"]}
    if reference is not None:
        ref = _stats(reference, t0, t1, harmonics)
        out["reference_internal_model_off"] = ref
        num = math.hypot(ref["x_rms_m"], ref["y_rms_m"])
        den = math.hypot(out["x_rms_m"], out["y_rms_m"])
        out["attenuation_db"] = (20 * math.log10(num / den) if den > 0 and num > 0
                                 else float("nan"))
        out["attenuation_db_per_harmonic_x"] = {
            k: (20 * math.log10(ref["x_harmonic_amplitude_m"][k] / a) if a > 0 else float("inf"))
            for k, a in out["x_harmonic_amplitude_m"].items()}
    return out
