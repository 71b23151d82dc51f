"""Regenerate the golden summaries: ``python tests/golden/regenerate.py``.

Runs every shipped scenario and study through the command line, in process, and writes
each ``summary.json`` (and a study's ``comparison.json``) under ``tests/golden/summaries/``
as ``<scenario>.json`` and ``study_<study>__<run folder>.json``. Regenerate only for a
deliberate change of behaviour, and list the changed fields in the commit message.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from importlib import resources
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE / "summaries"


def shipped(kind: str) -> list[Path]:
    folder = Path(str(resources.files("magbearing").joinpath(kind)))
    return sorted(folder.glob("*.toml"))


def produce(work: Path) -> dict[str, Path]:
    """Run everything shipped into ``work``; golden name -> file written."""
    import matplotlib

    matplotlib.use("Agg")
    from magbearing.cli import main

    made: dict[str, Path] = {}
    for path in shipped("scenarios"):
        out = work / path.stem
        main(["run", str(path), "--out", str(out)])
        made[path.stem] = out / "summary.json"
    for path in shipped("studies"):
        out = work / f"study_{path.stem}"
        main(["compare", str(path), "--out", str(out)])
        made[f"study_{path.stem}__comparison"] = out / "comparison.json"
        for run in sorted(p for p in out.iterdir() if (p / "summary.json").exists()):
            made[f"study_{path.stem}__{run.name}"] = run / "summary.json"
    return made


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        made = produce(Path(tmp))
        OUT.mkdir(exist_ok=True)
        for name, src in made.items():
            shutil.copyfile(src, OUT / f"{name}.json")
    print(f"wrote {len(made)} golden summaries to {OUT}", file=sys.stderr)
