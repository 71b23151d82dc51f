"""Model mismatch of the slice motor's internal-model regulator: the controller designed on
the nominal parameters (``[design]``), the plant simulated with perturbed ones.

The scenario is ``scenarios/bsm_fig6.toml`` (heartbeat speed, force harmonics 1..4,
internal model n = 4 with the constant mode) with the regulator left on, run to 0.3 s and
analysed over the window [0.2, 0.3] s: ``attenuation_db`` is the kit's window attenuation
of the residual against the same mismatched plant with the internal model off (the
companion run), ``worst_harmonic_db`` the smallest per-harmonic attenuation. A point
*works* when the rotor stays levitated (no touchdown) and attenuation_db >= 60 dB.

1. The table at k_s x (0.7, 1.3), k_i x (0.8, 1.2) and the four corners.
2. Where it stops working: bisection of the k_i scale (down and up), of c_s (up from the
   nominal 0.3 to 0.999; its range ends below 1) and of the position-sensor gain (a ``gain`` fault on x and y for the whole
   run; down and up), for "works" and for "levitated" apart, each to BISECTIONS halvings.

Usage: .venv/bin/python scripts/mismatch.py [--out DIR] [--quick]
Writes DIR/mismatch.json and DIR/mismatch.md.
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "bsm_fig6.toml"
TARGET_DB = 60.0
BISECTIONS = 7
WINDOW = (0.2, 0.3)


def base_data() -> dict:
    data = tomllib.loads(SCENARIO.read_text())
    data["t_end"] = WINDOW[1]
    data["controller"]["regulator_off_time"] = math.inf
    data["window"] = [{"t_start": WINDOW[0], "t_end": WINDOW[1], "label": "mismatch"}]
    data["design"] = {}                              # the nominal parameters
    return data


def nominal():
    from magbearing.scenario import scenario_from_dict

    return scenario_from_dict(base_data()).params()


def evaluate(scale: dict[str, float] | None = None, *, c_s: float | None = None,
             sensor_gain: float | None = None) -> dict:
    """One mismatched run: plant parameters scaled by ``scale`` (name -> factor), c_s set,
    position sensors scaled by ``sensor_gain``."""
    from magbearing.run import build_case, run_case, summarize
    from magbearing.scenario import scenario_from_dict

    p0 = nominal()
    data = copy.deepcopy(base_data())
    over = {k: getattr(p0, k) * f for k, f in (scale or {}).items()}
    if c_s is not None:
        over["c_s"] = c_s
    data["plant"]["overrides"] = over
    if sensor_gain is not None:
        data["faults"] = [{"kind": "gain", "channel": ch, "gain": sensor_gain}
                          for ch in ("x", "y")]
    case = build_case(scenario_from_dict(data))
    run = run_case(case)
    s = summarize(case, run)
    w = (s.get("windows") or [{}])[0]
    per = w.get("attenuation_db_per_harmonic_x") or {}
    att = w.get("attenuation_db")
    levitated = s["status"] == "completed"
    finite = [v for v in per.values() if isinstance(v, (int, float))]
    return {"scale": scale or {}, "c_s": c_s if c_s is not None else p0.c_s,
            "sensor_gain": sensor_gain if sensor_gain is not None else 1.0,
            "status": s["status"], "levitated": levitated,
            "attenuation_db": att if levitated else None,
            "worst_harmonic_db": min(finite) if levitated and finite else None,
            "window_x_peak_m": w.get("x_peak_m") if levitated else None,
            "works": bool(levitated and att is not None and att >= TARGET_DB)}


def bisect(make, good: float, bad: float, criterion: str, steps: int) -> dict:
    """The edge between ``good`` (criterion holds) and ``bad`` (it fails), by halving."""
    g, b = make(good), make(bad)
    if not g[criterion]:
        return {"good": good, "bad": bad, "edge": None, "note": f"fails already at {good:g}"}
    if b[criterion]:
        return {"good": good, "bad": bad, "edge": None, "note": f"holds still at {bad:g}"}
    for _ in range(steps):
        mid = 0.5 * (good + bad)
        if make(mid)[criterion]:
            good = mid
        else:
            bad = mid
    return {"good": good, "bad": bad, "edge": 0.5 * (good + bad),
            "note": f"holds at {good:.4g}, fails at {bad:.4g}"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("mismatch_out"))
    ap.add_argument("--quick", action="store_true", help="the table only, no bisection")
    a = ap.parse_args(argv)
    from magbearing.jsonio import write_json

    t0 = time.monotonic()
    points = [{}, {"k_s": 0.7}, {"k_s": 1.3}, {"k_i": 0.8}, {"k_i": 1.2}]
    points += [{"k_s": ks, "k_i": ki} for ks in (0.7, 1.3) for ki in (0.8, 1.2)]
    table = []
    for sc in points:
        table.append(evaluate(sc))
        print(f"{sc or 'nominal'}: {table[-1]['status']}, {table[-1]['attenuation_db']}",
              file=sys.stderr)
    edges = {}
    if not a.quick:
        p0 = nominal()
        searches = {
            "k_i scale, down": (lambda v: evaluate({"k_i": v}), 1.0, 0.05),
            "k_i scale, up": (lambda v: evaluate({"k_i": v}), 1.0, 4.0),
            "c_s, up": (lambda v: evaluate(c_s=v), p0.c_s, 0.999),
            "sensor gain, down": (lambda v: evaluate(sensor_gain=v), 1.0, 0.05),
            "sensor gain, up": (lambda v: evaluate(sensor_gain=v), 1.0, 4.0),
        }
        for name, (make, good, bad) in searches.items():
            edges[name] = {crit: bisect(make, good, bad, crit, BISECTIONS)
                           for crit in ("works", "levitated")}
            print(f"{name}: {edges[name]}", file=sys.stderr)
    out = {"scenario": "scenarios/bsm_fig6.toml (regulator on, t_end 0.3 s)",
           "window_s": list(WINDOW), "target_db": TARGET_DB, "table": table, "edges": edges,
           "seconds": time.monotonic() - t0}
    a.out.mkdir(parents=True, exist_ok=True)
    write_json(a.out / "mismatch.json", out)
    tmp = a.out / "mismatch.md.tmp"
    tmp.write_text(markdown(out))
    tmp.replace(a.out / "mismatch.md")
    print(markdown(out))
    return 0


def _f(v, fmt=".1f") -> str:
    return "-" if v is None else format(v, fmt)


def markdown(out: dict) -> str:
    lines = ["| plant (design nominal) | status | attenuation [dB] | worst harmonic [dB] | "
             ">= 60 dB and levitated |", "|---|---|---|---|---|"]
    for r in out["table"]:
        name = ", ".join(f"{k} x {v:g}" for k, v in r["scale"].items()) or "nominal"
        lines.append(f"| {name} | {r['status']} | {_f(r['attenuation_db'])} | "
                     f"{_f(r['worst_harmonic_db'])} | {'yes' if r['works'] else '**no**'} |")
    if out["edges"]:
        lines += ["", "| parameter, direction | works (levitated, >= 60 dB) until | "
                  "levitated until |", "|---|---|---|"]
        for name, e in out["edges"].items():
            lines.append(f"| {name} | {e['works']['note']} | {e['levitated']['note']} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
