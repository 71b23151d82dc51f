"""Coil power of a run: RMS currents, copper losses and peak inputs against closed forms."""

import math

import numpy as np
import pytest

from magbearing.plants.bsm.power import bsm_coil_power, coil_power
from magbearing.plants.bsm.params import default_bsm_params
from magbearing.sim.result import SimResult, Signals

TS = 1e-4                 # s, sample time
N = 10_000                # samples: 1 s
F = 50.0                  # Hz: 200 samples per period, a whole number of periods per window
A_SIN = 2.0               # A, amplitude of i_x
I_CONST = -0.7            # A, constant i_y
I_OFFSET, A_M = 1.2, 0.5  # A, i_m = offset + A_M cos
V_PEAK = 17.0             # V, amplitude of u_x
# Sums of sin^2 over whole periods of a uniform grid are exact up to rounding:
RMS_REL_TOL = 1e-9
# Over a part period the discrete mean of sin^2 departs from 1/2 by O(1/samples):
PART_PERIOD_REL_TOL = 2e-2


def _result(t_shift=0.0) -> SimResult:
    t = np.arange(N) * TS + t_shift
    w = 2 * math.pi * F
    states = np.column_stack([A_SIN * np.sin(w * t), np.full(N, I_CONST),
                              I_OFFSET + A_M * np.cos(w * t), np.zeros(N)])
    applied = np.column_stack([V_PEAK * np.sin(w * t), np.full(N, -3.0), np.full(N, 5.0)])
    empty = Signals((), (), np.zeros((N, 0)))
    return SimResult(
        t=t, states=Signals(("i_x", "i_y", "i_m", "x"), ("A", "A", "A", "m"), states),
        measured=empty, commands=Signals(("u_x", "u_y", "u_m"), ("V", "V", "V"), applied),
        applied=Signals(("u_x", "u_y", "u_m"), ("V", "V", "V"), applied),
        status="completed", t_end=N * TS)


R = {"i_x": 1.5, "i_y": 1.5, "i_m": 1.0}


def test_rms_and_losses_match_closed_forms():
    out = coil_power(_result(), R)
    c = out["coils"]
    assert out["samples"] == N
    assert c["i_x"]["rms_A"] == pytest.approx(A_SIN / math.sqrt(2), rel=RMS_REL_TOL)
    assert c["i_y"]["rms_A"] == pytest.approx(abs(I_CONST), rel=RMS_REL_TOL)
    rms_m = math.sqrt(I_OFFSET ** 2 + A_M ** 2 / 2)
    assert c["i_m"]["rms_A"] == pytest.approx(rms_m, rel=RMS_REL_TOL)
    assert c["i_x"]["copper_loss_W"] == pytest.approx(A_SIN ** 2 / 2 * 1.5, rel=RMS_REL_TOL)
    assert c["i_y"]["copper_loss_W"] == pytest.approx(I_CONST ** 2 * 1.5, rel=RMS_REL_TOL)
    total = (A_SIN ** 2 / 2 + I_CONST ** 2) * 1.5 + rms_m ** 2 * 1.0
    assert out["total_copper_loss_W"] == pytest.approx(total, rel=RMS_REL_TOL)
    assert c["i_x"]["peak_A"] == pytest.approx(A_SIN, rel=RMS_REL_TOL)
    assert "x" not in c


def test_peak_applied_voltage_is_absolute_and_per_input():
    out = coil_power(_result(), R)
    assert out["peak_voltage_V"]["u_x"] == pytest.approx(V_PEAK, rel=RMS_REL_TOL)
    assert out["peak_voltage_V"]["u_y"] == pytest.approx(3.0)
    assert out["peak_voltage_V"]["u_m"] == pytest.approx(5.0)
    assert out["peak_applied"]["u_y"] == {"peak": pytest.approx(3.0), "unit": "V"}


def test_window_is_half_open_and_uses_only_its_samples():
    res = _result()
    # [0.2, 0.4): 2000 samples, ten whole periods. [0, 0.005) is the rising quarter of the
    # sine, 50 samples: the crest sample at t1 = 0.005 s must be left out.
    out = coil_power(res, R, 0.2, 0.4)
    assert out["samples"] == 2000
    assert out["coils"]["i_x"]["rms_A"] == pytest.approx(A_SIN / math.sqrt(2), rel=RMS_REL_TOL)
    quarter = coil_power(res, R, 0.0, 0.25 / F)
    assert quarter["samples"] == 50
    k = np.arange(50)
    expect = A_SIN * math.sqrt(np.mean(np.sin(2 * math.pi * F * k * TS) ** 2))
    assert quarter["coils"]["i_x"]["rms_A"] == pytest.approx(expect, rel=RMS_REL_TOL)
    assert quarter["coils"]["i_x"]["rms_A"] == pytest.approx(A_SIN / math.sqrt(2),
                                                             rel=PART_PERIOD_REL_TOL)
    # peak of sin over its rising quarter excludes the crest sample at t1
    assert quarter["peak_voltage_V"]["u_x"] < V_PEAK
    assert coil_power(res, R, 0.0, 0.25 / F + TS)["peak_voltage_V"]["u_x"] == pytest.approx(V_PEAK)


def test_unknown_resistance_and_empty_window():
    out = coil_power(_result(), {"i_x": None, "i_y": 2.0})
    assert out["coils"]["i_x"]["copper_loss_W"] is None
    assert out["coils"]["i_x"]["rms_A"] == pytest.approx(A_SIN / math.sqrt(2), rel=RMS_REL_TOL)
    assert out["total_copper_loss_W"] == pytest.approx(I_CONST ** 2 * 2.0, rel=RMS_REL_TOL)
    empty = coil_power(_result(), R, 5.0, 6.0)
    assert empty["samples"] == 0
    assert math.isnan(empty["coils"]["i_x"]["rms_A"]) and math.isnan(empty["total_copper_loss_W"])
    with pytest.raises(KeyError, match="signal 'i_z'; available: i_x"):
        coil_power(_result(), {"i_z": 1.0})


def test_bsm_coil_power_uses_bearing_and_drive_resistances():
    p = default_bsm_params(R=2.5, R_A=0.8)
    out = bsm_coil_power(_result(), p, 0.0, 1.0)
    c = out["coils"]
    assert c["i_x"]["resistance_ohm"] == c["i_y"]["resistance_ohm"] == 2.5
    assert c["i_m"]["resistance_ohm"] == 0.8
    total = (A_SIN ** 2 / 2 + I_CONST ** 2) * 2.5 + (I_OFFSET ** 2 + A_M ** 2 / 2) * 0.8
    assert out["total_copper_loss_W"] == pytest.approx(total, rel=RMS_REL_TOL)
