"""The walk of docs/your-own-machine.md, from an empty file to a levitated run, as a test:
every captioned code block of the page is written to its file (blocks with the same caption
appended in order, as the page builds the file step by step), and every command of its
console blocks is run in a fresh folder through the command line (``python -m magbearing``)
in a subprocess, as a user would."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "your-own-machine.md"
BLOCK = re.compile(r"```\{code-block\} (\w+)\n(?::caption: (\S+)\n)?\n?(.*?)```", re.S)
FINAL_ERROR_M = 2e-6       # |position - setpoint| at the end: noise (0.5 um) and ADC level
PEAK_AFTER_SETTLE_M = 3e-6  # peak |error| after the settle time (measured 0.85 um)


def _walk() -> tuple[dict[str, str], list[list[str]]]:
    files: dict[str, str] = {}
    commands: list[list[str]] = []
    for lang, caption, body in BLOCK.findall(DOC.read_text(encoding="utf-8")):
        if lang == "console":
            commands += [shlex.split(line[2:]) for line in body.splitlines()
                         if line.startswith("$ ")]
        elif caption:
            files[caption] = files.get(caption, "") + body
    return files, commands


def test_the_page_has_the_whole_walk():
    files, commands = _walk()
    assert set(files) == {"my_shaft.py", "look_at_it.py", "my_shaft.toml"}
    assert files["my_shaft.py"].startswith("import sympy as sp")
    assert "DESCRIPTION = d" in files["my_shaft.py"]
    assert [c[:2] for c in commands] == [["python", "look_at_it.py"], ["magbearing", "check"],
                                         ["magbearing", "run"], ["magbearing", "design"],
                                         ["magbearing", "codegen"]]
    assert "src/magbearing/plants/amb_rotor/description.py" in DOC.read_text().rsplit("##", 1)[1]


def test_the_walk_ends_in_a_levitated_run(tmp_path):
    files, commands = _walk()
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    env = dict(os.environ)
    env.setdefault("MAGBEARING_CACHE", str(tmp_path / "cache"))
    for cmd in commands:
        argv = ([sys.executable, "-m", "magbearing", *cmd[1:]] if cmd[0] == "magbearing"
                else [sys.executable, *cmd[1:]])
        proc = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True,
                              timeout=300)
        assert proc.returncode == 0, f"{' '.join(cmd)}: exit {proc.returncode}: {proc.stderr}"
        if cmd[:2] == ["magbearing", "check"]:
            assert proc.stdout.startswith("my_shaft.toml: ok (my_shaft_release)")
            assert "warning" not in proc.stdout
        if cmd[:2] == ["magbearing", "run"]:
            assert "my_shaft_release: completed" in proc.stdout
    summary = json.loads((tmp_path / "my_out" / "summary.json").read_text())
    assert summary["status"] == "completed"
    m = summary["metrics"]
    loop = m["loops"]["position"]
    assert m["levitated_at_end"] is True
    assert m["states"]["x"]["min"] == pytest.approx(-1e-4, rel=0.05)   # released there
    assert abs(loop["final_error"]) <= FINAL_ERROR_M
    assert loop["peak_error_after_settle"] <= PEAK_AFTER_SETTLE_M
    assert summary["design"]["closed_loop"]["stable"] is True
    for name in ("report.html", "outputs.png", "timeseries.npz", "scenario.toml"):
        assert (tmp_path / "my_out" / name).is_file()
    report = (tmp_path / "my_out" / "report.html").read_text()
    assert "Machine description" in report and "Loop response" in report
    assert (tmp_path / "my_gen" / "my_shaft_pid.c").is_file()
