"""Running a sweep on Dask, chunk by chunk, into one Parquet file per chunk.

The folder holds ``sweep.json`` (the manifest: spec hash, the plan, the chunk size) and
``chunks/<hash16>-<chunk:06d>.parquet``. A chunk file is written by the client process to
a temporary name in the same folder and moved into place with ``os.replace``, so it is
there whole or not at all: a sweep killed at any moment (SIGKILL included) and started again
skips the chunks whose file exists and runs the others, and no run is counted twice.

Executor (nothing here schedules work; Dask does):

* ``scheduler=ADDRESS``: an existing cluster (``dask scheduler`` + ``dask worker``);
* a sweep whose estimated work is below :data:`IN_PROCESS_BELOW_S`: a Dask client in this
  process (one thread), since starting worker processes would cost more than it saves;
* otherwise a ``LocalCluster`` of worker processes (one thread each).
"""

from __future__ import annotations

import math
import os
import secrets
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from magbearing.scenario import ScenarioError
from magbearing.sweep.plan import Plan, chunks
from magbearing.sweep.runner import run_chunk, run_one, single_threaded_blas

MANIFEST = "sweep.json"
CHUNK_FOLDER = "chunks"
IN_PROCESS_BELOW_S = 8.0
"""Estimated serial work [s] below which the sweep runs in this process (a LocalCluster of
worker processes takes 2-6 s to start here)."""
OVERHEAD_LIMIT = 0.02
"""Largest share of a task's time spent on scheduling it [1]."""
TARGET_CHUNK_S = 1.0
"""Work per chunk aimed at when the overhead limit allows less [s] (bounds the number of
files); at least :data:`CHUNKS_PER_WORKER` chunks per worker are kept for balance."""
CHUNKS_PER_WORKER = 8
"""Fewest chunks per worker the chunk size leaves (the last chunks idle some workers)."""


@dataclass(frozen=True)
class Execution:
    """How a sweep ran: the executor chosen and why, workers, chunk size, times [s]."""

    executor: str
    reason: str
    workers: int
    chunk_size: int
    chunks_total: int
    chunks_run: int
    runs_run: int
    wall_s: float
    compute_s: float
    task_overhead_s: float


def chunk_path(folder: Path, plan: Plan, index: int) -> Path:
    return folder / CHUNK_FOLDER / f"{plan.spec_hash[:16]}-{index:06d}.parquet"


def write_atomic(table, path: Path) -> None:
    """The Arrow table as Parquet at ``path``, via a temporary file in the same folder."""
    import pyarrow.parquet as pq

    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    try:
        pq.write_table(table, tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def pilot(plan: Plan) -> float:
    """Run run 0 in this process (builds what is built once: the compiled libraries; the
    first of runs 0 to 7 that simulates gives the metric columns), then time runs 1 to 3
    (each with its own draws, so a design per distinct input is counted), BLAS on one
    thread as in a task: returns the mean time per run [s]."""
    with single_threaded_blas():
        return _pilot(plan)


def _pilot(plan: Plan) -> float:
    for i in range(min(plan.runs, 8)):          # the first run that simulates
        row, _ = run_one(plan, i)
        if row.get("metrics"):
            break
    else:
        raise ScenarioError(f"sweep: none of the first {min(plan.runs, 8)} runs simulates "
                            f"(run {i}: {row['status']}: {row['message']}); allowed: draws "
                            "and grid values inside the scenario's ranges")
    plan.columns = tuple(sorted(row["metrics"]))
    timed = range(1, min(4, plan.runs)) or range(0, 1)
    t0 = time.perf_counter()
    for i in timed:
        run_one(plan, i)
    return (time.perf_counter() - t0) / len(timed)


def check_criteria(plan: Plan) -> None:
    """Every criterion and the 'keep.by' path name a column of the pilot's summary."""
    import difflib

    paths = [(f"pass.criteria[{j}]", c.path) for j, c in enumerate(plan.spec.pass_.parsed())]
    if plan.spec.keep.by is not None:
        paths.append(("keep.by", plan.spec.keep.by))
    for where, path in paths:
        if path == "status" or path in plan.columns:
            continue
        near = difflib.get_close_matches(path, plan.columns, n=1, cutoff=0.6)
        hint = f"did you mean {near[0]!r}? " if near else ""
        raise ScenarioError(f"{where}: {path!r} is not a metric of the run summary; {hint}"
                            f"allowed: 'status' or one of {len(plan.columns)} numeric summary "
                            f"paths such as {plan.columns[0]!r} (docs/sweeps.md)")
    if plan.spec.keep.worst and plan.spec.keep.by is None:
        raise ScenarioError(f"keep.worst: {plan.spec.keep.worst} needs keep.by; allowed: a "
                            "summary path to rank the runs by")


def choose_chunk_size(runs: int, run_s: float, overhead_s: float, workers: int) -> int:
    """Runs per task: scheduling at most :data:`OVERHEAD_LIMIT` of a task's time, about
    :data:`TARGET_CHUNK_S` of work per task but at least :data:`CHUNKS_PER_WORKER` tasks
    per worker."""
    run_s = max(run_s, 1e-6)
    floor = math.ceil(overhead_s / (OVERHEAD_LIMIT * run_s))
    target = min(math.ceil(TARGET_CHUNK_S / run_s),
                 math.ceil(runs / (CHUNKS_PER_WORKER * max(workers, 1))))
    return int(min(max(floor, target, 1), runs))


def _load_manifest(folder: Path) -> dict[str, Any] | None:
    import json

    path = folder / MANIFEST
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"{path}: unreadable sweep manifest ({exc}); allowed: a folder "
                            "written by magbearing sweep, or a new folder") from None


def prepare(plan: Plan, folder: Path) -> tuple[int, float | None]:
    """Check the folder against the plan (a different sweep is refused with one line) and
    return (the stored chunk size or 0, the pilot's run time or None when resuming).
    A new folder gets its manifest after the pilot run (:func:`write_manifest`)."""
    manifest = _load_manifest(folder)
    if manifest is None:
        return 0, None
    if manifest.get("spec_hash") != plan.spec_hash:
        raise ScenarioError(
            f"{folder}: holds the results of another sweep ({manifest.get('name')!r}, spec "
            f"hash {str(manifest.get('spec_hash'))[:12]}); this sweep file or its base "
            f"scenario differs (hash {plan.spec_hash[:12]}); allowed: the same sweep, or "
            "another --out folder")
    plan.columns = tuple(manifest["columns"])
    return int(manifest["chunk_size"]), None


def write_manifest(plan: Plan, folder: Path, chunk_size: int, run_s: float) -> None:
    from magbearing import jsonio

    jsonio.write_json(folder / MANIFEST, {
        "name": plan.spec.name, "spec_hash": plan.spec_hash, "runs": plan.runs,
        "chunk_size": chunk_size, "pilot_run_s": run_s, "columns": list(plan.columns),
        "varied": list(plan.varied_keys), "nominal": plan.nominal,
        "spec": plan.spec.model_dump(mode="json", by_alias=True),
        "base_scenario": plan.base_toml})


def plan_from_folder(folder: Path) -> Plan:
    """The plan stored in a sweep folder (for ``--scenario-of`` and the result page)."""
    from magbearing.sweep.spec import spec_from_dict

    manifest = _load_manifest(folder)
    if manifest is None:
        raise ScenarioError(f"{folder}: no {MANIFEST}; allowed: a folder written by "
                            "magbearing sweep")
    spec = spec_from_dict(manifest["spec"])
    return Plan(spec=spec, base_toml=manifest["base_scenario"], nominal=manifest["nominal"],
                spec_hash=manifest["spec_hash"], columns=tuple(manifest["columns"]))


def _timed_chunk(plan: Plan, indices: range):
    t0 = time.perf_counter()
    table = run_chunk(plan, indices)
    return table, time.perf_counter() - t0


def _noop(i: int) -> int:
    return i


def measure_task_overhead(client, tasks: int = 40) -> float:
    """Mean wall time per no-op task submitted together [s] (scheduling, transfer)."""
    client.gather(client.map(_noop, range(tasks), pure=False))       # warm
    t0 = time.perf_counter()
    client.gather(client.map(_noop, range(tasks, 2 * tasks), pure=False))
    return (time.perf_counter() - t0) / tasks


def open_client(*, scheduler: str | None, workers: int, estimate_s: float):
    """(client, cluster or None, executor name, reason)."""
    from dask.distributed import Client, LocalCluster

    if scheduler:
        client = Client(scheduler, timeout="20s")
        n = len(client.scheduler_info().get("workers", {}))
        return client, None, f"Dask scheduler at {scheduler}", f"--scheduler given ({n} workers)"
    if estimate_s < IN_PROCESS_BELOW_S:
        client = Client(processes=False, n_workers=1, threads_per_worker=1,
                        dashboard_address=":0")
        return client, None, "in-process Dask client (1 thread)", (
            f"estimated work {estimate_s:.1f} s < {IN_PROCESS_BELOW_S:g} s: starting worker "
            "processes would cost more than it saves")
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0")
    return Client(cluster), cluster, f"Dask LocalCluster ({workers} worker processes)", (
        f"estimated work {estimate_s:.1f} s >= {IN_PROCESS_BELOW_S:g} s")


def execute(plan: Plan, folder: Path, *, scheduler: str | None = None,
            workers: int | None = None, progress: bool = True,
            log=lambda line: print(line, file=sys.stderr)) -> Execution:
    """Run every chunk of the sweep whose Parquet file is not yet in ``folder``."""
    from tqdm import tqdm

    workers = workers or max(1, os.cpu_count() or 1)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / CHUNK_FOLDER).mkdir(exist_ok=True)
    for stale in (folder / CHUNK_FOLDER).glob(".*.tmp"):
        stale.unlink(missing_ok=True)
    chunk_size, run_s = prepare(plan, folder)
    if not chunk_size:
        run_s = pilot(plan)
        check_criteria(plan)
    t_start = time.perf_counter()
    stored = _load_manifest(folder)
    est_run = run_s if run_s is not None else float(stored.get("pilot_run_s") or 0.1)
    pending = plan.runs
    if chunk_size:                                   # resuming: only what is left counts
        pending = sum(len(r) for j, r in enumerate(chunks(plan.runs, chunk_size))
                      if not chunk_path(folder, plan, j).exists())
        if not pending:
            log(f"chunks: all {math.ceil(plan.runs / chunk_size)} done already; nothing to run")
            return Execution(executor="none", reason="every chunk was done", workers=0,
                             chunk_size=chunk_size, chunks_total=math.ceil(plan.runs /
                                                                           chunk_size),
                             chunks_run=0, runs_run=0, wall_s=0.0, compute_s=0.0,
                             task_overhead_s=0.0)
    client, cluster, executor, reason = open_client(
        scheduler=scheduler, workers=workers, estimate_s=est_run * pending)
    try:
        overhead = measure_task_overhead(client)
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        if not chunk_size:
            chunk_size = plan.spec.chunk_size or choose_chunk_size(plan.runs, est_run,
                                                                   overhead, n_workers)
            write_manifest(plan, folder, chunk_size, est_run)
        parts = chunks(plan.runs, chunk_size)
        todo = [(j, r) for j, r in enumerate(parts) if not chunk_path(folder, plan, j).exists()]
        done_runs = plan.runs - sum(len(r) for _, r in todo)
        log(f"executor: {executor}; {reason}")
        log(f"chunks: {len(parts)} of {chunk_size} runs (measured {est_run * 1e3:.1f} ms per "
            f"run, {overhead * 1e3:.2f} ms per task), {len(parts) - len(todo)} already done")
        compute = 0.0
        if todo:
            from dask.distributed import as_completed

            remote_plan = client.scatter(plan, broadcast=True)
            futures = {client.submit(_timed_chunk, remote_plan, r, pure=False,
                                     key=f"sweep-{plan.spec_hash[:12]}-{j}"): j
                       for j, r in todo}
            bar = tqdm(total=plan.runs, initial=done_runs, unit="run", file=sys.stderr,
                       disable=not progress, smoothing=0.1, dynamic_ncols=True)
            with bar:
                for future, (table, seconds) in as_completed(futures, with_results=True):
                    write_atomic(table, chunk_path(folder, plan, futures[future]))
                    compute += seconds
                    bar.update(table.num_rows)
        return Execution(executor=executor, reason=reason, workers=n_workers,
                         chunk_size=chunk_size, chunks_total=len(parts), chunks_run=len(todo),
                         runs_run=sum(len(r) for _, r in todo),
                         wall_s=time.perf_counter() - t_start, compute_s=compute,
                         task_overhead_s=overhead)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
