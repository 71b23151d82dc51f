"""The AMB rotor as a plant kit (``magbearing.kit.PlantKit``), registered as ``amb_rotor``."""

from __future__ import annotations

from typing import Any, Callable

from magbearing.kit import ReportInput, Run

from magbearing.plants.amb_rotor import case as _case
from magbearing.plants.amb_rotor.scenario import AMBScenario

EXAMPLES = {
    "lift": '''name = "amb_lift_short"
description = "lift-off from the backup bearings at standstill, decentralized PID"
t_end = 0.03
seed = 1

[plant]
model = "amb_rotor"

[initial]
start = "backup"

[controller]
lift_time = 0.015
''',
    "spin": '''name = "amb_spin_short"
description = "levitated at 6000 rpm, centralized PID with gyroscopic cross-feedback and synchronous rejection"
t_end = 0.02
seed = 2

[plant]
model = "amb_rotor"

[initial]
speed = 628.0

[speed]
omega = 628.0

[controller]
type = "centralized"

[controller.unbalance_rejection]
harmonics = [1]
points = 4
''',
}


class AMBRotorKit:
    model = "amb_rotor"
    title = "Rigid rotor on two radial and one axial AMB (5 DOF, symbolic model)"
    scenario_type = AMBScenario

    def build_case(self, scenario: AMBScenario):
        return _case.build_case(scenario)

    def run_case(self, case, *, engine: str | None = None,
                 progress: Callable[[float], None] | None = None) -> Run:
        return _case.run_case(case, engine=engine, progress=progress)

    def simulations(self, case) -> dict[str, Any]:
        return _case.simulations(case)

    def summarize(self, case, run: Run) -> dict[str, Any]:
        return _case.summarize(case, run)

    def figures(self, case, run: Run) -> dict[str, Any]:
        from magbearing.plants.amb_rotor.figures import figures

        return figures(case, run)

    def design_summary(self, case) -> dict[str, Any]:
        return _case.design_summary(case)

    def controller_form(self, case):
        return case.form

    def study_row(self, case, run: Run, summary: dict[str, Any],
                  window: tuple[float, float]) -> dict[str, Any]:
        return _case.study_row(case, run, summary, window)

    def report_sections(self, data: ReportInput) -> list[tuple[str, str, str]]:
        from magbearing.plants.amb_rotor.report import report_sections

        return report_sections(data)

    def example_scenarios(self) -> dict[str, str]:
        return dict(EXAMPLES)

    def check(self, case) -> list[str]:
        """build_case checks the sampled loop at 9 speeds (and the rejection table's grid and
        midpoints); here the modes: a warning for a mode damped below 5 %."""
        from magbearing.plants.amb_rotor.analysis import campbell

        if case.form is None:
            return []
        out = []
        for row in campbell(case):
            for m in row["modes"]:
                if m["damping"] < 0.05:
                    out.append(f"mode at {m['freq_hz']:.4g} Hz ({m['whirl']}) has damping "
                               f"{m['damping']:.3g} < 0.05 at {row['speed_rad_s']:.4g} rad/s")
        return out

    def to_control(self, case) -> dict[str, Any]:
        from magbearing.plants.amb_rotor.analysis import to_control

        return to_control(case)


KIT = AMBRotorKit()
