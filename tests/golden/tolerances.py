"""Cross-machine tolerances of the golden summaries of runs with noise, per metric class.

A run with sensor noise or quantizing converters turns the design's rounding, which
differs from machine to machine by about 1e-13, into another trajectory in its details.
How far each kind of number then moves was measured by ``rounding_spread.py`` (the design
moved by rounding-sized amounts, every noisy golden run repeated); each tolerance below is
a few times the largest departure seen in its class, and docs/testing.md lists them with
the measurement. Noise-free runs and the recording machine do not use these (1e-9 and
1e-12 relative, tests/integration/test_golden_summaries.py).
"""

from __future__ import annotations

import re

CROSS_MACHINE: dict[str, tuple[float, float]] = {
    "model": (1e-6, 1e-9),
    "rms": (5e-2, 1e-8),
    "peak": (5e-2, 1e-8),
    "peak_voltage": (5e-2, 1e-2),
    "time": (5e-2, 1e-3),
    "attenuation_db": (5e-2, 0.1),
    "count": (0.0, 0.0),
    "other": (5e-2, 1e-9),
}
"""class -> (relative, absolute) tolerance: |got - golden| <= relative |golden| + absolute."""

_MODEL = re.compile(r"^(design|gains|loops|loop_model|stops|sensitivity_iso14839_3)\b|"
                    r"(^|\.)(sensitivity|design)[._]")
_UNIT = re.compile(r"_(m|db|A|V|W|s|rad)(?=_|\.|$)")


def metric_class(path: str, value=None) -> str:
    """The tolerance class of the number at the dotted ``path`` of a summary."""
    if isinstance(value, int) and not isinstance(value, bool):
        return "count"
    if _MODEL.search(path):
        return "model"
    units = _UNIT.findall(path)
    if "attenuation" in path or (units and units[-1] == "db"):
        return "attenuation_db"
    if units and units[-1] == "V":
        return "peak_voltage"
    if "rms" in path:
        return "rms"
    if "peak" in path or "max" in path:
        return "peak"
    if units and units[-1] == "s":
        return "time"
    return "other"
