"""Processor in the loop, full replays: instructions per step of the generated slice-motor
controllers (baseline, internal model n = 1, 2, 4) and the EMS-wheel controller on an
emulated Cortex-M4F, and the fraction of their sample period (100 us, 1 ms) at 168 MHz.

    MAGBEARING_CACHE=... .venv/bin/python bench/pil_costs.py [--samples N] [--json FILE]

Every replay also checks the target against the host build (bit for bit) and QEMU
(mps2-an386) when it is installed. The whole run takes several minutes (the double
builds are emulated in software floating point)."""

from __future__ import annotations

import argparse
import sys
from importlib import resources

from magbearing import jsonio
from magbearing.pil.session import run_pil
from magbearing.scenario import load_scenario

SCEN = resources.files("magbearing").joinpath("scenarios")


def cases():
    fig6 = load_scenario(str(SCEN.joinpath("bsm_fig6.toml")))
    return [("baseline (demo)", load_scenario(str(SCEN.joinpath("demo.toml")))),
            ("internal model n = 1", fig6.replace("controller.harmonics", [1])),
            ("internal model n = 2", fig6.replace("controller.harmonics", [1, 2])),
            ("internal model n = 4 (bsm_fig6)", fig6),
            ("EMS wheel PID (ems_levitation)", load_scenario(str(SCEN.joinpath("ems_levitation.toml"))))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=None, help="replay length (default: the "
                    "whole recorded run)")
    ap.add_argument("--clock-hz", type=float, default=168e6)
    ap.add_argument("--json", default=None, help="write the rows as JSON here")
    args = ap.parse_args(argv)
    rows = []
    print("| controller | precision | samples | instructions min / median / max | fraction of "
          "the period (max, CPI 1.5) | stack [B] | code / tables [B] | = host | = QEMU |")
    print("|---|---|---|---|---|---|---|---|---|")
    for label, sc in cases():
        data, _codes, _series, _run = run_pil(sc, samples=args.samples, clock_hz=args.clock_hz,
                                              closed_loop_s=0.0)
        for precision, p in data["precisions"].items():
            c = p["cost"]
            ins = c["instructions"]
            q = p["qemu_cross_check"] or {}
            row = {"controller": label, "precision": precision, "samples": p["samples"],
                   "sample_time_s": data["sample_time_s"], **ins,
                   "fraction_of_period_max": c["fraction_of_period_max"],
                   "stack_bytes": c["stack_bytes_max"], "code_bytes": c["code_bytes"],
                   "table_bytes": c["table_bytes"], "bit_identical_to_host": p["bit_identical_to_host"],
                   "qemu": q.get("bit_identical_to_unicorn", q.get("skipped"))}
            rows.append(row)
            print(f"| {label} | {precision} | {p['samples']} | {ins['min']} / {ins['median']:g} / "
                  f"{ins['max']} | {100 * c['fraction_of_period_max']['cpi_assumed']:.1f} % of "
                  f"{data['sample_time_s'] * 1e6:g} us | {c['stack_bytes_max']} | {c['code_bytes']} / "
                  f"{c['table_bytes']} | {'yes' if p['bit_identical_to_host'] else 'NO'} | "
                  f"{row['qemu']} |", flush=True)
    if args.json:
        jsonio.write_json(args.json, rows)
    return 0 if all(r["bit_identical_to_host"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
