"""The mutation run: every mutant of ``mutate.py`` (1740 files) through ``magbearing
check``, and the accepted ones with a short run through ``magbearing run``; counts the
tracebacks and the exit codes outside the contract (docs/exit-codes.md).

    .venv/bin/python tests/fuzz/run_mutants.py [--limit N] [--runs 150]
                                              [--json results.json]

Each file is handled by ``magbearing.cli.main`` in a worker process (imports and builds
paid once per worker); a worker that dies (a signal, a bus error) or exceeds --timeout is
counted against the contract and replaced. Exit status 0 when there is no traceback and
no exit code outside the contract, 1 otherwise.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import io
import json
import os
import select
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
CONTRACT = {"check": {0, 2, 3}, "run": {0, 1, 2, 3}}
"""Exit codes a mutant may give: check 0 (accepted) or 2 (refused, one line) or 3
(environment); run also 1 (ended early or unstable). 4 (internal error) is a failure."""
RUN_SAMPLE_LIMIT = 20_000
"""Largest run (samples, from check's estimate) the mutation run simulates."""


def classify(command: str, code: int | None, err: str) -> list[str]:
    """What is wrong with one answer (empty: it keeps the contract)."""
    bad = []
    if "Traceback (most recent call last)" in err or code == 4:
        bad.append("traceback")
    if code not in CONTRACT[command]:
        bad.append(f"exit {code}")
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith(
        ("notice: ", "warning: ", "\r", "simulat"))]
    if code in (2, 3) and (len(lines) != 1 or not lines[0].startswith("error: ")):
        bad.append("not one error line")
    if any(len(ln) > 1000 for ln in err.splitlines()):
        bad.append("line over 1000 characters")
    return bad


# ----------------------------------------------------------------------------- worker
def worker() -> None:
    """Answer one JSON task per line on stdin: {"command", "path", "out"} ->
    {"code", "stdout", "stderr", "seconds"}."""
    import matplotlib

    matplotlib.use("Agg")
    from magbearing.cli import main

    for line in sys.stdin:
        task = json.loads(line)
        argv = [task["command"], task["path"]] + (["--out", task["out"]] if task.get("out")
                                                  else [])
        out, err = io.StringIO(), io.StringIO()
        t0 = time.monotonic()
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                code = main(argv)
        except BaseException as exc:          # noqa: BLE001 - anything escaping main
            import traceback

            code = None
            err.write("escaped main: Traceback (most recent call last)\n"
                      + "".join(traceback.format_exception(exc))[-2000:])
        reply = {"code": code, "stdout": out.getvalue()[-4000:],
                 "stderr": err.getvalue()[-4000:], "seconds": time.monotonic() - t0}
        sys.stdout.write(json.dumps(reply) + "\n")
        sys.stdout.flush()
        import matplotlib.pyplot as plt

        plt.close("all")


class Worker:
    def __init__(self) -> None:
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(
            [str(HERE), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)}
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__)), "--worker"],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=env)

    def ask(self, task: dict, timeout: float) -> dict:
        self.proc.stdin.write(json.dumps(task) + "\n")
        self.proc.stdin.flush()
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        if not ready:
            self.kill()
            return {"code": "timeout", "stdout": "", "stderr": "", "seconds": timeout}
        line = self.proc.stdout.readline()
        if not line:
            rc = self.proc.wait()
            tail = self.proc.stderr.read()[-2000:]
            return {"code": f"died ({rc})", "stdout": "", "stderr": tail, "seconds": 0.0}
        return json.loads(line)

    def kill(self) -> None:
        self.proc.kill()
        self.proc.wait()


# ----------------------------------------------------------------------------- driver
def run_all(mutants, *, timeout: float, runs: int, workdir: Path, log=print) -> dict:
    """Check every mutant, then run up to ``runs`` of the accepted ones; the counts."""
    results = []
    w = Worker()
    accepted = []
    t0 = time.monotonic()
    for j, m in enumerate(mutants):
        path = workdir / f"{m.name}.toml"
        path.write_bytes(m.data)
        ans = w.ask({"command": "check", "path": str(path)}, timeout)
        if not isinstance(ans["code"], int) or ans["code"] is None:
            w = Worker() if w.proc.poll() is not None else w
        bad = classify("check", ans["code"] if isinstance(ans["code"], int) else None,
                       ans["stderr"])
        if isinstance(ans["code"], str):
            bad.append(ans["code"])
        results.append({"name": m.name, "kind": m.kind, "base": m.base, "what": m.what,
                        "command": "check", "code": ans["code"], "bad": bad,
                        "error": ans["stderr"].strip().splitlines()[-1:] if ans["stderr"]
                        else [], "seconds": round(ans["seconds"], 3)})
        if ans["code"] == 0:
            est = [ln for ln in ans["stdout"].splitlines() if ln.startswith("run estimate:")]
            n = int(est[0].split()[2]) if est else RUN_SAMPLE_LIMIT + 1
            if n <= RUN_SAMPLE_LIMIT:
                accepted.append((m, path))
        else:
            path.unlink()
        if (j + 1) % 100 == 0:
            log(f"  checked {j + 1} files in {time.monotonic() - t0:.0f} s")
    for m, path in accepted[:runs]:
        out = workdir / f"{m.name}.out"
        ans = w.ask({"command": "run", "path": str(path), "out": str(out)}, timeout)
        if w.proc.poll() is not None:
            w = Worker()
        bad = classify("run", ans["code"] if isinstance(ans["code"], int) else None,
                       ans["stderr"])
        if isinstance(ans["code"], str):
            bad.append(ans["code"])
        if ans["code"] in (0, 1) and not (out / "summary.json").exists():
            bad.append("no summary.json")
        results.append({"name": m.name, "kind": m.kind, "base": m.base, "what": m.what,
                        "command": "run", "code": ans["code"], "bad": bad,
                        "error": ans["stderr"].strip().splitlines()[-1:] if ans["stderr"]
                        else [], "seconds": round(ans["seconds"], 3)})
    w.kill()
    return summarize(results)


def summarize(results: list[dict]) -> dict:
    checks = [r for r in results if r["command"] == "check"]
    runs = [r for r in results if r["command"] == "run"]
    by_kind = collections.defaultdict(collections.Counter)
    for r in checks:
        by_kind[r["kind"]][str(r["code"])] += 1
    return {
        "files": len(checks),
        "check_exit_codes": dict(collections.Counter(str(r["code"]) for r in checks)),
        "run_exit_codes": dict(collections.Counter(str(r["code"]) for r in runs)),
        "runs": len(runs),
        "tracebacks": sum("traceback" in r["bad"] for r in results),
        "outside_contract": sum(any(b.startswith(("exit", "died", "timeout")) for b in r["bad"])
                                for r in results),
        "not_one_line": sum("not one error line" in r["bad"] for r in results),
        "failures": [r for r in results if r["bad"]],
        "by_class": {k: dict(v) for k, v in sorted(by_kind.items())},
        "seconds": round(sum(r["seconds"] for r in results), 1),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--limit", type=int, default=None, help="only the first N mutants")
    ap.add_argument("--runs", type=int, default=150, help="most accepted mutants to run")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per file")
    ap.add_argument("--json", default=None, help="write every result to this file")
    args = ap.parse_args()
    if args.worker:
        worker()
        return 0
    sys.path.insert(0, str(HERE))
    import mutate

    mutants = list(mutate.mutants())[:args.limit]
    print(f"{len(mutants)} mutants of {len(mutate.BASES)} base scenarios, "
          f"{len(mutate.CLASSES)} classes", file=sys.stderr)
    with tempfile.TemporaryDirectory(prefix="magbearing-mutants-") as tmp:
        report = run_all(mutants, timeout=args.timeout, runs=args.runs, workdir=Path(tmp),
                         log=lambda s: print(s, file=sys.stderr))
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
    short = {k: v for k, v in report.items() if k != "failures"}
    print(json.dumps(short, indent=1))
    for r in report["failures"][:40]:
        print(f"FAIL {r['name']} {r['command']} {r['code']} {r['bad']}: {r['what']} "
              f"-> {r['error']}")
    return 0 if report["tracebacks"] == 0 and report["outside_contract"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
