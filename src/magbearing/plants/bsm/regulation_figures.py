"""Figures in the manner of the paper's Figs. 6 and 7: normalized position above, the
disturbance amplitude and the rotation frequency below."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from magbearing.sim.result import SimResult


def regulation_figure(result: SimResult, reference: SimResult | None, disturbances,
                      title: str = "") -> Figure:
    fig = Figure(figsize=(8, 7), layout="constrained")
    ax1, ax2, ax3 = (fig.add_subplot(3, 1, i + 1) for i in range(3))
    fig.suptitle(title or "Harmonic disturbance rejection")
    t = result.t
    x = result.states["x"]
    norm_src = reference.states["x"] if reference is not None else x
    settle = t >= min(0.02, t[-1] / 4) if t.size else t
    scale = np.max(np.abs(norm_src[settle])) if np.any(settle) else 1.0
    scale = scale if scale > 0 else 1.0
    if reference is not None:
        ax1.plot(reference.t, reference.states["x"] / scale, color="0.7", lw=0.7,
                 label="internal model off")
    ax1.plot(t, x / scale, lw=0.8, label="x")
    ax1.set_ylabel("x / max|x_off|")
    ax1.legend(loc="upper right")
    phi, w = result.states["phi"], result.states["omega"]
    for loc in ("force", "current", "measurement"):
        ds = [d for d in disturbances if d.location == loc]
        if not ds:
            continue
        amp = np.zeros_like(t)
        for d in ds:
            on = (t >= d.t_on) & (t < d.t_off)
            a = d.amplitude * ((w / d.omega_ref) ** 2 if d.speed_squared else 1.0)
            amp += np.where(on, a * np.cos(d.harmonic * phi + d.phase), 0.0)
        peak = np.max(np.abs(amp)) or 1.0
        ax2.plot(t, amp / peak, lw=0.6, label=loc)
    ax2.set_ylabel("disturbance (normalized)")
    ax2.legend(loc="upper right")
    ax3.plot(t, w / (2 * np.pi), lw=0.9)
    ax3.set_ylabel("rotation frequency [Hz]")
    ax3.set_xlabel("t [s]")
    for ax in (ax1, ax2, ax3):
        ax.grid(True, alpha=0.3)
    return fig
