"""A finished sweep's results: the rows of every chunk, the pass yield with its confidence
interval, the worst runs, the time series of the runs asked for, ``summary.json``.

The yield's interval is Clopper-Pearson (exact binomial, ``scipy.stats.binomtest(...)
.proportion_ci(method="exact")``): it never covers less than its confidence level.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from magbearing.scenario import ScenarioError, dump_scenario
from magbearing.sweep.execute import CHUNK_FOLDER, chunk_path
from magbearing.sweep.plan import Plan, chunks
from magbearing.sweep.runner import run_one

CONFIDENCE = 0.95
"""Confidence level of the yield interval [1]."""
SERIES_FOLDER = "series"


def read_rows(plan: Plan, folder: Path, chunk_size: int):
    """Every row of the sweep as a pandas DataFrame sorted by run index; raises
    ScenarioError when a chunk is missing or a run index is missing or repeated."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = chunks(plan.runs, chunk_size)
    missing = [j for j in range(len(parts)) if not chunk_path(folder, plan, j).exists()]
    if missing:
        raise ScenarioError(f"{folder / CHUNK_FOLDER}: {len(missing)} of {len(parts)} chunks "
                            f"missing (first: {missing[0]}); allowed: run the same sweep "
                            "again to finish it")
    table = pa.concat_tables([pq.read_table(chunk_path(folder, plan, j))
                              for j in range(len(parts))])
    df = table.to_pandas().sort_values("run_index", kind="stable").reset_index(drop=True)
    idx = df["run_index"].to_numpy()
    if idx.size != plan.runs or (idx != range(plan.runs)).any():
        raise ScenarioError(f"{folder}: the chunks hold {idx.size} rows for {plan.runs} runs "
                            "or repeat a run index; allowed: one row per run")
    return df


def yield_interval(passed: int, runs: int, confidence: float = CONFIDENCE) -> dict[str, Any]:
    """Pass yield and its Clopper-Pearson interval."""
    from scipy.stats import binomtest

    if runs == 0:
        return {"passed": 0, "runs": 0, "yield": None, "low": None, "high": None,
                "confidence": confidence, "method": "clopper-pearson"}
    ci = binomtest(passed, runs).proportion_ci(confidence_level=confidence, method="exact")
    return {"passed": int(passed), "runs": int(runs), "yield": passed / runs,
            "low": float(ci.low), "high": float(ci.high), "confidence": confidence,
            "method": "clopper-pearson"}


def worst_runs(plan: Plan, df, n: int) -> list[int]:
    """Run indices of the ``n`` worst runs by ``keep.by`` (NaN last)."""
    by = plan.spec.keep.by
    if not n or by is None or by not in df:
        return []
    ordered = df.sort_values(by, ascending=not plan.spec.keep.largest_is_worst,
                             na_position="last", kind="stable")
    return [int(i) for i in ordered["run_index"].head(n)]


def kept_runs(plan: Plan, df) -> dict[int, str]:
    """Run index -> why its time series is kept (worst by keep.by, or failed)."""
    keep = plan.spec.keep
    out = {i: f"worst by {keep.by}" for i in worst_runs(plan, df, keep.worst)}
    for i in df.loc[~df["passed"], "run_index"].head(keep.failures):
        out.setdefault(int(i), "failed")
    return out


def save_series(plan: Plan, folder: Path, df, kept: dict[int, str]) -> list[dict[str, Any]]:
    """Simulate the kept runs again (run i is reproducible) and save their time series,
    summary and scenario under ``series/run_<i>/``; checks the run gives its row again."""
    from magbearing import jsonio

    out = []
    for i, why in sorted(kept.items()):
        row, kept_run = run_one(plan, i, keep_run=True)
        entry = {"run_index": i, "why": why, "folder": None, "same_as_row": None}
        if kept_run is not None:
            case, run, summary = kept_run
            sub = folder / SERIES_FOLDER / f"run_{i:07d}"
            sub.mkdir(parents=True, exist_ok=True)
            run.result.save_npz(sub / "timeseries.npz")
            jsonio.write_json(sub / "summary.json", summary)
            (sub / "scenario.toml").write_text(dump_scenario(case.scenario))
            entry["folder"] = str(sub.relative_to(folder))
            stored = df.loc[df["run_index"] == i].iloc[0]
            entry["same_as_row"] = all(
                _same(stored.get(c), v) for c, v in row["metrics"].items() if c in df)
        out.append(entry)
    return out


def _same(a: Any, b: Any) -> bool:
    a, b = float(a), float(b)
    return (math.isnan(a) and math.isnan(b)) or a == b


def summarize_sweep(plan: Plan, df, execution: dict[str, Any], kept: list[dict[str, Any]]
                    ) -> dict[str, Any]:
    """The JSON-ready summary of the sweep (written as ``summary.json``)."""
    statuses = df["status"].value_counts().to_dict()
    failed_by = df.loc[~df["passed"], "failed_criterion"].value_counts().to_dict()
    metrics = {}
    for c in plan.columns:
        col = df[c]
        if col.notna().any():
            metrics[c] = {"min": col.min(), "max": col.max(), "mean": col.mean(),
                          "p50": col.quantile(0.5), "p99": col.quantile(0.99)}
    worst = worst_runs(plan, df, max(plan.spec.keep.worst, 10))
    cols = ["run_index", *plan.varied_keys, "seed", "status", "passed"]
    if plan.spec.keep.by:
        cols.append(plan.spec.keep.by)
    return {
        "name": plan.spec.name, "description": plan.spec.description,
        "spec_hash": plan.spec_hash, "runs": plan.runs,
        "pass": {"status": plan.spec.pass_.status, "criteria": list(plan.spec.pass_.criteria)},
        "yield": yield_interval(int(df["passed"].sum()), len(df)),
        "status_counts": {str(k): int(v) for k, v in statuses.items()},
        "failed_by": {str(k): int(v) for k, v in failed_by.items()},
        "varied": {k: {"min": df[k].min(), "max": df[k].max()} if df[k].dtype.kind in "fi"
                   else {"values": sorted(map(str, df[k].unique()))} for k in plan.varied_keys},
        "nominal": plan.nominal,
        "keep_by": plan.spec.keep.by,
        "metrics": metrics,
        "worst": [{c: _plain(r[c]) for c in cols} for _, r in
                  df.set_index("run_index", drop=False).loc[worst].iterrows()] if worst else [],
        "kept_series": kept,
        "execution": execution,
    }


def _plain(v: Any) -> Any:
    return v.item() if hasattr(v, "item") else v
