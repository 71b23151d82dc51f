"""The bearing physics of the AMB rotor against the issue's numbers and independent methods."""


import numpy as np
import pytest
import sympy as sp

from magbearing.plants.amb_rotor import physics

RTOL = 1e-6          # the issue's "within 1e-6 relative"


def test_issue_values_of_ks_ki_keq_ceq():
    k = physics.magnet_constant(200, 1e-4, 0.392)
    ks, ki = physics.linearized_pair(k, 1.0, 1.0e-3)
    assert ks == pytest.approx(-4645.2686, rel=RTOL)
    assert ki == pytest.approx(4.645269, rel=RTOL)
    w = 1.0
    c_jw = 1.0 + 1.0 * (1j * w) / (1 + 1j * w / 1e4)          # kp + kd s / (1 + s / 1e4)
    k_eq, c_eq = physics.equivalent_coefficients(ks, ki, c_jw, w)
    assert k_eq == pytest.approx(-4640.6229, rel=RTOL)
    assert c_eq == pytest.approx(4.645269, rel=RTOL)


@pytest.mark.parametrize("ic0", [0.0, 0.3, -0.7, 1.4, -2.5])
def test_linearization_about_a_load_equals_the_derivatives_of_the_force_law(ic0):
    """k_s = -dF/dx, k_i = dF/dic at (0, ic0) by sympy on the nonnegative-current law,
    both coils conducting and beyond the switching current (one coil alone)."""
    x, ic = sp.symbols("x ic", real=True)
    k, i0, g0 = 2.0e-6, 1.0, 5e-4
    F = k * (sp.Max(0, i0 + ic) ** 2 / (g0 - x) ** 2 - sp.Max(0, i0 - ic) ** 2 / (g0 + x) ** 2)
    at = {x: 0, ic: ic0}
    ks_ref = -float(sp.diff(F, x).subs(at))
    ki_ref = float(sp.diff(F, ic).subs(at))
    ks, ki = physics.linearized_pair(k, i0, g0, ic0)
    assert ks == pytest.approx(ks_ref, rel=1e-12)
    assert ki == pytest.approx(ki_ref, rel=1e-12)


@pytest.mark.parametrize("load", [0.0, 5.0, -20.0, 60.0])
def test_static_control_current_carries_the_load(load):
    k, i0, g0 = 2.0e-6, 1.0, 5e-4
    ic = physics.static_control_current(k, i0, g0, load)
    assert physics.pair_force(k, i0, ic, g0, 0.0) == pytest.approx(load, rel=1e-12, abs=1e-12)


def test_gyroscopic_matrix_gives_the_free_rotor_nutation():
    """A free rigid rotor (no bearings) has a forward whirl at I_p Omega / I_t and one at 0:
    eigenvalues of M q'' + Omega G q' = 0 in the tilts."""
    from magbearing.plants.amb_rotor.params import default_params

    p = default_params()
    omega = 800.0
    M, G = physics.mass_matrix(p)[2:, 2:], physics.gyroscopic_matrix(p)[2:, 2:]
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 2)), -np.linalg.solve(M, omega * G)]])
    lam = np.linalg.eigvals(A)
    assert max(abs(lam.imag)) == pytest.approx(p.polar_inertia * omega / p.transverse_inertia,
                                               rel=1e-12)


def test_plane_matrix_moves_a_tilted_axis():
    T = physics.plane_matrix(-0.1, 0.2)
    q = np.array([1e-5, -2e-5, 3e-4, -4e-4])       # x, y, theta, psi
    x_a, y_a, x_b, y_b = T @ q
    assert x_a == pytest.approx(1e-5 + (-0.1) * (-4e-4))
    assert y_b == pytest.approx(-2e-5 - 0.2 * 3e-4)
