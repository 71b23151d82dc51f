"""Formula audit of the EMS-wheel paper (Park, Tahk, Nam, Seo, Lee, Lim): dynamics (1)-(2),
kinematics (3)-(7), allocation (8)-(22), force law (23), PID (24) and gains (25).

One test per row of docs/paper-audit.md. Each test evaluates the printed form against an
independent derivation (sympy, numpy's SVD / pseudo-inverse, scipy) and against the tool
(magbearing.plants.ems_wheel.model, .allocation, .loops; magbearing.synthesis.pid).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from numpy.testing import assert_allclose
from scipy.linalg import expm
from scipy.optimize import brentq

from magbearing.synthesis.pid import PIDGains, pid_response
from magbearing.plants.ems_wheel.allocation import (PLAIN, SHIFTED, allocate, allocation_matrix,
                                                   min_norm, wrench)
from magbearing.plants.ems_wheel.loops import closed_loop_poles, loop_models
from magbearing.plants.ems_wheel.model import (EMSPlantInputs, current_for_force,
                                              levitated_state, levitation_point, magnet_force,
                                              magnet_gaps, magnet_xy, pose_from_sensor_gaps,
                                              rhs, sensor_gaps, sensor_xy)
from magbearing.plants.ems_wheel.params import MU0, default_ems_params

NUM_RTOL = 1e-12          # the same arithmetic evaluated two ways
LIN_ATOL = 1e-12          # linear algebra on O(1) numbers
CONSEQ_RTOL = 1e-3        # the quoted consequence numbers (4 significant digits)
PID_RTOL = 1e-2           # discrete PID against the continuous (24) well below Nyquist
P = default_ems_params()
W, WS = P.magnet_radius, P.sensor_offset
TS, Z_REF = 1e-3, 3e-4
PAPER_GAINS = {"z": (1000.0, 5000.0, 100.0), "tilt": (20.0, 8.33, 0.013)}   # (25), as SI
z, ph, th = sp.symbols("z phi theta", real=True)
fz, Tx, Ty, mg = sp.symbols("f_z T_x T_y mg", real=True)
Ws, We = sp.symbols("W_s W_e", positive=True)
Ls, Le = sp.symbols("L_s1:5", real=True), sp.symbols("L_e1:5", real=True)


def _rise(px, py):
    """Upward displacement of a rotor point, small angles (phi about X, theta about Y)."""
    return z + py * ph - px * th


def _printed_13(b1, tx, ty, w):
    """(13) as printed: f_i = (f_z + m g)/4 -+ T/(2 W_e)."""
    q = b1 / 4
    return [q - ty / (2 * w), q + tx / (2 * w), q + ty / (2 * w), q - tx / (2 * w)]


def _wrenches(rng, n=30):
    return rng.normal(size=(n, 3)) * [10.0, 0.3, 0.3] + [9.81, 0.0, 0.0]


# ----------------------------------------------------------------------------- (1)-(2)
def test_eq_1_rigid_body_dynamics():
    """(1) m z'' = f_z, I phi'' = T_x, I theta'' = T_y (no spin, no gyroscopic terms):
    the tool's rhs with the magnet forces of (2)."""
    inputs = EMSPlantInputs(P, "ideal")
    x = levitated_state(inputs, Z_REF)
    x[1], x[2], x[4], x[5] = 1e-4, -2e-4, 0.3, -0.2          # tilted and turning
    cur = np.array([0.5, 0.7, 0.6, 0.4])
    f = [magnet_force(P.k_mag, c, g) for c, g in zip(cur, magnet_gaps(P, *x[:3]))]
    d = rhs(0.0, x, cur, inputs)
    assert_allclose(d[:3], x[3:6], rtol=0)
    assert d[3] * P.mass == pytest.approx(sum(f) - P.weight, rel=NUM_RTOL)
    assert d[4] * P.inertia == pytest.approx(W * (f[1] - f[3]), rel=NUM_RTOL)
    assert d[5] * P.inertia == pytest.approx(W * (f[2] - f[0]), rel=NUM_RTOL)


def test_eq_2_forces_and_torques():
    """(2) f_z = sum f - m g, T_x = W_e (f2 - f4), T_y = W_e (f3 - f1): r x F of vertical
    forces at E1..E4 = (W,0), (0,W), (-W,0), (0,-W) (T_x = y F, T_y = -x F)."""
    f = sp.symbols("f1:5", positive=True)
    pos = [(We, 0), (0, We), (-We, 0), (0, -We)]
    tx = sum(py * fi for (px, py), fi in zip(pos, f))
    ty = sum(-px * fi for (px, py), fi in zip(pos, f))
    assert sp.simplify(tx - We * (f[1] - f[3])) == 0
    assert sp.simplify(ty - We * (f[2] - f[0])) == 0
    assert magnet_xy(P) == ((W, 0.0), (0.0, W), (-W, 0.0), (0.0, -W))


# ----------------------------------------------------------------------------- (3)-(7)
def test_eq_3_sensor_gaps():
    """(3) l_si = L_si - z +- W_s theta +- W_s phi: gaps of sensors on the diagonals
    (W_s, W_s), (-W_s, W_s), (-W_s, -W_s), (W_s, -W_s); the tool's sensor_gaps."""
    printed = [Ls[0] - z + Ws * th - Ws * ph, Ls[1] - z - Ws * th - Ws * ph,
               Ls[2] - z - Ws * th + Ws * ph, Ls[3] - z + Ws * th + Ws * ph]
    pos = [(Ws, Ws), (-Ws, Ws), (-Ws, -Ws), (Ws, -Ws)]
    for L_i, (px, py), want in zip(Ls, pos, printed):
        assert sp.expand(L_i - _rise(px, py) - want) == 0
    tool = sensor_gaps(P, z, ph, th)
    for (px, py), got in zip(sensor_xy(P), tool):
        assert sp.expand(got - (P.sensor_gap_rest - _rise(px, py))) == 0
    assert sensor_xy(P)[0] == (WS, WS)


def _pose_from_printed_3():
    """Least-squares inverse of (3) (4 equations, 3 unknowns), derived by sympy."""
    l = sp.symbols("l1:5", real=True)
    gaps = [Ls[0] - z + Ws * th - Ws * ph, Ls[1] - z - Ws * th - Ws * ph,
            Ls[2] - z - Ws * th + Ws * ph, Ls[3] - z + Ws * th + Ws * ph]
    J = sp.Matrix([[sp.diff(g, v) for v in (z, ph, th)] for g in gaps])
    c = sp.Matrix([g.subs({z: 0, ph: 0, th: 0}) for g in gaps])
    sol = sp.simplify((J.T * J).inv() * J.T * (sp.Matrix(l) - c))
    return l, sol


@pytest.mark.parametrize("row,eq", [(0, 4), (1, 5), (2, 6)], ids=["eq_4_z", "eq_5_phi",
                                                                   "eq_6_theta"])
def test_eq_4_5_6_pose_from_sensor_gaps(row, eq):
    """(4) z, (5) phi, (6) theta: the exact least-squares inverse of (3), and the tool's
    pose_from_sensor_gaps (all L_si equal in the tool)."""
    l, sol = _pose_from_printed_3()
    printed = {
        4: ((Ls[0] + Ls[1] + Ls[2] + Ls[3]) - (l[0] + l[1] + l[2] + l[3])) / 4,
        5: ((l[2] + l[3] - l[0] - l[1]) - (Ls[2] + Ls[3] - Ls[0] - Ls[1])) / (4 * Ws),
        6: ((l[0] + l[3] - l[1] - l[2]) - (Ls[0] + Ls[3] - Ls[1] - Ls[2])) / (4 * Ws),
    }[eq]
    assert sp.simplify(sol[row] - printed) == 0
    rng = np.random.default_rng(eq)
    for q in rng.normal(size=(10, 3)) * [2e-4, 2e-3, 2e-3]:
        got = pose_from_sensor_gaps(P, *sensor_gaps(P, *q))
        assert got[row] == pytest.approx(q[row], abs=1e-15)


def test_eq_7_magnet_gaps():
    """(7) l_e1 = L - z + W_e theta, l_e2 = L - z - W_e phi, l_e3 = L - z - W_e theta,
    l_e4 = L - z + W_e phi: the magnets of (2) on the axes; the tool's magnet_gaps with
    L_ei = the gap at rest on the base (0.8 mm), z measured from there."""
    printed = [Le[0] - z + We * th, Le[1] - z - We * ph, Le[2] - z - We * th, Le[3] - z + We * ph]
    pos = [(We, 0), (0, We), (-We, 0), (0, -We)]
    for L_i, (px, py), want in zip(Le, pos, printed):
        assert sp.expand(L_i - _rise(px, py) - want) == 0
    for got, want in zip(magnet_gaps(P, z, ph, th),
                         [p.subs({Le[i]: P.gap_rest, We: W}) for i, p in enumerate(printed)]):
        assert sp.expand(got - want) == 0
    assert magnet_gaps(P, Z_REF, 0.0, 0.0)[0] == pytest.approx(5e-4, rel=NUM_RTOL)


# ----------------------------------------------------------------------------- (8)-(12)
def test_eq_8_allocation_system():
    """(8) A f = b restates (2): A f - b = 0 for b = (f_z + m g, T_x, T_y) from (2); rank 3,
    a one-dimensional null space (infinitely many solutions)."""
    f = sp.symbols("f1:5", real=True)
    A = sp.Matrix([[1, 1, 1, 1], [0, We, 0, -We], [-We, 0, We, 0]])
    eq2 = sp.Matrix([sum(f) - mg, We * (f[1] - f[3]), We * (f[2] - f[0])])
    b = sp.Matrix([eq2[0] + mg, eq2[1], eq2[2]])
    assert sp.simplify(A * sp.Matrix(f) - b) == sp.zeros(3, 1)
    assert A.rank() == 3 and len(A.nullspace()) == 1


def test_eq_9_allocation_matrix():
    """(9) A = [[1,1,1,1],[0,W,0,-W],[-W,0,W,0]]: the tool's allocation_matrix and wrench."""
    A = np.array([[1, 1, 1, 1], [0, W, 0, -W], [-W, 0, W, 0]], float)
    assert_allclose(allocation_matrix(W), A, rtol=0)
    f = np.array([1.0, 2.0, 3.0, 4.0])
    assert_allclose(wrench(f, W), [10.0, W * (2 - 4), W * (3 - 1)], rtol=NUM_RTOL)


def _svd():
    A = allocation_matrix(W)
    U, s, Vt = np.linalg.svd(A)
    return A, U, s, Vt.T


def test_eq_10_singular_value_decomposition():
    """(10) A = U Sigma V^T = U1 Sigma1 V1^T with r = rank = 3 = m < n = 4: U2 is empty
    (3 x 0), V2 is 4 x 1 and spans [1, -1, 1, -1]."""
    A, U, s, V = _svd()
    r = np.linalg.matrix_rank(A)
    assert r == 3 and U.shape == (3, 3)
    Sigma = np.hstack([np.diag(s), np.zeros((3, 1))])
    assert_allclose(U @ Sigma @ V.T, A, atol=LIN_ATOL)
    assert_allclose(U[:, :r] @ np.diag(s) @ V[:, :r].T, A, atol=LIN_ATOL)
    assert U[:, r:].shape == (3, 0)
    v2 = V[:, r]
    assert_allclose(np.abs(v2), 0.5, rtol=NUM_RTOL)
    assert_allclose(v2 * np.sign(v2[0]), [0.5, -0.5, 0.5, -0.5], rtol=NUM_RTOL)


def test_eq_11_sigma1():
    """(11) Sigma1 = diag(sigma_i): the singular values are sqrt(eig(A A^T)) =
    {2, sqrt(2) W_e, sqrt(2) W_e} (A A^T = diag(4, 2 W^2, 2 W^2))."""
    A, U, s, V = _svd()
    assert_allclose(A @ A.T, np.diag([4.0, 2 * W**2, 2 * W**2]), atol=LIN_ATOL)
    assert_allclose(s, [2.0, math.sqrt(2) * W, math.sqrt(2) * W], rtol=NUM_RTOL)


def test_eq_12_ordering():
    """(12) sigma1 >= sigma2 >= sigma3 > 0 (for W_e = 50 mm: 2 >= 0.0707 = 0.0707 > 0)."""
    _, _, s, _ = _svd()
    assert s[0] >= s[1] >= s[2] > 0
    assert s[1] == pytest.approx(0.0707107, rel=CONSEQ_RTOL)


# ----------------------------------------------------------------------------- (13)-(22)
def test_thm1_pseudo_inverse_definition():
    """Theorem 1: A+ = V Sigma+ U^T equals numpy's pinv and A^T (A A^T)^-1."""
    A, U, s, V = _svd()
    Sp = np.vstack([np.diag(1 / s), np.zeros((1, 3))])
    Ap = V @ Sp @ U.T
    assert_allclose(Ap, np.linalg.pinv(A), atol=1e-12)
    assert_allclose(Ap, A.T @ np.linalg.inv(A @ A.T), atol=1e-10)
    assert_allclose(A @ Ap, np.eye(3), atol=1e-12)


def test_eq_13_allocation_pseudo_inverse():
    """(13) f = A+ b = (f_z + m g)/4 -+ T/(2 W_e): sympy A^T (A A^T)^-1 b, numpy pinv and
    the tool's min_norm (and allocate, when all f_i >= 0)."""
    A = sp.Matrix([[1, 1, 1, 1], [0, We, 0, -We], [-We, 0, We, 0]])
    b = sp.Matrix([fz + mg, Tx, Ty])
    sym = A.T * (A * A.T).inv() * b
    for got, want in zip(sym, _printed_13(fz + mg, Tx, Ty, We)):
        assert sp.simplify(got - want) == 0
    rng = np.random.default_rng(13)
    for bv in _wrenches(rng):
        printed = _printed_13(*bv, W)
        assert_allclose(printed, np.linalg.pinv(allocation_matrix(W)) @ bv, atol=1e-10)
        assert_allclose(min_norm(bv, W), printed, rtol=NUM_RTOL, atol=1e-14)
        f, case = allocate(bv, W)
        if min(printed) >= 0:
            assert case == PLAIN
            assert_allclose(f, printed, rtol=NUM_RTOL, atol=1e-14)


def test_eq_13_23_negative_forces_have_no_current():
    """(13) with (23): (13) asks a magnet to push when b1 < 2 |T| / W_e; (23) then has no
    real current. Example b = (m g, 0, 0.3 N m): f1 = -0.548 N. The tool shifts along the
    null space [1, -1, 1, -1] to f >= 0 with A f = b exactly (exists iff
    b1 >= (|T_x| + |T_y|) / W_e)."""
    b = np.array([P.weight, 0.0, 0.3])
    printed = _printed_13(*b, W)
    assert printed[0] == pytest.approx(P.weight / 4 - 0.3 / (2 * W), rel=NUM_RTOL)
    assert printed[0] == pytest.approx(-0.548334, rel=CONSEQ_RTOL)
    with pytest.raises(ValueError):
        current_for_force(P.k_mag, printed[0], 5e-4)
    f, case = allocate(b, W)
    assert case == SHIFTED and min(f) >= 0.0
    assert_allclose(wrench(f, W), b, atol=1e-12)
    assert all(math.isfinite(current_for_force(P.k_mag, fi, 5e-4)) for fi in f)


def test_eq_14_minimum_norm():
    """(14) ||h|| > ||f|| for every other solution h = f + a [1,-1,1,-1]:
    ||h||^2 = ||f||^2 + 4 a^2; the tool's shifted allocation has exactly that norm."""
    rng = np.random.default_rng(14)
    n = np.array([1.0, -1.0, 1.0, -1.0])
    for bv in _wrenches(rng, 10):
        f = np.array(_printed_13(*bv, W))
        for a in (-0.7, 0.01, 2.0):
            h = f + a * n
            assert_allclose(wrench(h, W), bv, atol=1e-12)
            assert h @ h == pytest.approx(f @ f + 4 * a * a, rel=NUM_RTOL)
            assert np.linalg.norm(h) > np.linalg.norm(f)
    b = np.array([P.weight, 0.0, 0.3])
    f0 = np.array(min_norm(b, W))
    f, _ = allocate(b, W)
    a = (np.asarray(f) - f0) @ n / 4
    assert np.dot(f, f) == pytest.approx(f0 @ f0 + 4 * a * a, rel=1e-12)


def test_eq_15_rotated_coordinates():
    """(15) c = U^T b = [c1; c2], d = V^T f = [d1; d2], c1, d1 in R^3: c2 is empty
    (m = r = 3) and d2 is a scalar."""
    _, U, s, V = _svd()
    rng = np.random.default_rng(15)
    b, f = rng.normal(size=3), rng.normal(size=4)
    c, d = U.T @ b, V.T @ f
    assert c.shape == (3,) and c[3:].size == 0
    assert d.shape == (4,) and d[3:].size == 1


def test_eq_16_residual_chain():
    """(16): every line of the chain equals ||b - A f||^2 (||U^T||_2 = 1, orthogonal
    invariance); ||c2||^2 = 0 (c2 empty). Read with the Frobenius norm the first line
    would be 3 ||b - A f||^2: the spectral norm is meant."""
    A, U, s, V = _svd()
    Sigma = np.hstack([np.diag(s), np.zeros((3, 1))])
    rng = np.random.default_rng(16)
    for _ in range(5):
        b, f = rng.normal(size=3), rng.normal(size=4)
        c, d = U.T @ b, V.T @ f
        r2 = np.sum((b - A @ f) ** 2)
        lines = [np.linalg.norm(U.T, 2) ** 2 * r2, np.sum((U.T @ b - U.T @ (U @ Sigma @ V.T @ f))
                                                           ** 2),
                 np.sum((U.T @ b - Sigma @ V.T @ f) ** 2), np.sum((c - Sigma @ d) ** 2),
                 np.sum((c[:3] - np.diag(s) @ d[:3]) ** 2) + np.sum(c[3:] ** 2)]
        assert_allclose(lines, r2, rtol=1e-10)
        assert np.linalg.norm(U.T, "fro") ** 2 == pytest.approx(3.0, rel=NUM_RTOL)


def test_eq_17_minimal_residual():
    """(17) ||b - A f|| is minimal iff Sigma1 d1 = c1; here the minimum is 0 for every b."""
    A, U, s, V = _svd()
    rng = np.random.default_rng(17)
    b = rng.normal(size=3)
    d1 = (U.T @ b) / s
    for d2 in (0.0, 1.3):
        f = V @ np.concatenate([d1, [d2]])
        assert np.linalg.norm(b - A @ f) < 1e-12
    f_off = V @ np.concatenate([d1 + [1e-3, 0, 0], [0.0]])
    assert np.linalg.norm(b - A @ f_off) == pytest.approx(1e-3 * s[0], rel=1e-9)


def test_eq_18_exact_solution_condition():
    """(18) zero residual iff c1 = Sigma1 d1 and c2 = 0: c2 is empty, so (8) is solvable
    for every wrench b (A has full row rank)."""
    A = allocation_matrix(W)
    rng = np.random.default_rng(18)
    for bv in _wrenches(rng, 10):
        f, *_ = np.linalg.lstsq(A, bv, rcond=None)
        assert np.linalg.norm(A @ f - bv) < 1e-12 * (1 + np.linalg.norm(bv))


def test_eq_19_general_solution_coordinates():
    """(19) d = [Sigma1^-1 c1; d2] (d2 free): f = V d solves (8) for every d2."""
    A, U, s, V = _svd()
    b = np.array([12.0, 0.1, -0.2])
    for d2 in (-2.0, 0.0, 5.0):
        f = V @ np.concatenate([(U.T @ b) / s, [d2]])
        assert_allclose(A @ f, b, atol=1e-12)


def test_eq_20_pseudo_inverse_solution():
    """(20) f = V [Sigma1^-1 c1; 0] = V Sigma+ U^T b = A+ b = the closed form (13)."""
    A, U, s, V = _svd()
    rng = np.random.default_rng(20)
    for bv in _wrenches(rng, 10):
        f = V @ np.concatenate([(U.T @ bv) / s, [0.0]])
        assert_allclose(f, _printed_13(*bv, W), atol=1e-10)
        assert_allclose(f, min_norm(bv, W), atol=1e-10)


def test_eq_21_other_solutions():
    """(21) every other solution is h = V [Sigma1^-1 c1; d2], d2 != 0, i.e. h - f is a
    multiple of V2 = +-[1,-1,1,-1]/2 (the null space of A)."""
    A, U, s, V = _svd()
    b = np.array([12.0, 0.1, -0.2])
    f = np.array(_printed_13(*b, W))
    h = f + 0.8 * np.array([1.0, -1.0, 1.0, -1.0])
    d = V.T @ h
    assert_allclose(d[:3], (U.T @ b) / s, atol=1e-12)
    assert abs(d[3]) == pytest.approx(1.6, rel=1e-12)


def test_eq_22_norm_of_other_solutions():
    """(22) ||h||^2 = ||Sigma1^-1 c1||^2 + ||d2||^2 > ||f||^2."""
    A, U, s, V = _svd()
    b = np.array([12.0, 0.1, -0.2])
    f = np.array(_printed_13(*b, W))
    for d2 in (-0.4, 0.05, 3.0):
        h = V @ np.concatenate([(U.T @ b) / s, [d2]])
        assert h @ h == pytest.approx(np.sum(((U.T @ b) / s) ** 2) + d2**2, rel=1e-12)
        assert h @ h > f @ f
        assert f @ f == pytest.approx(np.sum(((U.T @ b) / s) ** 2), rel=1e-12)


# ----------------------------------------------------------------------------- (23)
def test_eq_23_current_for_force():
    """(23) i = (l_e/n) sqrt(8 f / (mu0 G)): the inverse of f = mu0 G n^2 i^2 / (8 l^2) (two
    gaps in series, G = both pole faces), with l = l_ei of (7), the gap of that magnet;
    the tool's current_for_force / magnet_force. Read with a fixed nominal l_e (0.8 mm)
    at z = 0.3 mm the force is 2.56 times too large, and the z loop with K_P = 1000 N/m
    faces the negative stiffness 3.92e4 N/m: a pole at +151.7 rad/s."""
    mu0, G, n, i, l, f = sp.symbols("mu0 G n i l f", positive=True)
    B = mu0 * n * i / (2 * l)                                # two gaps l in series
    force = 2 * (B**2 / (2 * mu0)) * (G / 2)
    eq23 = l / n * sp.sqrt(8 * f / (mu0 * G))
    assert sp.simplify(force.subs(i, eq23) - f) == 0
    assert sp.simplify(force - mu0 * G * n**2 * i**2 / (8 * l**2)) == 0
    assert P.k_mag == pytest.approx(MU0 * P.pole_area * P.turns**2 / 8, rel=NUM_RTOL)
    for fv, (zz, pp, tt) in ((2.45, (3e-4, 0, 0)), (1.1, (2e-4, 1e-3, -2e-3))):
        for gap in magnet_gaps(P, zz, pp, tt):
            printed = gap / P.turns * math.sqrt(8 * fv / (MU0 * P.pole_area))
            assert current_for_force(P.k_mag, fv, gap) == pytest.approx(printed, rel=NUM_RTOL)
            assert magnet_force(P.k_mag, printed, gap) == pytest.approx(fv, rel=NUM_RTOL)
    lev = levitation_point(P, Z_REF)
    i_nominal = current_for_force(P.k_mag, lev.force, P.gap_rest)
    ratio = magnet_force(P.k_mag, i_nominal, lev.gap) / lev.force
    assert ratio == pytest.approx((0.8 / 0.5) ** 2, rel=NUM_RTOL)
    kp, ki, kd = PAPER_GAINS["z"]
    roots_fixed = np.roots([P.mass, kd, kp - lev.stiffness_z, ki])
    assert max(roots_fixed.real) == pytest.approx(151.73, rel=CONSEQ_RTOL)
    assert max(np.roots([P.mass, kd, kp, ki]).real) < 0


# ----------------------------------------------------------------------------- (24)-(25)
def test_eq_24_pid_law():
    """(24) u = K_P e + K_D e' + K_I int e, e = x_ref - x: the tool's discrete PID
    (backward Euler, T_f = 0) matches it well below Nyquist; the sign restores (e = -q)."""
    g = PIDGains(1000.0, 5000.0, 100.0)
    for w in (2 * math.pi * 0.5, 2 * math.pi * 1.0, 2 * math.pi * 2.0):
        cont = g.kp + g.ki / (1j * w) + g.kd * 1j * w
        assert abs(pid_response(g, TS, [w])[0] - cont) < PID_RTOL * abs(cont)
    for kp, ki, kd in PAPER_GAINS.values():
        K = np.diag([kp, kp, kp])
        assert np.all(np.linalg.eigvalsh(K) > 0) and ki > 0 and kd > 0


def _paper_loop(M, K, kp, ki, kd, ts=TS):
    """Independent closed loop of one axis at 1 kHz: M q'' = K q + F_a, F_a = F_k - K q_k
    held (law (23) at the measured gap), ideal amplifier; PID of (24) in backward Euler.
    State [q, q', s_{k-1}, e_{k-1}]."""
    A = np.array([[0.0, 1.0], [K / M, 0.0]])
    B = np.array([[0.0], [1.0 / M]])
    E = expm(np.block([[A, B], [np.zeros((1, 3))]]) * ts)
    Phi, Gam = E[:2, :2], E[:2, 2:]
    r = np.array([[-kp - ki * ts - kd / ts - K, 0.0, ki, -kd / ts]])
    top = np.hstack([Phi, np.zeros((2, 2))]) + Gam @ r
    return np.vstack([top, [-ts, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0]])


def test_eq_25_paper_gains_as_si():
    """(25) as SI at 1 kHz: z stable (max |z| = 0.9931), both tilt loops unstable
    (max |z| = 1.0090): K_D = 0.013 is below the exact boundary 0.0353 N m s/rad (ideal
    amplifier, no delay; the tool's estimate (K_t + K_P) Ts/2 = 0.0345). In continuous time
    the tilt loop has only 4.56 deg of phase margin. K_D = 0.1 makes it stable."""
    lev = levitation_point(P, Z_REF)
    tool = loop_models(P, Z_REF, ts=TS, delay=False, amplifier="ideal")
    rho = {}
    for name, M, K, gains in (("z", P.mass, lev.stiffness_z, PAPER_GAINS["z"]),
                              ("phi", P.inertia, lev.stiffness_tilt, PAPER_GAINS["tilt"])):
        rho[name] = max(abs(np.linalg.eigvals(_paper_loop(M, K, *gains))))
        tool_rho = max(abs(closed_loop_poles(tool[name], PIDGains(*gains))))
        assert rho[name] == pytest.approx(tool_rho, rel=1e-9)
    assert rho["z"] == pytest.approx(0.99310, rel=CONSEQ_RTOL) and rho["z"] < 1.0
    assert rho["phi"] == pytest.approx(1.00903, rel=CONSEQ_RTOL) and rho["phi"] > 1.0
    kp, ki, kd = PAPER_GAINS["tilt"]
    M, K = P.inertia, lev.stiffness_tilt

    def margin(kd_):
        return max(abs(np.linalg.eigvals(_paper_loop(M, K, kp, ki, kd_)))) - 1.0

    boundary = brentq(margin, kd, 1.0, xtol=1e-9)
    assert boundary == pytest.approx(0.03531, rel=CONSEQ_RTOL)
    assert tool["phi"].kd_min_estimate(kp) == pytest.approx(0.034517, rel=CONSEQ_RTOL)
    assert margin(0.1) < 0.0

    def L(w):
        return (kp + ki / (1j * w) + kd * 1j * w) / (M * (1j * w) ** 2)

    wc = brentq(lambda w: abs(L(w)) - 1.0, 1.0, 1e4)
    assert 180.0 + math.degrees(np.angle(L(wc))) == pytest.approx(4.558, rel=CONSEQ_RTOL)
