"""The ball kit object: everything the generic layers of magbearing need from this machine
(implements ``magbearing.kit.PlantKit``). Registered in ``pyproject.toml``::

    [project.entry-points."magbearing.plants"]
    ball = "magbearing_ball.kit:KIT"
"""

from __future__ import annotations

from typing import Any, Callable

from magbearing.kit import ReportInput, Run

from magbearing_ball import case as _case
from magbearing_ball.scenario import BallScenario

EXAMPLES = {
    "lift": '''name = "ball_lift_short"
description = "lift from the floor pad to g0 over 0.15 s, noisy sensor, 12-bit converters"
t_end = 0.25
seed = 3

[plant]
model = "ball"

[setpoint]
lift_time = 0.15

[simulation]
settle_time = 0.2
''',
    "step": '''name = "ball_step_short"
description = "levitated at g0, setpoint step to 4.5 mm at 5 ms, ideal converters, one-sample delay"
t_end = 0.12

[plant]
model = "ball"

[initial]
start = "levitated"

[controller]
compute_delay = true

[[setpoint.step]]
time = 0.005
gap = 4.5e-3

[sensors.gap]
noise_std = 0.0
adc_bits = 0

[actuators]
dac_bits = 0
''',
}


class BallKit:
    """The levitated ball as a plant kit."""

    model = "ball"
    title = "Levitated steel ball (1 DOF, one electromagnet, PID)"
    scenario_type = BallScenario

    def build_case(self, scenario: BallScenario) -> _case.BallCase:
        return _case.build_case(scenario)

    def run_case(self, case: _case.BallCase, *, engine: str | None = None,
                 progress: Callable[[float], None] | None = None) -> Run:
        return _case.run_case(case, engine=engine, progress=progress)

    def summarize(self, case: _case.BallCase, run: Run) -> dict[str, Any]:
        return _case.summarize(case, run)

    def figures(self, case: _case.BallCase, run: Run) -> dict[str, Any]:
        from magbearing_ball.figures import current_figure, gap_figure

        res = run.result
        p = case.params
        title = f"{case.scenario.name}: {res.status}"
        return {"gap.png": gap_figure(res, _case.setpoint(case, res.t), g_min=p.g_min,
                                      g_max=p.g_max, title=title),
                "current.png": current_figure(res, bias=case.levitation.current,
                                              current_limit=p.current_limit, title=title)}

    def design_summary(self, case: _case.BallCase) -> dict[str, Any]:
        return _case.design_summary(case)

    def controller_form(self, case: _case.BallCase):
        return case.form

    def study_row(self, case: _case.BallCase, run: Run, summary: dict[str, Any],
                  window: tuple[float, float]) -> dict[str, Any]:
        return _case.study_row(case, run, summary, window)

    def report_sections(self, data: ReportInput) -> list[tuple[str, str, str]]:
        from magbearing_ball.report import report_sections

        return report_sections(data)

    def example_scenarios(self) -> dict[str, str]:
        return dict(EXAMPLES)

    def check(self, case: _case.BallCase) -> list[str]:
        """build_case already checks the sampled closed loop of the one operating point: no
        further check, no warnings."""
        return []


KIT = BallKit()
