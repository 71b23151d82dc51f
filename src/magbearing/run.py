"""From a scenario to a run, whatever the plant: the kit named by ``plant.model`` (found
through ``magbearing.kit``) builds the case, runs it and summarizes it.

``build_case(scenario)``, ``run_case(case, engine=, progress=) -> Run``,
``summarize(case, run)``, ``figures(case, run)`` (file name -> Figure),
``design_summary(case)``; for code generation ``generate_code(case, name=, precision=)``
(the kit's controller form rendered with constants folded) and
``with_generated_controller(case, code)`` (that code in the loop).
"""

from __future__ import annotations

from dataclasses import replace

from magbearing.kit import Run, kit_of


def build_case(scenario):
    return kit_of(scenario).build_case(scenario)


def run_case(case, *, engine=None, progress=None) -> Run:
    return kit_of(case.scenario).run_case(case, engine=engine, progress=progress)


def summarize(case, run: Run) -> dict:
    return kit_of(case.scenario).summarize(case, run)


def figures(case, run: Run) -> dict:
    return kit_of(case.scenario).figures(case, run)


def design_summary(case) -> dict:
    return kit_of(case.scenario).design_summary(case)


def generate_code(case, *, name: str, precision: str):
    from magbearing.codegen.render import CodegenError

    form = kit_of(case.scenario).controller_form(case)
    if form is None:
        raise CodegenError(f"controller: scenario {case.scenario.name!r} has no controller to "
                           "generate")
    return form.c_source(name=name, precision=precision, fold=True)


def with_generated_controller(case, code):
    """The same case with generated C code in the loop (software in the loop)."""
    from magbearing.codegen.sil import GeneratedController

    form = kit_of(case.scenario).controller_form(case)
    return replace(case, controller=GeneratedController(form, code))
