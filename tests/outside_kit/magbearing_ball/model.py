"""The levitated ball: pure functions of (t, x, u, p), the readable twin of ``model.c``.

State  x = [g, v, i]: gap from the pole face to the ball (m, positive down), its rate
       v = dg/dt (m/s, positive when the ball falls), coil current (A).
Input  u = [i_cmd]: current command to the amplifier (A).
Output y = [g_meas]: the gap the sensor sees (m), before noise and ADC.
Event  g - g_min: the run stops when the ball touches the magnet's cover (status
       "touchdown").

    dg/dt = v
    dv/dt = gravity - (k_mag i^2 / g^2 + N) / mass
    di/dt = amp_bandwidth (i_cmd - i)

with the floor pad's Hunt-Crossley force N = max(0, k_f d (1 + lambda v)) at a penetration
d = g - g_max > 0 (zero otherwise): continuous at first contact, damped while it presses
in, never pulling. The force law is evaluated at max(g, g_min / 2), a numerical guard for
Runge-Kutta stages that look past the cover (the event stops the run at g_min first).
``p`` is a :class:`magbearing_ball.params.BallParams`.
"""

from __future__ import annotations

import math

import numpy as np

from magbearing_ball.params import BallParams

STATE_NAMES = ("g", "v", "i_coil")
STATE_UNITS = ("m", "m/s", "A")
INPUT_NAMES = ("i_cmd",)
INPUT_UNITS = ("A",)
OUTPUT_NAMES = ("g_meas",)
OUTPUT_UNITS = ("m",)


def floor_force(g: float, v: float, p: BallParams) -> float:
    """Force of the floor pad on the ball, upwards [N]."""
    d = g - p.g_max
    if d > 0.0:
        n = p.floor_stiffness * d * (1.0 + p.floor_damping * v)
        if n > 0.0:
            return n
    return 0.0


def magnet_force(g: float, i: float, p: BallParams) -> float:
    """Pull of the magnet on the ball, upwards [N]."""
    gf = g if g > 0.5 * p.g_min else 0.5 * p.g_min
    return p.k_mag * i * i / (gf * gf)


def rhs(t: float, x, u, p: BallParams) -> np.ndarray:
    g, v, i = float(x[0]), float(x[1]), float(x[2])
    a = p.gravity - (magnet_force(g, i, p) + floor_force(g, v, p)) / p.mass
    return np.array([v, a, p.amp_bandwidth * (float(u[0]) - i)])


def output(t: float, x, u, p: BallParams) -> np.ndarray:
    return np.array([float(x[0])])


def event(t: float, x, p: BallParams) -> float:
    return float(x[0]) - p.g_min


def rest_state(p: BallParams) -> tuple[float, float, float]:
    """The ball resting on the floor pad, coil off: g = g_max + m g / k_f."""
    return (p.g_max + p.rest_penetration, 0.0, 0.0)


def levitated_state(p: BallParams, gap: float) -> tuple[float, float, float]:
    """The ball at rest at ``gap`` [m] with the current that carries it [A]."""
    return (gap, 0.0, gap * math.sqrt(p.weight / p.k_mag))
