"""Angle-locked harmonic amplitudes: regression and order tracking against a known signal
whose speed varies (where a plain FFT smears the harmonics)."""

import numpy as np
import pytest

from magbearing.analysis.spectrum import angle_locked_amplitudes, fft_spectrum, order_spectrum

AMP_RTOL = 5e-3      # order tracking: linear interpolation at 64 points per revolution


def _signal():
    ts = 1e-4
    t = np.arange(0, 0.6, ts)
    w = 2 * np.pi * (50 + 7 * np.sin(2 * np.pi * 1.2 * t))          # heartbeat speed
    phi = np.cumsum(w) * ts
    amps = {1: 2e-6, 2: 7e-7, 3: 3e-7, 5: 1e-7}
    x = sum(a * np.cos(k * phi + 0.3 * k) for k, a in amps.items())
    return t, phi, x, amps, ts


def test_regression_recovers_the_amplitudes_while_the_speed_varies():
    _, phi, x, amps, _ = _signal()
    got = angle_locked_amplitudes(x, phi, sorted(amps) + [4])
    for k, a in amps.items():
        assert got[k] == pytest.approx(a, rel=1e-9)
    assert got[4] < 1e-15


def test_order_tracking_recovers_the_amplitudes():
    _, phi, x, amps, _ = _signal()
    orders, spec = order_spectrum(x, phi, max_order=8)
    for k, a in amps.items():
        j = int(np.argmin(np.abs(orders - k)))
        assert spec[j] == pytest.approx(a, rel=AMP_RTOL)


def test_plain_fft_smears_the_harmonics_of_a_varying_speed():
    _, phi, x, amps, ts = _signal()
    f, spec = fft_spectrum(x, ts)
    near = (f > 40) & (f < 60)
    assert spec[near].max() < 0.8 * amps[1]        # the first harmonic is spread over 14 Hz
