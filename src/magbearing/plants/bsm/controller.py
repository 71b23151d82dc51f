"""The slice-motor controller in its one canonical discrete form.

The same data (``BSMControllerForm``) drives the readable Python twin below and the C
step rendered from ``templates/bsm.c.j2`` (``c_source``): with ``fold=False`` it is the
compiled engine's built-in controller, with ``fold=True`` what ``magbearing codegen``
writes for the target. Per sample t_k, from the measured
y = [i_x, i_y, i_m, x, y, phi, omega]:

1. acceleration of each axis from currents and positions, a = a(i, r, phi) (derived);
2. the linear per-axis controller, scheduled on the measured speed (tables over omega,
   linear interpolation, the speed clamped to the table range and the clamp counted):
   [nu, v^] = Cc xi + Dc [pos, a];  xi <- Ac xi + Bc [pos, a];
3. voltage u = alpha(i, r, phi, v^, omega) + beta nu (linearizing feedback, derived);
4. drive: u_m from the speed state feedback with integral action and feedforward;
5. every voltage limited to +-voltage_limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from magbearing.controllers.speed_profile import SpeedProfile
from magbearing.plants.bsm.params import BSMParams

MAX_XI = 40


@dataclass(frozen=True)
class BSMControllerForm:
    params: BSMParams
    ts: float                       # s
    omega_grid: np.ndarray          # (n_omega,) rad/s, increasing
    Ac: np.ndarray                  # (n_omega, nxi, nxi)
    Bc: np.ndarray                  # (n_omega, nxi, 2)
    Cc: np.ndarray                  # (n_omega, 2, nxi)
    Dc: np.ndarray                  # (n_omega, 2, 2)
    k_drive: np.ndarray             # (3,) V/A, V s/rad, V/rad
    speed_profile: SpeedProfile
    im_off_time: float = math.inf   # s; from then on the "off" tables are used
    Ac_off: np.ndarray | None = None  # tables without the internal-model feedforward
    Bc_off: np.ndarray | None = None  # (None: the same as the "on" tables)
    Cc_off: np.ndarray | None = None
    Dc_off: np.ndarray | None = None
    voltage_limit: float = math.inf  # V, the generated step limits its outputs to +-this
    delay: bool = False             # the design assumed a one-sample computation delay
    description: str = ""           # what the controller is (for generated documentation)
    source: str = ""                # the scenario it was designed for

    counter_names: ClassVar[tuple[str, ...]] = ("speed_clamped_samples",)

    def __post_init__(self) -> None:
        n, nxi = self.Ac.shape[0], self.Ac.shape[1]
        if nxi > MAX_XI:
            raise ValueError(f"controller order {nxi} per axis exceeds {MAX_XI}")
        shapes = {"omega_grid": (n,), "Ac": (n, nxi, nxi), "Bc": (n, nxi, 2), "Cc": (n, 2, nxi),
                  "Dc": (n, 2, 2), "k_drive": (3,)}
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"controller form: {name} has shape {getattr(self, name).shape}, "
                                 f"expected {shape}")

        for name in ("Ac", "Bc", "Cc", "Dc"):
            off = getattr(self, f"{name}_off")
            if off is not None and off.shape != getattr(self, name).shape:
                raise ValueError(f"controller form: {name}_off has shape {off.shape}")

    @property
    def nxi(self) -> int:
        return self.Ac.shape[1]

    def tables(self, regulator_off: bool) -> tuple[np.ndarray, ...]:
        on = (self.Ac, self.Bc, self.Cc, self.Dc)
        if not regulator_off:
            return on
        off = (self.Ac_off, self.Bc_off, self.Cc_off, self.Dc_off)
        return tuple(o if o is not None else m for o, m in zip(off, on))

    def clamp_speed(self, omega: float) -> float:
        """The speed the scheduled step uses: clamped to the table (NaN -> lowest)."""
        g = self.omega_grid
        if g.size == 1 or g[0] <= omega <= g[-1]:
            return omega
        return float(g[-1]) if omega > g[-1] else float(g[0])

    def matrices_at(self, omega: float, *, regulator_off: bool = False):
        """(Ac, Bc, Cc, Dc, clamped) interpolated linearly at omega (clamped to the grid)."""
        g = self.omega_grid
        tabs = self.tables(regulator_off)
        if g.size == 1:
            return tabs[0][0], tabs[1][0], tabs[2][0], tabs[3][0], False
        clamped = not (g[0] <= omega <= g[-1])
        w = self.clamp_speed(omega)
        j = min(int(np.searchsorted(g, w, side="right")) - 1, g.size - 2)
        f = (w - g[j]) / (g[j + 1] - g[j])
        mats = [(1 - f) * M[j] + f * M[j + 1] for M in tabs]
        return (*mats, clamped)

    def twin(self) -> "BSMControllerTwin":
        """The readable Python implementation of the step."""
        return BSMControllerTwin(self)

    def c_source(self, *, name: str, precision: str = "double", fold: bool = True):
        """NAME.h, NAME.c, NAME.md context and the SIL adapter (``plants.bsm.codegen``)."""
        from magbearing.plants.bsm.codegen import generate_bsm

        return generate_bsm(self, name=name, precision=precision, fold=fold)

    def sil_config(self) -> list[float]:
        """Run-time values of the SIL adapter: the speed command and the time the internal
        model is switched off [s]."""
        return [*self.speed_profile.c_values(), float(self.im_off_time)]


@dataclass(frozen=True)
class BSMControllerState:
    """The controller's state: per-axis linear state (2, nxi), the integral of the speed
    error [rad], and the number of samples whose speed was clamped to the schedule."""

    xi: np.ndarray
    sigma: float = 0.0
    clamped: int = 0


class BSMControllerTwin:
    """Readable Python implementation of the canonical step (slow; for tests)."""

    def __init__(self, form: BSMControllerForm):
        from magbearing.plants.bsm.linearize import python_linearization

        self.form = form
        self.ts = form.ts
        self._accel, self._alpha = python_linearization()

    def init(self) -> BSMControllerState:
        return BSMControllerState(xi=np.zeros((2, self.form.nxi)))

    def counters(self, state: BSMControllerState) -> dict:
        return {"speed_clamped_samples": state.clamped}

    def c_binding(self, ffi, lib):
        return None

    def step(self, t: float, y, state: BSMControllerState):
        f, p = self.form, self.form.params
        i_x, i_y, i_m, px, py, phi, w = (float(v) for v in y)
        a = self._accel(p, i_x, i_y, px, py, phi)
        Ac, Bc, Cc, Dc, clamped = f.matrices_at(w, regulator_off=t >= f.im_off_time)
        xi = state.xi.copy()
        out = []
        for ax, pos in enumerate((px, py)):
            ym = np.array([pos, a[ax]])
            out.append(Cc @ xi[ax] + Dc @ ym)
            xi[ax] = Ac @ xi[ax] + Bc @ ym
        (nu_x, vh_x), (nu_y, vh_y) = out
        al_x, al_y, beta = self._alpha(p, i_x, i_y, px, py, phi, vh_x, vh_y, f.clamp_speed(w))
        w_ref, w_dot = f.speed_profile.omega_and_rate(t)
        i_ff = (p.k_load * w_ref * abs(w_ref) + p.inertia * w_dot) / p.k_torque
        u_ff = p.R_A * i_ff + p.k_emf * w_ref
        e = w - w_ref
        k1, k2, k3 = f.k_drive
        u_m = u_ff - k1 * (i_m - i_ff) - k2 * e - k3 * state.sigma
        new = BSMControllerState(xi=xi, sigma=state.sigma + f.ts * e,
                                 clamped=state.clamped + int(clamped))
        u = np.clip([al_x + beta * nu_x, al_y + beta * nu_y, u_m], -f.voltage_limit,
                    f.voltage_limit)
        return u, new, int(clamped)
