"""Sensor and actuator blocks (``magbearing.sim.blocks``) and the C quantizer twin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magbearing.sim.blocks import ActuatorChannel, SensorChannel, quantize

NAN, INF = math.nan, math.inf


# ---- quantize ----------------------------------------------------------------------------
# 3 bits over [-1, 1): step q = 1/4, codes 0 .. 7 at -1 + m/4 (-1 .. 0.75); 0 is a code
# (mid-tread) and ties round up (floor(x + 1/2)). All values below are exact in binary.
@pytest.mark.parametrize("v, expected", [
    (0.0, 0.0),
    (0.12, 0.0), (0.125, 0.25), (0.13, 0.25),          # half a step: round half up
    (-0.12, 0.0), (-0.125, 0.0), (-0.13, -0.25),
    (0.3, 0.25), (0.5, 0.5), (-0.6, -0.5), (0.74, 0.75),
])
def test_quantize_rounds_to_the_nearest_code(v, expected):
    assert quantize(v, 3, -1.0, 1.0) == expected


@pytest.mark.parametrize("v, expected", [
    (-1.0, -1.0), (-1.2, -1.0), (-1e6, -1.0),          # below the range: code 0
    (0.875, 0.75), (1.0, 0.75), (1e6, 0.75),           # the top code is hi - q, not hi
])
def test_quantize_clamps_to_codes_0_to_2_pow_bits_minus_1(v, expected):
    assert quantize(v, 3, -1.0, 1.0) == expected


def test_quantize_values_are_on_the_code_grid():
    lo, hi, bits = -0.3, 1.7, 5
    q = (hi - lo) / 2**bits
    v = np.linspace(-2.0, 3.0, 1001)
    out = np.array([quantize(x, bits, lo, hi) for x in v])
    codes = np.round((out - lo) / q)
    np.testing.assert_allclose((out - lo) / q, codes, rtol=0, atol=1e-9)
    assert codes.min() == 0 and codes.max() == 2**bits - 1
    assert np.all(np.abs(out - v)[(v >= lo) & (v < hi - q / 2)] <= q / 2 + 1e-15)


def test_quantize_nan_maps_to_the_lowest_code():
    assert quantize(NAN, 3, -1.0, 1.0) == -1.0
    assert quantize(NAN, 8, 0.0, 2 * math.pi) == 0.0


@pytest.mark.parametrize("v", [0.123456789, -7.5, 1e9, INF, -INF])
def test_quantize_zero_bits_is_the_identity(v):
    assert quantize(v, 0, -1.0, 1.0) == v
    assert math.isnan(quantize(NAN, 0, -1.0, 1.0))


@pytest.mark.parametrize("v, expected", [(INF, 0.75), (-INF, -1.0)])
def test_quantize_infinity_clamps_to_the_end_codes(v, expected):
    assert quantize(v, 3, -1.0, 1.0) == expected


# ---- channel validation --------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, message", [
    ({"noise_std": -0.1}, "sensor noise_std"),
    ({"noise_std": NAN}, "sensor noise_std"),
    ({"noise_std": INF}, "sensor noise_std"),
    ({"adc_bits": 12, "lo": 1.0, "hi": 1.0}, "sensor ADC range"),
    ({"adc_bits": 12, "lo": 1.0, "hi": -1.0}, "sensor ADC range"),
])
def test_sensor_channel_rejects(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SensorChannel(**kwargs)


def test_sensor_channel_accepts():
    SensorChannel()
    SensorChannel(noise_std=0.0, adc_bits=16, lo=-1e-3, hi=1e-3)
    SensorChannel(adc_bits=0, lo=1.0, hi=-1.0)       # ideal: the range is not used


@pytest.mark.parametrize("kwargs, message", [
    ({"lo": 1.0, "hi": 1.0}, "actuator range"),
    ({"lo": 2.0, "hi": 1.0}, "actuator range"),
    ({"lo": NAN, "hi": 1.0}, "actuator range"),
    ({"lo": -1.0, "hi": INF, "dac_bits": 10}, "actuator DAC needs a finite range"),
    ({"dac_bits": 10}, "actuator DAC needs a finite range"),
])
def test_actuator_channel_rejects(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ActuatorChannel(**kwargs)


# ---- ActuatorChannel.apply -------------------------------------------------------------------
def test_actuator_apply_replaces_nan_saturates_then_quantizes():
    """apply(v) = DAC(saturate(v)), a NaN replaced by 0 first.

    With the DAC spanning the saturation range, saturate-then-quantize equals
    quantize-then-saturate for every number; the order shows with NaN: replaced by 0
    before the DAC it gives the code of 0, not the lowest code.
    """
    ch = ActuatorChannel(-1.0, 1.0, dac_bits=3)
    for v in np.linspace(-3.0, 3.0, 601):
        assert ch.apply(v) == quantize(min(max(v, -1.0), 1.0), 3, -1.0, 1.0)
    assert ch.apply(5.0) == 0.75 and ch.apply(-5.0) == -1.0
    assert ch.apply(INF) == 0.75 and ch.apply(-INF) == -1.0
    assert ch.apply(NAN) == 0.0                      # not -1.0 (quantize(NaN))
    # saturation only
    sat = ActuatorChannel(-2.0, 0.5)
    assert [sat.apply(v) for v in (-3.0, 0.3, 0.7, NAN)] == [-2.0, 0.3, 0.5, 0.0]
    # ideal: identity except NaN -> 0
    ideal = ActuatorChannel()
    assert [ideal.apply(v) for v in (-1e9, 0.3, INF, NAN)] == [-1e9, 0.3, INF, 0.0]


# ---- the C twin ------------------------------------------------------------------------------
def _random_quantizer_cases(n: int = 10_000, seed: int = 2024):
    """(v, bits, lo, hi): bits 0 .. 16, random ranges, v over three times the range
    (so about a third out of range), 5 % NaN."""
    rng = np.random.default_rng(seed)
    bits = rng.integers(0, 17, n)
    lo = rng.uniform(-10.0, 10.0, n)
    hi = lo + 10.0 ** rng.uniform(-4, 2, n)
    v = rng.uniform(lo - (hi - lo), hi + (hi - lo))
    v[rng.random(n) < 0.05] = NAN
    return [(float(a), int(b), float(c), float(d)) for a, b, c, d in zip(v, bits, lo, hi)]


def _python_and_c(cases):
    from magbearing._core.build import load_core

    ffi, lib = load_core()
    py = np.array([quantize(*c) for c in cases])
    cc = np.array([lib.mb_quantize(*c) for c in cases])
    return py, cc


def test_mb_quantize_matches_python_quantize():
    """Same code for every value; the value lo + code q equal to within one ulp of the
    range magnitude |lo| + |hi|.

    The core is built with -march=native and GCC's default -ffp-contract=fast, which
    turns lo + code * q into one fused multiply-add (one rounding instead of two, so the
    C value is the correctly rounded one); the rounding of code * q in Python can differ
    by an ulp of lo + code * q's terms, not only of the (possibly small) result. See the
    bit-exact test below.
    """
    cases = _random_quantizer_cases()
    py, cc = _python_and_c(cases)
    v, bits, lo, hi = (np.array(col) for col in zip(*cases))
    assert np.isnan(v).sum() > 300 and np.sum((v < lo) | (v > hi)) > 2000
    ideal = bits == 0
    np.testing.assert_array_equal(py[ideal], cc[ideal])            # NaN == NaN here
    q = (hi - lo) / 2.0 ** bits
    code_py = np.round((py - lo) / q)[~ideal]
    code_c = np.round((cc - lo) / q)[~ideal]
    np.testing.assert_array_equal(code_py, code_c)
    assert code_py.min() == 0 and np.all(code_py <= 2.0 ** bits[~ideal] - 1)
    one_ulp_of_range = np.spacing(np.abs(lo) + np.abs(hi))[~ideal]
    assert np.all(np.abs(py - cc)[~ideal] <= one_ulp_of_range)


def test_mb_quantize_is_bit_identical_to_python_quantize():
    py, cc = _python_and_c(_random_quantizer_cases())
    np.testing.assert_array_equal(py, cc)
