"""What the single-run core gives on Dask: runs/s in one process and on a LocalCluster, the
task overhead, the chunk size the sweep chooses and the share of the workers' time not
spent in ``run_chunk``. Last line one JSON object.

    python bench/sweep_dask.py [--runs N] [--workers W]

The runs are the first N of sweeps/bsm_tolerance.toml (slice motor, baseline controller
designed on the nominal plant, 0.05 s at 10 kHz, RK4 x4, k_s, k_i, c_s, mass drawn). The
workers are warmed (libraries built, one design made) before anything is timed; the
LocalCluster's start-up time is reported on its own.
"""

from __future__ import annotations

import argparse
import json
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "sweeps" / "bsm_tolerance.toml"


def plan_of(runs: int):
    from magbearing.scenario import load_scenario
    from magbearing.sweep.execute import pilot
    from magbearing.sweep.plan import make_plan
    from magbearing.sweep.spec import spec_from_dict

    raw = tomllib.loads(SWEEP.read_text())
    raw["samples"] = runs
    spec = spec_from_dict(raw)
    plan = make_plan(spec, load_scenario(SWEEP.parent / spec.scenario))
    pilot(plan)                                   # fixes the columns, builds the libraries
    return plan


def _warm(plan, _worker: int) -> float:
    from magbearing.sweep.runner import run_chunk

    t0 = time.perf_counter()
    run_chunk(plan, range(0, 2))
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=600)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    from dask.distributed import Client, LocalCluster

    from magbearing.sweep.execute import _timed_chunk, choose_chunk_size, measure_task_overhead
    from magbearing.sweep.plan import chunks
    from magbearing.sweep.runner import run_chunk

    plan = plan_of(args.runs)
    n_seq = max(args.runs // 6, 20)
    t0 = time.perf_counter()
    run_chunk(plan, range(n_seq))
    seq_s = (time.perf_counter() - t0) / n_seq
    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0")
    client = Client(cluster)
    start_s = time.perf_counter() - t0
    try:
        remote = client.scatter(plan, broadcast=True)
        client.gather([client.submit(_warm, remote, w, pure=False, workers=[addr])
                       for w, addr in enumerate(client.scheduler_info()["workers"])])
        overhead = measure_task_overhead(client)
        size = choose_chunk_size(args.runs, seq_s, overhead, args.workers)
        parts = chunks(args.runs, size)
        t0 = time.perf_counter()
        results = client.gather([client.submit(_timed_chunk, remote, r, pure=False)
                                 for r in parts])
        wall = time.perf_counter() - t0
    finally:
        client.close()
        cluster.close()
    compute = sum(s for _, s in results)
    print(json.dumps({
        "runs": args.runs, "workers": args.workers, "run_s_single_process": seq_s,
        "runs_per_s_single_process": 1.0 / seq_s, "runs_per_s_dask": args.runs / wall,
        "speedup_vs_single_process": seq_s * args.runs / wall,
        "chunk_size": size, "chunks": len(parts), "task_overhead_s": overhead,
        "task_overhead_fraction_of_chunk": overhead / (size * seq_s),
        "dask_overhead_fraction": 1.0 - compute / (args.workers * wall),
        "cluster_start_s": start_s}))


if __name__ == "__main__":
    main()
