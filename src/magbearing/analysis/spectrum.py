"""Harmonic amplitudes of a signal locked to the rotor angle (order tracking by regression).

Over a window, the signal is fitted by least squares with a constant plus cos(k phi) and
sin(k phi) for each asked harmonic k, phi the unwrapped rotor angle. The fit resolves the
harmonics exactly even while the speed varies (the harmonics are locked to the angle, not
to time), as resampling against the angle would.
"""

from __future__ import annotations

import numpy as np


def angle_locked_amplitudes(signal: np.ndarray, phi: np.ndarray, harmonics) -> dict[int, float]:
    """{k: amplitude} of ``signal`` at the harmonics k of the angle ``phi`` (rad)."""
    ks = list(harmonics)
    signal = np.asarray(signal, float)
    if signal.size < 2 * len(ks) + 2:
        return {k: float("nan") for k in ks}
    phi = np.unwrap(np.asarray(phi, float))
    cols = [np.ones_like(phi)]
    for k in ks:
        cols += [np.cos(k * phi), np.sin(k * phi)]
    X = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(X, signal, rcond=None)
    return {k: float(np.hypot(coef[1 + 2 * j], coef[2 + 2 * j])) for j, k in enumerate(ks)}
