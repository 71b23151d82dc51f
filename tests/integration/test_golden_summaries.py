"""Every shipped scenario and study reproduces its golden summary.

The golden files (``tests/golden/summaries``, made by ``tests/golden/regenerate.py``) were
recorded before the move to plant kits; behaviour must stay the same: every number within
RELATIVE_TOLERANCE, every string and key equal, except the fields listed in CHANGED with
the reason they changed.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

GOLDEN = Path(__file__).resolve().parents[1] / "golden"
RELATIVE_TOLERANCE = 1e-12
ABSOLUTE_FLOOR = 1e-300          # numbers this small compare as equal to zero

# golden name pattern ("*" any) -> dotted paths whose value changed on purpose, and why
CHANGED: dict[str, dict[str, str]] = {}


def _load_regenerate():
    spec = importlib.util.spec_from_file_location("regenerate", GOLDEN / "regenerate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _changed(name: str, path: str) -> bool:
    return any((pat == "*" or pat == name) and any(path == p or path.startswith(p + ".")
                                                   for p in paths)
               for pat, paths in CHANGED.items())


def differences(name: str, want, got, path: str = "") -> list[str]:
    """Where ``got`` departs from ``want`` (dotted paths with both values)."""
    if path and _changed(name, path):
        return []
    if isinstance(want, dict) and isinstance(got, dict):
        out = []
        for k in sorted(set(want) | set(got)):
            sub = f"{path}.{k}" if path else str(k)
            if k not in want or k not in got:
                if not _changed(name, sub):
                    out.append(f"{sub}: {'missing' if k not in got else 'new'}")
                continue
            out += differences(name, want[k], got[k], sub)
        return out
    if isinstance(want, list) and isinstance(got, list):
        if len(want) != len(got):
            return [f"{path}: length {len(got)}, golden {len(want)}"]
        return [d for i, (a, b) in enumerate(zip(want, got))
                for d in differences(name, a, b, f"{path}.{i}")]
    if isinstance(want, bool) or isinstance(got, bool) or not (
            isinstance(want, (int, float)) and isinstance(got, (int, float))):
        return [] if want == got else [f"{path}: {got!r}, golden {want!r}"]
    if math.isnan(want) and math.isnan(got):
        return []
    if want == got or abs(got - want) <= max(RELATIVE_TOLERANCE * abs(want), ABSOLUTE_FLOOR):
        return []
    return [f"{path}: {got!r}, golden {want!r}"]


def test_differences_finds_a_change_beyond_the_tolerance():
    assert differences("x", {"a": 1.0}, {"a": 1.0 + 1e-14}) == []
    assert differences("x", {"a": 1.0}, {"a": 1.0 + 1e-10}) != []
    assert differences("x", {"a": "completed"}, {"a": "touchdown"}) != []
    assert differences("x", {"a": [1, 2]}, {"a": [1]}) != []
    assert differences("x", {"a": 1}, {"b": 1}) != []


@pytest.fixture(scope="module")
def produced(tmp_path_factory):
    return _load_regenerate().produce(tmp_path_factory.mktemp("golden_runs"))


def test_every_golden_file_is_produced(produced):
    names = {p.stem for p in (GOLDEN / "summaries").glob("*.json")}
    assert names == set(produced)


@pytest.mark.parametrize("golden", sorted(p.stem for p in (GOLDEN / "summaries").glob("*.json")))
def test_summary_matches_golden(golden, produced):
    want = json.loads((GOLDEN / "summaries" / f"{golden}.json").read_text())
    got = json.loads(produced[golden].read_text())
    diffs = differences(golden, want, got)
    assert not diffs, f"{golden}: {len(diffs)} differences, first: " + "; ".join(diffs[:8])
