"""Immutable simulation results: arrays, signal names and units, and the run status."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

STATUSES = ("completed", "touchdown", "diverged")


@dataclass(frozen=True)
class Signals:
    """A labelled block of sampled signals: ``data[k, j]`` is signal ``names[j]`` at ``t[k]``."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    data: np.ndarray

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, self.names.index(name)]

    def unit(self, name: str) -> str:
        return self.units[self.names.index(name)]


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
        if self.status not in STATUSES:
            raise ValueError(f"status: {self.status!r} not one of {STATUSES}")

    @property
    def completed(self) -> bool:
        return self.status == "completed"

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
