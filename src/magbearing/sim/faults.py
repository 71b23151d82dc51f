"""Sensor and actuator faults over time windows, as both engines apply them.

A fault acts on one channel over the samples t_start <= t_k < t_end (k_start <= k <
k_end). The engines take a resolved table (:func:`resolve_faults`): sample windows,
channel indices and the values each kind needs, with the random or sparse parts (a noise
burst, spikes) drawn once per run into a per-sample ``series``, so that the Python twin
and the C loop (``_core/engine.c``) read the same numbers.

Sensor faults (``channel`` names one of the plant's outputs), in the unit of that output,
applied in list order to the reading after the sensor noise and before the ADC:

``dropout``      the reading is ``value``;
``bias``         ``bias`` is added (a step at t_start, removed at t_end);
``gain``         the reading is multiplied by ``gain``;
``spikes``       ``amplitude`` is added at single samples: every ``period`` from t_start,
                 or at the listed ``times`` (each at the first sample at or after it);
``noise_burst``  seeded white noise of ``std`` is added (``seed``: its own generator);
``delay``        the reading is the one of ``delay`` seconds earlier (rounded to whole
                 samples, >= 1; before the first sample: the first sample's reading);

and after the ADC:

``stuck``        the converted reading stays at the last value before the window (a window
                 starting at t = 0: the first reading).

Actuator faults (``channel`` names one of the plant's inputs) act on the input applied to
the plant (after saturation, DAC and the computation delay; the command the controller
asked for is logged unchanged), in list order:

``voltage_sag``  the channel's saturation limits are scaled by ``fraction`` (a finite limit
                 lo or hi becomes fraction * lo, fraction * hi: an amplifier whose supply
                 sagged);
``gain_drop``    the input is multiplied by ``gain``;
``coil_open``    the input is zero (what zero means is the kit's input: a coil voltage of
                 zero, a commanded coil current of zero).

The measured speed of a kit is one of its outputs, so its faults (dropout, glitch as a
spike, delay) are sensor faults on that channel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

# codes shared with magbearing.h (enum mb_fault_kind)
SENSOR_KINDS = {"dropout": 1, "bias": 2, "gain": 3, "spikes": 4, "noise_burst": 5, "delay": 6,
                "stuck": 7}
ACTUATOR_KINDS = {"voltage_sag": 11, "gain_drop": 12, "coil_open": 13}
KINDS = {**SENSOR_KINDS, **ACTUATOR_KINDS}
STUCK = SENSOR_KINDS["stuck"]
DELAY = SENSOR_KINDS["delay"]


class FaultError(ValueError):
    """A fault names no channel of the plant or cannot be placed on the sample grid."""


@dataclass(frozen=True)
class ResolvedFault:
    """One fault on the sample grid (what the engines read)."""

    kind: str
    code: int
    channel: int                 # output index (sensor) or input index (actuator)
    k_start: int                 # first sample of the window
    k_end: int                   # one past the last sample of the window
    value: float = 0.0           # dropout value, bias, gain, sag fraction
    series: np.ndarray | None = None   # (k_end - k_start,) added values: spikes, noise
    delay: int = 0               # delay in samples

    @property
    def sensor(self) -> bool:
        return self.code < 10


def first_sample_at(t: float, ts: float, n: int) -> int:
    """Index of the first sample t_k = k ts with t_k >= t (clamped to [0, n])."""
    if math.isinf(t):
        return n if t > 0 else 0
    k = math.ceil(t / ts - 1e-9)
    return min(max(k, 0), n)


def _channel(names: Sequence[str], name: str, where: str, what: str) -> int:
    if name not in names:
        raise FaultError(f"{where}.channel: {str(name)[:80]!r} is not {what} of the plant; "
                         f"allowed: one of {', '.join(repr(v) for v in names)}")
    return list(names).index(name)


def resolve_faults(specs: Sequence[Any], plant: Any, ts: float, n: int) -> tuple[ResolvedFault, ...]:
    """The faults ``specs`` (objects with ``kind``, ``channel``, ``t_start``, ``t_end`` and
    the attributes of their kind, as the scenario's ``[[faults]]`` entries) on the grid of
    ``n`` samples of ``ts`` seconds, for ``plant`` (its ``output_names``, ``input_names``)."""
    out = []
    for j, f in enumerate(specs):
        where = f"faults[{j}]"
        kind = f.kind
        if kind not in KINDS:
            raise FaultError(f"{where}.kind: {kind!r} is not a fault kind; allowed: one of "
                             + ", ".join(repr(k) for k in KINDS))
        sensor = kind in SENSOR_KINDS
        ch = (_channel(plant.output_names, f.channel, where, "an output") if sensor
              else _channel(plant.input_names, f.channel, where, "an input"))
        k0 = first_sample_at(float(f.t_start), ts, n)
        k1 = first_sample_at(float(f.t_end), ts, n)
        k1 = max(k1, k0)
        value, series, delay = 0.0, None, 0
        if kind == "dropout":
            value = float(f.value)
        elif kind == "bias":
            value = float(f.bias)
        elif kind in ("gain", "gain_drop"):
            value = float(f.gain)
        elif kind == "voltage_sag":
            value = float(f.fraction)
        elif kind == "noise_burst":
            series = np.random.default_rng(int(f.seed)).standard_normal(k1 - k0) * float(f.std)
        elif kind == "spikes":
            series = np.zeros(k1 - k0)
            period = getattr(f, "period", None)
            if period is not None and float(period) <= ts:
                hits = list(range(k0, k1))           # a spike at every sample
            elif period is not None:
                hits, j = [], 0
                while (k := first_sample_at(float(f.t_start) + j * float(period), ts, n)) < k1:
                    hits.append(k)
                    j += 1
            else:
                hits = [first_sample_at(float(t), ts, n) for t in f.times]
            for k in hits:
                if k0 <= k < k1:
                    series[k - k0] = float(f.amplitude)
        elif kind == "delay":
            delay = int(round(float(f.delay) / ts))
            if delay < 1:
                raise FaultError(f"{where}.delay: {f.delay!r} is shorter than half a sample; "
                                 f"allowed: a number >= {0.5 * ts:.6g} [s] (half the sample "
                                 "time)")
        out.append(ResolvedFault(kind=kind, code=KINDS[kind], channel=ch, k_start=k0,
                                 k_end=k1, value=value, series=series, delay=delay))
    return tuple(out)


# ----------------------------------------------------------------------------- Python twin
class FaultState:
    """What the faults remember during a run: the delay lines and the stuck values."""

    def __init__(self, faults: Sequence[ResolvedFault]) -> None:
        self.faults = tuple(faults)
        self.buffers = [np.full(f.delay + 1 if f.code == DELAY else 1, math.nan)
                        for f in self.faults]


def apply_sensor_faults(state: FaultState, k: int, y: np.ndarray, *, after_adc: bool) -> None:
    """Apply the sensor faults of sample ``k`` to the readings ``y`` in place: before the
    ADC every kind but ``stuck``, after it ``stuck`` (the C twin is ``sensor_faults``)."""
    for f, buf in zip(state.faults, state.buffers):
        if not f.sensor or (f.code == STUCK) != after_adc:
            continue
        on = f.k_start <= k < f.k_end
        c = f.channel
        if f.code == DELAY:
            m = f.delay + 1
            buf[k % m] = y[c]
            if on:
                y[c] = buf[(k - f.delay if k >= f.delay else 0) % m]
        elif f.code == STUCK:
            if on:
                if buf[0] != buf[0]:
                    buf[0] = y[c]
                y[c] = buf[0]
            else:
                buf[0] = y[c]
        elif not on:
            continue
        elif f.kind == "dropout":
            y[c] = f.value
        elif f.kind == "bias":
            y[c] = y[c] + f.value
        elif f.kind == "gain":
            y[c] = y[c] * f.value
        else:                                   # spikes, noise_burst
            y[c] = y[c] + f.series[k - f.k_start]


def apply_actuator_faults(state: FaultState, k: int, u_held: np.ndarray, lo: Sequence[float],
                          hi: Sequence[float]) -> np.ndarray:
    """The input applied to the plant on [t_k, t_k+1) from the held command ``u_held`` (the
    C twin is ``actuator_faults``)."""
    u = np.array(u_held, dtype=float)
    for f in state.faults:
        if f.sensor or not f.k_start <= k < f.k_end:
            continue
        c = f.channel
        if f.kind == "voltage_sag":
            a = lo[c] * f.value if math.isfinite(lo[c]) else lo[c]
            b = hi[c] * f.value if math.isfinite(hi[c]) else hi[c]
            u[c] = min(max(u[c], a), b)
        elif f.kind == "gain_drop":
            u[c] = u[c] * f.value
        else:                                   # coil_open
            u[c] = 0.0
    return u


# ----------------------------------------------------------------------------- C table
def c_fault_table(ffi: Any, faults: Sequence[ResolvedFault]) -> tuple[Any, list]:
    """The ``mb_fault`` array of the compiled engine and what must stay alive with it."""
    keep: list = []
    table = ffi.new("mb_fault[]", len(faults))
    for row, f in zip(table, faults):
        row.kind, row.channel = f.code, f.channel
        row.k_start, row.k_end = f.k_start, f.k_end
        row.value, row.delay = f.value, f.delay
        if f.series is not None and f.series.size:
            s = np.ascontiguousarray(f.series, dtype=float)
            keep.append(s)
            row.series = ffi.cast("double *", ffi.from_buffer(s))
        else:
            row.series = ffi.NULL
        buf = np.full(f.delay + 1 if f.code == DELAY else 1, math.nan)
        keep.append(buf)
        row.buffer = ffi.cast("double *", ffi.from_buffer(buf))
    keep.append(table)
    return table, keep
