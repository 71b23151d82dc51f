"""Commanded rotor speed profiles (rad/s): constant, ramp and heartbeat."""

from __future__ import annotations

import math
from dataclasses import dataclass

KINDS = ("constant", "ramp", "heartbeat")


@dataclass(frozen=True)
class SpeedProfile:
    """omega_ref(t) in rad/s.

    constant:  values = (w,)
    ramp:      values = (w0, w1, t0, t1): w0 before t0, linear to w1 at t1, w1 after
    heartbeat: values = (w_mean, dw, f_rate): w_mean + dw sin(2 pi f_rate t)
    """

    kind: str
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"speed.profile: {self.kind!r}; allowed: {KINDS}")
        need = {"constant": 1, "ramp": 4, "heartbeat": 3}[self.kind]
        if len(self.values) != need:
            raise ValueError(f"speed profile {self.kind}: {need} values required")

    @property
    def code(self) -> int:
        return KINDS.index(self.kind)

    def omega(self, t: float) -> float:
        return self.omega_and_rate(t)[0]

    def omega_and_rate(self, t: float) -> tuple[float, float]:
        """(omega_ref (rad/s), d omega_ref / dt (rad/s^2)) at time t (s)."""
        v = self.values
        if self.kind == "constant":
            return v[0], 0.0
        if self.kind == "ramp":
            w0, w1, t0, t1 = v
            if t <= t0:
                return w0, 0.0
            if t >= t1:
                return w1, 0.0
            slope = (w1 - w0) / (t1 - t0)
            return w0 + slope * (t - t0), slope
        w_mean, dw, f = v
        arg = 2.0 * math.pi * f * t
        return w_mean + dw * math.sin(arg), dw * 2.0 * math.pi * f * math.cos(arg)

    def range(self) -> tuple[float, float]:
        v = self.values
        if self.kind == "constant":
            return v[0], v[0]
        if self.kind == "ramp":
            return min(v[0], v[1]), max(v[0], v[1])
        return v[0] - abs(v[1]), v[0] + abs(v[1])
