"""Every installed kit through the batched core: a block of its example runs, each with its
own initial offset and noise seed, equals the same runs made one at a time with
``simulate()`` (compiled), to the bit. Kits with block kernels (the slice motor) run them;
the others run batched through their single-run C functions."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from magbearing.kit import KitError, kits

try:
    KITS = kits()
except KitError:                          # reported by test_kit_conformance
    KITS = {}

N_SAMPLES = 150            # samples per run
N_RUNS = 3                 # runs per block
OFFSET = 1e-3              # relative perturbation of the initial state (of each state's scale)

CASES = [pytest.param(name, label, id=f"{name}-{label}")
         for name, kit in sorted(KITS.items()) for label in sorted(kit.example_scenarios())]


@functools.lru_cache(maxsize=None)
def _case(name: str, label: str):
    from magbearing.scenario import load_scenario_text

    kit = KITS[name]
    case = kit.build_case(load_scenario_text(kit.example_scenarios()[label],
                                             source=f"{name}:{label}"))
    t = case.timing
    return dataclasses.replace(case, timing=dataclasses.replace(
        t, t_end=min(t.t_end, N_SAMPLES * t.ts)))


@pytest.mark.parametrize("name,label", CASES)
def test_block_equals_runs_alone(name, label):
    from magbearing.sim.batch import simulate_batch
    from magbearing.sim.engine import simulate

    case = _case(name, label)
    if case.plant.c_binding is None or (case.setup.controller_on and case.controller is None):
        pytest.skip(f"{name}:{label} has no compiled loop")
    if getattr(case.setup, "faults", ()):
        pytest.skip(f"{name}:{label} has faults (the batched core refuses them)")
    x0 = np.array(case.x0, float)
    scale = np.where(x0 != 0.0, np.abs(x0), 1e-6)
    x0s = [x0 + OFFSET * j * scale for j in range(N_RUNS)]
    setups = [dataclasses.replace(case.setup, seed=case.setup.seed + j) for j in range(N_RUNS)]
    block = simulate_batch([case.plant] * N_RUNS, [case.controller] * N_RUNS, case.timing,
                           setups, x0s)
    for j in range(N_RUNS):
        alone = simulate(case.plant, case.controller, case.timing, setups[j], x0s[j],
                         engine="compiled")
        got = block.results[j]
        assert (got.status, got.t_end) == (alone.status, alone.t_end)
        for part in ("states", "measured", "commands", "applied"):
            assert_array_equal(getattr(got, part).data, getattr(alone, part).data,
                               err_msg=f"{name}:{label} run {j} {part}")

