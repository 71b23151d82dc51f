"""Closed-form physics of the AMB rotor, numbers only (no sympy): the differential-pair force
law and its linearization about a static load, the equivalent stiffness and damping of a
bearing under a controller, and the rigid-rotor matrices (mass, gyroscopic, bearing and
sensor geometry). docs/amb_rotor.md derives each formula.

Conventions (Friswell et al., Dynamics of Rotating Machines, ch. 3): generalized
coordinates q = [x, y, theta, psi] of the centre of mass, theta the rotation about x, psi
about y, spin Omega about +z. A point of the axis at z = s moves by
x(s) = x + s psi, y(s) = y - s theta. The rotor obeys M q'' + Omega G q' = Q with
M = diag(m, m, I_t, I_t) and G[2, 3] = I_p, G[3, 2] = -I_p.

Rotordynamic sign convention for a bearing: the force on the rotor is F = -k x - c x'; the
open magnet gives F = -k_s x + k_i i_c with k_s = -dF/dx < 0 (negative stiffness) and
k_i = dF/di_c; under i_c = -C(s) x (unit amplifier and sensor gains)
k_eq(w) = k_s + k_i Re C(jw), c_eq(w) = k_i Im C(jw) / w.
"""

from __future__ import annotations

import math

import numpy as np

from magbearing.plants.amb_rotor.params import AMBRotorParams

MU0 = 4e-7 * math.pi
"""Magnetic constant [H/m] (the pre-2019 exact value, as the other kits use)."""


def magnet_constant(turns: float, area: float, half_angle: float = 0.0) -> float:
    """k = mu0 N^2 A cos(alpha) / 4 [N m^2 / A^2] of F = k i^2 / g^2 (one electromagnet)."""
    return MU0 * turns ** 2 * area * math.cos(half_angle) / 4.0


def coil_currents(i0: float, ic: float) -> tuple[float, float]:
    """(i1, i2) = (max(0, i0 + ic), max(0, i0 - ic)) [A]: coils conduct one way only."""
    return max(0.0, i0 + ic), max(0.0, i0 - ic)


def pair_force(k: float, i0: float, ic: float, g0: float, x: float) -> float:
    """F [N] of a differential pair on the rotor at displacement x [m] toward coil 1."""
    i1, i2 = coil_currents(i0, ic)
    return k * (i1 ** 2 / (g0 - x) ** 2 - i2 ** 2 / (g0 + x) ** 2)


def linearized_pair(k: float, i0: float, g0: float, ic0: float = 0.0) -> tuple[float, float]:
    """(k_s, k_i) at x = 0 and the static control current ic0 [A] (the one carrying a static
    load): k_s = -dF/dx [N/m], k_i = dF/dic [N/A]. Both coils conducting (|ic0| < i0):
    k_s = -4 k (i0^2 + ic0^2) / g0^3, k_i = 4 k i0 / g0^2; beyond the switching force one
    coil alone: k_s = -2 k (i0 + |ic0|)^2 / g0^3, k_i = 2 k (i0 + |ic0|) / g0^2."""
    i1, i2 = coil_currents(i0, ic0)
    ks = -2.0 * k * (i1 ** 2 + i2 ** 2) / g0 ** 3
    ki = 2.0 * k * ((i1 if i1 > 0 else 0.0) + (i2 if i2 > 0 else 0.0)) / g0 ** 2
    return ks, ki


def static_control_current(k: float, i0: float, g0: float, load: float) -> float:
    """ic0 [A] whose force at x = 0 is ``load`` [N]: load g0^2 / (4 k i0) while both coils
    conduct (F is linear in ic at x = 0), sqrt(|load| / k) g0 - i0 beyond."""
    switching = 4.0 * k * i0 ** 2 / g0 ** 2          # the force at ic = i0 (coil 2 off)
    if abs(load) <= switching:
        return load * g0 ** 2 / (4.0 * k * i0)
    return math.copysign(math.sqrt(abs(load) / k) * g0 - i0, load)


def equivalent_coefficients(ks: float, ki: float, c_jw: complex, w: float, *,
                            amplifier_gain: float = 1.0, sensor_gain: float = 1.0
                            ) -> tuple[float, float]:
    """(k_eq [N/m], c_eq [N s/m]) at w [rad/s] of a bearing axis under the controller
    response C(jw) [A/m with the gains]: k_s + k_i g Re C, k_i g Im C / w, g the product of
    amplifier [A/A] and sensor [m/m] gains."""
    g = amplifier_gain * sensor_gain
    return ks + ki * g * c_jw.real, ki * g * c_jw.imag / w


# ----------------------------------------------------------------------------- rotor
def mass_matrix(p: AMBRotorParams) -> np.ndarray:
    """M = diag(m, m, I_t, I_t) [kg, kg, kg m^2, kg m^2] over q = [x, y, theta, psi]."""
    return np.diag([p.mass, p.mass, p.transverse_inertia, p.transverse_inertia])


def gyroscopic_matrix(p: AMBRotorParams) -> np.ndarray:
    """G [kg m^2] of M q'' + Omega G q' = Q (skew: G[2, 3] = I_p, G[3, 2] = -I_p)."""
    G = np.zeros((4, 4))
    G[2, 3], G[3, 2] = p.polar_inertia, -p.polar_inertia
    return G


def plane_matrix(za: float, zb: float) -> np.ndarray:
    """[x_A, y_A, x_B, y_B] = T q for planes at z = za and z = zb [m]."""
    return np.array([[1.0, 0.0, 0.0, za], [0.0, 1.0, -za, 0.0],
                     [1.0, 0.0, 0.0, zb], [0.0, 1.0, -zb, 0.0]])


def bearing_matrix(p: AMBRotorParams) -> np.ndarray:
    return plane_matrix(-p.bearing_a, p.bearing_b)


def sensor_matrix(p: AMBRotorParams) -> np.ndarray:
    return plane_matrix(-p.sensor_a, p.sensor_b)


def radial_constants(p: AMBRotorParams) -> float:
    return magnet_constant(p.turns, p.pole_area, p.pole_half_angle)


def axial_constant(p: AMBRotorParams) -> float:
    return magnet_constant(p.turns_axial, p.pole_area_axial, 0.0)


def bearing_loads(p: AMBRotorParams) -> tuple[float, float]:
    """Static vertical loads (F_A, F_B) [N] that carry the weight (moment balance)."""
    w = p.mass * p.gravity
    span = p.bearing_a + p.bearing_b
    return w * p.bearing_b / span, w * p.bearing_a / span


def gravity_currents(p: AMBRotorParams) -> tuple[float, float]:
    """Static control currents (ic_Ay, ic_By) [A] that carry the weight at the centre."""
    k = radial_constants(p)
    fa, fb = bearing_loads(p)
    return (static_control_current(k, p.bias_current, p.gap, fa),
            static_control_current(k, p.bias_current, p.gap, fb))


def bearing_linearization(p: AMBRotorParams) -> dict[str, tuple[float, float]]:
    """(k_s, k_i) per bearing axis about the gravity load: 'Ax', 'Ay', 'Bx', 'By', 'z'."""
    k = radial_constants(p)
    ia, ib = gravity_currents(p)
    out = {"Ax": linearized_pair(k, p.bias_current, p.gap),
           "Ay": linearized_pair(k, p.bias_current, p.gap, ia),
           "Bx": linearized_pair(k, p.bias_current, p.gap),
           "By": linearized_pair(k, p.bias_current, p.gap, ib),
           "z": linearized_pair(axial_constant(p), p.bias_current_axial, p.gap_axial)}
    return out


def rigid_modes_open(p: AMBRotorParams) -> dict[str, float]:
    """Unstable open-loop rates [1/s] of the magnets' negative stiffness: translation
    sqrt(-(k_sA + k_sB) / m), tilt sqrt(-(k_sA a^2 + k_sB b^2) / I_t) (x axes)."""
    lin = bearing_linearization(p)
    ka, kb = lin["Ax"][0], lin["Bx"][0]
    return {"translation": math.sqrt(-(ka + kb) / p.mass),
            "tilt": math.sqrt(-(ka * p.bearing_a ** 2 + kb * p.bearing_b ** 2)
                              / p.transverse_inertia),
            "axial": math.sqrt(-lin["z"][0] / p.mass)}
