"""How far each golden number moves when the design moves by rounding: the measurement
behind the cross-machine tolerances of ``tests/golden/tolerances.py`` (docs/testing.md).

    python tests/golden/rounding_spread.py [--delta 1e-13 --delta -1e-13 ...]
                                           [--json spread.json]

Another machine rounds the design differently (other BLAS kernels, other vectorized
numpy functions: design values about 1e-13 apart); a noise-free run carries that
difference on continuously, a run with sensor noise or quantizing converters can turn it
into another trajectory in its details (a reading one ADC step apart). This script
emulates that: every shipped scenario (and with it every study) is run again with the
rotor mass scaled by 1 + delta, which moves the design and the plant by rounding-sized
amounts, and each golden number of the runs with noise is compared with its recording.
It prints, per tolerance class of ``tolerances.py``, the largest relative and absolute
departure seen and the tolerance, and writes every field's departure with ``--json``.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import shutil
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, HERE / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def perturbed_tree(root: Path, delta: float) -> None:
    """Copies of the shipped scenarios (mass x (1 + delta)) and studies under ``root``."""
    from magbearing.scenario import dump_scenario, load_scenario

    regen = _load("regenerate")
    (root / "scenarios").mkdir(parents=True)
    (root / "studies").mkdir()
    for path in regen.shipped("scenarios"):
        sc = load_scenario(path)
        sc = sc.replace("plant.overrides.mass", sc.params().mass * (1.0 + delta))
        (root / "scenarios" / path.name).write_text(dump_scenario(sc))
    for path in regen.shipped("studies"):
        shutil.copyfile(path, root / "studies" / path.name)


def produce_from(root: Path, work: Path) -> dict[str, Path]:
    """regenerate.produce over the scenarios and studies of ``root``."""
    regen = _load("regenerate")
    folders = {"scenarios": sorted((root / "scenarios").glob("*.toml")),
               "studies": sorted((root / "studies").glob("*.toml"))}
    original = regen.shipped
    regen.shipped = lambda kind: folders[kind]
    try:
        return regen.produce(work)
    finally:
        regen.shipped = original


def numbers(tree, path: str = ""):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from numbers(v, f"{path}.{k}" if path else str(k))
    elif isinstance(tree, list):
        for j, v in enumerate(tree):
            yield from numbers(v, f"{path}.{j}")
    elif isinstance(tree, (int, float)) and not isinstance(tree, bool):
        yield path, tree


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Departures of the golden numbers under a "
                                             "rounding-sized change of the design.")
    ap.add_argument("--delta", type=float, action="append",
                    help="relative change of the rotor mass (default 1e-13, -1e-13, 3e-13)")
    ap.add_argument("--json", type=Path, help="write every field's departure here")
    a = ap.parse_args(argv)
    tol = _load("tolerances")
    golden = HERE / "summaries"
    report = json.loads((HERE / "CHANGES.json").read_text())
    noisy = {n for n, e in report["files"].items() if not e["noise_free"]}
    worst: dict[str, list] = {}
    fields: dict[str, dict] = {}
    for delta in a.delta or [1e-13, -1e-13, 3e-13]:
        with tempfile.TemporaryDirectory() as tmp:
            perturbed_tree(Path(tmp) / "tree", delta)
            made = produce_from(Path(tmp) / "tree", Path(tmp) / "runs")
            for name in sorted(noisy & set(made)):
                want = dict(numbers(json.loads((golden / f"{name}.json").read_text())))
                got = dict(numbers(json.loads(made[name].read_text())))
                for path, w in want.items():
                    g = got.get(path)
                    if g is None or not (math.isfinite(w) and math.isfinite(g)):
                        continue
                    cls = tol.metric_class(path)
                    dev = abs(g - w)
                    rel = dev / abs(w) if w else (math.inf if dev else 0.0)
                    key = f"{name}:{path}"
                    fields[key] = {"class": cls, "abs": max(dev, fields.get(key, {}).get("abs", 0)),
                                   "rel": max(rel, fields.get(key, {}).get("rel", 0))}
                    rtol, atol = tol.CROSS_MACHINE[cls]
                    w_list = worst.setdefault(cls, [0.0, 0.0, "", 0])
                    if dev > atol and rel > w_list[0]:
                        w_list[0], w_list[2] = rel, key
                    w_list[1] = max(w_list[1], dev)
                    w_list[3] += int(dev > rtol * abs(w) + atol)
        print(f"delta {delta:g}: done", file=sys.stderr, flush=True)
    print("| class | largest relative departure above its floor | largest absolute | "
          "tolerance (relative, absolute) | beyond it |")
    print("|---|---|---|---|---:|")
    for cls in tol.CROSS_MACHINE:
        rel, dev, key, beyond = worst.get(cls, [0.0, 0.0, "", 0])
        rtol, atol = tol.CROSS_MACHINE[cls]
        print(f"| {cls} | {rel:.3g} ({key}) | {dev:.3g} | {rtol:g}, {atol:g} | {beyond} |")
    if a.json:
        a.json.write_text(json.dumps(fields, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
