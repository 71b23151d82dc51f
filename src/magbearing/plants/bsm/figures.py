"""Plots of a run. Each function returns a matplotlib Figure and has no side effects."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from magbearing.sim.result import SimResult


def _figure(rows: int, title: str) -> tuple[Figure, list]:
    fig = Figure(figsize=(8, 2.4 * rows), layout="constrained")
    axes = [fig.add_subplot(rows, 1, i + 1) for i in range(rows)]
    fig.suptitle(title)
    return fig, axes


def positions_figure(result: SimResult, title: str = "", settle_time: float = 0.0) -> Figure:
    """Rotor position over the run, and zoomed after the settle time."""
    fig, (ax1, ax2) = _figure(2, title or "Rotor position")
    t = result.t
    for name in ("x", "y"):
        ax1.plot(t, result.states[name] * 1e6, label=name, lw=0.8)
    ax1.set_ylabel("position [um]")
    ax1.legend(loc="upper right")
    after = t >= settle_time
    for name in ("x", "y"):
        ax2.plot(t[after], result.states[name][after] * 1e6, label=name, lw=0.8)
    ax2.set_ylabel(f"after {settle_time:g} s [um]")
    ax2.set_xlabel("t [s]")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    return fig


def currents_figure(result: SimResult, title: str = "") -> Figure:
    fig, (ax1, ax2) = _figure(2, title or "Coil currents and voltages")
    t = result.t
    for name in ("i_x", "i_y", "i_m"):
        ax1.plot(t, result.states[name], label=name, lw=0.8)
    ax1.set_ylabel("current [A]")
    ax1.legend(loc="upper right")
    for name in result.applied.names:
        ax2.plot(t, result.applied[name], label=name, lw=0.8)
    ax2.set_ylabel("voltage [V]")
    ax2.set_xlabel("t [s]")
    ax2.legend(loc="upper right")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    return fig


def speed_figure(result: SimResult, reference=None, title: str = "") -> Figure:
    fig, (ax,) = _figure(1, title or "Rotor speed")
    t = result.t
    ax.plot(t, result.states["omega"] * 60 / (2 * np.pi), lw=0.9, label="speed")
    if reference is not None:
        ax.plot(t, np.asarray(reference) * 60 / (2 * np.pi), "--", lw=0.9, label="command")
    ax.set_ylabel("speed [rpm]")
    ax.set_xlabel("t [s]")
    ax.legend(loc="lower right")
    ax.grid(True, alpha=0.3)
    return fig


ZONES = ((0.0, 3.0, "A", "#d8f0d8"), (3.0, 4.0, "B", "#fbf3c4"), (4.0, 5.0, "C", "#fde0c2"),
         (5.0, math.inf, "D", "#f8cccc"))


def sensitivity_figure(curves, title: str = "") -> Figure:
    """|S| of one bearing axis per speed (``curves``: speed [rad/s] -> SensitivityResult)
    over the ISO 14839-3 zone bands."""
    fig = Figure(figsize=(8, 3.4), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    top = 6.0
    for w, r in curves.items():
        ax.semilogx(r.freq_hz, r.magnitude, lw=1.2, label=f"{w * 30 / math.pi:.0f} rpm")
        top = max(top, 1.15 * r.peak)
    for lo, hi, zone, colour in ZONES:
        ax.axhspan(lo, min(hi, top), color=colour, zorder=0)
        ax.text(1.02, (lo + min(hi, top)) / 2, zone, transform=ax.get_yaxis_transform(),
                va="center", fontweight="bold")
    ax.set_ylim(0, top)
    ax.set_xlabel("f [Hz]")
    ax.set_ylabel("|S|")
    ax.set_title(title or "Axis sensitivity |S| with the ISO 14839-3 zones")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    return fig
