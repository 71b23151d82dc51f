"""The ball's sections of a run report: (anchor, title, HTML) from the run's summary."""

from __future__ import annotations

import html
from typing import Any

from magbearing.kit import ReportInput

SECTION_TITLES = ("Levitation point and gains", "Setpoint response")


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.5g}"
    return str(v)


def _table(rows: list[tuple[str, Any, str]]) -> str:
    body = "".join(f"<tr><th>{html.escape(n)}</th><td class=\"num\">{html.escape(_fmt(v))}</td>"
                   f"<td>{html.escape(u)}</td></tr>" for n, v, u in rows)
    return f'<table class="kv"><tbody>{body}</tbody></table>'


def _design(s: dict) -> str:
    d = s.get("design") or {}
    lev = d.get("levitation_point") or {}
    g = d.get("gains") or {}
    loop = d.get("closed_loop") or {}
    rows = [("gap g0", lev.get("gap_m"), "m"), ("bias current i0", lev.get("bias_current_A"), "A"),
            ("k_s (negative stiffness)", lev.get("k_s_N_per_m"), "N/m"),
            ("k_i (current gain)", lev.get("k_i_N_per_A"), "N/A"),
            ("open-loop unstable pole", lev.get("open_loop_unstable_pole_rad_s"), "rad/s"),
            ("kp", g.get("kp_A_per_m"), "A/m"), ("ki", g.get("ki_A_per_m_s"), "A/(m s)"),
            ("kd", g.get("kd_A_s_per_m"), "A s/m"), ("T_f", g.get("tf_s"), "s"),
            ("sample time", d.get("sample_time_s"), "s"),
            ("largest closed-loop |z|", loop.get("max_pole_modulus"), "1"),
            ("slowest closed-loop decay", loop.get("slowest_decay_rate_per_s"), "1/s")]
    note = ("<p>Gains of u = i0 + kp e + ki s + kd d with e = setpoint - gap: negative, since "
            "more current lifts the ball to a smaller gap.</p>")
    return note + _table(rows)


def _response(s: dict) -> str:
    m = s.get("metrics") or {}
    rows = [("lift-off", m.get("lift_off_time_s"), "s"),
            ("final gap", m.get("final_gap_m"), "m"),
            ("final gap error", m.get("final_gap_error_m"), "m"),
            ("peak |gap error| after the settle time", m.get("peak_gap_error_after_settle_m"), "m"),
            ("RMS gap error after the settle time", m.get("rms_gap_error_after_settle_m"), "m"),
            ("settle time", m.get("settle_time_s"), "s"),
            ("peak coil current", m.get("peak_coil_current_A"), "A"),
            ("levitating at the end", m.get("levitating_at_end"), "")]
    steps = m.get("setpoint_steps") or []
    head = "<tr><th>t [s]</th><th>from [m]</th><th>to [m]</th><th>overshoot</th>" \
           "<th>2 % settling [s]</th></tr>"
    body = "".join("<tr>" + "".join(f"<td class=\"num\">{html.escape(_fmt(q.get(k)))}</td>"
                                    for k in ("time_s", "from_m", "to_m", "overshoot_fraction",
                                              "settling_time_s")) + "</tr>" for q in steps)
    table = (f"<h3>Setpoint steps</h3><table><thead>{head}</thead><tbody>{body}</tbody></table>"
             if steps else '<p class="muted">No setpoint steps.</p>')
    return _table(rows) + table


def report_sections(data: ReportInput) -> list[tuple[str, str, str]]:
    s = data.summary or {}
    m = s.get("metrics") or {}
    if m.get("levitating_at_end") is False and s.get("status") == "completed":
        data.warnings.append("The ball does not levitate at the end of the run (gap "
                             f"{_fmt(m.get('final_gap_m'))} m, setpoint "
                             f"{_fmt(m.get('final_setpoint_m'))} m).")
    if s.get("controller_faults"):
        data.warnings.append(f"The controller held its output in {s['controller_faults']} "
                             "samples (non-finite reading or arithmetic).")
    return [("ball-design", SECTION_TITLES[0], _design(s)),
            ("ball-response", SECTION_TITLES[1], _response(s))]
