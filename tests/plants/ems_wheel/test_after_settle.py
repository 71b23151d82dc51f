"""The EMS wheel's ``after_settle`` block: peak coil currents and current commands from
the settled lift-off on (closed forms on a synthetic run), and the kit's summary."""

import numpy as np
import pytest

from magbearing.plants.ems_wheel.kit import KIT
from magbearing.plants.ems_wheel.metrics import SETTLE_RULE, after_settle_metrics
from magbearing.plants.ems_wheel.model import INPUT_NAMES
from magbearing.scenario import scenario_from_dict
from magbearing.sim.result import SimResult, Signals

REL = 1e-12
TS = 1e-3                   # s
N = 200
SETTLE = 0.05               # s


def _result():
    t = np.arange(N) * TS
    # coil j: a lift-off spike 10 j A before SETTLE, then a ramp to j A at the end
    cur = np.column_stack([np.where(t < SETTLE, 10.0 * j, j * t / t[-1]) for j in range(1, 5)])
    cmd = 0.5 * cur
    names = tuple(f"i_{j}" for j in range(1, 5))
    sig = lambda n, d: Signals(tuple(n), ("A",) * len(n), d)  # noqa: E731
    return SimResult(t=t, states=sig(names, cur), measured=sig(names, cur),
                     commands=sig(INPUT_NAMES, cmd), applied=sig(INPUT_NAMES, cmd),
                     status="completed", t_end=N * TS)


def test_peaks_after_settle():
    m = after_settle_metrics(_result(), SETTLE)
    assert m["settle_rule"] == SETTLE_RULE and m["settle_time_s"] == SETTLE
    assert m["samples"] == N - round(SETTLE / TS)
    assert m["peak_coil_current_A"] == pytest.approx({f"i_{j}": float(j) for j in range(1, 5)},
                                                     rel=REL)
    assert m["peak_current_command_A"] == pytest.approx(
        {n: 0.5 * (j + 1) for j, n in enumerate(INPUT_NAMES)}, rel=REL)


def test_never_settled_gives_nulls():
    m = after_settle_metrics(_result(), None)
    assert m["samples"] == 0 and m["settle_time_s"] is None
    assert set(m["peak_coil_current_A"].values()) == {None}
    assert set(m["peak_current_command_A"].values()) == {None}


def test_kit_summary_has_both():
    import tomllib

    data = tomllib.loads(KIT.example_scenarios()["levitation"])
    case = KIT.build_case(scenario_from_dict(data))
    run = KIT.run_case(case)
    s = KIT.summarize(case, run)
    settled = s["z_step"]["settling_time_2pct_s"]
    assert s["after_settle"] == after_settle_metrics(run.result, settled)
    keys = list(s)
    assert keys.index("after_settle") == keys.index("peak_coil_current_A") + 1
    assert settled is not None and s["after_settle"]["samples"] > 0
    for j in range(1, 5):      # the lift-off peak is left out
        assert s["after_settle"]["peak_coil_current_A"][f"i_{j}"] < \
            s["peak_coil_current_A"][f"i_{j}"]
