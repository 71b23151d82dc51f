"""Controller comparison studies: several runs of scenarios, each with overrides, compared
in one table (``magbearing compare STUDY.toml --out DIR``).

A study file:

    name = "bsm_lvad"
    [analysis]                  # the window the slice-motor metrics are taken over [s]
    t_start = 0.3
    t_end = 0.5
    [[run]]
    label = "baseline"
    scenario = "../scenarios/bsm_lvad.toml"    # relative to the study file
    [run.overrides.controller]                  # merged into the scenario before validation
    type = "baseline"

Per run the table holds: residual per harmonic (angle-locked amplitude of x), RMS and peak
position, copper loss and peak voltage, convergence time, sensitivity peak and ISO zone.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from magbearing.scenario import ScenarioError, scenario_from_dict


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class StudyRun(_Strict):
    label: str = Field(..., min_length=1)
    scenario: str = Field(..., min_length=1, description="scenario file, relative to the study")
    overrides: dict[str, Any] = Field(default_factory=dict)


class StudyWindow(_Strict):
    t_start: float = Field(..., ge=0.0, description="[s]")
    t_end: float = Field(..., gt=0.0, description="[s]")


class Study(_Strict):
    name: str = Field(..., min_length=1)
    description: str = ""
    analysis: StudyWindow
    run: tuple[StudyRun, ...] = Field(..., min_length=1)


def _merge(base: dict, extra: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in extra.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_study(path: str | Path) -> tuple[Study, Path]:
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such study file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: invalid TOML: {exc}") from None
    try:
        study = Study.model_validate(raw)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"])
        raise ScenarioError(f"study {loc}: {err['msg']}") from None
    if not study.analysis.t_end > study.analysis.t_start:
        raise ScenarioError("study analysis.t_end: must exceed analysis.t_start")
    return study, path.parent


def _scenario(run: StudyRun, base: Path, j: int):
    path = (base / run.scenario).resolve()
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ScenarioError(f"run[{j}].scenario: {run.scenario!r} not found") from None
    try:
        return scenario_from_dict(_merge(data, run.overrides))
    except ScenarioError as exc:
        raise ScenarioError(f"run[{j}] ({run.label}): {exc}") from None


def _bsm_row(case, result, summary, t0, t1) -> dict:
    from magbearing.analysis.power import bsm_coil_power
    from magbearing.analysis.spectrum import angle_locked_amplitudes

    sc = case.scenario
    t = result.t
    sel = (t >= t0) & (t < t1)
    x, y = result.states["x"], result.states["y"]
    r = np.hypot(x, y)
    ks = sorted({d.harmonic for d in sc.disturbance}) or [1]
    amps = angle_locked_amplitudes(x[sel], result.states["phi"][sel], ks)
    power = bsm_coil_power(result, sc.params(), t0, t1)
    limit = 2.0 * float(np.max(r[sel])) if sel.any() else math.nan
    outside = np.nonzero(r > limit)[0]
    conv = float(t[outside[-1] + 1]) if outside.size and outside[-1] + 1 < t.size else 0.0
    sens = summary.get("sensitivity_iso14839_3") or {}
    return {
        "plant": "bsm", "status": summary["status"],
        "controller": sc.controller.type,
        **{f"x_h{k}_m": a for k, a in amps.items()},
        "x_rms_m": float(np.sqrt(np.mean(x[sel] ** 2))), "x_peak_m": float(np.max(np.abs(x[sel]))),
        "radial_peak_m": float(np.max(r[sel])),
        "copper_loss_W": power["total_copper_loss_W"],
        "bearing_copper_loss_W": sum(power["coils"][c]["copper_loss_W"] for c in ("i_x", "i_y")),
        "peak_voltage_V": max(power["peak_voltage_V"][u] for u in ("u_x", "u_y")),
        "convergence_time_s": conv,
        "sensitivity_peak": sens.get("worst_peak"), "sensitivity_zone": sens.get("worst_zone"),
    }


def _ems_row(case, result, summary) -> dict:
    from magbearing.analysis.sensitivity import ems_loop_sensitivity

    peaks = {}
    for name, loop in case.loops.items():
        peaks[name] = ems_loop_sensitivity(loop, case.gains[name])
    worst = max(peaks.values(), key=lambda s: s.peak)
    z = result.states["z"]
    after = result.t >= 1.0
    return {
        "plant": "ems_wheel", "status": summary["status"],
        "controller": f"PID ({summary.get('loops_verdict')})",
        "z_rms_m": float(np.std(z[after])) if after.any() else math.nan,
        "peak_coil_current_A": max(summary["peak_coil_current_A"].values()),
        "contacts": (summary.get("contacts") or {}).get("total_entries"),
        "sensitivity_peak": worst.peak if worst.stable else math.inf,
        "sensitivity_zone": worst.zone if worst.stable else "unstable loop",
    }


def run_study(study: Study, base: Path, out: Path, *, progress=None) -> list[dict]:
    """Run every case of the study; write per-run results (summary, time series, figures,
    scenario) and the comparison table."""
    from magbearing.run import build_case, figures, run_case, summarize
    from magbearing.scenario import dump_scenario

    out.mkdir(parents=True, exist_ok=True)
    scenarios = [_scenario(r, base, j) for j, r in enumerate(study.run)]   # validate all first
    rows = []
    for run, sc in zip(study.run, scenarios):
        case = build_case(sc)
        result = run_case(case)
        summary = summarize(case, result)
        folder = out / "".join(c if c.isalnum() else "_" for c in run.label)
        folder.mkdir(exist_ok=True)
        (folder / "summary.json").write_text(json.dumps(summary, indent=2, default=_json))
        result.save_npz(folder / "timeseries.npz")
        (folder / "scenario.toml").write_text(dump_scenario(sc))
        for fname, fig in figures(case, result).items():
            fig.savefig(folder / fname, dpi=90)
        row = (_bsm_row(case, result, summary, study.analysis.t_start, study.analysis.t_end)
               if sc.plant.model == "bsm" else _ems_row(case, result, summary))
        rows.append({"label": run.label, "folder": folder.name, **row})
        if progress is not None:
            progress(run.label)
    add_attenuation(rows)
    (out / "comparison.json").write_text(json.dumps(rows, indent=2, default=_json))
    (out / "comparison.md").write_text(markdown_table(rows))
    return rows


def add_attenuation(rows: list[dict]) -> None:
    """Per harmonic, the attenuation of x in dB against the study's baseline run (the first
    slice-motor run with the baseline controller), side by side with the sensitivity peak."""
    ref = next((r for r in rows if r.get("plant") == "bsm" and r.get("controller") == "baseline"),
               None)
    if ref is None:
        return
    for r in rows:
        if r.get("plant") != "bsm":
            continue
        for key in [k for k in r if k.startswith("x_h") and k.endswith("_m")]:
            a, b = ref.get(key), r[key]
            k = key[3:-2]
            r[f"attenuation_h{k}_db"] = (20 * math.log10(a / b) if a and b and a > 0 and b > 0
                                         else None)


def _json(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def _cell(v) -> str:
    if isinstance(v, float):
        return "inf" if math.isinf(v) else f"{v:.3g}"
    return "" if v is None else str(v)


def markdown_table(rows: list[dict]) -> str:
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_cell(r.get(c)) for c in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"
