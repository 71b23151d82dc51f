"""Sensitivity function of a slice-motor bearing axis after ISO 14839-3.

ISO 14839-3 (mechanical vibration, vibration of rotating machinery equipped with active
magnetic bearings, part 3: evaluation of stability margin) rates each controlled axis by
the peak of its sensitivity function |S| = |1 / (1 + G_o)|, G_o the open loop broken at
the controller output where a test engineer injects the excitation. Zones by the peak:
A below 3 (9.5 dB), B from 3 to 4 (12 dB), C from 4 to 5 (14 dB), D above 5.

Model: one axis of the sampled-data loop at c_s = 0 (the exact sampled axis, voltage held
over the sample, optional one-sample delay) with the discrete controller of the canonical
form at a given speed: y = [i, p] measured, a = (k_i i + k_s p) / m, and the voltage
u = R i + alpha_v v^ + beta nu (the linearizing feedback at c_s = 0). The excitation d is
added to u; S(z) = u_total / d = 1 / (1 - K(z) P(z)) with u_K = K y (positive feedback
convention of the canonical form).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from magbearing.plants.bsm.controller import BSMControllerForm
from magbearing.design.discretize import zoh

ZONE_LIMITS = ((3.0, "A"), (4.0, "B"), (5.0, "C"))


def iso_zone(peak: float) -> str:
    for limit, zone in ZONE_LIMITS:
        if peak < limit:
            return zone
    return "D"


@dataclass(frozen=True)
class SensitivityResult:
    freq_hz: np.ndarray
    magnitude: np.ndarray          # |S|
    peak: float
    peak_freq_hz: float
    zone: str
    stable: bool = True            # False: the closed loop is unstable, the peak means nothing

    @property
    def peak_db(self) -> float:
        return 20 * math.log10(self.peak)

    def summary(self) -> dict:
        return {"peak": self.peak, "peak_db": self.peak_db, "peak_freq_hz": self.peak_freq_hz,
                "zone": self.zone, "zone_limits": {"A": "< 3 (9.5 dB)", "B": "3 to 4",
                                                     "C": "4 to 5", "D": "> 5 (14 dB)"}}


def axis_loop_matrices(form: BSMControllerForm, omega: float, *, delay: bool = False):
    """(Phi, Gam, C) of the sampled axis (input u, outputs [i, p]) and (Ak, Bk, Ck, Dk) of
    the controller from [i, p] to u at the speed omega."""
    p = form.params
    A = np.array([[-p.R / p.L, 0.0, -p.k_i / p.L], [0.0, 0.0, 1.0],
                  [p.k_i / p.mass, p.k_s / p.mass, 0.0]])
    B = np.array([[1.0 / p.L], [0.0], [0.0]])
    Phi, Gam = zoh(A, B, form.ts)
    C = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    if delay:
        Phi = np.block([[Phi, Gam], [np.zeros((1, 4))]])
        Gam = np.vstack([np.zeros((3, 1)), [[1.0]]])
        C = np.hstack([C, np.zeros((2, 1))])
    Ac, Bc, Cc, Dc, _ = form.matrices_at(omega)
    M = np.array([[0.0, 1.0], [p.k_i / p.mass, p.k_s / p.mass]])      # [i, p] -> [p, a]
    beta = p.mass * p.L / p.k_i
    alpha_v = p.k_i - p.L * p.k_s / p.k_i
    out = np.array([[beta, alpha_v]])                                 # [nu, v^] -> u
    Ck = out @ Cc
    Dk = out @ Dc @ M + np.array([[p.R, 0.0]])
    return (Phi, Gam, C), (Ac, Bc @ M, Ck, Dk)


def _freq_response(A, B, C, D, z):
    n = A.shape[0]
    return C @ np.linalg.solve(z * np.eye(n) - A, B) + D


def bsm_axis_sensitivity(form: BSMControllerForm, omega: float, *, delay: bool = False,
                         freq_hz=None, points: int = 2000) -> SensitivityResult:
    """|S| of one axis on a grid up to half the sample rate."""
    (Phi, Gam, C), (Ak, Bk, Ck, Dk) = axis_loop_matrices(form, omega, delay=delay)
    ts = form.ts
    if freq_hz is None:
        freq_hz = np.geomspace(1.0, 0.5 / ts, points)
    mag = np.empty(len(freq_hz))
    for n, f in enumerate(freq_hz):
        z = np.exp(2j * math.pi * f * ts)
        P = _freq_response(Phi, Gam, C, np.zeros((2, 1)), z)
        K = _freq_response(Ak, Bk, Ck, Dk, z)
        mag[n] = abs(1.0 / (1.0 - (K @ P)[0, 0]))
    j = int(np.argmax(mag))
    return SensitivityResult(freq_hz=np.asarray(freq_hz), magnitude=mag, peak=float(mag[j]),
                             peak_freq_hz=float(freq_hz[j]), zone=iso_zone(float(mag[j])))


def measured_sensitivity(injection: np.ndarray, applied: np.ndarray, ts: float,
                         bins: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|S| at FFT bins from a periodic steady-state record: applied input over injection."""
    D = np.fft.rfft(injection)
    U = np.fft.rfft(applied)
    freqs = np.fft.rfftfreq(injection.size, ts)
    return freqs[bins], np.abs(U[bins] / D[bins])


def ems_loop_sensitivity(loop, gains, *, points: int = 2000) -> SensitivityResult:
    """|S| = |1 / (1 + L)| of one EMS-wheel loop (``design.ems_loops``: the discrete PID
    times the sampled plant with the force law refreshed at samples), up to half the
    sample rate; ``stable`` from the closed-loop poles."""
    from magbearing.plants.ems_wheel.loops import closed_loop_poles
    from magbearing.design.pid import pid_response

    w = np.geomspace(2 * math.pi * 0.1, math.pi / loop.ts * (1 - 1e-9), points)
    L = pid_response(gains, loop.ts, w) * loop.response(w)
    mag = np.abs(1.0 / (1.0 + L))
    j = int(np.argmax(mag))
    stable = bool(np.all(np.abs(closed_loop_poles(loop, gains)) < 1.0))
    return SensitivityResult(freq_hz=w / (2 * math.pi), magnitude=mag, peak=float(mag[j]),
                             peak_freq_hz=float(w[j] / (2 * math.pi)),
                             zone=iso_zone(float(mag[j])) if stable else "unstable", stable=stable)
