"""The compiled loop, its Python twin and a solve_ivp oracle agree on the same closed loop."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from magbearing.cli import demo_path
from magbearing.run import build_case, run_case
from magbearing.scenario import load_scenario_text

TWIN_RTOL = 1e-9        # compiled vs Python engine: same arithmetic up to rounding
ORACLE_ATOL_M = 1e-9    # RK4 (4 substeps at 10 kHz) vs DOP853 at rtol 1e-13


def _scenario(t_end=0.03, extra=""):
    text = demo_path().read_text()
    text = text.replace("t_end = 0.2 ", f"t_end = {t_end} ").replace("settle_time = 0.05", "settle_time = 0.01")
    return load_scenario_text(text + extra)


@pytest.fixture(scope="module")
def case():
    return build_case(_scenario())


def test_compiled_equals_python_twin(case):
    rc = run_case(case, engine="compiled").result
    rp = run_case(case, engine="python").result
    assert rc.status == rp.status == "completed"
    scale = np.abs(rp.states.data).max(axis=0) + 1e-30
    assert np.max(np.abs(rc.states.data - rp.states.data) / scale) < TWIN_RTOL
    assert_allclose(rc.applied.data, rp.applied.data, rtol=0, atol=TWIN_RTOL * 24)


def test_engine_agrees_with_solve_ivp_oracle():
    from dataclasses import replace

    sc = _scenario(t_end=0.012)
    case = build_case(sc)
    rc = run_case(case, engine="compiled").result
    oracle_case = replace(case, timing=replace(case.timing, integrator="solve_ivp"))
    ro = run_case(oracle_case, engine="python").result
    dev = np.max(np.abs(rc.states.data[:, 3:5] - ro.states.data[:, 3:5]))
    assert dev < ORACLE_ATOL_M
    # and the oracle is really a different integration (not the same numbers)
    assert dev > 0
