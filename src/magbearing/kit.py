"""The interfaces between the generic layers and the machines, and the registry of kits.

A *plant kit* is everything that knows one machine (``magbearing/plants/<kit>/`` for the
shipped ones, or any installed package): its parameters, its model in Python and C, its
controller designs, its scenario schema, its case (scenario -> runnable loop, summary,
figures, report sections). The generic layers (``sim``, ``_core``, ``synthesis``,
``controllers``, ``codegen``, ``analysis``, ``report``, ``scenario``, ``cli``) know no
machine: they use the protocols below and find kits only through :func:`kits`.

Kits are registered as entry points of the group ``magbearing.plants``; the name of the
entry point is the scenario's ``plant.model`` and it loads a :class:`PlantKit` object::

    [project.entry-points."magbearing.plants"]
    ball = "my_ball_kit.kit:KIT"

The two shipped kits register in magbearing's own ``pyproject.toml`` the same way.

Units are SI throughout; every signal carries its unit (``Plant.state_units`` ...).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Mapping, Protocol, Sequence, runtime_checkable

import numpy as np

ENTRY_POINT_GROUP = "magbearing.plants"
# plant.model of a scenario file that names none (files written before there were kits)
DEFAULT_MODEL = "bsm"


class KitError(ValueError):
    """A scenario names no installed kit, or a kit breaks its interface (one line)."""


# ----------------------------------------------------------------------------- plant
@runtime_checkable
class Plant(Protocol):
    """A continuous plant: named signals with units, pure functions, frozen parameters.

    ``rhs(t, x, u, p) -> dx/dt`` and ``output(t, x, u, p) -> y`` (what the sensors see,
    before noise and ADC) are pure; ``p`` is ``params``. ``event(t, x, p) -> g``: the run
    stops when g <= 0, with status ``event_status`` (for example "touchdown" when the
    rotor reaches the backup bearing) and message ``event_name at t = ...``; None: no
    event. ``c_binding(ffi, lib, p) -> (mb_plant *, keepalive)`` fills the compiled
    engine's plant descriptor (``ffi``, ``lib`` are the core's); None: Python engine only.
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
    c_binding: Callable | None
    event_name: str
    event_status: str

    @property
    def nx(self) -> int: ...

    @property
    def nu(self) -> int: ...

    @property
    def ny(self) -> int: ...


# ----------------------------------------------------------------------------- controller
@dataclass(frozen=True)
class ControllerBinding:
    """A controller as the compiled engine calls it: the ``mb_controller`` descriptor (in
    the core's ffi), what must stay alive while it runs, and a reader of its counters."""

    descriptor: Any
    keepalive: Any
    counters: Callable[[], dict[str, Any]]


@runtime_checkable
class DiscreteController(Protocol):
    """A sampled controller with explicit state.

    ``init() -> state``; ``step(t, y, state) -> (u, state, flags)``: at the sample instant
    ``t`` [s] it reads the measured outputs ``y`` (the plant's ``output_names`` and units,
    after noise and ADC) and returns the command ``u`` (the plant's ``input_names``), the
    next state and a fault word (0: none; the engine counts samples with flags != 0). The
    step must not change the ``state`` it is given. ``counters(state)`` reports what the
    controller counted (clamped speeds, limited outputs ...). ``c_binding(ffi, lib)`` gives
    the compiled step for the compiled engine, None where there is none.
    """

    ts: float

    def init(self) -> Any: ...

    def step(self, t: float, y: np.ndarray, state: Any) -> tuple[np.ndarray, Any, int]: ...

    def counters(self, state: Any) -> dict[str, Any]: ...

    def c_binding(self, ffi: Any, lib: Any) -> ControllerBinding | None: ...


@runtime_checkable
class ControllerForm(Protocol):
    """The canonical discrete form of a controller: plain data (gains, tables, limits)
    from which both its readable Python twin and its C code come.

    ``twin()`` is the reference implementation. ``c_source(name=, precision=, fold=)``
    renders the C99 step (``precision`` "double" or "float"; ``fold``: constants folded
    into the expressions, as for firmware, or kept as named constants so the double build
    rounds as the twin does) together with its software-in-the-loop adapter. The adapter
    takes run-time values ``sil_config()`` (speed command, switch times ...) and reports
    ``counter_names`` in order.
    """

    ts: float
    counter_names: ClassVar[tuple[str, ...]]

    def twin(self) -> DiscreteController: ...

    def c_source(self, *, name: str, precision: str, fold: bool = True) -> Any: ...

    def sil_config(self) -> Sequence[float]: ...


@runtime_checkable
class ControllerDesign(Protocol):
    """A finished design: the controller form, the warnings of the checks it passed with
    reservations, and a JSON-ready summary (gains, designed and achieved poles ...)."""

    form: Any
    warnings: tuple[str, ...]

    def summary(self) -> dict[str, Any]: ...


# ----------------------------------------------------------------------------- case and run
@dataclass(frozen=True)
class Run:
    """What running a case produced: the main result and, by name, companion runs the
    analysis needs (for example the same loop with the internal model switched off)."""

    result: Any                                   # sim.result.SimResult
    companions: Mapping[str, Any] = field(default_factory=dict)


def run_simulations(sims: Mapping[str, Any], engine: str,
                    progress: Callable[[float], None] | None = None) -> Run:
    """The :class:`Run` of a kit's ``simulations(case)`` (name -> case; ``""`` the main
    run, the others its companions), each simulated with its own plant, controller,
    timing, setup and initial state on ``engine``; ``progress`` follows the main run."""
    from magbearing.sim.engine import simulate

    def sim(c, **kw):
        return simulate(c.plant, c.controller, c.timing, c.setup, c.x0, engine=engine, **kw)

    return Run(result=sim(sims[""], progress=progress),
               companions={name: sim(c) for name, c in sims.items() if name})


@dataclass(frozen=True)
class ReportInput:
    """What a kit's report sections may use: the run folder's summary, the scenario (None
    when it could not be loaded), the time series (None when missing), the folder, and two
    lists the sections append to: ``warnings`` (what the reader must know about the run)
    and ``notes`` (what the report could not show)."""

    summary: dict[str, Any]
    scenario: Any
    result: Any
    folder: Any
    warnings: list[str]
    notes: list[str]


@runtime_checkable
class PlantKit(Protocol):
    """Everything the generic layers need from one machine.

    ``model`` is the scenario's ``plant.model``; ``scenario_type`` the pydantic model of a
    whole scenario of this machine (a subclass of ``scenario.base.ScenarioHeader``). A case
    (``build_case``) is a frozen dataclass with at least the fields ``scenario``,
    ``plant`` (:class:`Plant`), ``controller`` (:class:`DiscreteController` or None),
    ``timing``, ``setup`` and ``x0``; everything else in it is the kit's.

    ``run_case`` simulates (``sim.engine.simulate``) and returns a :class:`Run`;
    ``summarize`` makes the JSON-ready summary (at least ``scenario``, ``status``,
    ``t_end``, ``message``, ``engine``, ``controller_implementation``, ``samples``);
    ``figures`` returns file name -> matplotlib Figure (no side effects);
    ``controller_form`` the form code generation renders (None: no controller);
    ``study_row`` one row of a comparison table over the study's analysis window [s];
    ``report_sections`` the kit's (anchor, title, HTML) sections of a run's report;
    ``example_scenarios`` label -> scenario TOML text, short runs that exercise the kit
    (the conformance suite runs each of them);
    ``check`` the thorough design check of ``magbearing check`` (beyond what
    ``build_case`` checks on every run): the warnings, one line each; a ``DesignError``
    when the design fails it.

    ``run_case`` must simulate with the case's own ``timing``, ``setup`` and
    ``controller``: code generation, the converter-free comparison and the conformance
    suite replace them (``dataclasses.replace``) to run variants of a case. The report's
    parameter table uses ``scenario.params()`` (the parameter dataclass, whose module has a
    ``sets/`` folder), ``scenario.plant.parameter_set`` and ``scenario.plant.overrides``.

    Optional: ``to_control(case)`` -> the design as named python-control systems (at least
    ``"plant"``, ``"controller"`` and ``"loop"``), what :meth:`magbearing.api.Design.to_control`
    returns; a kit without it is refused there with one line naming the kit.

    Optional: ``simulations(case)`` -> name -> case, the loops ``run_case`` simulates
    (``""`` the main run, the others the companions of its :class:`Run`); a kit that has it
    runs ``run_case`` as :func:`run_simulations` of it, and a sweep runs the loops of many
    cases through the batched core (``magbearing.run.run_cases``).
    """

    model: str
    title: str
    scenario_type: type

    def build_case(self, scenario: Any) -> Any: ...

    def run_case(self, case: Any, *, engine: str | None = None,
                 progress: Callable[[float], None] | None = None) -> Run: ...

    def summarize(self, case: Any, run: Run) -> dict[str, Any]: ...

    def figures(self, case: Any, run: Run) -> dict[str, Any]: ...

    def design_summary(self, case: Any) -> dict[str, Any]: ...

    def controller_form(self, case: Any) -> ControllerForm | None: ...

    def study_row(self, case: Any, run: Run, summary: dict[str, Any],
                  window: tuple[float, float]) -> dict[str, Any]: ...

    def report_sections(self, data: ReportInput) -> list[tuple[str, str, str]]: ...

    def example_scenarios(self) -> dict[str, str]: ...

    def check(self, case: Any) -> list[str]: ...


# ----------------------------------------------------------------------------- registry
_PROTOCOL_NAMES = ("model", "title", "scenario_type", "build_case", "run_case", "summarize",
                   "figures", "design_summary", "controller_form", "study_row",
                   "report_sections", "example_scenarios", "check")


@functools.lru_cache(maxsize=1)
def _registry() -> tuple[dict[str, PlantKit], dict[str, str]]:
    """(kits by model, why each broken entry point could not be used)."""
    from importlib.metadata import entry_points

    found: dict[str, PlantKit] = {}
    broken: dict[str, str] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in found or ep.name in broken:
            continue                       # the first installed distribution wins
        try:
            kit = ep.load()
        except Exception as exc:  # noqa: BLE001 - a broken kit must not hide the others
            broken[ep.name] = (f"plant kit {ep.name!r} ({ep.value}) failed to load: "
                               f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}")
            continue
        missing = [n for n in _PROTOCOL_NAMES if not hasattr(kit, n)]
        if missing:
            broken[ep.name] = (f"plant kit {ep.name!r} ({ep.value}) is not a PlantKit; "
                               f"missing: {', '.join(missing)}")
        elif kit.model != ep.name:
            broken[ep.name] = (f"plant kit {ep.name!r}: its model is {kit.model!r}; the "
                               "entry point's name must equal the kit's model")
        else:
            found[ep.name] = kit
    return found, broken


def kits() -> dict[str, PlantKit]:
    """Every installed, working kit by its ``model`` name (entry-point group
    ``magbearing.plants``). A kit that fails to load is left out here; naming it in a
    scenario gives its error (:func:`kit_for`), and :func:`broken_kits` lists them."""
    return dict(_registry()[0])


def broken_kits() -> dict[str, str]:
    """model -> the one-line reason an installed kit could not be used."""
    return dict(_registry()[1])


def kit_for(model: str) -> PlantKit:
    """The kit of ``plant.model = model`` (KitError naming the installed ones)."""
    available, broken = _registry()
    if model in broken:
        raise KitError(broken[model])
    if model not in available:
        allowed = ", ".join(repr(m) for m in sorted(available)) or "none installed"
        raise KitError(f"plant.model: {str(model)[:80]!r} is not an installed plant model; "
                       f"allowed: one of {allowed}")
    return available[model]


def kit_of(scenario: Any) -> PlantKit:
    """The kit of a validated scenario."""
    return kit_for(scenario.plant.model)
