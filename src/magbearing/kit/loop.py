"""The loop of a case as the engine runs it: the runner of a kit's loops."""

from __future__ import annotations

from typing import Any, Callable, Mapping

from magbearing.interfaces import Run
from magbearing.sim.engine import simulate


def run_simulations(sims: Mapping[str, Any], engine: str,
                    progress: Callable[[float], None] | None = None) -> Run:
    """The :class:`Run` of a kit's ``simulations(case)``.

    Parameters
    ----------
    sims : mapping of str to case
        Name -> case; ``""`` the main run, the others its companions. Each is simulated
        with its own plant, controller, timing, setup and initial state.
    engine : {"compiled", "python"}
        The engine of every run.
    progress : callable or None
        Follows the main run (fraction done).

    Returns
    -------
    Run
        The main result and the companions by name.
    """
    def sim(c, **kw):
        return simulate(c.plant, c.controller, c.timing, c.setup, c.x0, engine=engine, **kw)

    return Run(result=sim(sims[""], progress=progress),
               companions={name: sim(c) for name, c in sims.items() if name})
