"""The symbolic builder reproduces the hand-written slice-motor plant: a sympy description
of ``magbearing.plants.bsm.model`` (``slice_motor_description.py`` beside this file) gives
the same right-hand side, outputs and touchdown margin, in Python and in C, at many random
states, inputs and times, to 1e-12 relative (each component relative to its largest
magnitude over the sample), with the shipped parameter set and with changed parameters."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from magbearing._core.build import load_core
from magbearing.plants.bsm.model import (AngleLockedDisturbance, BSMPlantInputs, c_plant_binding,
                                         output, rhs, touchdown_margin)
from magbearing.plants.bsm.params import default_bsm_params
from magbearing.symbolic import build_plant, load_description

DESCRIPTION = Path(__file__).with_name("slice_motor_description.py")
RTOL = 1e-12              # relative to the largest |value| of each component over the sample
N_POINTS = 400
# parameter changes applied to both models (the second parametrization)
CHANGED = {"mass": 0.13, "k_s": 1.4e4, "c_s": 0.45, "k_i": 1.9, "R": 1.1, "L": 2.6e-3,
           "psi_pm": 0.013, "phases": 3, "pole_pairs": 2, "k_load": 2.0e-7}


def _hand_inputs(desc, changes):
    dist = tuple(AngleLockedDisturbance(loc, int(h), a, ph, sq, w_ref, t_on, t_off)
                 for loc, (h, a, ph, sq, w_ref, t_on, t_off) in desc.DISTURBANCES.items())
    return BSMPlantInputs(default_bsm_params(**changes), dist)


def _points(seed: int, n: int):
    rng = np.random.default_rng(seed)
    scale = np.array([5.0, 5.0, 5.0, 4e-4, 4e-4, 30.0, 0.2, 0.2, 2500.0])
    X = rng.uniform(-1.0, 1.0, (n, 9)) * scale
    X[:, 5] = rng.uniform(-30.0, 60.0, n)           # phi over several turns, negative too
    U = rng.uniform(-24.0, 24.0, (n, 3))
    T = rng.uniform(0.0, 0.6, n)                     # inside and outside the windows
    return T, X, U


def _assert_close(what: str, ref: np.ndarray, got: np.ndarray) -> None:
    scale = np.max(np.abs(ref), axis=0)
    err = np.max(np.abs(ref - got), axis=0)
    assert np.all(err <= RTOL * scale), f"{what}: error {err} against magnitude {scale}"


@pytest.fixture(scope="module")
def described():
    import importlib.util

    spec = importlib.util.spec_from_file_location("slice_motor_description_module", DESCRIPTION)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, load_description(DESCRIPTION)


@pytest.mark.parametrize("changes", [{}, CHANGED], ids=["shipped-set", "changed-parameters"])
def test_python_rhs_output_event_equal_the_hand_written_model(described, changes):
    module, d = described
    plant = build_plant(d, changes)
    hand = _hand_inputs(module, changes)
    assert plant.state_names == ("i_x", "i_y", "i_m", "x", "y", "phi", "v_x", "v_y", "omega")
    assert plant.output_names == ("i_x", "i_y", "i_m", "x", "y", "phi", "omega")
    T, X, U = _points(1, N_POINTS)
    ref = {"rhs": [], "output": [], "event": []}
    got = {"rhs": [], "output": [], "event": []}
    for t, x, u in zip(T, X, U):
        ref["rhs"].append(rhs(t, x, u, hand))
        got["rhs"].append(plant.rhs(t, x, u, plant.params))
        ref["output"].append(output(t, x, u, hand))
        got["output"].append(plant.output(t, x, u, plant.params))
        ref["event"].append([touchdown_margin(t, x, hand)])
        got["event"].append([plant.event(t, x, plant.params)])
    for what in ref:
        _assert_close(what, np.array(ref[what]), np.array(got[what]))


@pytest.mark.parametrize("changes", [{}, CHANGED], ids=["shipped-set", "changed-parameters"])
def test_generated_c_equals_the_hand_written_c(described, changes):
    module, d = described
    plant = build_plant(d, changes)
    hand = _hand_inputs(module, changes)
    ffi, lib = load_core()
    hand_desc, keep1 = c_plant_binding(ffi, lib, hand)
    sym_desc, keep2 = plant.c_binding(ffi, lib, plant.params)
    T, X, U = _points(2, N_POINTS)
    rows = {k: ([], []) for k in ("rhs", "output", "event", "python rhs")}
    for t, x, u in zip(T, X, U):
        xb, ub = ffi.new("double[]", list(x)), ffi.new("double[]", list(u))
        for j, desc in enumerate((hand_desc, sym_desc)):
            dx, y = ffi.new("double[]", 9), ffi.new("double[]", 7)
            desc.rhs(float(t), xb, ub, desc.params, dx)
            desc.output(float(t), xb, ub, desc.params, y)
            rows["rhs"][j].append(list(dx))
            rows["output"][j].append(list(y))
            rows["event"][j].append([desc.event(float(t), xb, desc.params)])
        rows["python rhs"][0].append(rows["rhs"][1][-1])                # generated C
        rows["python rhs"][1].append(plant.rhs(t, x, u, plant.params))  # generated Python
    for what, (ref, got) in rows.items():
        _assert_close(what, np.array(ref), np.array(got))
    del keep1, keep2


def test_the_generated_c_has_no_hand_written_part(described):
    _module, d = described
    text = build_plant(d).c_source
    assert "Generated from the description 'slice_motor'" in text
    assert text.count("void mbsym_") == 3 and "double mbsym_event" in text
    assert "bsm_" not in text
