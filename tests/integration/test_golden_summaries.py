"""Every shipped scenario and study reproduces its golden summary.

The golden files (``tests/golden/summaries``, made by ``tests/golden/regenerate.py``) were
recorded before the move to plant kits; behaviour must stay the same: every number within
RELATIVE_TOLERANCE, every string and key equal, except the fields listed in CHANGED with
the reason they changed.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

GOLDEN = Path(__file__).resolve().parents[1] / "golden"
RELATIVE_TOLERANCE = 1e-12
ABSOLUTE_FLOOR = 1e-300          # numbers this small compare as equal to zero

# Deliberate changes, by golden file: a relative tolerance in place of RELATIVE_TOLERANCE,
# the key names whose values are rounding-level diagnostics (exempt), and the reason.
HEARTBEAT_SCHEDULE = {
    "tolerance": 1e-5,
    "exempt": ("observer_pole_error", "worst_observer_pole_error", "regulator_residual",
               "interpolation_matrix_error", "worst_interpolation_pole_error",
               "closed_loop_poles_z", "interpolation_pole_error"),
    "reason": "the internal-model schedule's speed range now comes from the one speed-profile "
              "implementation (SpeedProfile.range: w_mean -+ dw) instead of the schema's second "
              "formula 2 pi (f_mean -+ f_swing); for a heartbeat profile the end points move by "
              "one rounding step, the design tables by 1e-12 to 4e-8 relative, and the "
              "simulated residuals by up to 2e-6 relative (in the regulator-off window, where "
              "the residual is at the converter's resolution); the exempt keys are "
              "rounding-level diagnostics (pole errors near 1e-12, poles at 0)",
}
OBSERVER_GAIN_ROUNDING = {
    "tolerance": RELATIVE_TOLERANCE,
    "exempt": HEARTBEAT_SCHEDULE["exempt"],
    "reason": "the observer gain is no longer divided and multiplied by the scaling factor "
              "tau (a no-op that rounded); only rounding-level diagnostics change (pole errors "
              "near 1e-12, poles at 0), every other number stays within 1e-12",
}
WINDOWS = ("windows",)   # every window's numbers are now steady-state ones after the onset
# transient (with the transient, the whole window, the floor that limits them, and harmonic
# amplitudes with a speed-dependent envelope): deliberately new, compared by their own tests
CHANGED: dict[str, dict] = {"bsm_fig7": {**OBSERVER_GAIN_ROUNDING,
                                         "exempt": OBSERVER_GAIN_ROUNDING["exempt"] + WINDOWS}}
CHANGED |= {name: HEARTBEAT_SCHEDULE for name in (
    "bsm_fig6", "bsm_lvad", "study_bsm_lvad__internal_model_n_1",
    "study_bsm_lvad__internal_model_n_2", "study_bsm_lvad__internal_model_n_4",
    "study_bsm_lvad__notch_1_4", "study_bsm_lvad__comparison")}
CHANGED["bsm_fig6"] = {**HEARTBEAT_SCHEDULE, "exempt": HEARTBEAT_SCHEDULE["exempt"] + WINDOWS}

# EMS wheel fidelity corrections (docs/ems_wheel.md): the rotor's rim contacts the base and
# cover (it used to touch at four points on the magnet axes) and the cover clearance gives the
# paper's +-0.12 deg gimbal range, so contacts, the push response and everything after
# lift-off change; margins of an unstable loop are null with a note; the loop analysis gains
# the alternative models; the paper-gains scenario starts the derivative at zero (the kick of
# eq. (24)); the study row's z RMS is the deviation from z_ref
EMS_FIDELITY = {
    "tolerance": RELATIVE_TOLERANCE,
    "exempt": ("contacts", "push", "verdict", "peak_abs_phi_rad", "peak_abs_theta_rad",
               "z_step", "levitated_before_push", "loops", "stops", "loop_model",
               "peak_coil_current_A", "allocation", "lift_off_time_s"),
    "reason": "EMS rim contact and gimbal range, null margins of unstable loops, loop-model "
              "alternatives, derivative start, allocation counters split",
}
for _name in ("ems_levitation", "ems_paper_gains", "study_bsm_lvad__EMS_wheel__paper_gains",
              "study_bsm_lvad__EMS_wheel__tuned_gains"):
    CHANGED[_name] = EMS_FIDELITY
CHANGED["study_bsm_lvad__comparison"] = {
    **HEARTBEAT_SCHEDULE,
    "exempt": HEARTBEAT_SCHEDULE["exempt"] + ("contacts", "z_rms_m", "peak_coil_current_A",
                                              "sensitivity_peak"),
    "reason": HEARTBEAT_SCHEDULE["reason"] + "; EMS rows: " + EMS_FIDELITY["reason"]}


# The slice-motor summary's metrics are now two blocks, "whole_run" and "after_settle"
# (the golden layout mixed them: positions after the settle time, peak currents, voltages
# and radial position over the whole run). Mapped back to that layout, every value must
# still match; the EMS summaries gained an "after_settle" block (new, tested on its own).
OLD_WHOLE_RUN = ("peak_coil_current_A", "peak_voltage_V", "peak_radial_m")


def old_metrics_layout(summary):
    """The summary with its slice-motor metric blocks mapped back to the golden layout."""
    if not isinstance(summary, dict):
        return summary
    m = summary.get("metrics")
    if not (isinstance(m, dict) and "whole_run" in m and "after_settle" in m):
        return {k: v for k, v in summary.items() if k != "after_settle"}
    after, whole = m["after_settle"], m["whole_run"]
    old = {"settle_time_s": m["settle_time_s"], "samples_after_settle": after["samples"]}
    old |= {k: (whole if k in OLD_WHOLE_RUN else after)[k] for k in after if k != "samples"}
    old["final_speed_rad_s"] = m["final_speed_rad_s"]
    return {**summary, "metrics": old}


def _load_regenerate():
    spec = importlib.util.spec_from_file_location("regenerate", GOLDEN / "regenerate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _changed(name: str, path: str) -> bool:
    exempt = CHANGED.get(name, {}).get("exempt", ())
    return any(part in exempt for part in path.split("."))


def differences(name: str, want, got, path: str = "") -> list[str]:
    """Where ``got`` departs from ``want`` (dotted paths with both values)."""
    if path and _changed(name, path):
        return []
    if isinstance(want, dict) and isinstance(got, dict):
        out = []
        for k in sorted(set(want) | set(got)):
            sub = f"{path}.{k}" if path else str(k)
            if k not in want or k not in got:
                if not _changed(name, sub):
                    out.append(f"{sub}: {'missing' if k not in got else 'new'}")
                continue
            out += differences(name, want[k], got[k], sub)
        return out
    if isinstance(want, list) and isinstance(got, list):
        if len(want) != len(got):
            return [f"{path}: length {len(got)}, golden {len(want)}"]
        return [d for i, (a, b) in enumerate(zip(want, got))
                for d in differences(name, a, b, f"{path}.{i}")]
    if got is None and isinstance(want, float) and not math.isfinite(want):
        return []          # strict JSON writes unbounded or undefined values as null (jsonio)
    if isinstance(want, bool) or isinstance(got, bool) or not (
            isinstance(want, (int, float)) and isinstance(got, (int, float))):
        return [] if want == got else [f"{path}: {got!r}, golden {want!r}"]
    if math.isnan(want) and math.isnan(got):
        return []
    rtol = CHANGED.get(name, {}).get("tolerance", RELATIVE_TOLERANCE)
    if want == got or abs(got - want) <= max(rtol * abs(want), ABSOLUTE_FLOOR):
        return []
    return [f"{path}: {got!r}, golden {want!r}"]


def test_differences_finds_a_change_beyond_the_tolerance():
    assert differences("x", {"a": 1.0}, {"a": 1.0 + 1e-14}) == []
    assert differences("x", {"a": 1.0}, {"a": 1.0 + 1e-10}) != []
    assert differences("x", {"a": "completed"}, {"a": "touchdown"}) != []
    assert differences("x", {"a": [1, 2]}, {"a": [1]}) != []
    assert differences("x", {"a": 1}, {"b": 1}) != []


@pytest.fixture(scope="module")
def produced(tmp_path_factory):
    return _load_regenerate().produce(tmp_path_factory.mktemp("golden_runs"))


def test_every_golden_file_is_produced(produced):
    names = {p.stem for p in (GOLDEN / "summaries").glob("*.json")}
    assert names == set(produced)


@pytest.mark.parametrize("golden", sorted(p.stem for p in (GOLDEN / "summaries").glob("*.json")))
def test_summary_matches_golden(golden, produced):
    want = json.loads((GOLDEN / "summaries" / f"{golden}.json").read_text())
    got = old_metrics_layout(json.loads(produced[golden].read_text()))
    diffs = differences(golden, want, got)
    assert not diffs, f"{golden}: {len(diffs)} differences, first: " + "; ".join(diffs[:8])
