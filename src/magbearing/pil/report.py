"""Figures and the HTML report section of a processor-in-the-loop run (from ``pil.json``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def _figure(title: str, ylabel: str):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 3.6))
    ax = fig.add_subplot(1, 1, 1)
    ax.set_title(title)
    ax.set_xlabel("time of the replayed sample [s]")
    ax.set_ylabel(ylabel)
    return fig, ax


def pil_figures(data: dict, series: dict) -> dict:
    """``pil_instructions.png`` (instructions per step over the replay, with the budget of
    the sample period at the clock for the assumed CPI) and ``pil_deviation.png`` (the
    target's deviation from the simulated controller per sample)."""
    ts, clock = data["sample_time_s"], data["clock_hz"]
    fig_i, ax_i = _figure("Instructions per step on the emulated Cortex-M4F",
                          "instructions per step")
    fig_d, ax_d = _figure("Target outputs against the simulated controller (open loop)",
                          "|u_target - u_sim| / max|u_sim|")
    cpi = None
    for n, (precision, ser) in enumerate(series.items()):
        p = data["precisions"][precision]
        ins = np.asarray(ser["instructions"], float)
        ax_i.plot(np.arange(ins.size) * ts, ins, lw=0.8, color=f"C{n}", label=precision)
        cpi = p["cost"].get("cpi_assumed", cpi)
        dev = np.asarray(ser["deviation"], float)
        ax_d.semilogy(np.arange(dev.size) * ts, np.maximum(dev, 1e-18), lw=0.8, color=f"C{n}",
                      label=precision)
        b = p["deviation_from_simulated_controller"]["bound"]
        ax_d.axhline(b, ls=":", lw=1, color=f"C{n}", label=f"{precision} bound {b:g}")
    if cpi:
        ax_i.axhline(clock * ts / cpi, color="k", ls="--", lw=1,
                     label=f"budget: period at {clock / 1e6:g} MHz / CPI {cpi:g}")
    ax_i.set_yscale("log")
    for fig, ax in ((fig_i, ax_i), (fig_d, ax_d)):
        ax.legend(fontsize=8)
        fig.tight_layout()
    return {"pil_instructions.png": fig_i, "pil_deviation.png": fig_d}


def pil_section(folder: Path) -> str:
    """The HTML of the report's processor-in-the-loop section."""
    from magbearing.report.html import esc, figure_html, fmt, table

    data = json.loads((folder / "pil.json").read_text())
    rows = []
    for precision, p in data["precisions"].items():
        c = p["cost"]
        ins = c.get("instructions", {})
        frac = c.get("fraction_of_period_max", {})
        cl = p.get("closed_loop") or {}
        qemu = p.get("qemu_cross_check") or {}
        dev_h = cl.get("max_abs_deviation_vs_host_build") or {}
        rows.append([precision, ins.get("min"), ins.get("median"), ins.get("max"),
                     frac.get("cpi_assumed"), c.get("stack_bytes_max"), c.get("code_bytes"),
                     c.get("table_bytes"), p["bit_identical_to_host"],
                     qemu.get("bit_identical_to_unicorn", qemu.get("skipped")),
                     p["deviation_from_simulated_controller"]["max_relative"],
                     max(dev_h.values()) if dev_h else None])
    head = ["precision", "instr. min", "median", "max", "fraction of period (max)",
            "stack [B]", "code [B]", "tables [B]", "= host build", "QEMU = unicorn",
            "dev. from simulated", "closed loop: max |dx| vs host build"]
    body = (f"<p>Scenario <b>{esc(data['scenario'])}</b> on an emulated {esc(data['target'])} at "
            f"{fmt(data['clock_hz'] / 1e6)} MHz, sample time {fmt(data['sample_time_s'])} s. "
            f"Compiler: <code>{esc(' '.join(data['compiler']['flags']))}</code>.</p>"
            + table(head, rows) + f"<p class=\"muted\">{esc(data['note'])}</p>")
    figs = ""
    for fname, caption in (("pil_instructions.png", "instructions per step and the budget line"),
                           ("pil_deviation.png", "deviation from the simulated controller")):
        if (folder / "pil_figures" / fname).exists():
            figs += figure_html((folder / "pil_figures" / fname).read_bytes(), caption)
    return body + (f'<div class="figs">{figs}</div>' if figs else "")

