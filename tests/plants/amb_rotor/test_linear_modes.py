"""What ``plants.amb_rotor.linear`` reads from a closed loop, on loops built here with
known modes: the frequency, damping and whirl direction of each mode, the modes the sensors
do not see and the real ones left out; the unbalance forcing's phases; |S| = 1 without
feedback."""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from magbearing.plants.amb_rotor import linear

TS = 1e-4


def _loop(A_cont, C):
    n = A_cont.shape[0]
    pm = linear.PlantMatrices(A=A_cont, B=np.zeros((n, 5)), C=C, states=(), speed=0.0)
    return linear.ClosedLoop(A=expm(A_cont * TS), B=np.zeros((n, 5)), C=C,
                             Cu=np.zeros((5, n)), Du=np.eye(5), n_plant=n, plant=pm, ts=TS)


def _whirl(sigma, w, sense):
    """x, y of one sensor plane turning at w [rad/s], decaying at sigma [1/s]: forward
    (x = cos, y = sin) or backward."""
    b = w if sense == "forward" else -w
    return np.array([[-sigma, -b], [b, -sigma]])


@pytest.mark.parametrize("sense", ["forward", "backward"])
def test_a_whirl_mode_is_read_with_its_frequency_damping_and_direction(sense):
    sigma, w = 30.0, 2 * math.pi * 120.0
    C = np.zeros((5, 2))
    C[0, 0] = C[2, 0] = 1.0                        # x at both sensor planes
    C[1, 1] = C[3, 1] = 1.0                        # y at both
    (mode,) = linear.modes(_loop(_whirl(sigma, w, sense), C))
    assert mode.whirl == sense
    assert mode.freq_hz == pytest.approx(120.0, rel=1e-9)
    assert mode.damping == pytest.approx(sigma / math.hypot(sigma, w), rel=1e-9)
    assert mode.z_abs == pytest.approx(math.exp(-sigma * TS), rel=1e-12)


def test_axial_unseen_real_and_fast_modes():
    A = np.zeros((6, 6))
    A[:2, :2] = _whirl(10.0, 2 * math.pi * 50.0, "forward")     # seen by the x, y readings
    A[2:4, 2:4] = _whirl(5.0, 2 * math.pi * 300.0, "forward")   # seen by the axial reading
    A[4:6, 4:6] = _whirl(1.0, 2 * math.pi * 700.0, "forward")   # seen by no sensor
    C = np.zeros((5, 6))
    C[0, 0] = C[1, 1] = 1.0
    C[4, 2] = 1.0
    found = linear.modes(_loop(A, C))
    assert [(round(m.freq_hz), m.whirl) for m in found] == [(50, "forward"), (300, "axial")]
    assert [round(m.freq_hz) for m in linear.modes(_loop(A, C), max_hz=100.0)] == [50]
    real = np.diag([-5.0, -8.0])                                # no oscillation
    assert linear.modes(_loop(real, np.vstack([np.eye(2), np.zeros((3, 2))]))) == []


def test_the_unbalance_forcing_turns_with_the_rotor():
    class P:
        unbalance_static, unbalance_couple, unbalance_couple_angle = 2e-4, 3e-5, 0.7
        mass, transverse_inertia = 4.0, 0.05

    W = 900.0
    F = linear.unbalance_forcing(P, W)
    t = np.linspace(0.0, 0.01, 7)
    fx, fy = (np.real(F[k] * np.exp(1j * W * t)) for k in (0, 1))
    np.testing.assert_allclose(fx, P.unbalance_static * W ** 2 * np.cos(W * t), atol=1e-12)
    np.testing.assert_allclose(fy, P.unbalance_static * W ** 2 * np.sin(W * t), atol=1e-12)
    cu = P.unbalance_couple * W ** 2
    assert F[3] == pytest.approx(cu * np.exp(0.7j), rel=1e-15)
    assert F[2] == pytest.approx(1j * cu * np.exp(0.7j), rel=1e-15)
    rows = linear.FORCE_ROWS
    pm = linear.PlantMatrices(A=-np.eye(4), B=np.zeros((4, 5)), C=np.zeros((5, 4)),
                              states=rows, speed=0.0)
    cl = linear.ClosedLoop(A=np.exp(-TS) * np.eye(4), B=np.zeros((4, 5)), C=np.eye(5, 4),
                           Cu=np.zeros((5, 4)), Du=np.eye(5), n_plant=4, plant=pm, ts=TS)
    assert np.all(linear.unbalance_response(cl, P, 0.0) == 0)       # at rest: no forcing


def test_without_feedback_every_sensitivity_is_one():
    cl = _loop(_whirl(10.0, 300.0, "forward"), np.zeros((5, 2)))
    S = linear.sensitivity(cl, np.array([1.0, 50.0, 400.0]))
    np.testing.assert_allclose(S, 1.0, rtol=0, atol=1e-15)
    assert S.shape == (3, 5)
