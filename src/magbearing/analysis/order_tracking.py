"""Order tracking: the amplitude of each multiple (order) of the rotation, driven by the
measured rotor angle, while the speed varies.

Two estimators, each where it serves:

- ``order_amplitudes``: one amplitude per order over an angle window, for the window
  numbers (attenuation, detection, verdicts). A joint least-squares fit, on the samples of
  the window, of every model order k (the asked ones, all integer orders from 0 to one
  above the highest asked, and any further integer order found in the residual) as
  ``Re(c_k(u) exp(j k phi))``, each complex envelope ``c_k`` a Legendre polynomial in the
  normalised angle u of the window (-1 to 1). The degrees of the envelopes are raised, first all together, then
  order by order, where the next one or two degrees lower the residual significantly (F
  test), and not where the new columns are nearly collinear with the chosen ones
  (``MIN_TOLERANCE``); a backward step then drops a degree whose removal is not
  significant. The amplitude is the RMS of ``|c_k|`` over the window's angle,
  ``sqrt((1/2) * integral |c_k(u)|^2 du)``, exact from the Legendre coefficients.
- ``track_orders``: the envelope of each order against time, for plots and for following an
  order through a run-up: a Vold-Kalman order-tracking filter (second generation: a joint
  least-squares problem over the whole record, data term plus ``r^2`` times the squared
  p-th difference of each envelope), with its half-power bandwidth stated in Hz or per
  revolution.

Why not one method for both (``scripts/order_tracking_table.py``, table in
``docs/order-tracking.md``). The hard case is a large order whose amplitude follows the
speed next to orders the controller has cancelled to 1e-5 of it, over a short window (the
internal model on {1, 3} against {1, 2, 3} under the heartbeat speed, 50 +- 7 Hz at 1.2 Hz,
3.4 revolutions). Over that window the constant-amplitude fit (and the old speed-polynomial
envelope, whose degree is 0 there) reports harmonics 1 and 3 about 30 dB high: the large
order's modulation leaks. Computed order tracking (resampling at equal angle steps, then an
FFT over whole revolutions) has the same leak, a window taper does not remove it at 1e-5,
and per-revolution estimates have one order of resolution. The Vold-Kalman filter does not
leak (its envelopes are band-limited far below the order spacing) but its envelope near a
time t is a weighted mean over about 1/bandwidth around t, so its numbers over a short
window use samples outside the window and its noise statistics are those of a smoother. The
window fit uses exactly the window's samples, its noise propagates in closed form (the
detection test's floor), and with the envelope degree chosen by the data it meets the
leakage-free reference within a fraction of a dB from 2 to 40 revolutions.

Signals are in any unit (the amplitudes are in the signal's unit); the angle ``phi`` is the
unwrapped rotor angle in rad, ``t`` in s. Order 0 is the constant component.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np
from numpy.polynomial import legendre
from scipy import linalg, stats

DEGREE_MAX = 24
"""Highest Legendre degree of an envelope over a window."""
MIN_TOLERANCE = 1e-3
"""A new envelope column whose part not explained by the chosen columns is below this
fraction of its norm is collinear with them and refused."""
TIE_FRACTION = 0.9
"""Envelope degrees that lower the residual by this fraction of what the best one (per
coefficient) does, or more, go to the order of the largest amplitude."""
DEGREE_SIGNIFICANCE = 1e-3
"""A higher envelope degree is taken when it lowers the residual at this significance."""
SEARCH_FALSE_ALARM = 1e-3
"""False-alarm probability at which an integer order found in the residual joins the model."""
SEARCH_MIN_RELATIVE = 1e-9
"""An order found in the residual joins the model only above this fraction of the largest
fitted amplitude (below it its leak is under the fit's rounding)."""
SEARCH_ROUNDS = 3
"""Rounds of the residual search for orders outside the model."""
MAX_WINDOW_REVOLUTIONS = 40.0
"""A longer window is fitted in equal parts of at most this length [revolutions]."""
MIN_PROBES = 32
"""Probes of the residual's spectrum (between the orders) that set the local noise level."""
MIN_REVOLUTIONS = 1.0
"""Shortest window [revolutions]."""


class OrderTrackingError(ValueError):
    """Bad input to order tracking: one line naming the field, the value and what is allowed."""

    def __init__(self, field: str, value, reason: str, allowed: str) -> None:
        self.field, self.value = field, value
        super().__init__(f"{field}: {value!r} {reason}; allowed: {allowed}")


def _vector(name: str, value, size: int | None = None) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 1:
        raise OrderTrackingError(name, f"shape {arr.shape}", "is not one-dimensional",
                                 "a 1-D array of samples")
    if size is not None and arr.size != size:
        raise OrderTrackingError(name, f"{arr.size} samples", f"differs from the signal's {size}",
                                 "as many samples as the signal")
    if not np.all(np.isfinite(arr)):
        bad = int(np.nonzero(~np.isfinite(arr))[0][0])
        raise OrderTrackingError(f"{name}[{bad}]", float(arr[bad]), "is not finite",
                                 "finite numbers")
    return arr


def _orders(name: str, orders: Iterable[int]) -> tuple[int, ...]:
    try:
        raw = list(orders)
    except TypeError:
        raise OrderTrackingError(name, orders, "is not a list", "a list of integers >= 0") from None
    out = []
    for k in raw:
        if isinstance(k, bool) or not float(k) == int(k) or int(k) < 0:
            raise OrderTrackingError(name, raw, f"holds {k!r}", "integers >= 0")
        out.append(int(k))
    if not out:
        raise OrderTrackingError(name, raw, "is empty", "at least one order")
    return tuple(sorted(set(out)))


def _positive(name: str, value, allowed: str = "a number > 0") -> float:
    v = float(value)
    if not (np.isfinite(v) and v > 0):
        raise OrderTrackingError(name, value, "is out of range", allowed)
    return v


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr = np.array(arr)
    arr.setflags(write=False)
    return arr


# --------------------------------------------------------------------------- window fit


@dataclass(frozen=True)
class OrderAmplitudes:
    """Amplitudes of the asked orders over one angle window (``order_amplitudes``).

    Attributes
    ----------
    orders : tuple of int
        The asked orders.
    amplitude : dict
        Order -> RMS over the window's angle of the envelope ``|c_k|`` [signal unit]; for a
        constant amplitude A it is A, for order 0 the RMS of the constant component.
    phase : dict
        Order -> phase [rad] of the window-mean envelope, ``signal ~ A cos(k phi + phase)``.
    phi_window : tuple of float
        The window's angle (start, end) [rad].
    revolutions : float
        Length of the window [revolutions].
    samples : int
        Samples in the window.
    envelope_degree : dict
        Model order -> Legendre degree of its envelope over the window.
    model_orders : tuple of int
        Orders fitted jointly (the asked ones and the guards).
    condition_number : float
        Condition number of the regression.
    statistic : dict
        Order -> the order's share of the fit's sum of squares (the increase of the
        residual's sum of squares were the order left out) [signal unit^2].
    dof : dict
        Order -> coefficients of the order's envelope (2 (degree + 1); degree + 1 for 0).
    noise_gain : dict
        Order -> expected squared amplitude this estimator reports for white noise of unit
        variance and no signal (``amplitude^2 = noise_gain * variance`` on average).
    noise_variance : dict
        Order -> variance of white noise [signal unit^2] with the residual's spectral level
        near the order (probes of the residual between the orders).
    noise_dof : dict
        Order -> degrees of freedom of that noise level (2 per probe).
    model_leak : dict
        Order -> how much the order's amplitude moves were the other orders' envelopes one
        degree higher [signal unit] (root sum of squares over the other orders): the leak
        the envelope model leaves uncertain.
    residual_rms : float
        RMS of the fit's residual over the window [signal unit].
    subwindows : int
        Equal parts the window was fitted in (windows longer than
        ``MAX_WINDOW_REVOLUTIONS``); amplitudes and noise gains combine as angle means of
        the squares, statistics and dof add.
    """

    orders: tuple[int, ...]
    amplitude: dict
    phase: dict
    phi_window: tuple[float, float]
    revolutions: float
    samples: int
    envelope_degree: dict
    model_orders: tuple[int, ...]
    condition_number: float
    statistic: dict
    dof: dict
    noise_gain: dict
    noise_variance: dict
    noise_dof: dict
    model_leak: dict
    residual_rms: float
    subwindows: int


@dataclass(frozen=True)
class _Fit:
    model: tuple[int, ...]
    degree: dict               # order -> Legendre degree of its envelope
    columns: dict              # order -> indices into coef, by degree (cos, sin per degree)
    coef: np.ndarray
    cov: np.ndarray            # (X^T X)^-1 of the chosen columns
    residual: np.ndarray
    condition: float
    shifts: dict               # order -> coefficient change were its envelope a degree higher


def _design(u: np.ndarray, phi: np.ndarray, model: tuple[int, ...], degree: int):
    """Columns of every order up to ``degree``, and (order, degree) -> column indices."""
    basis = legendre.legvander(u, degree)
    blocks, where, j = [], {}, 0
    for d in range(degree + 1):
        for m in model:
            car = [np.ones_like(phi)] if m == 0 else [np.cos(m * phi), np.sin(m * phi)]
            blocks += [basis[:, d] * c for c in car]
            where[(m, d)] = list(range(j, j + len(car)))
            j += len(car)
    return np.stack(blocks, axis=1), where


def _fit(x: np.ndarray, u: np.ndarray, phi: np.ndarray, model: tuple[int, ...],
         max_degree: int, revolutions: float) -> _Fit:
    """Joint fit, each order's envelope degree chosen by the data (module docstring)."""
    q = sum(1 if m == 0 else 2 for m in model)
    cap = int(min(max_degree, DEGREE_MAX, max(2, np.ceil(2 * revolutions)),
                  max(0, (x.size - 8) // q - 1)))
    X, where = _design(u, phi, model, cap)
    P = X.shape[1]
    aug = linalg.qr(np.column_stack([X, x]), mode="r")[0]    # R of [X | x]: R, Q^T x, rest
    Rf, z = aug[:P, :P], aug[:P, P]
    outside = float(aug[P, P] ** 2) if aug.shape[0] > P else 0.0
    degree = _select_degrees(Rf, z, outside, x.size, model, cap, where)
    degree = _prune_degrees(Rf, z, outside, x.size, model, degree, where)
    sel = [c for m in model for d in range(degree[m] + 1) for c in where[(m, d)]]
    Xs = X[:, sel]
    scale = np.linalg.norm(Xs, axis=0)
    Qs, Rs = linalg.qr(Xs / scale, mode="economic")
    coef = linalg.solve_triangular(Rs, Qs.T @ x) / scale
    rinv = linalg.solve_triangular(Rs, np.eye(len(sel)))
    cov = (rinv @ rinv.T) / np.outer(scale, scale)
    pos = {c: i for i, c in enumerate(sel)}
    columns = {m: [pos[c] for d in range(degree[m] + 1) for c in where[(m, d)]] for m in model}
    shifts = _next_degree_shifts(Rf, z, sel, coef, cov, degree, cap, where)
    return _Fit(model, degree, columns, coef, cov, x - Xs @ coef, float(np.linalg.cond(Rs)),
                shifts)


def _next_degree_shifts(Rf, z, sel, coef, cov, degree, cap, where) -> dict:
    """Order m -> the change of every coefficient were m's envelope one degree higher (in
    the compressed problem): how much each estimate depends on where m's envelope was cut.
    Orders at the degree cap, or whose next degree is collinear, are left out."""
    A = Rf[:, sel]
    resid = z - A @ coef
    out = {}
    for m, d in degree.items():
        if d >= cap:
            continue
        Z = Rf[:, where[(m, d + 1)]]
        AZ = A.T @ Z
        S = Z.T @ Z - AZ.T @ cov @ AZ
        norms = np.sqrt(np.diag(Z.T @ Z))
        if np.min(np.linalg.eigvalsh(S / np.outer(norms, norms))) < MIN_TOLERANCE ** 2:
            continue
        gamma = np.linalg.solve(S, Z.T @ resid)
        out[m] = -(cov @ (AZ @ gamma))
    return out


def _orthogonalize(cols: np.ndarray, basis: np.ndarray) -> np.ndarray:
    for _ in range(2):
        cols = cols - basis @ (basis.T @ cols)
    return cols


def _select_degrees(Rf, z, outside, n, model, cap, where) -> dict:
    """Forward selection in the compressed problem (R of the full design, Q^T x): from
    degree 0, raise the degree of every order together while the next one or two degrees
    lower the residual significantly (F test at ``DEGREE_SIGNIFICANCE``), then order by
    order (the one whose next degrees lower it most per coefficient; where others lower
    it by ``TIE_FRACTION`` of that or more, the largest order), in both stages only
    while the new columns are not nearly collinear with the chosen ones (tolerance below
    ``MIN_TOLERANCE``)."""
    unit = Rf / np.linalg.norm(Rf, axis=0)
    start = [c for m in model for c in where[(m, 0)]]
    basis, _ = np.linalg.qr(unit[:, start])
    resid = z - basis @ (basis.T @ z)
    degree = {m: 0 for m in model}
    while degree[model[0]] < cap:                 # first every order together
        d = degree[model[0]]
        cand = _orthogonalize(unit[:, [c for k in range(d + 1, min(cap, d + 2) + 1)
                                       for m in model for c in where[(m, k)]]], basis)
        option = _next_degrees(cand, len(start), resid, outside, n, basis.shape[1])
        if not option or option[0] <= 0:
            break
        q, _ = np.linalg.qr(_orthogonalize(cand[:, :option[1] * len(start)], basis))
        basis = np.hstack([basis, q])
        resid = resid - q @ (q.T @ resid)
        degree = {m: d + option[1] for m in model}

    def candidate(m):
        cols = [c for d in range(degree[m] + 1, min(cap, degree[m] + 2) + 1) for c in where[(m, d)]]
        return _orthogonalize(unit[:, cols], basis) if cols else None

    size = _start_amplitudes(Rf, z, model, where)
    pending = {m: candidate(m) for m in sorted(model, key=lambda m: -size[m])}
    while True:
        options = {}
        for m, cand in list(pending.items()):
            option = _next_degrees(cand, len(where[(m, 0)]), resid, outside, n, basis.shape[1])
            if option is None:
                del pending[m]
            elif option[0] > 0:
                options[m] = option
        if not options:
            return degree
        best = max(options, key=lambda m: options[m][0])
        total = {m: o[0] * o[1] * len(where[(m, 0)]) for m, o in options.items()}
        m = max((m for m in options if total[m] >= TIE_FRACTION * total[best]),
                key=lambda m: size[m])
        look = options[m][1]
        width = look * len(where[(m, 0)])
        q, _ = np.linalg.qr(_orthogonalize(pending[m][:, :width], basis))
        basis = np.hstack([basis, q])
        resid = resid - q @ (q.T @ resid)
        degree[m] += look
        for o in pending:
            pending[o] = pending[o] - q @ (q.T @ pending[o])
        pending[m] = candidate(m) if degree[m] < cap else None
        if pending[m] is None:
            del pending[m]


def _start_amplitudes(Rf, z, model, where) -> dict:
    """Order -> amplitude of the constant-envelope fit (ranks the orders: an envelope misfit
    that two orders explain about as well belongs to the larger)."""
    start = [c for m in model for c in where[(m, 0)]]
    coef = np.linalg.lstsq(Rf[:, start], z, rcond=None)[0]
    out, j = {}, 0
    for m in model:
        w = len(where[(m, 0)])
        out[m] = float(np.linalg.norm(coef[j:j + w]))
        j += w
    return out


def _prune_degrees(Rf, z, outside, n, model, degree, where) -> dict:
    """Backward step after the forward selection: drop an order's highest degree while its
    removal does not raise the residual significantly (an envelope degree taken early can
    become superfluous once a neighbour's is raised)."""
    def rss(deg):
        cols = [c for m in model for d in range(deg[m] + 1) for c in where[(m, d)]]
        q, _ = np.linalg.qr(Rf[:, cols])
        return outside + float(np.sum((z - q @ (q.T @ z)) ** 2)), len(cols)

    degree = dict(degree)
    while True:
        full, p = rss(degree)
        worst = None
        for m in model:
            if degree[m] == 0:
                continue
            fewer = {**degree, m: degree[m] - 1}
            low, q = rss(fewer)
            if not _significantly_better(low, full, p - q, n - p):
                gain = (low - full) / (p - q)
                if worst is None or gain < worst[0]:
                    worst = (gain, m)
        if worst is None:
            return degree
        degree[worst[1]] -= 1


def _next_degrees(cand, width, resid, outside, n, p):
    """(gain per coefficient, degrees added) of raising an order's envelope degree by one,
    else by two (``cand``: their columns, orthogonal to the chosen ones), when significant;
    gain 0 when neither is; None when no higher degree can be taken (collinear)."""
    rss = float(resid @ resid) + outside
    for look in (1, 2):
        k = look * width
        if cand is None or cand.shape[1] < k:
            break
        q, r = np.linalg.qr(cand[:, :k])
        if np.min(np.abs(np.diag(r))) < MIN_TOLERANCE:
            return None if look == 1 else (0.0, 0)
        gain = float(np.sum((q.T @ resid) ** 2))
        if _significantly_better(rss, rss - gain, k, n - p - k):
            return gain / k, look
    return 0.0, 0


def _significantly_better(rss_low: float, rss_high: float, extra: int, dof: int) -> bool:
    if dof <= 0 or extra <= 0:
        return False
    if rss_high <= 0.0:
        return rss_low > 0.0
    f = ((rss_low - rss_high) / extra) / (rss_high / dof)
    return bool(stats.f.sf(f, extra, dof) < DEGREE_SIGNIFICANCE)


def _order_numbers(fit: _Fit, order: int) -> tuple[float, float, float, float, int, float]:
    """(amplitude, phase, statistic, noise gain, dof, model leak) of one order of a fit."""
    idx = np.array(fit.columns[order])
    beta = fit.coef[idx]
    weight = np.repeat(1.0 / (2 * np.arange(fit.degree[order] + 1) + 1), 1 if order == 0 else 2)
    amp = float(np.sqrt(np.sum(weight * beta ** 2)))
    leak = float(np.sqrt(sum(np.sum(weight * shift[idx] ** 2)
                             for m, shift in fit.shifts.items() if m != order)))
    cov = fit.cov[np.ix_(idx, idx)]
    statistic = float(beta @ np.linalg.solve(cov, beta))
    gain = float(np.sum(weight * np.diag(cov)))
    if order == 0:
        phase = 0.0 if beta[0] >= 0 else float(np.pi)
    else:
        phase = float(np.angle(beta[0] - 1j * beta[1]))
    return amp, phase, statistic, gain, idx.size, leak


def _residual_power(residual: np.ndarray, phi: np.ndarray, orders: np.ndarray) -> np.ndarray:
    """|sum_n r_n exp(-j o phi_n)|^2 / n at the orders o: for white noise of variance s^2
    its mean is s^2 at every o. Orders on a uniform grid are evaluated in blocks by
    multiplying one exponential per block with the powers of the grid step."""
    out = np.empty(orders.size)
    n = phi.size
    ph = phi - phi[0]
    uniform = orders.size > 2 and np.allclose(np.diff(orders), orders[1] - orders[0], rtol=1e-9)
    if not uniform:
        for i, o in enumerate(orders):
            out[i] = abs(np.exp(-1j * o * ph) @ residual) ** 2 / n
        return out
    block = 32
    powers = np.exp(-1j * np.outer(np.arange(block) * (orders[1] - orders[0]), ph))
    for i in range(0, orders.size, block):
        k = min(block, orders.size - i)
        e = powers[:k] * np.exp(-1j * orders[i] * ph)[None, :]
        out[i:i + k] = np.abs(e @ residual) ** 2 / n
    return out


def _probe_grid(fit: _Fit, revolutions: float, top_order: float) -> np.ndarray:
    """A grid of orders of step 1/revolutions and the mask of those between the orders:
    clear of every integer order by the envelope's half-band around a model order, by one
    bin around the others."""
    step = 1.0 / revolutions
    grid = np.arange(0.5 * step, top_order, step)
    ints = np.arange(0, int(np.ceil(top_order)) + 1)
    guard = np.array([(fit.degree[m] + 2) * 0.5 * step if m in fit.degree else step
                      for m in ints])
    dist = np.abs(grid[:, None] - ints[None, :])
    return grid, np.all(dist >= guard[None, :], axis=1)


def _noise_levels(fit: _Fit, phi: np.ndarray, revolutions: float, nyquist: float,
                  targets: Iterable[int]) -> dict[int, tuple[float, int]]:
    """Order -> (noise variance near it, its dof) from the residual's probes; the residual's
    variance over its dof where too few probes exist."""
    top = min(0.8 * nyquist, 2.0 * max(fit.model) + 4.0)
    grid, clear = _probe_grid(fit, revolutions, top)
    n, p = phi.size, fit.coef.size
    if clear.sum() < 4:
        var = float(np.sum(fit.residual ** 2)) / max(1, n - p)
        return {k: (var, max(1, n - p)) for k in targets}
    power = _residual_power(fit.residual, phi, grid)[clear]
    probes = grid[clear]
    out = {}
    for k in targets:
        dist = np.abs(probes - k)
        near = np.argsort(dist, kind="stable")[:MIN_PROBES]
        near = np.union1d(near, np.nonzero(dist <= 1.0)[0])
        out[k] = (float(np.mean(power[near])), 2 * int(near.size))
    return out


def _search_outside(fit: _Fit, phi: np.ndarray, revolutions: float, nyquist: float) -> list[int]:
    """Integer orders above the model that the residual holds above its local noise and
    above ``SEARCH_MIN_RELATIVE`` of the largest fitted order."""
    top = int(min(0.8 * nyquist, 2 * max(fit.model) + 4))
    cand = list(range(max(fit.model) + 1, top + 1))
    if not cand:
        return []
    levels = _noise_levels(fit, phi, revolutions, nyquist, cand)
    power = _residual_power(fit.residual, phi, np.array(cand, float))
    largest = max(_order_numbers(fit, m)[0] for m in fit.model)
    least = phi.size * (SEARCH_MIN_RELATIVE * largest) ** 2 / 4.0   # n A^2 / 4 of order A
    found = []
    for m, pw in zip(cand, power):
        var, dof = levels[m]
        if pw > least and (var == 0.0 or stats.f.sf(pw / var, 2, dof) < SEARCH_FALSE_ALARM):
            found.append(m)
    return found


def _window_samples(signal, phi, window) -> tuple[np.ndarray, np.ndarray, float, float]:
    x = _vector("signal", signal)
    ph = _vector("phi", phi, x.size)
    if x.size < 16:
        raise OrderTrackingError("signal", f"{x.size} samples", "is too short", "at least 16 samples")
    if window is None:
        lo, hi = float(ph[0]), float(ph[-1])
        if not hi > lo:
            raise OrderTrackingError("phi", f"{lo:.6g} .. {hi:.6g} rad", "does not increase",
                                     "the unwrapped rotor angle, increasing over the record")
        sel = np.ones(x.size, bool)
    else:
        lo, hi = (float(w) for w in window)
        if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
            raise OrderTrackingError("window", window, "is not an increasing angle interval",
                                     "(phi_start, phi_end) in rad with phi_end > phi_start")
        sel = (ph >= lo) & (ph < hi)
    revs = (hi - lo) / (2 * np.pi)
    if revs < MIN_REVOLUTIONS:
        raise OrderTrackingError("window", f"{revs:.3g} revolutions", "is too short",
                                 f"at least {MIN_REVOLUTIONS:g} revolution")
    if sel.sum() < 16:
        raise OrderTrackingError("window", window, f"holds {int(sel.sum())} samples",
                                 "at least 16 samples of the record")
    return x[sel], ph[sel], lo, hi


def order_amplitudes(signal, phi, orders: Iterable[int], *, window=None,
                     model_orders: Iterable[int] | None = None,
                     max_degree: int = DEGREE_MAX) -> OrderAmplitudes:
    """Amplitude and phase of each asked order over one angle window, free of leakage.

    Parameters
    ----------
    signal : array_like, shape (n,)
        The signal [any unit; the amplitudes come in it].
    phi : array_like, shape (n,)
        Unwrapped rotor angle at the signal's samples [rad].
    orders : iterable of int
        Orders to report (multiples of the rotation; 0 is the constant component).
    window : (float, float), optional
        Angle window (phi_start, phi_end) [rad]; samples with phi_start <= phi < phi_end.
        Default: the whole record. At least ``MIN_REVOLUTIONS`` long.
    model_orders : iterable of int, optional
        Orders fitted jointly besides the asked ones. Default: every integer order from 0 to
        one above the highest asked, and any higher integer order the residual holds above
        its noise (searched up to twice the highest model order plus 4, below the angular
        Nyquist order).
    max_degree : int
        Highest Legendre degree of the envelopes (0: constant amplitudes over the window).

    Returns
    -------
    OrderAmplitudes
        Amplitudes, phases and the fit's noise statistics (for ``detect_orders``).
    """
    from threadpoolctl import threadpool_limits

    asked = _orders("orders", orders)
    if isinstance(max_degree, bool) or int(max_degree) != max_degree or max_degree < 0:
        raise OrderTrackingError("max_degree", max_degree, "is out of range", "an integer >= 0")
    x, ph, lo, hi = _window_samples(signal, phi, window)
    revs = (hi - lo) / (2 * np.pi)
    steps = np.abs(np.diff(ph))
    nyquist = np.pi / float(steps.max()) if steps.size and steps.max() > 0 else 1.0
    if max(asked) >= nyquist:
        raise OrderTrackingError("orders", max(asked), "is above the angular Nyquist order "
                                 f"{nyquist:.3g} of the sampling", "orders below it")
    if model_orders is None:
        guard = max(asked) + 1
        model = tuple(sorted(set(asked) | set(range(guard + 1 if guard < nyquist else guard))))
    else:
        model = tuple(sorted(set(asked) | set(_orders("model_orders", model_orders))))
        if max(model) >= nyquist:
            raise OrderTrackingError("model_orders", max(model), "is above the angular "
                                     f"Nyquist order {nyquist:.3g} of the sampling",
                                     "orders below it")
    parts = int(np.ceil(revs / MAX_WINDOW_REVOLUTIONS))
    edges = lo + (hi - lo) * np.arange(parts + 1) / parts
    with threadpool_limits(1, user_api="blas"):     # small matrices: one thread is fastest
        fits = [_sub_window(x, ph, a, b, asked, model, model_orders is None, int(max_degree),
                            nyquist) for a, b in zip(edges[:-1], edges[1:])]
    return _combine(asked, fits, (lo, hi), revs, int(x.size))


def _sub_window(x, ph, lo, hi, asked, model, search, max_degree, nyquist):
    """(fit, {order: (amplitude, phase, statistic, noise gain, dof, leak)}, {order: noise})
    of one sub-window."""
    sel = (ph >= lo) & (ph < hi)
    x, ph = x[sel], ph[sel]
    revs = (hi - lo) / (2 * np.pi)
    u = 2.0 * (ph - lo) / (hi - lo) - 1.0
    fit = _fit(x, u, ph, model, max_degree, revs)
    for _ in range(SEARCH_ROUNDS if search else 0):
        extra = _search_outside(fit, ph, revs, nyquist)
        if not extra:
            break
        fit = _fit(x, u, ph, tuple(sorted(set(fit.model) | set(extra))), max_degree, revs)
    return (fit, {k: _order_numbers(fit, k) for k in asked},
            _noise_levels(fit, ph, revs, nyquist, asked))


def _combine(asked, fits, window, revs, samples) -> OrderAmplitudes:
    """One window's numbers from equal sub-windows: squared amplitudes and noise gains are
    means over the angle, statistics and dof add, noise variances pool by their dof."""
    w = 1.0 / len(fits)
    amp, phase, stat, dof, gain, var, vdof, leak = {}, {}, {}, {}, {}, {}, {}, {}
    for k in asked:
        nums = [f[1][k] for f in fits]
        noise = [f[2][k] for f in fits]
        amp[k] = float(np.sqrt(w * sum(v[0] ** 2 for v in nums)))
        phase[k] = float(np.angle(sum(v[0] * np.exp(1j * v[1]) for v in nums)))
        stat[k] = float(sum(v[2] for v in nums))
        gain[k] = float(w * sum(v[3] for v in nums))
        leak[k] = float(np.sqrt(w * sum(v[5] ** 2 for v in nums)))
        dof[k] = int(sum(v[4] for v in nums))
        vdof[k] = int(sum(d for _, d in noise))
        var[k] = float(sum(v * d for v, d in noise) / vdof[k])
    model = tuple(sorted(set().union(*(f[0].model for f in fits))))
    degree = {m: max(f[0].degree.get(m, 0) for f in fits) for m in model}
    resid = np.concatenate([f[0].residual for f in fits])
    return OrderAmplitudes(
        orders=asked, amplitude=amp, phase=phase, phi_window=window, revolutions=revs,
        samples=samples, envelope_degree=degree, model_orders=model,
        condition_number=max(f[0].condition for f in fits), statistic=stat, dof=dof,
        noise_gain=gain, noise_variance=var, noise_dof=vdof, model_leak=leak,
        residual_rms=float(np.sqrt(np.mean(resid ** 2))), subwindows=len(fits))
