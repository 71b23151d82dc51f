"""A plant as the simulation engine knows it: pure functions of (t, x, u, p) with named
signals (implements ``magbearing.interfaces.Plant``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable


@dataclass(frozen=True)
class PlantModel:
    """A continuous plant: named signals, pure functions, frozen parameters.

    ``rhs(t, x, u, p)`` -> dx/dt, ``output(t, x, u, p)`` -> measured signals,
    ``event(t, x, p)`` -> g, the run stops when g <= 0 (None: no event) with status
    ``event_status`` and the message "``event_name`` at t = ...".
    ``c_binding(ffi, lib, p)`` -> (mb_plant cdata, keepalive) for the compiled engine;
    ``c_block_binding(ffi, lib, [p, ...])`` -> (mb_block_plant cdata, keepalive), the kit's
    block kernels for a block of runs (``magbearing.sim.batch``; None: the batched core
    runs the single-run functions one run at a time).
    """

    name: str
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    rhs: Callable
    output: Callable
    event: Callable | None
    params: Any
    c_binding: Callable | None = None
    event_name: str = "event"
    event_status: str = "touchdown"
    c_block_binding: Callable | None = None

    @property
    def nx(self) -> int:
        return len(self.state_names)

    @property
    def nu(self) -> int:
        return len(self.input_names)

    @property
    def ny(self) -> int:
        return len(self.output_names)
