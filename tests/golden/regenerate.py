"""Regenerate the golden summaries: ``python tests/golden/regenerate.py``.

Runs every shipped scenario and study through the command line, in process, and writes
each ``summary.json`` (and a study's ``comparison.json``) under ``tests/golden/summaries/``
as ``<scenario>.json`` and ``study_<study>__<run folder>.json``, and the machine they were
recorded on (:func:`fingerprint`) as ``tests/golden/machine.json``. Regenerate only for a
deliberate change of behaviour (list the changed fields in the commit message) or to move
the recording to another machine (then check first that the new machine's summaries agree
with the old recording within the cross-machine tolerance of
``tests/integration/test_golden_summaries.py``).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
from importlib import resources
from pathlib import Path

HERE = Path(__file__).resolve().parent
OUT = HERE / "summaries"
MACHINE = HERE / "machine.json"


def fingerprint() -> dict:
    """What decides the summaries to the last bit besides the code: the CPU features numpy
    dispatches on, the BLAS libraries and the kernels they chose for this CPU, the numpy,
    scipy and C library versions and the C compiler (the compiled core rounds in IEEE
    double without fused multiply-add, so its vector width does not matter)."""
    import platform

    import numpy as np
    import scipy
    import scipy.linalg  # noqa: F401  (loads scipy's BLAS, so that it is listed)
    from threadpoolctl import threadpool_info

    from magbearing._core.build import compiler_identity

    try:
        from numpy._core._multiarray_umath import __cpu_features__
    except ImportError:                                    # numpy 1
        from numpy.core._multiarray_umath import __cpu_features__
    blas = sorted(f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')}"
                  for i in threadpool_info() if i.get("user_api") == "blas")
    return {"machine": platform.machine(), "libc": " ".join(platform.libc_ver()),
            "numpy": np.__version__, "scipy": scipy.__version__,
            "cpu_features": sorted(k for k, v in __cpu_features__.items() if v),
            "blas": blas, "compiler": compiler_identity(os.environ.get("CC", "gcc"))[1]}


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
        for old in OUT.glob("*.json"):
            old.unlink()
        for name, src in made.items():
            shutil.copyfile(src, OUT / f"{name}.json")
    MACHINE.write_text(json.dumps(fingerprint(), indent=1) + "\n")
    print(f"wrote {len(made)} golden summaries to {OUT} and the machine to {MACHINE}",
          file=sys.stderr)
