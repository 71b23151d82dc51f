"""Vold-Kalman order tracking: the amplitude and phase envelope of each order against time.

The second-generation filter (after Vold and Leuridan, SAE 931288, 1993) is a
least-squares problem over the whole record:
the data term ``|x - sum_k Re(c_k exp(j k phi))|^2`` plus ``r^2`` times the squared p-th
difference of every envelope. All orders are solved at once, so orders that cross or lie
close do not bias each other, and there is no phase lag. The normal equations are banded
(samples interleaved, bandwidth (p + 1) times the envelope components) and solved by a
banded Cholesky factorisation. For a slowly varying carrier the envelope's response to a
modulation at f is ``1 / (1 + (r^2 / w) (2 sin(pi f ts))^(2p))``, w the carrier's mean
square (1/2; 1 for order 0); ``r`` is set from the stated half-power bandwidth
(``tests/unit/test_vold_kalman.py`` measures it).

Use it to follow orders through a run-up or a speed cycle (plots against time and speed,
``analysis.order_plots``); the window numbers (amplitude, detection, attenuation, verdict)
come from ``analysis.order_tracking.order_amplitudes``, which uses exactly the window's
samples (see that module for why).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np
from scipy import linalg
from scipy.special import comb

from magbearing.analysis.order_tracking import (OrderTrackingError, _orders, _positive,
                                                _readonly, _vector)

VKF_MAX_UNKNOWNS = 1_500_000
"""Largest problem (samples times envelope components) solved at once."""


@dataclass(frozen=True)
class OrderTrack:
    """Envelopes of orders against time from the Vold-Kalman filter (``track_orders``).

    ``signal ~ sum_k Re(envelope_k(t) exp(j k phi(t))) + residual``.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times [s].
    phi : ndarray, shape (n,)
        Unwrapped rotor angle [rad].
    speed_hz : ndarray, shape (n,)
        Rotation frequency d phi/dt / (2 pi) [Hz].
    orders : tuple of int
        The tracked orders.
    envelopes : ndarray, shape (len(orders), n), complex
        Complex envelope of each order [signal unit]; ``abs`` is the amplitude, ``angle``
        the phase in ``A cos(k phi + phase)``.
    bandwidth_hz : ndarray, shape (n,)
        Half-power bandwidth of the envelope filter at each sample [Hz] (constant when
        stated in Hz, the stated fraction of the rotation frequency when per revolution).
    filter_order : int
        Order p of the difference the filter penalises (the envelope's response falls as
        frequency^(-2 p) above the bandwidth).
    residual : ndarray, shape (n,)
        Signal minus the tracked orders [signal unit].
    """

    t: np.ndarray
    phi: np.ndarray
    speed_hz: np.ndarray
    orders: tuple[int, ...]
    envelopes: np.ndarray
    bandwidth_hz: np.ndarray
    filter_order: int
    residual: np.ndarray

    def _row(self, order: int) -> np.ndarray:
        if order not in self.orders:
            raise OrderTrackingError("order", order, "is not tracked", f"one of {list(self.orders)}")
        return self.envelopes[self.orders.index(order)]

    def amplitude(self, order: int) -> np.ndarray:
        """Amplitude envelope of ``order`` at every sample [signal unit].

        Parameters
        ----------
        order : int
            A tracked order.

        Returns
        -------
        ndarray, shape (n,)
        """
        return np.abs(self._row(order))

    def phase(self, order: int) -> np.ndarray:
        """Phase of ``order`` at every sample [rad], ``signal ~ A cos(k phi + phase)``.

        Parameters
        ----------
        order : int
            A tracked order.

        Returns
        -------
        ndarray, shape (n,)
        """
        return np.angle(self._row(order))

    def window_amplitude(self, order: int, window=None) -> float:
        """RMS over an angle window of the amplitude envelope of ``order`` [signal unit].

        Parameters
        ----------
        order : int
            A tracked order.
        window : (float, float), optional
            (phi_start, phi_end) [rad]; default the whole record.

        Returns
        -------
        float
        """
        env = self._row(order)
        sel = (np.ones(self.phi.size, bool) if window is None else
               (self.phi >= window[0]) & (self.phi < window[1]))
        if sel.sum() < 2:
            raise OrderTrackingError("window", window, "holds fewer than 2 samples",
                                     "an angle interval inside the record")
        ph, a2 = self.phi[sel], np.abs(env[sel]) ** 2
        return float(np.sqrt(np.trapezoid(a2, ph) / (ph[-1] - ph[0])))


def _uniform_step(t: np.ndarray) -> float:
    dt = np.diff(t)
    ts = float(np.median(dt)) if dt.size else 0.0
    if not ts > 0 or np.max(np.abs(dt - ts)) > 1e-6 * ts:
        raise OrderTrackingError("t", f"steps {dt.min():.6g} .. {dt.max():.6g} s",
                                 "are not uniform", "equally spaced increasing sample times")
    return ts


def _vkf_bandwidth(speed_hz, ts, bandwidth_hz, bandwidth_per_rev) -> np.ndarray:
    if (bandwidth_hz is None) == (bandwidth_per_rev is None):
        raise OrderTrackingError("bandwidth", (bandwidth_hz, bandwidth_per_rev),
                                 "must be given once", "bandwidth_hz or bandwidth_per_rev")
    fs = 1.0 / ts
    if bandwidth_hz is not None:
        bw = _positive("bandwidth_hz", bandwidth_hz, f"0 < bandwidth_hz <= {fs / 4:g} Hz")
        if bw > fs / 4:
            raise OrderTrackingError("bandwidth_hz", bandwidth_hz, "is out of range",
                                     f"0 < bandwidth_hz <= {fs / 4:g} Hz (a quarter of the "
                                     "sample rate)")
        return np.full(speed_hz.size, bw)
    beta = _positive("bandwidth_per_rev", bandwidth_per_rev, "0 < bandwidth_per_rev <= 0.5")
    if beta > 0.5:
        raise OrderTrackingError("bandwidth_per_rev", bandwidth_per_rev, "is out of range",
                                 "0 < bandwidth_per_rev <= 0.5 (half the order spacing)")
    return np.clip(beta * np.abs(speed_hz), fs / speed_hz.size, fs / 4)


def _vkf_solve(x, phi, orders, bandwidth, ts, p) -> np.ndarray:
    """Envelopes (n, components) of the second-generation Vold-Kalman filter: minimise
    |x - sum_k (a_k cos k phi + b_k sin k phi)|^2 + sum r_l^2 |D^p (a_k, b_k)|_l^2, the
    weight r_l^2 set so the envelope's response 1 / (1 + (r^2 / w) (2 sin(pi f ts))^(2p))
    (w = 1/2 the carrier's mean square, 1 for order 0) is 1/sqrt(2) at the bandwidth f."""
    n = x.size
    carriers, weights = [], []
    for m in orders:
        if m == 0:
            carriers.append(np.ones(n)), weights.append(1.0)
        else:
            carriers += [np.cos(m * phi), np.sin(m * phi)]
            weights += [0.5, 0.5]
    G = np.stack(carriers, axis=1)
    q = G.shape[1]
    half = q * (p + 1) - 1
    ab = np.zeros((half + 1, n * q))              # upper band storage, ab[half + i - j, j]
    for i in range(q):
        for j in range(i, q):
            ab[half + i - j, j::q] += G[:, i] * G[:, j]
    centre = bandwidth[p // 2: p // 2 + n - p]
    eps = (2.0 * np.sin(np.pi * centre * ts)) ** (2 * p)
    diff = np.array([(-1.0) ** (p - k) * comb(p, k) for k in range(p + 1)])
    for i, w in enumerate(weights):
        r2 = w * (np.sqrt(2.0) - 1.0) / eps
        for s in range(p + 1):
            band = np.zeros(n - s)
            for k in range(p + 1 - s):
                band[k:k + n - p] += r2 * diff[k] * diff[k + s]
            ab[half - s * q, s * q + i::q] += band
    sol = linalg.solveh_banded(ab, (G * x[:, None]).reshape(-1), check_finite=False)
    return sol.reshape(n, q), G


def track_orders(signal, phi, t, orders: Iterable[int], *, bandwidth_hz: float | None = None,
                 bandwidth_per_rev: float | None = None, filter_order: int = 2) -> OrderTrack:
    """Track the amplitude and phase envelope of each order with a Vold-Kalman filter.

    All orders are estimated jointly (second-generation filter), so close orders and
    crossing orders do not bias each other; the filter has no phase lag (it is a
    least-squares smoother over the whole record). Give the bandwidth once, in Hz or as a
    fraction of the rotation frequency.

    Parameters
    ----------
    signal : array_like, shape (n,)
        The signal [any unit].
    phi : array_like, shape (n,)
        Unwrapped rotor angle [rad].
    t : array_like, shape (n,)
        Sample times, equally spaced [s].
    orders : iterable of int
        Orders to track (0 the constant component). Orders present in the signal but not
        tracked pass to the residual (and, within the bandwidth of a tracked order's
        frequency, into its envelope).
    bandwidth_hz : float, optional
        Half-power bandwidth of every envelope [Hz], up to a quarter of the sample rate.
    bandwidth_per_rev : float, optional
        Half-power bandwidth as a fraction of the instantaneous rotation frequency (0 to
        0.5; 0.1 follows changes over about ten revolutions).
    filter_order : int
        Order of the penalised difference (1 to 3; 2 leaves a linear trend unbiased).

    Returns
    -------
    OrderTrack
    """
    from threadpoolctl import threadpool_limits

    x = _vector("signal", signal)
    ph = _vector("phi", phi, x.size)
    tt = _vector("t", t, x.size)
    ks = _orders("orders", orders)
    if isinstance(filter_order, bool) or filter_order not in (1, 2, 3):
        raise OrderTrackingError("filter_order", filter_order, "is out of range", "1, 2 or 3")
    if x.size < 4 * (filter_order + 1):
        raise OrderTrackingError("signal", f"{x.size} samples", "is too short",
                                 f"at least {4 * (filter_order + 1)} samples")
    ts = _uniform_step(tt)
    unknowns = x.size * sum(1 if k == 0 else 2 for k in ks)
    if unknowns > VKF_MAX_UNKNOWNS:
        raise OrderTrackingError("signal", f"{x.size} samples x {len(ks)} orders",
                                 "is too large for one solve",
                                 f"samples x envelope components <= {VKF_MAX_UNKNOWNS}; "
                                 "decimate or split the record")
    speed = np.gradient(ph, tt) / (2 * np.pi)
    bw = _vkf_bandwidth(speed, ts, bandwidth_hz, bandwidth_per_rev)
    with threadpool_limits(1, user_api="blas"):
        sol, G = _vkf_solve(x, ph, ks, bw, ts, filter_order)
    env, j = [], 0
    for k in ks:
        if k == 0:
            env.append(sol[:, j] + 0j)
            j += 1
        else:
            env.append(sol[:, j] - 1j * sol[:, j + 1])
            j += 2
    residual = x - np.sum(G * sol, axis=1)
    return OrderTrack(t=_readonly(tt), phi=_readonly(ph), speed_hz=_readonly(speed), orders=ks,
                      envelopes=_readonly(np.array(env)), bandwidth_hz=_readonly(bw),
                      filter_order=int(filter_order), residual=_readonly(residual))
