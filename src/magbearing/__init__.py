"""magbearing: control of magnetic bearings, from model to embedded controller.

From Python (see ``docs/conventions.md``)::

    import magbearing as mb

    sc = mb.load_scenario("scenarios/demo.toml").replace("t_end", 0.06)
    res = mb.simulate(sc)
    res.status, res.states["x"][-1]

The functions are those of :mod:`magbearing.api`; ``import magbearing`` loads none of the
heavy modules (python-control, matplotlib, the kits) until one of them is called.
"""

import sys
import types

from magbearing.api import (Design, Result, compare, design, generate_code, load_result,
                            load_scenario, simulate)


class _Package(types.ModuleType):
    """The package module: importing the subpackage ``magbearing.design`` (the design
    layer) does not replace the function ``magbearing.design`` of the API. The subpackage
    stays importable as usual (``from magbearing.design.place import ...``)."""

    def __setattr__(self, name: str, value) -> None:
        current = self.__dict__.get(name)
        if isinstance(value, types.ModuleType) and isinstance(current, types.FunctionType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package

__version__ = "0.1.0"

__all__ = ["Design", "Result", "__version__", "compare", "design", "generate_code",
           "load_result", "load_scenario", "simulate"]
