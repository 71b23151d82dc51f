"""What every built-in controller shares: the Python protocol served by its readable twin,
and the assembly of the engine's ``mb_controller`` descriptor for its compiled step."""

from __future__ import annotations

import numpy as np


class TwinBackedController:
    """Base of the engine controllers: ``reset``/``step`` run the Python twin (the python
    engine); subclasses add ``c_binding(ffi, lib)`` for the compiled step."""

    def __init__(self, form, twin):
        self.form = form
        self.twin = twin
        self._c_state = None

    def reset(self) -> None:
        self.twin.reset()

    def step(self, t: float, y) -> np.ndarray:
        return self.twin.step(t, y)

    def _descriptor(self, ffi, step_fn, state, config):
        """The engine's controller descriptor; keeps the state for counters read back."""
        self._c_state = state
        ctrl = ffi.new("mb_controller *")
        ctrl.step, ctrl.state, ctrl.config = step_fn, state, config
        return ctrl


def c_double_array(ffi, values) -> object:
    """A C array of doubles holding a copy of ``values`` (flattened, C order)."""
    arr = np.ascontiguousarray(values, dtype=np.float64).ravel()
    buf = ffi.new("double[]", max(arr.size, 1))
    ffi.memmove(buf, ffi.from_buffer(arr), arr.nbytes)
    return buf
