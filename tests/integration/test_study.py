"""Comparison studies: the shipped study validates; a short study runs and tabulates."""

import json
import pytest
import math
from importlib import resources


from magbearing.cli import main
from magbearing.study import load_study

SCEN = resources.files("magbearing").joinpath("scenarios")
STUDIES = resources.files("magbearing").joinpath("studies")

SHORT = """
name = "short"
[analysis]
t_start = 0.2
t_end = 0.3
[[run]]
label = "baseline"
scenario = "{s}/bsm_lvad.toml"
[run.overrides]
t_end = 0.3
[run.overrides.simulation]
settle_time = 0.2
[run.overrides.controller]
type = "baseline"
[[run]]
label = "notch"
scenario = "{s}/bsm_lvad.toml"
[run.overrides]
t_end = 0.3
[run.overrides.simulation]
settle_time = 0.2
[run.overrides.controller]
type = "notch"
constant_mode = false
[[run]]
label = "internal model"
scenario = "{s}/bsm_lvad.toml"
[run.overrides]
t_end = 0.3
[run.overrides.simulation]
settle_time = 0.2
[[run]]
label = "ems paper"
scenario = "{s}/ems_paper_gains.toml"
"""


def test_shipped_study_loads():
    study, _ = load_study(str(STUDIES.joinpath("bsm_lvad.toml")))
    assert len(study.run) == 7


def test_short_study_tabulates_the_trade_off(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(SHORT.replace("{s}", str(SCEN)))
    out = tmp_path / "out"
    assert main(["compare", str(p), "--out", str(out)]) == 0
    rows = {r["label"]: r for r in json.loads((out / "comparison.json").read_text())}
    base, notch, im = rows["baseline"], rows["notch"], rows["internal model"]
    # the internal model takes the harmonics out of the position (a harmonic the
    # detection test calls absent is null, its floor beside it, and the attenuation null
    # with the lower bound the floor gives) ...
    for k in (1, 2):
        left = im[f"x_h{k}_m"] if im[f"x_h{k}_m"] is not None else im[f"x_h{k}_floor_m"]
        assert left < base[f"x_h{k}_m"] / 50
        assert (im[f"attenuation_h{k}_db"] is None) == (im[f"x_h{k}_m"] is None)
        if im[f"x_h{k}_m"] is None:
            assert im[f"attenuation_h{k}_lower_bound_db"] == pytest.approx(
                20 * math.log10(base[f"x_h{k}_m"] / im[f"x_h{k}_floor_m"]), rel=1e-12)
    # ... the notch out of the bearing current, leaving them in the position
    assert notch["bearing_copper_loss_W"] < base["bearing_copper_loss_W"] / 10
    assert notch["x_h1_m"] > base["x_h1_m"]
    for r in (base, notch, im):
        assert r["sensitivity_zone"] in "ABCD" and r["sensitivity_peak"] > 1.0
    assert rows["ems paper"]["sensitivity_zone"] == "unstable loop"
    assert im["attenuation_h1_db"] > 30 and base["attenuation_h1_db"] == 0.0
    assert (out / "comparison.md").read_text().count("\n") == 6
    assert (out / "baseline" / "summary.json").exists()


def test_bad_override_names_the_run(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text(SHORT.replace("{s}", str(SCEN)).replace('type = "notch"', 'type = "notchh"'))
    assert main(["compare", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "run[1] (notch)" in err and "controller.type" in err and err.count("\n") == 1


TINY = """
name = "tiny"
[analysis]
t_start = 0.02
t_end = 0.03
[[run]]
label = "baseline"
scenario = "{s}/bsm_lvad.toml"
[run.overrides]
t_end = 0.03
[run.overrides.simulation]
settle_time = 0.02
[run.overrides.controller]
type = "baseline"
"""


def test_api_compare_writes_through_a_safe_output_folder(tmp_path):
    """The Python API's compare writes as the command line does: a folder of an earlier
    run replaced as a whole (no stale file survives), a foreign folder refused."""
    import pytest

    import magbearing as mb
    from magbearing.outputs import OutputError

    p = tmp_path / "t.toml"
    p.write_text(TINY.replace("{s}", str(SCEN)))
    out = tmp_path / "out"
    rows = mb.compare(p, out)
    assert [r["label"] for r in rows] == ["baseline"]
    assert (out / "comparison.json").is_file() and (out / "comparison.md").is_file()
    (out / "stale.png").write_bytes(b"old figure")
    mb.compare(p, out)
    assert not (out / "stale.png").exists()
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    with pytest.raises(OutputError, match="notes.txt|--force"):
        mb.compare(p, foreign)
    assert (foreign / "notes.txt").read_text() == "keep me"
