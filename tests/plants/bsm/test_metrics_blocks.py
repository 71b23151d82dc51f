"""The slice-motor summary metrics in two blocks, ``whole_run`` and ``after_settle``, on
a synthetic run with closed-form peaks and RMS values."""

import math

import numpy as np
import pytest

from magbearing.plants.bsm.metrics import bsm_metrics
from magbearing.plants.bsm.model import INPUT_NAMES, OUTPUT_NAMES, STATE_NAMES
from magbearing.sim.result import SimResult, Signals

REL = 1e-12                 # sums of a few hundred squares
TS = 1e-4                   # s
N_BEFORE, N_AFTER = 100, 400
B = 3e-4                    # m, offset before the settle time
A = 2e-6                    # m, amplitude after it (4 samples per period: peaks sampled)
SETTLE = N_BEFORE * TS


def _result():
    n = N_BEFORE + N_AFTER
    t = np.arange(n) * TS
    k = np.arange(N_AFTER)
    x = np.concatenate([np.full(N_BEFORE, B), A * np.sin(0.5 * math.pi * (k + 1))])
    y = np.concatenate([np.full(N_BEFORE, -B), A * np.cos(0.5 * math.pi * (k + 1))])
    states = np.zeros((n, len(STATE_NAMES)))
    for name, v in (("x", x), ("y", y), ("i_x", np.where(t < SETTLE, 5.0, 0.5)),
                    ("i_y", np.where(t < SETTLE, -4.0, 0.25)), ("i_m", np.full(n, 1.0)),
                    ("omega", np.linspace(0.0, 300.0, n))):
        states[:, STATE_NAMES.index(name)] = v
    measured = np.zeros((n, len(OUTPUT_NAMES)))
    measured[:, OUTPUT_NAMES.index("x")], measured[:, OUTPUT_NAMES.index("y")] = x, y
    applied = np.column_stack([np.where(t < SETTLE, 24.0, 3.0), np.where(t < SETTLE, -20.0, 2.0),
                               np.full(n, 7.0)])
    sig = lambda names, data: Signals(tuple(names), ("",) * len(names), data)  # noqa: E731
    return SimResult(t=t, states=sig(STATE_NAMES, states), measured=sig(OUTPUT_NAMES, measured),
                     commands=sig(INPUT_NAMES, applied), applied=sig(INPUT_NAMES, applied),
                     status="completed", t_end=n * TS)


def test_blocks_have_the_same_names():
    m = bsm_metrics(_result(), SETTLE)
    assert m["settle_time_s"] == SETTLE
    assert set(m["whole_run"]) == set(m["after_settle"])
    assert m["whole_run"]["samples"] == N_BEFORE + N_AFTER
    assert m["after_settle"]["samples"] == N_AFTER
    assert m["final_speed_rad_s"] == pytest.approx(300.0, rel=REL)


def test_after_settle_values():
    a = bsm_metrics(_result(), SETTLE)["after_settle"]
    # sin and cos over whole periods: mean square 1/2; x^2 + y^2 = A^2 at every sample
    assert a["position_x_m"] == pytest.approx({"peak": A, "rms": A / math.sqrt(2)}, rel=REL)
    assert a["measured_position_y_m"] == pytest.approx({"peak": A, "rms": A / math.sqrt(2)},
                                                       rel=REL)
    assert a["radial_m"] == pytest.approx({"peak": A, "rms": A}, rel=REL)
    assert a["peak_radial_m"] == pytest.approx(A, rel=REL)
    assert a["peak_coil_current_A"] == pytest.approx({"i_x": 0.5, "i_y": 0.25, "i_m": 1.0},
                                                     rel=REL)
    assert a["peak_voltage_V"] == pytest.approx({"u_x": 3.0, "u_y": 2.0, "u_m": 7.0}, rel=REL)


def test_whole_run_values():
    w = bsm_metrics(_result(), SETTLE)["whole_run"]
    n = N_BEFORE + N_AFTER
    rms_x = math.sqrt((N_BEFORE * B**2 + N_AFTER * A**2 / 2) / n)
    assert w["position_x_m"] == pytest.approx({"peak": B, "rms": rms_x}, rel=REL)
    assert w["radial_m"]["peak"] == pytest.approx(math.sqrt(2) * B, rel=REL)
    assert w["peak_coil_current_A"] == pytest.approx({"i_x": 5.0, "i_y": 4.0, "i_m": 1.0},
                                                     rel=REL)
    assert w["peak_voltage_V"] == pytest.approx({"u_x": 24.0, "u_y": 20.0, "u_m": 7.0}, rel=REL)


def test_settle_time_after_the_run_gives_empty_block():
    a = bsm_metrics(_result(), 1.0)["after_settle"]
    assert a["samples"] == 0 and a["position_x_m"] == {"peak": None, "rms": None}
    assert a["peak_coil_current_A"]["i_x"] is None and a["peak_radial_m"] is None
