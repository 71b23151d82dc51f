"""Every shipped scenario and study reproduces its golden summary.

The golden files (``tests/golden/summaries``, made by ``tests/golden/regenerate.py``) were
recorded on the machine described in ``tests/golden/machine.json``. What a summary holds
to the last bit depends on that machine, not only on the code: the BLAS kernels chosen for
the CPU and numpy's vectorized functions round differently from one CPU to another
(design values move by about 1e-13 relative, quantities that are zero by construction by
1e-16 absolute), and a run with sensor noise and converters turns such a difference into
another trajectory in its details (a reading one ADC step apart, a peak 1 % away).

So the comparison has two strengths:

* on the recording machine (same fingerprint), every number within
  EXACT_RELATIVE_TOLERANCE and every string and key equal: behaviour is unchanged;
* on another machine, every string, key and list length equal, design values within
  CROSS_MACHINE_DESIGN (relative, plus an absolute floor for values that are zero by
  construction), every other number within CROSS_MACHINE_RELATIVE or, for a quantity
  near zero, the absolute floor of its unit (UNIT_FLOOR, read off the key's unit suffix).
  The recording before this one (an AVX-512 machine with OpenBLAS "SkylakeX" kernels)
  agreed with this one (AMD Zen, "Haswell" kernels) within these tolerances in all 57
  files; the largest departures were 25 % on a 2 nm residual at the noise floor
  (within the 10 nm floor of metres) and 3.6 % on a 52 dB attenuation.
"""

from __future__ import annotations

import importlib.util
import json
import math
import re
from pathlib import Path

import pytest

from magbearing.provenance import REQUIRED

GOLDEN = Path(__file__).resolve().parents[1] / "golden"
EXACT_RELATIVE_TOLERANCE = 1e-12
ABSOLUTE_FLOOR = 1e-300          # numbers this small compare as equal to zero
CROSS_MACHINE_DESIGN = (1e-6, 1e-9)     # (relative, absolute) for keys under "design"
CROSS_MACHINE_RELATIVE = 5e-2
UNIT_FLOOR = {"m": 1e-8, "db": 0.1, "A": 1e-3, "V": 1e-2, "W": 1e-4, "s": 1e-3, "rad": 1e-6}
"""Absolute floor per unit suffix of a key [the unit]: below it a difference across
machines is rounding carried through noise and converters (10 nm is a third of the slice
motor's position ADC step, 0.1 dB a tenth of the resolution of the attenuation plots)."""
DEFAULT_FLOOR = 1e-9             # keys without a unit suffix (counts, ratios, margins)
_UNIT = re.compile(r"_(m|db|A|V|W|s|rad)(?=_|$)")   # x_rms_m, attenuation_db_per_harmonic


def _load_regenerate():
    spec = importlib.util.spec_from_file_location("regenerate", GOLDEN / "regenerate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def same_machine() -> bool:
    """Whether this machine is the one the golden files were recorded on."""
    recorded = json.loads((GOLDEN / "machine.json").read_text())
    return _load_regenerate().fingerprint() == recorded


def cross_machine_tolerance(path: str) -> tuple[float, float]:
    """(relative, absolute) tolerance of the number at dotted ``path`` across machines."""
    parts = path.split(".")
    if parts[0] == "design":
        return CROSS_MACHINE_DESIGN
    for part in reversed(parts):
        units = _UNIT.findall(part)
        if units:
            return CROSS_MACHINE_RELATIVE, UNIT_FLOOR[units[-1]]
    return CROSS_MACHINE_RELATIVE, DEFAULT_FLOOR


def differences(want, got, path: str = "", *, exact: bool = True) -> list[str]:
    """Where ``got`` departs from ``want`` (dotted paths with both values)."""
    if isinstance(want, dict) and isinstance(got, dict):
        out = []
        for k in sorted(set(want) | set(got)):
            sub = f"{path}.{k}" if path else str(k)
            if k not in want or k not in got:
                out.append(f"{sub}: {'missing' if k not in got else 'new'}")
                continue
            out += differences(want[k], got[k], sub, exact=exact)
        return out
    if isinstance(want, list) and isinstance(got, list):
        if len(want) != len(got):
            return [f"{path}: length {len(got)}, golden {len(want)}"]
        return [d for i, (a, b) in enumerate(zip(want, got))
                for d in differences(a, b, f"{path}.{i}", exact=exact)]
    if got is None and isinstance(want, float) and not math.isfinite(want):
        return []          # strict JSON writes unbounded or undefined values as null (jsonio)
    if isinstance(want, bool) or isinstance(got, bool) or not (
            isinstance(want, (int, float)) and isinstance(got, (int, float))):
        return [] if want == got else [f"{path}: {got!r}, golden {want!r}"]
    if math.isnan(want) and math.isnan(got):
        return []
    if exact:
        within = abs(got - want) <= max(EXACT_RELATIVE_TOLERANCE * abs(want), ABSOLUTE_FLOOR)
    else:
        rtol, atol = cross_machine_tolerance(path)
        within = abs(got - want) <= rtol * abs(want) + atol
    if want == got or within:
        return []
    return [f"{path}: {got!r}, golden {want!r}"]


def test_differences_finds_a_change_beyond_the_tolerance():
    assert differences({"a": 1.0}, {"a": 1.0 + 1e-14}) == []
    assert differences({"a": 1.0}, {"a": 1.0 + 1e-10}) != []
    assert differences({"a": "completed"}, {"a": "touchdown"}) != []
    assert differences({"a": [1, 2]}, {"a": [1]}) != []
    assert differences({"a": 1}, {"b": 1}) != []
    # across machines: 1 % on a position passes, 10 % does not; a design value moves by
    # rounding only; a status never changes
    assert differences({"peak_m": 2e-6}, {"peak_m": 2.02e-6}, exact=False) == []
    assert differences({"peak_m": 2e-6}, {"peak_m": 2.2e-6}, exact=False) != []
    assert differences({"peak_m": 2e-9}, {"peak_m": 2.5e-9}, exact=False) == []
    assert differences({"design": {"k": 3.0}}, {"design": {"k": 3.0 * (1 + 1e-13)}},
                       exact=False) == []
    assert differences({"design": {"k": 3.0}}, {"design": {"k": 3.0001}}, exact=False) != []
    assert differences({"status": "completed"}, {"status": "touchdown"}, exact=False) != []


def test_the_recording_machine_is_described():
    recorded = json.loads((GOLDEN / "machine.json").read_text())
    assert set(recorded) == set(_load_regenerate().fingerprint())


@pytest.fixture(scope="module")
def produced(tmp_path_factory):
    return _load_regenerate().produce(tmp_path_factory.mktemp("golden_runs"))


@pytest.fixture(scope="module")
def exact():
    return same_machine()


def test_every_golden_file_is_produced(produced):
    names = {p.stem for p in (GOLDEN / "summaries").glob("*.json")}
    assert names == set(produced)


@pytest.mark.parametrize("golden", sorted(p.stem for p in (GOLDEN / "summaries").glob("*.json")))
def test_summary_matches_golden(golden, produced, exact):
    want = json.loads((GOLDEN / "summaries" / f"{golden}.json").read_text())
    got = json.loads(produced[golden].read_text())
    if isinstance(got, dict):          # every summary records where and when it ran, not compared
        assert set(REQUIRED) <= set(got.pop("provenance")), f"{golden}: provenance incomplete"
        want.pop("provenance", None)
    diffs = differences(want, got, exact=exact)
    mode = "the recording machine, exact" if exact else "another machine, cross-machine tolerance"
    assert not diffs, (f"{golden} ({mode}): {len(diffs)} differences, first: "
                       + "; ".join(diffs[:8]))
