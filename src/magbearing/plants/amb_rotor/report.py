"""The AMB rotor's sections of a run's HTML report."""

from __future__ import annotations

import html

from magbearing.kit import ReportInput


def _fmt(v) -> str:
    return "-" if v is None else (f"{v:.4g}" if isinstance(v, float) else html.escape(str(v)))


def report_sections(data: ReportInput) -> list[tuple[str, str, str]]:
    s = data.summary
    m = s.get("metrics", {}) or {}
    d = s.get("design", {}) or {}
    rows = "".join(f"<tr><td>{html.escape(ax)}</td><td>{_fmt(v['k_s_N_m'])}</td>"
                   f"<td>{_fmt(v['k_i_N_A'])}</td></tr>"
                   for ax, v in (d.get("bearing_linearization") or {}).items())
    bearings = ("<table><tr><th>axis</th><th>k_s [N/m]</th><th>k_i [N/A]</th></tr>"
                f"{rows}</table>")
    sens = "".join(f"<tr><td>{html.escape(ax)}</td><td>{_fmt(v['peak'])}</td>"
                   f"<td>{_fmt(v['peak_freq_hz'])}</td><td>{html.escape(v['zone'])}</td></tr>"
                   for ax, v in (d.get("sensitivity") or {}).items())
    sens_t = ("<table><tr><th>axis</th><th>peak |S|</th><th>at [Hz]</th><th>zone</th></tr>"
              f"{sens}</table>") if sens else "<p>No controller.</p>"
    sync = m.get("synchronous_response")
    rej = m.get("rejection_off")
    sync_t = "<p>No synchronous response in the window.</p>"
    if sync:
        rows = "".join(
            f"<tr><td>{html.escape(n)}</td><td>{_fmt(v.get('h1_m'))}</td>"
            f"<td>{_fmt((rej or {}).get('synchronous_response', {}).get(n, {}).get('h1_m'))}</td>"
            f"<td>{_fmt((rej or {}).get('attenuation_db', {}).get(n))}</td></tr>"
            for n, v in sync.items())
        sync_t = ("<table><tr><th>sensor</th><th>1x amplitude [m]</th><th>rejection off [m]</th>"
                  f"<th>attenuation [dB]</th></tr>{rows}</table>")
    return [("amb-bearings", "AMB rotor: bearings about the gravity load", bearings),
            ("amb-sensitivity", "AMB rotor: ISO 14839-3 sensitivity per axis", sens_t),
            ("amb-synchronous", "AMB rotor: synchronous response in the window", sync_t)]
