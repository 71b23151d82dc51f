"""The slice-motor case: from a scenario to the plant, the controller and the loop; summary
and figures of a run."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from magbearing.plants.bsm.controller import BSMController
from magbearing.controllers.speed_profile import SpeedProfile
from magbearing.plants.bsm.baseline_design import BSMBaselineDesign, design_bsm_baseline
from magbearing.plants.bsm.internal_model_design import BSMInternalModelDesign, design_bsm_internal_model
from magbearing.plants.bsm.model import AngleLockedDisturbance, BSMPlantInputs, bsm_plant_model
from magbearing.sim.plant import PlantModel
from magbearing.scenario import Scenario
from magbearing.sim.blocks import ActuatorChannel, SensorChannel
from magbearing.sim.engine import LoopSetup, Timing, simulate
from magbearing.sim.result import SimResult

RPM = 2.0 * math.pi / 60.0


@dataclass(frozen=True)
class Case:
    """Everything one run needs, built once from a scenario."""

    scenario: Scenario
    plant: PlantModel
    controller: BSMController | None
    design: BSMBaselineDesign | BSMInternalModelDesign | None
    timing: Timing
    setup: LoopSetup
    x0: tuple[float, ...]
    speed_profile: SpeedProfile


def speed_profile_of(sc: Scenario) -> SpeedProfile:
    s = sc.speed
    if s.profile == "constant":
        return SpeedProfile("constant", (s.rpm * RPM,))
    if s.profile == "ramp":
        return SpeedProfile("ramp", (s.start_rpm * RPM, s.end_rpm * RPM, s.ramp_start, s.ramp_end))
    return SpeedProfile("heartbeat", (s.mean_rpm * RPM, 2 * math.pi * s.swing_hz, s.rate_hz))


def _disturbances(sc: Scenario) -> tuple[AngleLockedDisturbance, ...]:
    return tuple(AngleLockedDisturbance(
        location=d.location, harmonic=d.harmonic, amplitude=d.amplitude, phase=d.phase_rad,
        speed_squared=d.scaling == "speed_squared", omega_ref=d.reference_rpm * RPM,
        t_on=d.t_on, t_off=d.t_off) for d in sc.disturbance)


def _sensors(sc: Scenario) -> tuple[SensorChannel, ...]:
    s = sc.sensors

    def sym(spec):
        return SensorChannel(spec.noise_std, spec.adc_bits, -spec.range, spec.range)

    cur, pos = sym(s.current), sym(s.position)
    angle = SensorChannel(s.angle.noise_std, s.angle.adc_bits, 0.0, 2 * math.pi)
    return (cur, cur, cur, pos, pos, angle, sym(s.speed))


def build_case(sc: Scenario) -> Case:
    """Design the controller and assemble the loop (raises DesignError on a bad design)."""
    p = sc.params()
    profile = speed_profile_of(sc)
    plant = bsm_plant_model(BSMPlantInputs(p, _disturbances(sc)))
    ctl = sc.controller
    design = controller = None
    if ctl.type == "baseline":
        design = design_bsm_baseline(p, ts=ctl.sample_time, state_poles=ctl.state_poles_complex(),
                                     observer_poles=ctl.observer_poles_complex(),
                                     drive_poles=ctl.drive_poles_complex(),
                                     delay=ctl.compute_delay, speed_profile=profile)
        controller = BSMController(design.form)
    elif ctl.type in ("internal_model", "notch"):
        design = design_bsm_internal_model(
            p, ts=ctl.sample_time, state_poles=ctl.state_poles_complex(),
            observer_poles=ctl.observer_poles_complex(), drive_poles=ctl.drive_poles_complex(),
            delay=ctl.compute_delay, speed_profile=profile, harmonics=ctl.harmonics,
            constant=ctl.constant_mode, omega_range=sc.scheduled_range(),
            points=ctl.schedule_points, zeta=ctl.observer_zeta,
            regulator_off_time=ctl.regulator_off_time,
            mode="notch" if ctl.type == "notch" else "regulator")
        controller = BSMController(design.form)
    v = sc.actuators.voltage_limit
    act = tuple(ActuatorChannel(-v, v, sc.actuators.dac_bits) for _ in range(3))
    w0, w0_dot = profile.omega_and_rate(0.0)
    i_m0 = (p.k_load * w0 * abs(w0) + p.inertia * w0_dot) / p.k_torque
    u_init = (0.0, 0.0, p.R_A * i_m0 + p.k_emf * w0) if ctl.type == "off" else None
    x0 = (0.0, 0.0, i_m0, sc.initial.x, sc.initial.y, sc.initial.phi, sc.initial.vx,
          sc.initial.vy, w0)
    timing = Timing(ts=ctl.sample_time, t_end=sc.t_end, substeps=sc.simulation.substeps,
                    delay=ctl.compute_delay, integrator=sc.simulation.integrator)
    setup = LoopSetup(sensors=_sensors(sc), actuators=act, seed=sc.seed,
                      controller_on=ctl.type != "off", u_init=u_init)
    return Case(scenario=sc, plant=plant, controller=controller, design=design, timing=timing,
                setup=setup, x0=x0, speed_profile=profile)


def reference_case(case: Case) -> Case:
    """The same case with the internal-model part off from t = 0 (for attenuation)."""
    from dataclasses import replace

    form = replace(case.design.form, im_off_time=0.0)
    return replace(case, controller=BSMController(form))


def run_case(case: Case, *, engine: str | None = None,
             progress: Callable[[float], None] | None = None) -> SimResult:
    """Simulate; an internal-model case with windows also runs its reference (regulator
    off), returned in ``result.info["reference_result"]``."""
    eng = engine or case.scenario.simulation.engine
    result = simulate(case.plant, case.controller, case.timing, case.setup, case.x0,
                      engine=eng, progress=progress)
    if case.scenario.controller.type in ("internal_model", "notch") and case.scenario.window:
        ref = reference_case(case)
        result.info["reference_result"] = simulate(ref.plant, ref.controller, ref.timing,
                                                   ref.setup, ref.x0, engine=eng)
        result.info["reference_counters"] = ref.controller.c_counters()
    return result


def summarize(case: Case, result: SimResult) -> dict[str, Any]:
    from magbearing.plants.bsm.metrics import bsm_metrics

    counters = case.controller.c_counters() if case.controller is not None else {}
    ran = "generated C" if "controller" in counters else "built-in"
    if result.info.get("engine") == "python" and case.controller is not None:
        counters = {"speed_clamped_samples": case.controller.twin.clamped}
    return {
        "scenario": case.scenario.name,
        "status": result.status,
        "t_end": result.t_end,
        "message": result.message,
        "engine": result.info.get("engine"),
        "controller": case.scenario.controller.type,
        "controller_implementation": ran,
        "samples": int(result.t.size),
        "metrics": bsm_metrics(result, case.scenario.simulation.settle_time),
        "counters": counters,
        "design": case.design.summary() if case.design is not None else None,
        "warnings": list(getattr(case.design, "warnings", ())),
        "windows": window_summaries(case, result),
        "sensitivity_iso14839_3": sensitivity_summary(case),
    }


def sensitivity_summary(case: Case) -> dict | None:
    """Peak of the axis sensitivity function and ISO 14839-3 zone at the profile's lowest,
    mean and highest speed (the model of ``analysis.sensitivity``, c_s = 0 axis)."""
    from magbearing.analysis.sensitivity import bsm_axis_sensitivity

    if case.design is None:
        return None
    lo, hi = case.speed_profile.range()
    out = {}
    for w in sorted({lo, 0.5 * (lo + hi), hi}):
        out[f"{w:.6g}"] = bsm_axis_sensitivity(case.design.form, w,
                                               delay=case.scenario.controller.compute_delay,
                                               points=600).summary()
    worst = max(v["peak"] for v in out.values())
    return {"per_speed_rad_s": out, "worst_peak": worst,
            "worst_zone": next(v["zone"] for v in out.values() if v["peak"] == worst)}


def window_summaries(case: Case, result: SimResult) -> list[dict]:
    from magbearing.plants.bsm.windows import bsm_window_summary

    sc = case.scenario
    ref = result.info.get("reference_result")
    design_k = (set(sc.controller.harmonics) if sc.controller.type in ("internal_model", "notch")
                else set())
    harmonics = sorted(design_k | {d.harmonic for d in sc.disturbance}) or [1]
    return [bsm_window_summary(result, ref, w.t_start, w.t_end, w.label, harmonics,
                               sc.disturbance, sc.params()) for w in sc.window]


def speed_reference(case: Case, t: np.ndarray) -> np.ndarray:
    return np.array([case.speed_profile.omega(float(v)) for v in t])


def figures(case: Case, result: SimResult) -> dict:
    """The run's figures by file name (no side effects)."""
    from magbearing.plants.bsm.figures import currents_figure, positions_figure, speed_figure

    title = f"{case.scenario.name}: {result.status}"
    out = {"positions.png": positions_figure(result, title,
                                             settle_time=case.scenario.simulation.settle_time),
           "currents.png": currents_figure(result, title),
           "speed.png": speed_figure(result, speed_reference(case, result.t), title)}
    if case.scenario.disturbance:
        from magbearing.plants.bsm.regulation_figures import regulation_figure

        out["regulation.png"] = regulation_figure(result, result.info.get("reference_result"),
                                                  case.plant.params.disturbances, title)
    return out


def design_summary(case: Case) -> dict:
    return case.design.summary() if case.design is not None else {"controller": "off"}


def generate_code(case: Case, *, name: str, precision: str):
    """The scenario's controller as C99 (``magbearing.plants.bsm.codegen``)."""
    from magbearing.codegen.render import CodegenError
    from magbearing.plants.bsm.codegen import generate_bsm

    if case.design is None:
        raise CodegenError("controller.type: 'off' has no controller to generate")
    sc = case.scenario
    kind = sc.controller.type
    if kind in ("internal_model", "notch"):
        kind += f" (harmonics {list(sc.controller.harmonics)}"
        kind += ", constant mode)" if sc.controller.constant_mode else ")"
    return generate_bsm(case.design.form, name=name, precision=precision,
                        voltage_limit=sc.actuators.voltage_limit, scenario=sc.name, kind=kind,
                        delay=sc.controller.compute_delay)


def with_generated_controller(case: Case, code) -> Case:
    """The same case with the generated C controller in the loop (software in the loop)."""
    from dataclasses import replace

    from magbearing.codegen.sil import SILController

    sil = SILController(code, profile_code=case.speed_profile.code,
                        profile_values=case.speed_profile.values,
                        regulator_off_time=case.design.form.im_off_time)
    return replace(case, controller=sil)
