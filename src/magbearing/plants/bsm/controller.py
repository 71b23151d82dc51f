"""The slice-motor controller in its one canonical discrete form.

The same data (``BSMControllerForm``) drives the compiled step (``bsm_controller.c``),
the readable Python twin below, and code generation. Per sample t_k, from the measured
y = [i_x, i_y, i_m, x, y, phi, omega]:

1. acceleration of each axis from currents and positions, a = a(i, r, phi) (derived);
2. the linear per-axis controller, scheduled on the measured speed (tables over omega,
   linear interpolation, the speed clamped to the table range and the clamp counted):
   [nu, v^] = Cc xi + Dc [pos, a];  xi <- Ac xi + Bc [pos, a];
3. voltage u = alpha(i, r, phi, v^, omega) + beta nu (linearizing feedback, derived);
4. drive: u_m from the speed state feedback with integral action and feedforward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from magbearing.controllers.base import TwinBackedController, c_double_array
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


class BSMControllerTwin:
    """Readable Python implementation of the canonical step (slow; for tests)."""

    def __init__(self, form: BSMControllerForm):
        from magbearing.plants.bsm.linearize import python_linearization

        self.form = form
        self._accel, self._alpha = python_linearization()
        self.reset()

    def reset(self) -> None:
        self.xi = np.zeros((2, self.form.nxi))
        self.sigma = 0.0
        self.clamped = 0

    def step(self, t: float, y) -> np.ndarray:
        f, p = self.form, self.form.params
        i_x, i_y, i_m, px, py, phi, w = (float(v) for v in y)
        a = self._accel(p, i_x, i_y, px, py, phi)
        Ac, Bc, Cc, Dc, clamped = f.matrices_at(w, regulator_off=t >= f.im_off_time)
        self.clamped += int(clamped)
        out = []
        for ax, pos in enumerate((px, py)):
            ym = np.array([pos, a[ax]])
            out.append(Cc @ self.xi[ax] + Dc @ ym)
            self.xi[ax] = Ac @ self.xi[ax] + Bc @ ym
        (nu_x, vh_x), (nu_y, vh_y) = out
        al_x, al_y, beta = self._alpha(p, i_x, i_y, px, py, phi, vh_x, vh_y, f.clamp_speed(w))
        w_ref, w_dot = f.speed_profile.omega_and_rate(t)
        i_ff = (p.k_load * w_ref * abs(w_ref) + p.inertia * w_dot) / p.k_torque
        u_ff = p.R_A * i_ff + p.k_emf * w_ref
        e = w - w_ref
        k1, k2, k3 = f.k_drive
        u_m = u_ff - k1 * (i_m - i_ff) - k2 * e - k3 * self.sigma
        self.sigma += f.ts * e
        return np.array([al_x + beta * nu_x, al_y + beta * nu_y, u_m])


class BSMController(TwinBackedController):
    """The slice-motor controller for the engine: compiled step plus its Python twin."""

    def __init__(self, form: BSMControllerForm):
        super().__init__(form, BSMControllerTwin(form))

    def c_binding(self, ffi, lib):
        f, p = self.form, self.form.params
        cfg = ffi.new("bsm_ctrl_config *")
        for name in ("mass", "k_s", "c_s", "k_i", "R", "L"):
            setattr(cfg, name, float(getattr(p, name)))
        cfg.ts = f.ts
        cfg.nxi = f.nxi
        cfg.n_omega = f.omega_grid.size
        arrays = {}
        off_tables = dict(zip(("Ac_off", "Bc_off", "Cc_off", "Dc_off"), f.tables(True)))
        for name in ("omega_grid", "Ac", "Bc", "Cc", "Dc", *off_tables):
            src = off_tables[name] if name in off_tables else getattr(f, name)
            arrays[name] = c_double_array(ffi, src)
            setattr(cfg, name, arrays[name])
        cfg.im_off_time = f.im_off_time
        cfg.k_drive = [float(v) for v in f.k_drive]
        cfg.drive_R_A, cfg.drive_k_emf, cfg.drive_k_torque = p.R_A, p.k_emf, p.k_torque
        cfg.drive_k_load, cfg.drive_inertia = p.k_load, p.inertia
        cfg.profile = f.speed_profile.code
        vals = list(f.speed_profile.values) + [0.0] * (4 - len(f.speed_profile.values))
        cfg.prof = vals
        state = ffi.new("bsm_ctrl_state *")
        lib.bsm_ctrl_reset(state)
        return self._descriptor(ffi, lib.bsm_ctrl_step, state, cfg), (cfg, state, arrays)

    def c_counters(self) -> dict:
        """Counters of the last compiled run."""
        if self._c_state is None:
            return {"speed_clamped_samples": self.twin.clamped}
        return {"speed_clamped_samples": int(self._c_state.clamped)}
