"""A sample of the mutation run (tests/fuzz/run_mutants.py runs all 1740 files): 60
mutants covering every class of every base scenario go through ``magbearing check``, and
a few accepted ones through a short ``magbearing run``; every answer keeps the exit-code
contract (docs/exit-codes.md): no traceback, exit 0 or one error line with exit 2/3."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import mutate  # noqa: E402
from run_mutants import classify  # noqa: E402

from magbearing.cli import main  # noqa: E402

SAMPLE = mutate.sample(60)
RUNS = 4          # accepted mutants that are also run (short scenarios)


def test_the_sample_covers_every_class_and_base():
    assert {k for _, k, _ in SAMPLE} == set(mutate.CLASSES)
    assert {b for b, _, _ in SAMPLE} == set(mutate.BASES)
    assert mutate.TOTAL == 1740


def test_mutants_are_the_same_on_every_call():
    a, b = mutate.make("ems_wheel", "binary", 3), mutate.make("ems_wheel", "binary", 3)
    assert a.data == b.data and a.what == b.what


def test_classify_finds_what_breaks_the_contract():
    assert classify("check", 2, "error: x: bad\n") == []
    assert classify("check", 1, "") == ["exit 1"]
    assert "traceback" in classify("check", 2, "Traceback (most recent call last):\n")
    assert classify("check", 2, "error: a\nerror: b\n") == ["not one error line"]
    assert "exit 4" in classify("run", 4, "internal error: x\n")


@pytest.fixture(scope="module")
def answers(tmp_path_factory):
    import matplotlib

    matplotlib.use("Agg")
    folder = tmp_path_factory.mktemp("mutants")
    out = {}
    for base, kind, index in SAMPLE:
        m = mutate.make(base, kind, index)
        path = folder / f"{m.name}.toml"
        path.write_bytes(m.data)
        out[m.name] = (m, path)
    return out


@pytest.mark.parametrize("key", [f"{b}-{k}-{i:03d}" for b, k, i in SAMPLE])
def test_check_keeps_the_contract(key, answers, capsys):
    m, path = answers[key]
    code = main(["check", str(path)])
    err = capsys.readouterr().err
    assert classify("check", code, err) == [], f"{m.name} ({m.what}): exit {code}: {err}"


def test_accepted_mutants_run_within_the_contract(answers, tmp_path, capsys):
    ran = 0
    for key, (m, path) in answers.items():
        if ran == RUNS:
            break
        if main(["check", str(path)]) != 0:
            capsys.readouterr()
            continue
        capsys.readouterr()
        out = tmp_path / m.name
        code = main(["run", str(path), "--out", str(out)])
        err = capsys.readouterr().err
        assert classify("run", code, err) == [], f"{m.name} ({m.what}): exit {code}: {err}"
        assert code not in (0, 1) or (out / "summary.json").exists()
        ran += 1
    assert ran == RUNS
