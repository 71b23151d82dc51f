"""The command line: outputs, exit codes, one-line errors on bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest

from magbearing.cli import demo_path, main

BASE = demo_path().read_text().replace("t_end = 0.2 ", "t_end = 0.06 ")


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_demo_writes_summary_series_and_plots(tmp_path):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["t_end"] == pytest.approx(0.2)
    m = summary["metrics"]
    for key in ("position_x_m", "position_y_m"):
        assert 0 < m["after_settle"][key]["rms"] <= m["after_settle"][key]["peak"] < 2e-5
    whole = m["whole_run"]
    assert whole["peak_coil_current_A"]["i_x"] > 0 and whole["peak_voltage_V"]["u_x"] <= 24.0
    data = np.load(out / "timeseries.npz")
    names = list(data["signal_names"])
    assert "states/x" in names and data["signal_units"][names.index("states/x")] == "m"
    for png in ("positions.png", "currents.png", "speed.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_controller_off_touches_down(tmp_path, capsys):
    text = BASE.replace('type = "baseline"', 'type = "off"')
    out = tmp_path / "off"
    assert main(["run", _write(tmp_path, text), "--out", str(out)]) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "touchdown"
    assert 0 < summary["t_end"] < 0.06
    assert "touchdown at t =" in summary["message"]


BAD = [
    ("controler = 1\n", "controler: unknown key; did you mean 'controller'"),
    ("[plant.overrides]\nmass = -0.1\n", "plant.overrides.mass"),
    ("[plant.overrides]\nc_s = 1.0\n", "plant.overrides.c_s"),
]


@pytest.mark.parametrize("extra,needle", BAD)
def test_bad_files_exit_2_with_one_line(tmp_path, capsys, extra, needle):
    text = extra + BASE if extra.startswith("controler") else BASE + "\n" + extra
    code = main(["check", _write(tmp_path, text)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and needle in err, err


@pytest.mark.parametrize("old,new,needle", [
    ("sample_time = 1e-4", "sample_time = 5e-3", "controller.sample_time: 0.005 s is too long"),
    ("sample_time = 1e-4", "sample_time = 0.0", "controller.sample_time"),
    ("t_end = 0.06 ", 't_end = "abc" ', "t_end"),
    ("rpm = 3000.0", "rpm = -5.0", "speed.rpm"),
])
def test_bad_values_exit_2(tmp_path, capsys, old, new, needle):
    assert old in BASE
    code = main(["run", _write(tmp_path, BASE.replace(old, new)), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and needle in err, err


def test_console_script_runs_without_traceback(tmp_path):
    p = _write(tmp_path, BASE.replace("sample_tme", "x").replace("sample_time", "sample_tme"))
    proc = subprocess.run([sys.executable, "-m", "magbearing.cli", "check", p],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "did you mean 'sample_time'" in proc.stderr


def test_design_command_writes_json(tmp_path, capsys):
    j = tmp_path / "d.json"
    assert main(["design", _write(tmp_path, BASE), "--json", str(j)]) == 0
    d = json.loads(j.read_text())
    assert d["sample_time_s"] == 1e-4 and 0 < d["sampled_loop_max_pole_modulus"] < 1
