"""From a scenario to a run, whatever the plant: dispatch to the case module of its model.

Each case module (``magbearing.cases.<model>``) provides ``build_case(scenario)``,
``run_case(case, engine=, progress=)``, ``summarize(case, result)``,
``figures(case, result)`` (file name -> Figure), ``design_summary(case)``, and for code
generation ``generate_code(case, name=, precision=)`` and
``with_generated_controller(case, code)``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

CASE_MODULES = {"bsm": "magbearing.plants.bsm.case", "ems_wheel": "magbearing.plants.ems_wheel.case"}


def case_module(scenario) -> ModuleType:
    model = scenario.plant.model
    if model not in CASE_MODULES:
        raise ValueError(f"plant.model: {model!r}; allowed: {', '.join(CASE_MODULES)}")
    return importlib.import_module(CASE_MODULES[model])


def build_case(scenario):
    return case_module(scenario).build_case(scenario)


def run_case(case, *, engine=None, progress=None):
    return case_module(case.scenario).run_case(case, engine=engine, progress=progress)


def summarize(case, result) -> dict:
    return case_module(case.scenario).summarize(case, result)


def figures(case, result) -> dict:
    return case_module(case.scenario).figures(case, result)


def design_summary(case) -> dict:
    return case_module(case.scenario).design_summary(case)


def generate_code(case, *, name: str, precision: str):
    return case_module(case.scenario).generate_code(case, name=name, precision=precision)


def with_generated_controller(case, code):
    return case_module(case.scenario).with_generated_controller(case, code)
