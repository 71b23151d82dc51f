"""A self-contained HTML report of a run folder (``magbearing run ... --out DIR``).

``write_report(run_dir)`` reads ``summary.json``, ``timeseries.npz``, ``scenario.toml`` and
the PNG figures of the folder and writes ``run_dir/report.html``: one file, no network (the
figures are base64 data URIs, the CSS is inline, no scripts). Every section is built
separately; a section that cannot be built (say the scenario no longer loads) says so in
the Warnings section and the rest of the report still renders.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

MAX_ITEMS = 8        # scalars shown of a long list
MAX_ROWS = 6         # rows shown of a list of lists (matrix, poles)
MAX_DICTS = 3        # entries shown of a list of tables
FIGURE_ORDER = ("positions.png", "response.png", "currents.png", "speed.png", "push.png",
                "regulation.png", "loops.png")
ZONES = ((0.0, 3.0, "A", "#d8f0d8"), (3.0, 4.0, "B", "#fbf3c4"), (4.0, 5.0, "C", "#fde0c2"),
         (5.0, math.inf, "D", "#f8cccc"))

CSS = """
body{font-family:system-ui,sans-serif;margin:1.5em auto;max-width:1150px;color:#222;padding:0 1em}
h1{font-size:1.6em;margin-bottom:.2em}h3{margin-bottom:.3em}
h2{border-bottom:2px solid #3b6ea5;padding-bottom:.15em;margin-top:1.6em;color:#1f3f66}
table{border-collapse:collapse;margin:.4em 0;font-size:.88em}
th,td{border:1px solid #c8ccd2;padding:.2em .5em;text-align:left;vertical-align:top}
thead th{background:#e8eef6}table.kv>tbody>tr>th{background:#f4f6f9;font-weight:600}
.body>table.kv>tbody>tr>th{min-width:11em}
td.num{text-align:right;font-variant-numeric:tabular-nums;font-family:ui-monospace,monospace}
pre{background:#f6f8fa;border:1px solid #d8dde3;padding:.7em;overflow-x:auto;font-size:.82em}
.badge{display:inline-block;padding:.15em .6em;border-radius:.8em;color:#fff;font-weight:600}
.ok{background:#2e8b57}.bad{background:#c0392b}.body{overflow-x:auto}
.warnings{background:#fff4e5;border-left:5px solid #d98b1d;padding:.5em 1em}
.nowarn{background:#eef8ee;border-left:5px solid #2e8b57;padding:.5em 1em}
.figs{display:grid;grid-template-columns:repeat(auto-fill,minmax(540px,1fr));gap:1em}
figure{margin:0;border:1px solid #d8dde3;padding:.4em;background:#fff}
figure img{width:100%;height:auto}figcaption{font-size:.85em;color:#555}nav a{margin-right:1em}
.muted{color:#666;font-size:.9em}
"""


# ----------------------------------------------------------------------------- primitives
def _esc(v: Any) -> str:
    return html.escape(str(v), quote=True)


def _fmt(v: Any, digits: int = 5) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return "NaN" if math.isnan(v) else f"{float(v):.{digits}g}"
    return str(v)


def _cell(v: Any) -> str:
    num = isinstance(v, (int, float, np.number)) and not isinstance(v, bool)
    return f'<td class="num">{_esc(_fmt(v))}</td>' if num else f"<td>{_esc(_fmt(v))}</td>"


def _table(headers: list[str], rows: list[list[Any]]) -> str:
    head = "".join(f"<th>{_esc(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(_cell(v) for v in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _section(anchor: str, title: str, body: str) -> str:
    return (f'<section id="{_esc(anchor)}"><h2>{_esc(title)}</h2>\n<div class="body">{body}</div>'
            "</section>\n")


def _png_uri(data: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def _figure(data: bytes, caption: str) -> str:
    return (f'<figure><img src="{_png_uri(data)}" alt="{_esc(caption)}">'
            f"<figcaption>{_esc(caption)}</figcaption></figure>")


def _scalar(v: Any) -> bool:
    return v is None or isinstance(v, (str, int, float, bool, np.number))


def _key(k: Any) -> str:
    """An escaped key that may wrap after its underscores."""
    return _esc(k).replace("_", "_<wbr>")


def _flat(v: list, complex_pair: bool = False) -> str:
    if complex_pair and len(v) == 2 and all(isinstance(x, (int, float)) for x in v):
        return f"{_fmt(v[0])} {'-' if v[1] < 0 else '+'} {_fmt(abs(v[1]))}j"
    more = f", … ({len(v)} in all)" if len(v) > MAX_ITEMS else ""
    return "[" + ", ".join(_fmt(x) for x in v[:MAX_ITEMS]) + more + "]"


def nested_html(obj: Any, key: str = "") -> str:
    """A JSON-like value as nested tables; long lists are truncated ("… (n in all)"), pairs
    under a key naming poles are shown as complex numbers, and tables of tables with the
    same keys as one table with a column each."""
    if isinstance(obj, dict):
        if not obj:
            return '<span class="muted">empty</span>'
        cols = list(obj.values())
        if len(cols) > 1 and all(isinstance(c, dict) and c.keys() == cols[0].keys() for c in cols):
            head = "".join(f"<th>{_esc(k)}</th>" for k in obj)
            body = "".join(f"<tr><th>{_key(r)}</th>" + "".join(
                f"<td>{nested_html(c[r], str(r))}</td>" for c in cols) + "</tr>" for r in cols[0])
            return (f'<table class="kv"><thead><tr><th></th>{head}</tr></thead>'
                    f"<tbody>{body}</tbody></table>")
        rows = "".join(f"<tr><th>{_key(k)}</th><td>{nested_html(v, str(k))}</td></tr>"
                       for k, v in obj.items())
        return f'<table class="kv"><tbody>{rows}</tbody></table>'
    if not isinstance(obj, (list, tuple)):
        return _esc(_fmt(obj))
    n = len(obj)
    if all(_scalar(x) for x in obj):
        return _esc(_flat(list(obj)))
    if all(isinstance(x, (list, tuple)) and all(_scalar(y) for y in x) for x in obj):
        lines = [_flat(list(x), "pole" in key) for x in obj[:MAX_ROWS]]
        return "<br>".join(_esc(s) for s in lines + ([f"… ({n} rows in all)"] if n > MAX_ROWS
                                                        else []))
    more = f'<span class="muted">… ({n} entries in all)</span>' if n > MAX_DICTS else ""
    return nested_html({f"[{j}]": x for j, x in enumerate(obj[:MAX_DICTS])}, key) + more


def _lookup(row: dict, column: str) -> Any:
    if column in row:
        return row[column]
    v: Any = row
    for part in column.split("."):
        if not isinstance(v, dict) or part not in v:
            return None
        v = v[part]
    return v


def write_comparison_table(rows: list[dict], columns: list[str]) -> str:
    """An HTML table with one row per dict and the given columns (a missing value shows as
    "—"; a column "a.b" reaches into nested dicts when no key "a.b" exists)."""
    return _table(list(columns), [[_lookup(r, c) for c in columns] for r in rows])


# ----------------------------------------------------------------------------- data
def _is_bsm(summary: dict) -> bool:
    return "sensitivity_iso14839_3" in summary or "windows" in summary


# ----------------------------------------------------------------------------- sections
def _status(s: dict) -> str:
    ok = s.get("status") == "completed"
    badge = f'<span class="badge {"ok" if ok else "bad"}">{_esc(s.get("status", "?"))}</span>'
    keys = ("scenario", "t_end", "engine", "controller", "controller_implementation", "gains",
            "samples", "message", "verdict", "loops_verdict")
    rows = {k: s[k] for k in keys if k in s and s[k] not in ("", None)}
    return f"<p>Status: {badge}</p>{nested_html(rows)}"


def _metrics(s: dict) -> str:
    out = nested_html(s["metrics"]) if "metrics" in s else ""
    ems = {k: s[k] for k in ("levitation", "z_step", "peak_abs_phi_rad", "peak_abs_theta_rad",
                             "peak_coil_current_A", "coil_currents_within_limit",
                             "current_limit_A", "push", "allocation", "contacts") if k in s}
    return out + nested_html(ems) if ems else out


def _loops(s: dict) -> str:
    rows = [[n, lp.get("verdict"), lp.get("phase_margin_deg"), lp.get("crossover_hz"),
             lp.get("gain_margin_db"), lp.get("gain_margin_lower_db"), lp.get("max_pole_modulus"),
             *(lp.get("gains", {}).get(k) for k in ("kp", "ki", "kd"))]
            for n, lp in s.get("loops", {}).items()]
    head = ["loop", "verdict", "phase margin [deg]", "crossover [Hz]", "gain margin [dB]",
            "lower gain margin [dB]", "max |z| closed loop", "kp", "ki", "kd"]
    return _table(head, rows) + "<h3>Loop details (design)</h3>" + nested_html(s.get("loops", {}))


def _warnings(s: dict, notes: list[str]) -> list[str]:
    w = [str(x) for x in s.get("warnings", []) or []]
    w += [str(x) for x in (s.get("design") or {}).get("warnings", []) or [] if str(x) not in w]
    if s.get("status") not in (None, "completed"):
        w.append(f"The run ended early: {s['status']} at t = {_fmt(s.get('t_end'))} s"
                 + (f" ({s['message']})" if s.get("message") else ""))
    n = (s.get("counters") or {}).get("speed_clamped_samples", 0) or 0
    if n > 0:
        w.append(f"Speed clamped: in {n} samples the measured speed was outside the range of "
                 "the controller's speed schedule and was clamped to it.")
    zone = (s.get("sensitivity_iso14839_3") or {}).get("worst_zone")
    if zone in ("C", "D"):
        w.append(f"ISO 14839-3: the sensitivity peak is in zone {zone} "
                 f"(|S| = {_fmt(s['sensitivity_iso14839_3']['worst_peak'])}).")
    for name, lp in (s.get("loops") or {}).items():
        if lp.get("verdict") in ("unstable", "marginal"):
            w.append(f"Loop analysis: the {name} loop is {lp['verdict']} (phase margin "
                     f"{_fmt(lp.get('phase_margin_deg'), 4)} deg, largest closed-loop |z| = "
                     f"{_fmt(lp.get('max_pole_modulus'))}).")
    if s.get("loops_verdict") in ("unstable", "marginal"):
        w.append(f"Loops verdict: {s['loops_verdict']}. {s.get('verdict', '')}")
    a = s.get("allocation") or {}
    if a.get("infeasible_samples", 0) > 0:
        w.append(f"Force allocation infeasible in {a['infeasible_samples']} samples (null-space "
                 f"shift {a.get('null_space_shift_samples', 0)}, NNLS {a.get('nnls_samples', 0)}).")
    for key, what in (("current_limited_samples", "coil currents clipped at the limit"),
                      ("gap_floor_samples", "gap estimate at its floor"),
                      ("controller_faults", "controller faults")):
        if a.get(key, 0) > 0:
            w.append(f"Allocation: {what} in {a[key]} samples.")
    c = s.get("contacts") or {}
    if c.get("total_entries", 0) > 0:
        w.append(f"Contacts: the rotor touched the stops {c['total_entries']} times "
                 f"({c.get('base_entries', 0)} base, {c.get('cover_entries', 0)} cover), in "
                 f"contact {100 * c.get('fraction_of_time_in_contact', 0.0):.1f} % of the time.")
    lev = s.get("levitation") or {}
    if lev and not lev.get("lifted_off", True):
        w.append("The rotor never lifts off the base.")
    elif lev and not lev.get("levitating_at_end", True):
        w.append("The rotor does not levitate at the end of the run.")
    if s.get("coil_currents_within_limit") is False:
        w.append("Coil currents exceed the current limit.")
    for q in s.get("push") or []:
        if q.get("recovery_time_s") is None:
            w.append(f"No recovery from the push at t = {_fmt(q.get('t_start_s'))} s.")
    return w + [f"Report: {n}" for n in notes]


def _params(sc) -> str:
    from magbearing.params import describe, parameter_set_notes

    set_name = sc.plant.parameter_set
    notes = parameter_set_notes(type(sc.params()), set_name)
    overrides = dict(getattr(sc.plant, "overrides", {}) or {})
    rows = []
    for r in describe(sc.params()):
        n = notes.get(r["name"], {})
        src = n.get("source") or ("assumed" if n.get("assumed") else "")
        if r["name"] in overrides:
            src = f"scenario override (set: {_fmt(n.get('value'))})"
        rows.append([r["name"], r["value"], r["unit"], src, n.get("note", ""), r["description"]])
    return (f"<p>Parameter set <code>{_esc(set_name)}</code></p>"
            + _table(["name", "value", "unit", "source", "note", "description"], rows))


def _windows(s: dict) -> str:
    wins = s.get("windows") or []
    if not wins:
        return '<p class="muted">The scenario defines no time windows.</p>'
    def um(d: dict, k: str) -> float | None:
        return None if d.get(k) is None else 1e6 * d[k]

    rows = []
    for w in wins:
        ref = w.get("reference_internal_model_off") or {}
        att = w.get("attenuation_db_per_harmonic_x") or {}
        amp = w.get("x_harmonic_amplitude_m") or {}
        rows.append([w.get("label"), f"[{_fmt(w.get('t_start'))}, {_fmt(w.get('t_end'))})",
                     ", ".join(w.get("disturbance_locations", [])) or "none", w.get("samples"),
                     *(um(w, k) for k in ("x_peak_m", "y_peak_m", "x_rms_m", "y_rms_m")),
                     um(ref, "x_rms_m"), w.get("attenuation_db"),
                     "; ".join(f"{k}: {_fmt(a * 1e6, 3)}" for k, a in amp.items()),
                     "; ".join(f"{k}: {_fmt(a, 3)}" for k, a in att.items())])
    head = ["window", "t [s]", "disturbances", "samples", "x peak [µm]", "y peak [µm]",
            "x rms [µm]", "y rms [µm]", "x rms, IM off [µm]", "attenuation [dB]",
            "x harmonic amplitude [µm]", "attenuation per harmonic x [dB]"]
    return _table(head, rows)


def _sensitivity_figure(sc, speeds: list[float]) -> bytes:
    from matplotlib.figure import Figure

    from magbearing.analysis.sensitivity import bsm_axis_sensitivity
    from magbearing.run import build_case

    case = build_case(sc)
    fig = Figure(figsize=(8, 3.4), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    top = 6.0
    for w in speeds:
        r = bsm_axis_sensitivity(case.design.form, w, delay=sc.controller.compute_delay,
                                 points=600)
        ax.semilogx(r.freq_hz, r.magnitude, lw=1.2, label=f"{w * 30 / math.pi:.0f} rpm")
        top = max(top, 1.15 * r.peak)
    for lo, hi, zone, colour in ZONES:
        ax.axhspan(lo, min(hi, top), color=colour, zorder=0)
        ax.text(1.02, (lo + min(hi, top)) / 2, zone, transform=ax.get_yaxis_transform(),
                va="center", fontweight="bold")
    ax.set_ylim(0, top)
    ax.set_xlabel("f [Hz]")
    ax.set_ylabel("|S|")
    ax.set_title("Axis sensitivity |S| with the ISO 14839-3 zones")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return buf.getvalue()


def _sensitivity(s: dict, sc, notes: list[str]) -> str:
    sens = s.get("sensitivity_iso14839_3")
    if not sens:
        return '<p class="muted">No sensitivity (no controller design).</p>'
    per = sens.get("per_speed_rad_s", {})
    rows = [[float(k), float(k) * 30 / math.pi, v.get("peak"), v.get("peak_db"),
             v.get("peak_freq_hz"), v.get("zone")] for k, v in per.items()]
    out = _table(["speed [rad/s]", "speed [rpm]", "peak |S|", "peak [dB]", "at [Hz]", "zone"],
                 rows)
    out += (f"<p>Worst peak {_esc(_fmt(sens.get('worst_peak')))}, zone "
            f"<b>{_esc(sens.get('worst_zone'))}</b>. Zones: A &lt; 3 (9.5 dB), B 3 to 4, "
            "C 4 to 5, D &gt; 5 (14 dB).</p>")
    if sc is not None:
        try:
            out += _figure(_sensitivity_figure(sc, [float(k) for k in per]),
                           "|S| of one bearing axis (c_s = 0 model), zone bands A to D")
        except Exception as exc:  # noqa: BLE001 - the report must render anyway
            notes.append(f"sensitivity figure not drawn ({type(exc).__name__}: {exc})")
    return out


def _power_windows(s: dict, sc) -> list[tuple[str, float | None, float | None]]:
    out: list[tuple[str, float | None, float | None]] = [("whole run", None, None)]
    if sc is None:
        return out
    settle = getattr(getattr(sc, "simulation", None), "settle_time", None)
    if settle:
        out.append((f"after settle time ({_fmt(settle)} s)", settle, None))
    out += [(w.label or "window", w.t_start, w.t_end) for w in getattr(sc, "window", ())]
    for q in getattr(sc, "push", ()):
        out += [("before push", None, q.t_start), ("from push on", q.t_start, None)]
    return out


def _power(s: dict, result, sc) -> str:
    from magbearing.analysis.power import bsm_resistances, coil_power

    if _is_bsm(s):
        res: dict[str, float | None] = (bsm_resistances(sc.params()) if sc is not None
                                        else {k: None for k in ("i_x", "i_y", "i_m")})
    else:
        res = {n: None for n in result.states.names if n.startswith("i_")}
    known = any(r is not None for r in res.values())
    head = ["window", "samples"] + [f"{n} rms [A]" for n in res]
    head += ([f"{n} loss [W]" for n in res] + ["total loss [W]"]) if known else []
    head += [f"peak |{n}| [{u}]" for n, u in zip(result.applied.names, result.applied.units)]
    rows = []
    for label, t0, t1 in _power_windows(s, sc):
        p = coil_power(result, res, t0, t1)
        row = [label, p["samples"]] + [c["rms_A"] for c in p["coils"].values()]
        if known:
            row += [c["copper_loss_W"] for c in p["coils"].values()] + [p["total_copper_loss_W"]]
        rows.append(row + [v["peak"] for v in p["peak_applied"].values()])
    note = ("Copper loss I_rms² R with " + ", ".join(f"{n}: {_fmt(r)} Ω" for n, r in res.items())
            if known else "The parameter set has no coil resistance: RMS currents only")
    return _table(head, rows) + f'<p class="muted">{_esc(note)}; windows [t0, t1).</p>'


def _figures(run_dir: Path) -> str:
    pngs = sorted(run_dir.glob("*.png"), key=lambda p: (
        FIGURE_ORDER.index(p.name) if p.name in FIGURE_ORDER else len(FIGURE_ORDER), p.name))
    if not pngs:
        return '<p class="muted">No figures in the folder.</p>'
    return '<div class="figs">' + "".join(_figure(p.read_bytes(), p.name) for p in pngs) + "</div>"


# ----------------------------------------------------------------------------- report
def _try(notes: list[str], what: str, fn, *args) -> str:
    try:
        return fn(*args)
    except Exception as exc:  # noqa: BLE001 - one failed section must not stop the report
        notes.append(f"{what} not available ({type(exc).__name__}: {exc})")
        return f'<p class="muted">{_esc(what)} not available.</p>'


def write_report(run_dir: str | Path, *, title: str | None = None) -> Path:
    """Write ``run_dir/report.html`` (self-contained) and return its path."""
    run_dir = Path(run_dir)
    notes: list[str] = []
    try:
        summary = json.loads((run_dir / "summary.json").read_text())
    except (OSError, ValueError) as exc:
        summary = {}
        notes.append(f"summary.json not readable ({exc})")
    toml_path = run_dir / "scenario.toml"
    scenario_text = toml_path.read_text() if toml_path.exists() else ""
    sc = None
    try:
        from magbearing.scenario import load_scenario

        sc = load_scenario(toml_path)
    except Exception as exc:  # noqa: BLE001
        notes.append(f"scenario not loaded ({type(exc).__name__}: {exc})")
    result = None
    try:
        from magbearing.sim.result import SimResult

        result = SimResult.load_npz(run_dir / "timeseries.npz")
    except Exception as exc:  # noqa: BLE001
        notes.append(f"timeseries.npz not readable ({type(exc).__name__}: {exc})")
    name = summary.get("scenario") or getattr(sc, "name", run_dir.name)
    title = title or f"magbearing run: {name}"
    bsm = _is_bsm(summary)

    parts = [("status", "Status", _try(notes, "status", _status, summary)),
             ("metrics", "Key metrics", _try(notes, "metrics", _metrics, summary)),
             ("figures", "Time plots", _figures(run_dir))]
    if bsm:
        parts += [("windows", "Time windows", _try(notes, "windows table", _windows, summary)),
                  ("sensitivity", "Sensitivity (ISO 14839-3)",
                   _try(notes, "sensitivity", _sensitivity, summary, sc, notes))]
    else:
        parts.append(("loops", "Loops", _try(notes, "loop table", _loops, summary)))
    parts.append(("power", "Coil currents and power",
                  _try(notes, "coil power", _power, summary, result, sc) if result is not None
                  else '<p class="muted">No time series.</p>'))
    if summary.get("design") is not None:
        parts.append(("design", "Design", nested_html(summary["design"])))
    params = (_try(notes, "plant parameters", _params, sc) if sc is not None
              else '<p class="muted">Plant parameters not available.</p>')
    parts.append(("scenario", "Scenario", "<h3>Plant parameters</h3>" + params
                  + f"<h3>scenario.toml</h3><pre>{_esc(scenario_text)}</pre>"))

    warnings = _warnings(summary, notes)   # after the sections: they add notes
    warn = (f'<div class="warnings"><ul>{"".join(f"<li>{_esc(w)}</li>" for w in warnings)}</ul>'
            "</div>" if warnings else '<div class="nowarn">No warnings.</div>')
    parts.insert(1, ("warnings", f"Warnings ({len(warnings)})", warn))
    nav = "".join(f'<a href="#{a}">{_esc(t)}</a>' for a, t, _ in parts)
    desc = getattr(sc, "description", "") or ""
    doc = (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
           f"<title>{_esc(title)}</title><style>{CSS}</style></head><body>\n"
           f"<h1>{_esc(title)}</h1><p class=\"muted\">{_esc(desc)}</p><nav>{nav}</nav>\n"
           + "".join(_section(a, t, b) for a, t, b in parts) + "</body></html>\n")
    out = run_dir / "report.html"
    out.write_text(doc, encoding="utf-8")
    return out
