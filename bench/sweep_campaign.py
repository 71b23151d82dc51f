"""The kill-and-resume campaign of a sweep, and the same sweep on a separately started Dask
scheduler; last line one JSON object.

    python bench/sweep_campaign.py [SWEEP.toml] [--work DIR] [--kill-at FRACTION]

1. ``magbearing sweep SWEEP --out DIR/killed`` (a LocalCluster by default) is killed with
   SIGKILL once ``FRACTION`` of its chunk files exist (and a few seconds later, the leftover
   worker processes of its session, counted), then the same command is run again: it resumes.
2. ``dask scheduler`` and two ``dask worker`` processes are started on 127.0.0.1, the same
   sweep runs against them into ``DIR/scheduler`` (``--scheduler``), then they are stopped.
3. Both folders' rows are read back: each run index must be there exactly once, and the rows
   of the two sweeps must be equal (NaN equal to NaN).

Default: sweeps/bsm_tolerance.toml (20,000 runs). The suite runs the same functions on a
few hundred runs of a very short scenario (tests/integration/test_sweep_dask.py).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CLI = [sys.executable, "-m", "magbearing"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def sweep_cmd(sweep: Path, out: Path, *extra: str) -> list[str]:
    return [*CLI, "sweep", str(sweep), "--out", str(out), "--no-progress", *extra]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _session_pids(sid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if os.getsid(int(d.name)) == sid:
                    out.append(int(d.name))
            except (ProcessLookupError, PermissionError):
                continue
    return out


def killed_and_resumed(sweep: Path, out: Path, *, kill_at: float, chunks: int,
                       timeout_s: float = 7200.0) -> dict:
    """Start the sweep, SIGKILL it when ``kill_at`` of ``chunks`` files exist, resume it."""
    proc = subprocess.Popen(sweep_cmd(sweep, out), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    t0 = time.monotonic()
    folder = out / "chunks"
    while proc.poll() is None and time.monotonic() - t0 < timeout_s:
        if folder.exists() and len(list(folder.glob("*.parquet"))) >= kill_at * chunks:
            break
        time.sleep(0.05)
    if proc.poll() is not None:
        raise RuntimeError(f"the sweep ended before it was killed: {proc.stdout.read()[-2000:]}")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    at_kill = len(list(folder.glob("*.parquet")))
    time.sleep(3.0)
    leftovers = [p for p in _session_pids(proc.pid) if p != proc.pid]
    for pid in leftovers:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    temporaries = len(list(folder.glob(".*.tmp")))
    t1 = time.monotonic()
    resumed = subprocess.run(sweep_cmd(sweep, out), capture_output=True, text=True,
                             timeout=timeout_s)
    if resumed.returncode not in (0, 1):               # 1: the sweep ran, a run failed
        raise RuntimeError(f"resume failed ({resumed.returncode}): {resumed.stderr[-2000:]}")
    return {"killed_after_s": round(t1 - t0, 1), "chunks_at_kill": at_kill,
            "leftover_processes_after_kill": len(leftovers),
            "temporaries_left_by_kill": temporaries, "resume_s": round(time.monotonic() - t1, 1),
            "resume_log": [l for l in resumed.stderr.splitlines() if l.startswith("chunks:")]}


class DaskCluster:
    """``dask scheduler`` + ``dask worker`` x n on 127.0.0.1, started and stopped here."""

    def __init__(self, workers: int = 2) -> None:
        self.port = free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.workers = workers
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> "DaskCluster":
        bindir = Path(sys.executable).parent
        dask = str(bindir / "dask") if (bindir / "dask").exists() else "dask"
        self.procs.append(subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", str(self.port),
             "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        for _ in range(self.workers):
            self.procs.append(subprocess.Popen(
                [dask, "worker", self.address, "--nthreads", "1", "--nworkers", "1",
                 "--no-dashboard", "--host", "127.0.0.1"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from dask.distributed import Client

        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                with Client(self.address, timeout="5s") as c:
                    if len(c.scheduler_info()["workers"]) >= self.workers:
                        return self
            except OSError:
                pass
            time.sleep(0.5)
        self.__exit__()
        raise RuntimeError(f"the Dask cluster at {self.address} did not come up in 60 s")

    def __exit__(self, *exc) -> None:
        for p in reversed(self.procs):
            p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def read_rows(out: Path):
    """Every chunk row of a sweep folder, sorted by run index (a run twice stays twice)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted((out / "chunks").glob("*.parquet"))
    table = pa.concat_tables([pq.read_table(f) for f in files])
    return table.to_pandas().sort_values("run_index", kind="stable").reset_index(drop=True)


def compare(a: Path, b: Path, runs: int) -> dict:
    """Each run index exactly once in both, and the two sweeps' rows equal."""
    ra, rb = read_rows(a), read_rows(b)
    counts = ra["run_index"].value_counts()
    return {"rows_killed_resumed": len(ra), "rows_scheduler": len(rb),
            "every_index_once": bool(len(ra) == runs and counts.max() == 1
                                     and set(ra["run_index"]) == set(range(runs))),
            "rows_equal": bool(ra.equals(rb)),
            "passed": int(ra["passed"].sum())}


def campaign(sweep: Path, work: Path, *, kill_at: float) -> dict:
    from magbearing.sweep.spec import load_sweep

    spec, _ = load_sweep(sweep)
    runs = spec.runs
    t0 = time.monotonic()
    # the chunk count is only known once the sweep has chosen its chunk size: estimate it
    # from the manifest of a short start, or fall back to the runs / 20
    killed = work / "killed"
    chunks = _chunks_after_start(sweep, killed)
    report = {"sweep": str(sweep.relative_to(ROOT)) if sweep.is_relative_to(ROOT) else
              str(sweep), "runs": runs, "chunks": chunks}
    report.update(killed_and_resumed(sweep, killed, kill_at=kill_at, chunks=chunks))
    t1 = time.monotonic()
    with DaskCluster(workers=2) as cluster:
        proc = subprocess.run(sweep_cmd(sweep, work / "scheduler", "--scheduler",
                                        cluster.address), capture_output=True, text=True)
        if proc.returncode not in (0, 1):
            raise RuntimeError(f"sweep on the scheduler failed: {proc.stderr[-2000:]}")
    report["scheduler_sweep_s"] = round(time.monotonic() - t1, 1)
    report["scheduler_runs_per_s"] = round(runs / (time.monotonic() - t1), 2)
    report["killed_and_resumed_total_s"] = round(t1 - t0, 1)
    report.update(compare(killed, work / "scheduler", runs))
    summary = json.loads((killed / "summary.json").read_text())
    report["yield"] = summary["yield"]
    return report


def _chunks_after_start(sweep: Path, out: Path) -> int:
    """Chunk count of the sweep (known once its manifest exists)."""
    import math

    proc = subprocess.Popen(sweep_cmd(sweep, out), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    manifest = out / "sweep.json"
    deadline = time.monotonic() + 600
    while not manifest.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    data = json.loads(manifest.read_text())
    # this first start is killed at once (SIGKILL, nothing finished or a few chunks): the
    # campaign's kill below is the one measured
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    return math.ceil(data["runs"] / data["chunk_size"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", nargs="?", default=str(ROOT / "sweeps" / "bsm_tolerance.toml"))
    ap.add_argument("--work", default="sweep_campaign_out")
    ap.add_argument("--kill-at", type=float, default=0.4, help="fraction of chunks done "
                    "when the sweep is killed")
    args = ap.parse_args()
    work = Path(args.work)
    if work.exists() and any(work.iterdir()):
        sys.exit(f"error: --work {work}: not empty; allowed: a new or empty folder")
    work.mkdir(parents=True, exist_ok=True)
    print(json.dumps(campaign(Path(args.sweep).resolve(), work, kill_at=args.kill_at)))


if __name__ == "__main__":
    main()
