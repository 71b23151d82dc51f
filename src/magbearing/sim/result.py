"""Immutable simulation results: arrays, signal names and units, and the run status."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

# the engine's own words; a plant's event adds its own (``Plant.event_status``)
ENGINE_STATUSES = ("completed", "diverged")
STATUS_WORD = re.compile(r"^[a-z][a-z_]{0,31}$")


@dataclass(frozen=True)
class Signals:
    """A labelled block of sampled signals: ``data[k, j]`` is signal ``names[j]`` at ``t[k]``."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    data: np.ndarray

    def _index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"signal {name!r}; available: {', '.join(self.names)}") from None

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, self._index(name)]

    def unit(self, name: str) -> str:
        return self.units[self._index(name)]


@dataclass(frozen=True)
class SimResult:
    """What a sampled-data run produced.

    ``t[k]`` are the control sample instants t_k = k*Ts (s). ``states`` holds the plant
    state x(t_k) (before the sample's update), ``measured`` the sensor values the
    controller read at t_k (after noise and ADC), ``commands`` the controller output
    computed at t_k (after DAC and saturation), ``applied`` the input actually held on
    [t_k, t_k+1) (equal to ``commands`` without computation delay).
    """

    t: np.ndarray
    states: Signals
    measured: Signals
    commands: Signals
    applied: Signals
    status: str
    t_end: float
    message: str = ""
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not STATUS_WORD.match(str(self.status)):
            raise ValueError(f"status: {self.status!r}; allowed: a lower-case word such as "
                             f"{', '.join(ENGINE_STATUSES)} or a plant's event status")

    @property
    def completed(self) -> bool:
        return self.status == "completed"

    def to_xarray(self):
        """An ``xarray.Dataset``: coordinate ``t`` [s], one variable ``<group>__<name>`` per
        signal with ``units`` and ``group`` attributes; status, t_end, message as dataset
        attributes (:mod:`magbearing.sim.formats`)."""
        from magbearing.sim.formats import to_xarray

        return to_xarray(self)

    def to_pandas(self):
        """A ``pandas.DataFrame`` indexed by ``t`` [s], one column ``<group>__<name>`` per
        signal; units, status, t_end, message in ``DataFrame.attrs``
        (:mod:`magbearing.sim.formats`)."""
        from magbearing.sim.formats import to_pandas

        return to_pandas(self)

    def save_npz(self, path: str | Path) -> Path:
        """Write every signal with its name and unit to a compressed npz file."""
        path = Path(path)
        arrays: dict[str, Any] = {"t": self.t}
        names, units = ["t"], ["s"]
        for group_name in ("states", "measured", "commands", "applied"):
            group: Signals = getattr(self, group_name)
            for j, (n, u) in enumerate(zip(group.names, group.units)):
                key = f"{group_name}/{n}"
                arrays[key] = group.data[:, j]
                names.append(key)
                units.append(u)
        arrays["signal_names"] = np.array(names)
        arrays["signal_units"] = np.array(units)
        arrays["meta"] = np.array(json.dumps({"status": self.status, "t_end": self.t_end,
                                              "message": self.message}))
        np.savez_compressed(path, **arrays)
        return path

    @classmethod
    def load_npz(cls, path: str | Path) -> "SimResult":
        """The result written by :meth:`save_npz` (signals, names, units, status)."""
        with np.load(path) as d:
            units = dict(zip((str(v) for v in d["signal_names"]), (str(v) for v in d["signal_units"])))
            meta = json.loads(str(d["meta"])) if "meta" in d else {}
            groups: dict[str, Signals] = {}
            for g in ("states", "measured", "commands", "applied"):
                keys = [k for k in d.files if k.startswith(g + "/")]
                data = (np.column_stack([d[k] for k in keys]) if keys
                        else np.zeros((d["t"].size, 0)))
                groups[g] = Signals(tuple(k.split("/", 1)[1] for k in keys),
                                    tuple(units.get(k, "") for k in keys), data)
            t = np.array(d["t"])
        return cls(t=t, status=meta.get("status", "completed"),
                   t_end=float(meta.get("t_end", t[-1] if t.size else 0.0)),
                   message=meta.get("message", ""), **groups)
