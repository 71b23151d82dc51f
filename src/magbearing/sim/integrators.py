"""Fixed-step integrators with a declared order (the Python side; the compiled engine's
RK4 is ``mb_rk4_step`` in ``_core/engine.c``, and a test checks that they agree and that
the order is achieved)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class RK4:
    """The classical fourth-order Runge-Kutta step."""

    order: int = 4

    @staticmethod
    def step(f: Callable[[float, np.ndarray], np.ndarray], t: float, x: np.ndarray,
             h: float) -> np.ndarray:
        """x(t + h) from x(t) for dx/dt = f(t, x); the same operation order as the C step."""
        k1 = f(t, x)
        k2 = f(t + 0.5 * h, x + 0.5 * h * k1)
        k3 = f(t + 0.5 * h, x + 0.5 * h * k2)
        k4 = f(t + h, x + h * k3)
        return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def integrate(self, f, t0: float, x0: np.ndarray, t1: float, steps: int) -> np.ndarray:
        """x(t1) from x(t0) in ``steps`` equal steps."""
        h = (t1 - t0) / steps
        x = np.asarray(x0, float)
        for s in range(steps):
            x = self.step(f, t0 + s * h, x, h)
        return x


rk4 = RK4()
