"""The whole notebook flow in one test: load a shipped scenario, change two keys with
``replace``, simulate, take the results as an xarray Dataset and a pandas frame, and get
python-control objects whose margins agree with the summary's."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

import magbearing as mb

PM_TOL_DEG = 0.1          # python-control's margin against the tool's own, in degrees


def test_load_replace_simulate_export_and_control_margins():
    import control

    with resources.as_file(resources.files("magbearing") / "scenarios" / "ems_levitation.toml") as p:
        sc = mb.load_scenario(p)
    short = sc.replace("t_end", 2.0, "seed", 7)
    assert (short.t_end, short.seed) == (2.0, 7) and sc.t_end == 30.0

    res = mb.simulate(short)
    assert res.status == res.summary["status"] == "completed"
    ts = short.controller.sample_time
    assert res.summary["samples"] == round(2.0 / ts)

    ds = res.result.to_xarray()
    assert ds["t"].size == res.summary["samples"]
    z = [v for v in ds.data_vars if v.endswith("__z") and v.startswith("states")][0]
    assert ds[z].attrs["units"] == "m"
    np.testing.assert_array_equal(ds[z].values, res.states["z"])
    df = res.result.to_pandas()
    assert len(df) == res.summary["samples"]
    np.testing.assert_array_equal(df.index.values, res.result.t)

    d = mb.design(short)
    loops = d.to_control()["loops"]
    for name, want in ((n, lp["phase_margin_deg"]) for n, lp in d.summary["loops"].items()):
        _, pm, *_ = control.stability_margins(loops[name]["loop"])
        assert pm == pytest.approx(want, abs=PM_TOL_DEG), name
