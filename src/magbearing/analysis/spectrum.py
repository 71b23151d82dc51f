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


def order_spectrum(signal: np.ndarray, phi: np.ndarray, *, samples_per_rev: int = 64,
                   max_order: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Order tracking: resample ``signal`` at equal steps of the unwrapped rotor angle
    (linear interpolation), over the whole number of revolutions the record holds, then FFT.
    Returns (orders, amplitudes): the amplitude of each multiple k of the rotation
    frequency, sharp even while the speed varies."""
    phi = np.unwrap(np.asarray(phi, float))
    signal = np.asarray(signal, float)
    if phi[-1] < phi[0]:
        phi, signal = phi[::-1], signal[::-1]
    revs = int(np.floor((phi[-1] - phi[0]) / (2 * np.pi)))
    if revs < 1:
        raise ValueError("order_spectrum: the record covers less than one revolution")
    n = revs * samples_per_rev
    grid = phi[0] + np.arange(n) * (2 * np.pi / samples_per_rev)
    resampled = np.interp(grid, phi, signal)
    spec = np.fft.rfft(resampled) / n
    amps = np.abs(spec) * 2.0
    amps[0] /= 2.0
    orders = np.arange(spec.size) / revs
    if max_order is not None:
        keep = orders <= max_order
        orders, amps = orders[keep], amps[keep]
    return orders, amps


def fft_spectrum(signal: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Plain single-sided amplitude spectrum (Hann window, amplitude-corrected)."""
    signal = np.asarray(signal, float)
    w = np.hanning(signal.size)
    spec = np.fft.rfft((signal - signal.mean()) * w) / w.sum() * 2.0
    return np.fft.rfftfreq(signal.size, ts), np.abs(spec)
