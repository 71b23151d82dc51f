"""Build and load the compiled core (C, through cffi in ABI mode).

The shared library is made from the engine, the plant and controller sources and the C
code that sympy generates for the linearizing feedback. It is cached under
``$MAGBEARING_CACHE`` (default ``~/.cache/magbearing``), keyed by a hash of every input,
so it is rebuilt exactly when a source or a generator changes.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
from importlib import resources
from pathlib import Path

from cffi import FFI

PACKAGE = "magbearing"
# Every C source of the core and every header (cffi-parseable: plain declarations only;
# lines starting with '#' are dropped for cffi). A new plant or controller adds its files here.
STATIC_SOURCES = ("_core/engine.c", "plants/bsm/model.c", "plants/bsm/controller.c",
                  "plants/ems_wheel/model.c", "plants/ems_wheel/controller.c")
HEADERS = ("_core/magbearing.h", "plants/ems_wheel/model.h", "plants/ems_wheel/controller.h")
INCLUDE_DIRS = ("_core", "plants/bsm", "plants/ems_wheel")
GENERATOR_MODULES = ("plants/bsm/linearize.py", "plants/bsm/model.py", "_core/build.py")
# -ffp-contract=off: no fused multiply-add, so the core rounds as its Python twin does
CFLAGS = ("-O3", "-march=native", "-ffp-contract=off", "-fPIC", "-shared", "-std=gnu99",
          "-Wall", "-Wextra")


class BuildError(RuntimeError):
    """The C compiler is missing or failed."""


def _pkg_file(rel: str) -> Path:
    return Path(str(resources.files(PACKAGE).joinpath(rel)))


def cache_dir() -> Path:
    root = os.environ.get("MAGBEARING_CACHE") or os.path.join(Path.home(), ".cache", "magbearing")
    return Path(root)


def cdef_text() -> str:
    """The headers without preprocessor lines, for cffi."""
    text = "\n".join(_pkg_file(h).read_text() for h in HEADERS)
    return "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#"))


def _generated_sources() -> dict[str, str]:
    from magbearing.plants.bsm.linearize import bsm_linearization_c_source
    return {"bsm_linearization.c": bsm_linearization_c_source()}


def _build_key() -> str:
    h = hashlib.sha256()
    for rel in (*HEADERS, *STATIC_SOURCES, *GENERATOR_MODULES):
        h.update(rel.encode())
        h.update(_pkg_file(rel).read_bytes())
    h.update(" ".join(CFLAGS).encode())
    return h.hexdigest()[:20]


def compile_shared(sources: list[Path], out: Path, include_dirs: list[Path],
                   flags: tuple[str, ...] = CFLAGS) -> None:
    """Compile C sources into a shared library with the system C compiler."""
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise BuildError(f"C compiler '{cc}' not found; install gcc or set CC")
    cmd = [cc, *flags, *(f"-I{d}" for d in include_dirs), *map(str, sources), "-o", str(out), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"compiling the core failed: {proc.stderr.strip()[:2000]}")


@functools.lru_cache(maxsize=1)
def load_core():
    """Return (ffi, lib) of the compiled core, building it on first use."""
    ffi = FFI()
    ffi.cdef(cdef_text())
    target_dir = cache_dir() / _build_key()
    lib_path = target_dir / "libmagbearing_core.so"
    if not lib_path.exists():
        target_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=target_dir) as tmp:
            tmpdir = Path(tmp)
            gen = []
            for name, text in _generated_sources().items():
                (tmpdir / name).write_text(text)
                (target_dir / name).write_text(text)
                gen.append(tmpdir / name)
            tmp_lib = tmpdir / lib_path.name
            compile_shared([_pkg_file(s) for s in STATIC_SOURCES] + gen, tmp_lib,
                           [_pkg_file(d) for d in INCLUDE_DIRS])
            os.replace(tmp_lib, lib_path)
    return ffi, ffi.dlopen(str(lib_path))
