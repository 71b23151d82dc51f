"""docs/faults.md's campaign tables come from a run: they are exactly what
``scripts/fault_campaign.py --docs`` makes of the committed rows (docs/fault_campaign.json),
the rows cover every case of the campaign, and a sample of the cases run afresh agrees
with them within the script's stated tolerances (``--check`` runs every case)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = 12
"""Cases run afresh in the suite (spread over the campaign; the script checks all)."""


@pytest.fixture(scope="module")
def campaign():
    spec = importlib.util.spec_from_file_location("fault_campaign_doc",
                                                  ROOT / "scripts" / "fault_campaign.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def committed(campaign):
    return json.loads(campaign.ROWS.read_text())


def _key(r):
    return (r["system"], r["fault"], r["severity"], r["onset_s"])


def test_the_tables_are_those_of_the_committed_rows(campaign, committed):
    text = campaign.DOC.read_text()
    assert campaign.render_doc(text, committed) == text, (
        "docs/faults.md's generated tables differ from docs/fault_campaign.json: run "
        "scripts/fault_campaign.py --docs")
    alive = sum(r["survived"] for r in committed)
    assert f"{len(committed)} cases, {alive} survived" in text


def test_the_committed_rows_cover_every_case(campaign, committed):
    cases = {(s, c, sev, onset) for s, c, sev, onset, _ in campaign.expand()}
    assert {_key(r) for r in committed} == cases
    assert len(committed) == len(cases)


def test_row_differences_names_what_moved(campaign, committed):
    row = next(r for r in committed if r["survived"] and r["peak_over_clearance"] > 0.1)
    assert campaign.row_differences(committed, [row]) == []
    near = {**row, "peak_over_clearance": row["peak_over_clearance"] * 1.02}
    assert campaign.row_differences(committed, [near]) == []           # within 5 %
    far = {**row, "peak_over_clearance": row["peak_over_clearance"] * 1.2}
    assert "peak_over_clearance" in campaign.row_differences(committed, [far])[0]
    flipped = {**row, "survived": not row["survived"]}
    assert "survived" in campaign.row_differences(committed, [flipped])[0]


def test_a_sample_of_fresh_runs_agrees_with_the_committed_rows(campaign, committed):
    cases = campaign.expand(sample=SAMPLE)
    rows = campaign._jsonable(campaign.run_campaign(cases))
    assert len(rows) == SAMPLE
    diffs = campaign.row_differences(committed, rows)
    assert not diffs, "; ".join(diffs[:8])
