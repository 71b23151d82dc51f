"""The ball as the simulation engine knows it: a ``magbearing.sim.plant.PlantModel`` with
its compiled twin (``model.c``, built into the kit's own library)."""

from __future__ import annotations

from magbearing._core.build import load_kit_library, plant_descriptor
from magbearing.sim.plant import PlantModel

from magbearing_ball import model
from magbearing_ball.params import BallParams

PACKAGE = "magbearing_ball"
EVENT_NAME = "ball touches the magnet's cover"


def kit_library():
    """(ffi, lib) of the kit's C: ``model.c`` declared by ``model.h``."""
    return load_kit_library(PACKAGE, ("model.h",), ("model.c",))


def c_params(kit_ffi, p: BallParams):
    """The C parameter struct ``ball_params`` of ``p`` (in the kit's ffi)."""
    cp = kit_ffi.new("ball_params *")
    cp.mass, cp.k_mag, cp.gravity = p.mass, p.k_mag, p.gravity
    cp.amp_omega = p.amp_bandwidth
    cp.g_min, cp.g_max = p.g_min, p.g_max
    cp.floor_k, cp.floor_lambda = p.floor_stiffness, p.floor_damping
    return cp


def c_binding(ffi, lib, p: BallParams):
    """(mb_plant *, keepalive) for the compiled engine (``ffi``, ``lib``: the core's)."""
    kit_ffi, kit_lib = kit_library()
    cp = c_params(kit_ffi, p)
    desc = plant_descriptor(ffi, kit_ffi, kit_lib, prefix="ball", params=cp, nx=3, nu=1, ny=1,
                            event=True)
    return desc, (cp, kit_ffi, kit_lib)


def ball_plant(p: BallParams) -> PlantModel:
    return PlantModel(name="ball", state_names=model.STATE_NAMES, state_units=model.STATE_UNITS,
                      input_names=model.INPUT_NAMES, input_units=model.INPUT_UNITS,
                      output_names=model.OUTPUT_NAMES, output_units=model.OUTPUT_UNITS,
                      rhs=model.rhs, output=model.output, event=model.event, params=p,
                      c_binding=c_binding, event_name=EVENT_NAME, event_status="touchdown")
