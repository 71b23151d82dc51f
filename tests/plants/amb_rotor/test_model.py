"""The AMB rotor built by magbearing.symbolic from description.py against the closed forms
of physics.py (an independent derivation)."""

import functools

import numpy as np
import pytest

from magbearing.plants.amb_rotor import physics
from magbearing.plants.amb_rotor.params import default_params

RTOL = 1e-9


@functools.lru_cache(maxsize=1)
def _plant():
    from magbearing.plants.amb_rotor.case import plant_for

    return plant_for(())


def test_operating_point_carries_the_weight_with_the_gravity_currents():
    pl = _plant()
    x0, u0 = pl.operating_point()
    p = default_params()
    ia, ib = physics.gravity_currents(p)
    names = list(pl.input_names)
    assert u0[names.index("ic_Ay")] == pytest.approx(ia, rel=RTOL)
    assert u0[names.index("ic_By")] == pytest.approx(ib, rel=RTOL)
    assert np.max(np.abs(pl.rhs(0.0, x0, u0, pl.params))) < 1e-9


@pytest.mark.parametrize("speed", [0.0, 900.0])
def test_jacobian_is_the_rigid_rotor_with_negative_stiffness_and_gyroscopics(speed):
    """A[v, q] = -M^-1 T_b^T K_s T_b (the magnets' negative stiffness about the gravity
    load), A[v, v] = -Omega M^-1 G, the current inputs through the coils' first order."""
    pl = _plant()
    p = default_params()
    x0, u0 = (np.array(v, float) for v in pl.operating_point())
    s = list(pl.state_names)
    x0[s.index("Omega")] = speed
    u0[list(pl.input_names).index("w_cmd")] = speed
    A, B, C, D = pl.jacobians(0.0, x0, u0)
    q = [s.index(n) for n in ("xc", "yc", "theta", "psi")]
    v = [s.index(n) for n in ("vxc", "vyc", "wtheta", "wpsi")]
    lin = physics.bearing_linearization(p)
    Ks = np.diag([lin[a][0] for a in ("Ax", "Ay", "Bx", "By")])
    Tb = physics.bearing_matrix(p)
    M = physics.mass_matrix(p)
    expected = -np.linalg.solve(M, Tb.T @ Ks @ Tb)
    # the spin decelerates by the drag, I_p Omega' = -drag Omega: the terms -+I_p Omega' psi
    spin_rate_term = -p.drag * speed / p.transverse_inertia
    expected[2, 3] -= spin_rate_term
    expected[3, 2] += spin_rate_term
    np.testing.assert_allclose(A[np.ix_(v, q)], expected, rtol=RTOL, atol=1e-6)
    np.testing.assert_allclose(A[np.ix_(v, v)],
                               -speed * np.linalg.solve(M, physics.gyroscopic_matrix(p)),
                               rtol=RTOL, atol=1e-9)
    # sensors at the sensor planes (non-collocated)
    np.testing.assert_allclose(C[:4][:, q], physics.sensor_matrix(p), rtol=0, atol=1e-15)
    # a coil's current command: first order at the amplifier bandwidth
    i1 = s.index("i_Ax1")
    assert A[i1, i1] == pytest.approx(-p.amp_bandwidth, rel=RTOL)
    assert B[i1, list(pl.input_names).index("ic_Ax")] == pytest.approx(p.amp_bandwidth, rel=RTOL)


def test_voltage_limit_and_nonnegative_coil_command():
    """Far from the command the coil current moves at (+-V - R i) / L; a command of
    i0 + ic < 0 drives the coil to zero, not below."""
    pl = _plant()
    p = default_params()
    x0, u0 = (np.array(v, float) for v in pl.operating_point())
    s = list(pl.state_names)
    u = u0.copy()
    u[list(pl.input_names).index("ic_Ax")] = 2.5            # coil 1: 4 A, coil 2: max(0, -1) = 0
    dx = pl.rhs(0.0, x0, u, pl.params)
    i1, i2 = s.index("i_Ax1"), s.index("i_Ax2")
    assert dx[i1] == pytest.approx((p.amp_voltage - p.coil_resistance * x0[i1])
                                   / p.coil_inductance, rel=1e-12)
    x = x0.copy()
    x[i2] = 1e-3                                            # nearly off: the loop, unsaturated
    dx = pl.rhs(0.0, x, u, pl.params)
    assert dx[i2] == pytest.approx(p.amp_bandwidth * (0.0 - 1e-3), rel=1e-12)


def test_backup_contact_ends_the_run_only_when_armed():
    pl = _plant()
    p = default_params()
    x0, _ = pl.operating_point()
    x = np.array(x0, float)
    x[list(pl.state_names).index("yc")] = -1.01 * p.backup_clearance
    assert pl.event(0.0, x, pl.params) < 0.0               # armed from t = 0 in the set
    assert pl.event(0.0, np.array(x0, float), pl.params) > 0.0
