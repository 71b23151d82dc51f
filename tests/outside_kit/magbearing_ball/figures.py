"""Figures of a ball run. Each function returns a matplotlib Figure and has no side
effects (``matplotlib.figure.Figure``, not pyplot)."""

from __future__ import annotations

from matplotlib.figure import Figure

from magbearing.sim.result import SimResult


def gap_figure(result: SimResult, r, *, g_min: float, g_max: float, title: str = "") -> Figure:
    """True and measured gap against the setpoint ``r`` [m], with the travel limits."""
    fig = Figure(figsize=(8, 3.6), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    t = result.t
    ax.plot(t, result.measured["g_meas"] * 1e3, lw=0.5, color="0.65", label="measured")
    ax.plot(t, result.states["g"] * 1e3, lw=1.0, color="C0", label="gap g")
    ax.plot(t, r * 1e3, lw=0.9, ls="--", color="k", label="setpoint")
    for lim, what in ((g_min, "magnet cover"), (g_max, "floor")):
        ax.axhline(lim * 1e3, lw=0.8, ls=":", color="r")
        ax.text(t[-1] if t.size else 0.0, lim * 1e3, what, ha="right", va="bottom", fontsize=8,
                color="r")
    ax.invert_yaxis()        # the magnet is on top: a smaller gap is higher up
    ax.set_xlabel("t [s]")
    ax.set_ylabel("gap [mm] (magnet on top)")
    ax.set_title(title or "Gap")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center right", fontsize=8)
    return fig


def current_figure(result: SimResult, *, bias: float, current_limit: float,
                   title: str = "") -> Figure:
    """Coil current and its command [A], with the bias and the limit."""
    fig = Figure(figsize=(8, 3.0), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    t = result.t
    ax.plot(t, result.applied["i_cmd"], lw=0.6, color="0.6", label="command")
    ax.plot(t, result.states["i_coil"], lw=1.0, color="C1", label="coil current")
    ax.axhline(bias, lw=0.8, ls="--", color="k", label="bias i0")
    ax.axhline(current_limit, lw=0.8, ls=":", color="r", label="limit")
    ax.set_ylim(-0.05 * current_limit, 1.08 * current_limit)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("current [A]")
    ax.set_title(title or "Coil current")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return fig
