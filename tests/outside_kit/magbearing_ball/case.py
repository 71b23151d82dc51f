"""The ball case: from a scenario to the plant, the PID and the sampled-data loop; the
summary, the design facts and a study row of a run.

The PID (``magbearing.controllers.pid``) reads the measured gap and commands the coil
current with the bias i0 = g0 sqrt(m g / k) from the force balance at g0, limited to
[0, current_limit]; the engines run it as ``magbearing.codegen.sil.GeneratedController``
(the Python twin in the Python engine, its C, named constants in double, in the compiled
one).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from magbearing.codegen.sil import GeneratedController
from magbearing.controllers.pid import PIDChannel, PIDForm
from magbearing.synthesis.place import DesignError
from magbearing.kit import Run
from magbearing.scenario.faults import check_fault_channels
from magbearing.sim.blocks import ActuatorChannel, SensorChannel
from magbearing.sim.engine import LoopSetup, Timing, simulate
from magbearing.sim.plant import PlantModel

from magbearing_ball import design
from magbearing_ball.model import levitated_state, rest_state
from magbearing_ball.params import BallParams
from magbearing_ball.plant import ball_plant
from magbearing_ball.scenario import BallScenario

SETTLE_BAND = 0.02
"""Settling band of a setpoint step: 2 % of the step size."""
LEVITATION_BAND = 0.1
"""Levitating at the end: the gap within this fraction of (g0 - g_min) of the setpoint."""


@dataclass(frozen=True)
class BallCase:
    scenario: BallScenario
    plant: PlantModel
    controller: GeneratedController | None
    timing: Timing
    setup: LoopSetup
    x0: tuple[float, ...]
    params: BallParams
    form: PIDForm | None
    levitation: design.LevitationPoint
    gains: design.PIDGains | None
    closed_loop: dict | None
    r0: float                                   # m, setpoint at t = 0
    profile: tuple[tuple[float, float], ...]    # (s, m) setpoint breakpoints


def setpoint_profile(sc: BallScenario, p: BallParams) -> tuple[float, tuple]:
    """r(0) and the breakpoints: the lift ramp from the floor (start on the floor), then a
    step per ``[[setpoint.step]]`` (two breakpoints at its time)."""
    pts: list[tuple[float, float]] = []
    if sc.initial.start == "floor":
        r0 = p.g_max + p.rest_penetration
        pts.append((sc.setpoint.lift_time, p.g0))
    else:
        r0 = p.g0
    last = p.g0
    for s in sc.setpoint.step:
        pts += [(s.time, last), (s.time, s.gap)]
        last = s.gap
    return r0, tuple(pts)


def gains_of(sc: BallScenario, p: BallParams) -> design.PIDGains:
    return _gains(sc.controller, p)


def _gains(c, p: BallParams) -> design.PIDGains:
    if c.gains == "explicit":
        tf = c.derivative_filter_time if c.derivative_filter_time is not None else 0.0
        return design.PIDGains(kp=c.kp, ki=c.ki, kd=c.kd, tf=tf)
    tu = c.tuning_or_default()
    return design.tune(p, frequency=tu.frequency, damping=tu.damping,
                       integral_time=tu.integral_time, filter_ratio=tu.filter_ratio)


@functools.lru_cache(maxsize=16)
def design_pid(d: BallParams, c, r0: float, profile: tuple):
    """(gains, sampled closed loop, PID form) designed on the parameters ``d`` (the
    design's: ``[design]``, default the plant's) for the controller section ``c``: a
    function of these inputs alone, memoized (many perturbed plants, one design)."""
    lev = design.levitation_point(d)
    gains = _gains(c, d)
    loop = design.closed_loop(d, gains, c.sample_time, delay=c.compute_delay)
    if not loop["stable"]:
        raise DesignError(
            f"controller.gains: the sampled loop is unstable with kp = {gains.kp:.6g} A/m, "
            f"ki = {gains.ki:.6g} A/(m s), kd = {gains.kd:.6g} A s/m at sample_time = "
            f"{c.sample_time:g} s (largest closed-loop |z| = {loop['max_pole_modulus']:.4f}"
            "); allowed: gains giving a stable loop")
    channel = PIDChannel(y_index=0, u_index=0, setpoint=r0, kp=gains.kp, ki=gains.ki,
                         kd=gains.kd, tf=gains.tf, bias=lev.current, lo=0.0,
                         hi=d.current_limit, profile=profile)
    form = PIDForm(ts=c.sample_time, channels=(channel,), nu=1, ny=1,
                   title="levitated ball: PID on the gap, coil current out")
    return gains, loop, form


def build_case(sc: BallScenario) -> BallCase:
    """Gains (tuned or explicit), the sampled closed-loop check (DesignError when it is
    unstable), the PID form, all on the design's parameters, and the loop with the
    plant's."""
    p = sc.params()
    d = sc.design_params()
    c = sc.controller
    lev = design.levitation_point(d)
    r0, profile = setpoint_profile(sc, d)
    form = controller = gains = loop = None
    if c.type == "pid":
        gains, loop, form = design_pid(d, c, r0, profile)
        controller = GeneratedController(form)
    g = sc.sensors.gap
    sensors = (SensorChannel(g.noise_std, g.adc_bits, 0.0, g.range),)
    actuators = (ActuatorChannel(0.0, p.current_limit, sc.actuators.dac_bits),)
    levitated = sc.initial.start == "levitated"
    x0 = levitated_state(p, p.g0) if levitated else rest_state(p)
    timing = Timing(ts=c.sample_time, t_end=sc.t_end, substeps=sc.simulation.substeps,
                    delay=c.compute_delay, integrator=sc.simulation.integrator)
    setup = LoopSetup(sensors=sensors, actuators=actuators, seed=sc.seed,
                      controller_on=c.type == "pid", u_init=(x0[2],),
                      faults=check_fault_channels(sc.faults, ball_plant(p), c.sample_time))
    return BallCase(scenario=sc, plant=ball_plant(p), controller=controller, timing=timing,
                    setup=setup, x0=tuple(float(v) for v in x0), params=p, form=form,
                    levitation=lev, gains=gains, closed_loop=loop, r0=r0, profile=profile)


def run_case(case: BallCase, *, engine: str | None = None,
             progress: Callable[[float], None] | None = None) -> Run:
    result = simulate(case.plant, case.controller, case.timing, case.setup, case.x0,
                      engine=engine or case.scenario.simulation.engine, progress=progress)
    return Run(result=result)


def setpoint(case: BallCase, t) -> np.ndarray:
    """r(t) [m] at the times ``t`` [s] (the PID's profile)."""
    ch = PIDChannel(0, 0, case.r0, 0.0, 0.0, 0.0, profile=case.profile)
    return np.array([ch.setpoint_at(float(v)) for v in np.atleast_1d(t)])


def _f(v) -> float | None:
    """A JSON-ready finite float (None for a missing or non-finite value)."""
    v = float(v)
    return v if math.isfinite(v) else None


def _step_metrics(case: BallCase, t, g) -> list[dict]:
    """Overshoot and 2 % settling time of each setpoint step inside the run."""
    steps = case.scenario.setpoint.step
    out = []
    prev = case.params.g0
    for j, s in enumerate(steps):
        t_next = steps[j + 1].time if j + 1 < len(steps) else math.inf
        w = (t >= s.time) & (t < t_next)
        item: dict[str, Any] = {"time_s": s.time, "from_m": prev, "to_m": s.gap,
                                "overshoot_fraction": None, "settling_time_s": None}
        size = s.gap - prev
        prev = s.gap
        if not np.any(w) or size == 0.0:
            out.append(item)
            continue
        tw, gw = t[w], g[w]
        item["overshoot_fraction"] = _f(max(0.0, float(np.max((gw - s.gap) / size))))
        outside = np.nonzero(np.abs(gw - s.gap) > SETTLE_BAND * abs(size))[0]
        if outside.size == 0:
            item["settling_time_s"] = 0.0
        elif outside[-1] + 1 < tw.size:
            item["settling_time_s"] = _f(tw[outside[-1] + 1] - s.time)
        out.append(item)
    return out


def metrics(case: BallCase, run: Run) -> dict[str, Any]:
    res = run.result
    p = case.params
    t, g, i = res.t, res.states["g"], res.states["i_coil"]
    if t.size == 0:
        return {}
    r = setpoint(case, t)
    err = g - r
    settle = case.scenario.simulation.settle_time
    after = t >= settle
    lifted = np.nonzero(g < p.g_max - 1e-6)[0]
    levitating = bool(res.completed and g[-1] < p.g_max
                      and abs(err[-1]) <= LEVITATION_BAND * (p.g0 - p.g_min))
    return {
        "final_gap_m": _f(g[-1]), "final_setpoint_m": _f(r[-1]),
        "final_gap_error_m": _f(err[-1]),
        "settle_time_s": settle,
        "peak_gap_error_after_settle_m": _f(np.max(np.abs(err[after]))) if np.any(after) else None,
        "rms_gap_error_after_settle_m": (_f(np.sqrt(np.mean(err[after] ** 2)))
                                         if np.any(after) else None),
        "lift_off_time_s": (_f(t[lifted[0]]) if case.scenario.initial.start == "floor"
                            and lifted.size else None),
        "min_gap_m": _f(np.min(g)), "max_gap_m": _f(np.max(g)),
        "levitating_at_end": levitating,
        "peak_coil_current_A": _f(np.max(i)), "current_limit_A": p.current_limit,
        "setpoint_steps": _step_metrics(case, t, g),
    }


def design_summary(case: BallCase) -> dict[str, Any]:
    sc = case.scenario
    c = sc.controller
    out: dict[str, Any] = {
        "levitation_point": case.levitation.as_dict(),
        "controller": c.type, "sample_time_s": c.sample_time, "compute_delay": c.compute_delay,
        "gains_from": c.gains,
    }
    if c.gains == "tuned" and c.type == "pid":
        out["tuning"] = {"frequency_rad_s": c.tuning_or_default().frequency,
                         "damping": c.tuning_or_default().damping,
                         "integral_time_s": c.tuning_or_default().integral_time,
                         "filter_ratio": c.tuning_or_default().filter_ratio,
                         "method": "PD poles of the linearization at g0 placed at s^2 + 2 zeta "
                                   "w s + w^2; ki = kp / T_i; T_f = 1 / (N w)"}
    if case.gains is not None:
        out["gains"] = case.gains.as_dict()
        out["bias_current_A"] = case.levitation.current
        out["closed_loop"] = case.closed_loop
    return out


def summarize(case: BallCase, run: Run) -> dict[str, Any]:
    res = run.result
    sc = case.scenario
    ctl = case.controller
    counters = {k: int(v) for k, v in res.info.get("controller_counters", {}).items()}
    return {
        "scenario": sc.name,
        "status": res.status,
        "t_end": float(res.t_end),
        "message": res.message,
        "engine": str(res.info.get("engine", "")),
        "controller": sc.controller.type,
        "controller_implementation": getattr(ctl, "implementation", "none"),
        "samples": int(res.t.size),
        "controller_faults": int(res.info.get("controller_faults", 0)),
        "counters": counters,
        "metrics": metrics(case, run),
        "design": design_summary(case),
        **({"design_parameters": sc.design_parameters_summary()} if sc.design is not None
           else {}),
        **({"faults": [f.model_dump() for f in sc.faults]} if sc.faults else {}),
    }


def study_row(case: BallCase, run: Run, summary: dict[str, Any],
              window: tuple[float, float]) -> dict[str, Any]:
    """Gap error and current over the window [t0, t1) [s]."""
    res = run.result
    t = res.t
    w = (t >= window[0]) & (t < window[1])
    row: dict[str, Any] = {"scenario": summary.get("scenario"), "status": summary.get("status"),
                           "samples": int(np.count_nonzero(w))}
    if np.any(w):
        err = res.states["g"][w] - setpoint(case, t[w])
        cur = res.states["i_coil"][w]
        row.update({"rms_gap_error_m": _f(np.sqrt(np.mean(err ** 2))),
                    "peak_gap_error_m": _f(np.max(np.abs(err))),
                    "rms_coil_current_A": _f(np.sqrt(np.mean(cur ** 2))),
                    "peak_coil_current_A": _f(np.max(cur))})
    return row

