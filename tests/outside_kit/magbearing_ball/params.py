"""Parameters of the levitated ball: a steel ball under one electromagnet, SI units.

Geometry: the gap g [m] is measured downwards from the magnet's pole face (where the force
law's gap is zero) to the top of the ball. A non-magnetic cover on the pole stops the ball
at g = g_min; the floor, a pad below the magnet, carries the ball at g = g_max. The
levitation point is g = g0.

Force law: the magnet pulls the ball up with F = k_mag i^2 / g^2 (i [A] the coil current).
Amplifier: a current-controlled amplifier, first order, di/dt = amp_bandwidth (i_cmd - i),
commands limited to [0, current_limit].
Floor pad: a Hunt-Crossley contact, N = floor_stiffness d (1 + floor_damping v) >= 0 for a
penetration d = g - g_max > 0 at the speed v = dg/dt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from magbearing.params.base import ParameterError, load_parameter_set, param, validate_dataclass

DEFAULT_SET = "ball_assumed"


@dataclass(frozen=True)
class BallParams:
    """Ball, magnet, amplifier, travel limits and floor pad; SI units."""

    mass: float = param("kg", "ball mass", gt=0.0, le=100.0)
    k_mag: float = param("N m^2/A^2", "magnet constant k of F = k i^2 / g^2", gt=0.0, le=1.0)
    gravity: float = param("m/s^2", "acceleration of gravity", gt=0.0, le=100.0)
    amp_bandwidth: float = param("rad/s", "corner of the current amplifier, "
                                 "di/dt = w_a (i_cmd - i)", gt=0.0, le=1e7)
    current_limit: float = param("A", "largest current command of the amplifier (commands are "
                                 "limited to [0, current_limit])", gt=0.0, le=1e3)
    g0: float = param("m", "nominal levitation gap", gt=0.0, le=0.1)
    g_min: float = param("m", "gap at which the ball touches the magnet's cover", gt=0.0,
                         le=0.1)
    g_max: float = param("m", "gap at which the ball rests on the floor pad", gt=0.0, le=0.1)
    floor_stiffness: float = param("N/m", "stiffness k_f of the floor pad", gt=0.0, le=1e10)
    floor_damping: float = param("s/m", "Hunt-Crossley damping factor lambda of the floor pad",
                                 ge=0.0, le=1e3)

    def __post_init__(self) -> None:
        validate_dataclass(self, "plant.")
        if not self.g_min < self.g0 < self.g_max:
            raise ParameterError(f"plant.overrides.g0: {self.g0!r} is out of range; allowed: a "
                                 f"finite number > g_min = {self.g_min!r} and < g_max = "
                                 f"{self.g_max!r} [m]")
        if not self.bias_current <= self.current_limit:
            raise ParameterError(f"plant.overrides.current_limit: {self.current_limit!r} is out "
                                 f"of range; allowed: a finite number >= the current that "
                                 f"carries the ball at g0, {self.bias_current:.6g} [A]")

    @property
    def weight(self) -> float:
        """m g [N]."""
        return self.mass * self.gravity

    @property
    def bias_current(self) -> float:
        """i0 = g0 sqrt(m g / k_mag): the current whose force carries the ball at g0 [A]."""
        return self.g0 * math.sqrt(self.weight / self.k_mag)

    @property
    def lift_current(self) -> float:
        """g_max sqrt(m g / k_mag): the current that lifts the ball off the floor [A]."""
        return self.g_max * math.sqrt(self.weight / self.k_mag)

    @property
    def rest_penetration(self) -> float:
        """m g / k_f: how far the resting ball presses into the floor pad [m]."""
        return self.weight / self.floor_stiffness

    @property
    def floor_omega(self) -> float:
        """sqrt(k_f / m): angular frequency of the ball on the pad [rad/s]."""
        return math.sqrt(self.floor_stiffness / self.mass)


def default_ball_params(**overrides: float) -> BallParams:
    """The shipped set ``ball_assumed``, with optional overrides (SI)."""
    return load_parameter_set(BallParams, DEFAULT_SET, overrides)
