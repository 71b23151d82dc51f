"""Many cases at once (``run.run_cases``, ``sim.batch.simulate_many``) against each case run
alone (``run.run_case``): the same Runs, main result and companions, number for number.

The slice motor's cases share one structure and go through the batched core in blocks;
the internal-model case's regulator-off reference is a companion run in the same blocks;
the EMS wheel runs batched through its single-run plant; a case with a fault runs alone."""

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from magbearing.cli import demo_path
from magbearing.run import build_case, run_case, run_cases
from magbearing.scenario import load_scenario
from magbearing.sim.batch import block_key, simulate_many

SCENARIOS = demo_path().parent


def _short(name, t_end, **more):
    pairs = {"simulation.settle_time": t_end / 2, **more} if name != "ems_levitation" else more
    return load_scenario(SCENARIOS / f"{name}.toml").replace(
        "t_end", t_end, *[x for kv in pairs.items() for x in kv])


def _assert_same(a, b):
    assert a.status == b.status and a.t_end == b.t_end
    assert_array_equal(a.t, b.t)
    for name in ("states", "measured", "commands", "applied"):
        assert_array_equal(getattr(a, name).data, getattr(b, name).data, err_msg=name)
    assert a.info["controller_counters"] == b.info["controller_counters"]


@pytest.fixture(scope="module")
def demo_cases():
    base = build_case(_short("demo", 0.01))
    cases = []
    for j in range(5):     # one design, five noise seeds and initial offsets
        x0 = np.array(base.x0, float)
        x0[3] += 1e-5 * j
        cases.append(dataclasses.replace(base, x0=x0,
                                         setup=dataclasses.replace(base.setup, seed=10 + j)))
    return cases


def test_runs_of_one_structure_equal_the_runs_alone(demo_cases):
    together = run_cases(demo_cases)
    assert [r.result.info["engine"] for r in together] == ["compiled-batch"] * len(demo_cases)
    for case, run in zip(demo_cases, together):
        alone = run_case(case)
        _assert_same(run.result, alone.result)
        assert run.companions == {} == alone.companions


def test_companion_runs_are_batched_with_the_main_runs():
    sc = _short("bsm_fig6", 0.03, **{
        "window[0].t_start": 0.01, "window[0].t_end": 0.02, "window[1].t_start": 0.02,
        "window[1].t_end": 0.03, "controller.regulator_off_time": 0.02})
    base = build_case(sc)
    cases = [dataclasses.replace(base, setup=dataclasses.replace(base.setup, seed=s))
             for s in (1, 2)]
    together = run_cases(cases)
    for case, run in zip(cases, together):
        alone = run_case(case)
        assert set(run.companions) == {"reference"} == set(alone.companions)
        _assert_same(run.result, alone.result)
        _assert_same(run.companions["reference"], alone.companions["reference"])


def test_a_kit_without_block_kernels_and_a_case_with_faults():
    ems = build_case(_short("ems_levitation", 0.05))
    emss = [dataclasses.replace(ems, setup=dataclasses.replace(ems.setup, seed=s))
            for s in (3, 4)]
    faulty = build_case(_short("demo", 0.005, faults=[
        {"kind": "bias", "channel": "x", "t_start": 0.001, "t_end": 0.004, "bias": 1e-5}]))
    assert faulty.setup.faults
    assert block_key(faulty.plant, faulty.controller, faulty.timing, faulty.setup) is None
    cases = [*emss, faulty]
    together = run_cases(cases)
    assert [r.result.info["engine"] for r in together] == ["compiled-batch"] * 2 + ["compiled"]
    for case, run in zip(cases, together):
        _assert_same(run.result, run_case(case).result)


def test_simulate_many_keeps_the_order_and_runs_a_lone_structure_alone(demo_cases):
    c = demo_cases[0]
    other = dataclasses.replace(c.timing, substeps=2)
    loops = [(c.plant, c.controller, c.timing, c.setup, c.x0),
             (c.plant, c.controller, other, c.setup, c.x0),
             (c.plant, c.controller, c.timing, demo_cases[1].setup, demo_cases[1].x0)]
    got = simulate_many(loops, block=1)
    assert [r.info["engine"] for r in got] == ["compiled", "compiled", "compiled"]
    got = simulate_many(loops)
    assert [r.info["engine"] for r in got] == ["compiled-batch", "compiled", "compiled-batch"]
    assert got[1].states.data.shape[0] == loops[1][2].n_samples
