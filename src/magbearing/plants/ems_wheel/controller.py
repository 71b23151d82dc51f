"""The EMS-wheel controller: gap sensors -> pose -> PID -> allocation -> coil currents.

One canonical discrete form (``EMSControllerForm``) drives the compiled step
(``ems_pid.c``) and the readable Python twin below. Per sample t_k, from the four measured
sensor gaps y = [l_s1 .. l_s4] (m):

1. pose (z, phi, theta) by eqs. (4)-(6) with L_si = sensor_gap_rest;
2. per axis a PID (parallel form, SI: N/m, N m/rad, ...), e = r - y, r ramped from 0 to its
   value over ``ramp_time`` (0: a step at t = 0)::

       s_k = s_k-1 + Ts e_k                      (backward Euler; anti-windup see below)
       d_k = a d_k-1 + (x_k - x_k-1)/(T_f + Ts), a = T_f/(T_f + Ts),
             x = e (derivative on error) or -y (on measurement); x_-1 = x_0
       u_k = K_P e_k + K_I s_k + K_D d_k          -> (f_z, T_x, T_y)

   discrete transfer function K_P + K_I Ts z/(z-1) + K_D (z-1)/((T_f+Ts) z - T_f);
3. allocation of b = (f_z + m g, T_x, T_y) to four forces >= 0
   (``magbearing.plants.ems_wheel.allocation``: eq. (13), null-space shift, or NNLS), counted;
4. force-to-current law (23) at each magnet's measured gap (eq. (7) from the measured pose,
   floored at GAP_FLOOR): i = l sqrt(f / k_mag), limited to current_limit (counted).

Anti-windup uses the previous sample's saturation: the wrench the limited currents
produce at the measured gaps, u_ach, against the demand u_dem. "clamp": no integration on
an axis that saturated while e pushes further into the limit; "back_calculation":
s += Ts (u_ach - u_dem) / (K_I T_t) on a saturated axis.

The step returns a fault (counted by the compiled engine) when the wanted wrench could not
be produced: no nonnegative exact allocation, or a current limited.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from magbearing.controllers.base import TwinBackedController

from magbearing.plants.ems_wheel.allocation import NNLS, SHIFTED, allocate
from magbearing.plants.ems_wheel.model import GAP_FLOOR

ANTI_WINDUP = ("none", "clamp", "back_calculation")
AXES = ("z", "phi", "theta")
SAT_TOL = 1e-9


@dataclass(frozen=True)
class EMSControllerForm:
    """Everything the step needs (model constants are the controller's knowledge)."""

    ts: float                          # s
    mass: float                        # kg (gravity feedforward m g)
    gravity: float                     # m/s^2
    k_mag: float                       # N m^2/A^2
    magnet_radius: float               # m, W_e
    sensor_offset: float               # m, W_s
    gap_rest: float                    # m, L_e
    sensor_gap_rest: float             # m, L_s
    current_limit: float               # A
    ref: tuple[float, float, float]    # m, rad, rad
    ramp_time: float                   # s
    kp: tuple[float, float, float]     # N/m, N m/rad, N m/rad
    ki: tuple[float, float, float]     # N/(m s), N m/(rad s), N m/(rad s)
    kd: tuple[float, float, float]     # N s/m, N m s/rad, N m s/rad
    tf: tuple[float, float, float]     # s, derivative filter time constants
    derivative_on_measurement: bool = True
    anti_windup: str = "clamp"
    tracking_time: float = 0.01        # s
    gap_floor: float = GAP_FLOOR       # m

    def __post_init__(self) -> None:
        if self.anti_windup not in ANTI_WINDUP:
            raise ValueError(f"controller.anti_windup: {self.anti_windup!r}; allowed {ANTI_WINDUP}")


class EMSControllerTwin:
    """Readable Python implementation of the canonical step (slow; for tests)."""

    def __init__(self, form: EMSControllerForm):
        self.form = form
        self.reset()

    def reset(self) -> None:
        self.integ = [0.0] * 3
        self.dfilt = [0.0] * 3
        self.xprev = [0.0] * 3
        self.u_dem = [0.0] * 3
        self.u_ach = [0.0] * 3
        self.sat = [False] * 3
        self.force = [0.0] * 4
        self.started = False
        self.last_case = 0
        self.counters = {"samples": 0, "shifted": 0, "nnls": 0, "clipped": 0, "gap_floor": 0}

    def pose(self, y) -> tuple[float, float, float]:
        f = self.form
        l1, l2, l3, l4 = (float(v) for v in y[:4])
        z = (4.0 * f.sensor_gap_rest - (l1 + l2 + l3 + l4)) / 4.0
        phi = (l3 + l4 - l1 - l2) / (4.0 * f.sensor_offset)
        theta = (l1 + l4 - l2 - l3) / (4.0 * f.sensor_offset)
        return z, phi, theta

    def step(self, t: float, y) -> np.ndarray:
        f = self.form
        meas = self.pose(y)
        ramp = 1.0 if f.ramp_time <= 0.0 else min(1.0, t / f.ramp_time)
        aw = ANTI_WINDUP.index(f.anti_windup)
        for j in range(3):
            e = f.ref[j] * ramp - meas[j]
            xd = -meas[j] if f.derivative_on_measurement else e
            if not self.started:
                self.xprev[j] = xd
            excess = self.u_dem[j] - self.u_ach[j]
            if aw == 1 and self.sat[j] and e * excess > 0.0:
                pass
            elif aw == 2 and self.sat[j] and f.ki[j] > 0.0:
                self.integ[j] += f.ts * (e - excess / (f.ki[j] * f.tracking_time))
            else:
                self.integ[j] += f.ts * e
            a = f.tf[j] / (f.tf[j] + f.ts)
            self.dfilt[j] = a * self.dfilt[j] + (xd - self.xprev[j]) / (f.tf[j] + f.ts)
            self.xprev[j] = xd
            self.u_dem[j] = f.kp[j] * e + f.ki[j] * self.integ[j] + f.kd[j] * self.dfilt[j]
        self.started = True
        weight = f.mass * f.gravity
        b = (self.u_dem[0] + weight, self.u_dem[1], self.u_dem[2])
        force, case = allocate(b, f.magnet_radius)
        c = self.counters
        c["samples"] += 1
        c["shifted"] += int(case == SHIFTED)
        c["nnls"] += int(case == NNLS)
        self.last_case = case
        z, phi, th = meas
        w = f.magnet_radius
        gaps = (f.gap_rest - z + w * th, f.gap_rest - z - w * phi, f.gap_rest - z - w * th,
                f.gap_rest - z + w * phi)
        cur = [0.0] * 4
        f_ach = [0.0] * 4
        clipped = floored = False
        for j in range(4):
            gap = gaps[j]
            if gap <= f.gap_floor:
                gap = f.gap_floor
                floored = True
            i = gap * math.sqrt(force[j] / f.k_mag)
            if i > f.current_limit:
                i = f.current_limit
                clipped = True
            cur[j] = i
            f_ach[j] = f.k_mag * i * i / (gap * gap)
        c["clipped"] += int(clipped)
        c["gap_floor"] += int(floored)
        self.force = force
        self.u_ach = [f_ach[0] + f_ach[1] + f_ach[2] + f_ach[3] - weight,
                      w * (f_ach[1] - f_ach[3]), w * (f_ach[2] - f_ach[0])]
        tol = SAT_TOL * (1.0 + abs(b[0]))
        for j in range(3):
            lim = tol if j == 0 else tol * w
            self.sat[j] = abs(self.u_dem[j] - self.u_ach[j]) > lim
        self.fault = case == NNLS or clipped
        return np.array(cur)


class EMSController(TwinBackedController):
    """The EMS controller for the engine: compiled step plus its Python twin."""

    def __init__(self, form: EMSControllerForm):
        super().__init__(form, EMSControllerTwin(form))

    def c_binding(self, ffi, lib):
        f = self.form
        cfg = ffi.new("ems_ctrl_config *")
        for name in ("ts", "mass", "gravity", "k_mag", "gap_rest", "sensor_gap_rest",
                     "current_limit", "gap_floor", "ramp_time", "tracking_time"):
            setattr(cfg, name, float(getattr(f, name)))
        cfg.w_e, cfg.w_s = f.magnet_radius, f.sensor_offset
        for name in ("ref", "kp", "ki", "kd", "tf"):
            setattr(cfg, name, [float(v) for v in getattr(f, name)])
        cfg.deriv_on_measurement = int(f.derivative_on_measurement)
        cfg.anti_windup = ANTI_WINDUP.index(f.anti_windup)
        state = ffi.new("ems_ctrl_state *")
        lib.ems_ctrl_reset(state)
        return self._descriptor(ffi, lib.ems_ctrl_step, state, cfg), (cfg, state)

    def c_counters(self) -> dict:
        """Counters of the last compiled run."""
        s = self._c_state
        if s is None:
            return dict(self.twin.counters)
        return {"samples": int(s.samples), "shifted": int(s.shifted), "nnls": int(s.nnls),
                "clipped": int(s.clipped), "gap_floor": int(s.gap_floor)}

    def counters(self, engine: str) -> dict:
        """Counters of the last run on ``engine`` ("compiled" or "python")."""
        return self.c_counters() if engine == "compiled" else dict(self.twin.counters)
