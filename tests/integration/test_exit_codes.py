"""The exit-code contract of the command line (docs/exit-codes.md): 0 completed, 1 ended
early or unstable, 2 bad input (one line, never a traceback), 3 environment, 4 internal
error (one line naming the file with the traceback), 130 interrupted. The cases are the
defects found by the mutation run and listed in the issue, each with its one-line
message, and the run warnings a "completed" status would otherwise hide."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from magbearing.cli import demo_path, main

DEMO = demo_path().read_text()
SHORT = DEMO.replace("t_end = 0.2 ", "t_end = 0.02 ").replace("settle_time = 0.05 ",
                                                              "settle_time = 0.01 ")
EMS = (Path(str(demo_path())).parent / "ems_levitation.toml").read_text().replace(
    "t_end = 30.0 ", "t_end = 0.3 ")
EXPLICIT = EMS.split("[controller.tuning]")[0].replace('gains = "tuned"', 'gains = "explicit"')


def _sub(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def _overrides(**values) -> str:
    lines = "".join(f"{k} = {v}\n" for k, v in values.items())
    return _sub(SHORT, "[speed]", f"[plant.overrides]\n{lines}\n[speed]")


# (id, scenario text, command, exit code, words the one line must hold)
CASES = [
    ("sample_time 5e-324", _sub(SHORT, "sample_time = 1e-4", "sample_time = 5e-324"), "check",
     2, ["controller.sample_time", "5e-324", ">= 1e-06"]),
    ("mass 1e-300", _overrides(mass=1e-300), "check", 2, ["plant.overrides.mass = 1e-300",
                                                        "no usable design"]),
    ("L 1e-12", _overrides(L=1e-12), "check", 2, ["plant.overrides.L = 1e-12"]),
    ("R 1e12", _overrides(R=1e12), "check", 2, ["plant.overrides.R"]),
    ("EMS kp 1e308", _sub(EXPLICIT, 'gains = "explicit"', 'gains = "explicit"\nkp = [1e308, 1.0, 1.0]\n'
                          'ki = [0.0, 0.0, 0.0]\nkd = [0.0, 0.0, 0.0]'), "check", 2,
     ["controller.kp", "has a gain above 1e+09", "<= 1e+09"]),
    ("17 disturbances", SHORT + "[[disturbance]]\nharmonic = 1\namplitude = 0.01\n" * 17,
     "check", 2, ["disturbance", "19 entries"]),
    ("arrays 1000 deep", "x = " + "[" * 1000 + "]" * 1000 + "\n" + SHORT, "check", 2,
     ["nested too deeply", "at most 8 levels"]),
    ("tables 1000 deep", "x = " + "{a = " * 1000 + "1" + "}" * 1000 + "\n" + SHORT, "check", 2,
     ["nested too deeply"]),
    ("arrays 9 deep", _sub(SHORT, "[controller]", "[controller]\nharmonics = "
                           + "[" * 9 + "1" + "]" * 9), "check", 2,
     ["controller.harmonics", "nested 9 levels deep"]),
    ("100,000-digit integer", _sub(SHORT, "seed = 0", "seed = " + "9" * 100_000), "check", 2,
     ["an integer of 100000 digits", "64-bit"]),
    ("integer beyond 64 bits", _sub(SHORT, "seed = 0", "seed = " + "9" * 19 + "9"), "check", 2,
     ["seed", "64-bit range"]),
    ("t_end below sample_time", _sub(_sub(SHORT, "t_end = 0.02 ", "t_end = 1e-5 "),
                                     "settle_time = 0.01 ", "settle_time = 0.0 "), "run", 2,
     ["t_end", "shorter than one sample", ">= controller.sample_time"]),
    ("sample_time 1e-10", _sub(SHORT, "sample_time = 1e-4", "sample_time = 1e-10"), "check", 2,
     ["controller.sample_time", "1e-10"]),
    ("offset beyond clearance", _sub(SHORT, "x = 2e-4 ", "x = 6e-4 "), "check", 2,
     ["initial.x", "backup bearing", "clearance = 0.0005"]),
    ("omega_min for baseline", _sub(SHORT, "compute_delay = false", "omega_min_rpm = 100.0"),
     "check", 2, ["controller.omega_min_rpm", "type = 'baseline'"]),
    ("unknown plant key", _sub(SHORT, 'parameter_set = "huettner2005_assumed"',
                               "parameterset = 1"), "check", 2,
     ["plant.parameterset: unknown key", "did you mean 'parameter_set'",
      "allowed: model, overrides, parameter_set"]),
    ("tuning range", _sub(EMS, "phase_margin_deg = 45.0", "phase_margin_deg = 95.0"), "check",
     2, ["controller.tuning.phase_margin_deg: 95.0 is out of range",
         "allowed: a finite number > 0 and < 90 [deg]"]),
    ("100,000-character key", "k" * 100_000 + " = 1\n" + SHORT, "check", 2,
     ["key of 100000 characters", "at most 64"]),
    ("long string", _sub(SHORT, 'name = "demo"', 'name = "' + "n" * 10_000 + '"'), "check", 2,
     ["name", "string of 10000 characters"]),
    ("huge array", _sub(SHORT, "[controller]", "[controller]\nharmonics = ["
                        + ", ".join(["1"] * 5000) + "]"), "check", 2,
     ["controller.harmonics", "5000 entries"]),
    ("binary", "\x00\x01\x02binary", "check", 2, ["binary data"]),
    ("empty", "", "check", 2, ["missing"]),
]


def _line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err[:2000]
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("text,command,code,words", [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_with_exit_2(tmp_path, capsys, text, command, code, words):
    path = tmp_path / "s.toml"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    argv = [command, str(path)] + (["--out", str(tmp_path / "o")] if command == "run" else [])
    assert main(argv) == code
    line = _line(capsys.readouterr().err)
    assert len(line) < 600, line[:700]
    for w in words:
        assert w in line, (w, line)
    assert not (tmp_path / "o").exists()


def test_a_run_beyond_the_memory_limit_is_refused_before_it_starts(tmp_path, capsys,
                                                                   monkeypatch):
    """check and run estimate the run; the limit is half the available memory, lowered by
    MAGBEARING_MAX_MEMORY (here 1 MB, below the demo's 0.2 s = 2000 samples of ~1 kB)."""
    path = tmp_path / "demo.toml"
    path.write_text(DEMO)
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "run estimate: 2000 samples" in out
    monkeypatch.setenv("MAGBEARING_MAX_MEMORY", "1e6")
    for argv in (["check", str(path)], ["run", str(path), "--out", str(tmp_path / "o")]):
        assert main(argv) == 2
        line = _line(capsys.readouterr().err)
        assert "2000 samples" in line and "allowed: runs within 977 KiB" in line
    assert not (tmp_path / "o").exists()


def test_the_estimate_counts_the_logged_signals():
    from magbearing.run import COPIES, build_case, estimate
    from magbearing.scenario import load_scenario_text

    case = build_case(load_scenario_text(DEMO))
    est = estimate(case)
    p = case.plant
    assert est.samples == round(0.2 / 1e-4) == 2000
    assert est.bytes == 8 * COPIES * 2000 * (1 + p.nx + 2 * p.ny + 2 * p.nu)


def test_compute_delay_on_the_internal_model_is_designed(tmp_path, capsys):
    """It used to be refused: "regulator equations: no solution ... residual 1.6e-6"."""
    text = (Path(str(demo_path())).parent / "bsm_fig6.toml").read_text()
    text = _sub(text, "[controller]", "[controller]\ncompute_delay = true\nschedule_points = 8")
    text = _sub(text, "harmonics = [1, 2, 3, 4]", "harmonics = [1, 2]")
    path = tmp_path / "delay.toml"
    path.write_text(text)
    assert main(["design", str(path), "--json", str(tmp_path / "d.json")]) == 0
    design = json.loads((tmp_path / "d.json").read_text())
    assert design["compute_delay"] is True
    assert max(d["regulator_residual"] for d in design["per_speed"]) < 1e-10


def test_an_internal_error_is_one_line_with_the_traceback_file(tmp_path, capsys, monkeypatch):
    import magbearing.run as run

    def broken(case, **kwargs):
        raise RuntimeError("a bug\nover two lines")

    monkeypatch.setattr(run, "run_case", broken)
    path = tmp_path / "s.toml"
    path.write_text(SHORT)
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 4
    line = _line(capsys.readouterr().err)
    assert line.startswith("internal error: RuntimeError: a bug over two lines")
    trace = Path(line.split("full traceback: ")[1].split(";")[0])
    assert "Traceback (most recent call last)" in trace.read_text()
    assert "RuntimeError: a bug" in trace.read_text()
    trace.unlink()
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("exc,code,words", [
    (KeyboardInterrupt(), 130, ["interrupted"]),
    (MemoryError(), 3, ["out of memory"]),
    (OSError(28, "No space left on device", "x.npz"), 3, ["x.npz", "No space left"]),
])
def test_environment_and_interrupts_map_to_their_codes(tmp_path, capsys, monkeypatch, exc,
                                                       code, words):
    import magbearing.run as run

    def fail(case, **kwargs):
        raise exc

    monkeypatch.setattr(run, "run_case", fail)
    path = tmp_path / "s.toml"
    path.write_text(SHORT)
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == code
    line = _line(capsys.readouterr().err)
    for w in words:
        assert w in line
    assert not (tmp_path / "o").exists()


def test_a_drive_that_misses_its_speed_is_a_warning(tmp_path, capsys):
    """200,000 rpm: the drive reaches about 2800 of 20,944 rad/s and the speed sensor
    (+-2000 rad/s) is at its full scale all the run; the status stays "completed" (the
    rotor levitates), the summary and stderr say what it hides."""
    text = _sub(SHORT, "rpm = 3000.0", "rpm = 200000.0")
    path = tmp_path / "fast.toml"
    path.write_text(text)
    out = tmp_path / "o"
    assert main(["run", str(path), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    speed = [w for w in summary["warnings"] if w.startswith("speed:")]
    sensor = [w for w in summary["warnings"] if w.startswith("sensors.speed:")]
    assert len(speed) == 1 and "of 20944 rad/s" in speed[0]
    reached = float(speed[0].split("commanded speed: ")[1].split(" of")[0])
    final = summary["metrics"]["final_speed_rad_s"]
    assert math.isclose(reached, final, rel_tol=1e-5) and reached < 0.5 * 20944
    assert len(sensor) == 1 and "in 200 of 200 samples" in sensor[0]
    for w in speed + sensor:
        assert f"warning: {w}" in err


def test_a_shipped_scenario_has_no_run_warning(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(SHORT)
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["warnings"] == []
    assert "warning" not in capsys.readouterr().err


@pytest.mark.parametrize("target", ["/etc/passwd", "folder", "binary"])
def test_a_study_pointing_at_a_non_scenario_is_one_line(tmp_path, capsys, target):
    if target == "folder":
        target = str(tmp_path)
    elif target == "binary":
        (tmp_path / "b.toml").write_bytes(b"\x7fELF\x02\x01\x00\x00")
        target = "b.toml"
    study = tmp_path / "study.toml"
    study.write_text(f'name = "s"\n[analysis]\nt_start = 0.0\nt_end = 0.01\n'
                     f'[[run]]\nlabel = "a"\nscenario = "{target}"\n')
    assert main(["compare", str(study), "--out", str(tmp_path / "o")]) == 2
    line = _line(capsys.readouterr().err)
    assert line.startswith("error: run[0].scenario:")


def test_study_labels_sharing_a_folder_are_refused(tmp_path, capsys):
    study = tmp_path / "study.toml"
    study.write_text(f'name = "s"\n[analysis]\nt_start = 0.0\nt_end = 0.01\n'
                     f'[[run]]\nlabel = "a b"\nscenario = "{demo_path()}"\n'
                     f'[[run]]\nlabel = "a_b"\nscenario = "{demo_path()}"\n')
    assert main(["compare", str(study), "--out", str(tmp_path / "o")]) == 2
    line = _line(capsys.readouterr().err)
    assert "'a_b'" in line and "'a b'" in line and "folder" in line


def test_schedule_end_at_the_profiles_edge_is_accepted_and_designed():
    """An omega_min_rpm within the validation's 1e-12 of the lowest speed used to pass
    the schema and then be refused by the design ("schedule [270.2, 358.1] does not
    contain the speeds [270.2, 358.1]")."""
    from magbearing.run import build_case
    from magbearing.scenario import load_scenario_text

    text = (Path(str(demo_path())).parent / "bsm_fig6.toml").read_text()
    sc = load_scenario_text(text)
    lo, hi = sc.speed.omega_range()
    rpm = 60 / (2 * math.pi)
    edge = sc.replace("controller.omega_min_rpm", lo * rpm * (1 + 5e-13),
                      "controller.omega_max_rpm", hi * rpm * (1 - 5e-13),
                      "controller.schedule_points", 4, "controller.harmonics", [1],
                      "window", [], "t_end", 0.02, "simulation.settle_time", 0.01)
    w_min, w_max = edge.scheduled_range()
    assert w_min <= lo and w_max >= hi
    build_case(edge)
