"""Build and load compiled C (through cffi in ABI mode): the engine core, and the C of each
plant kit.

The core is ``engine.c`` alone; it calls plants and controllers through the function
pointers of ``mb_plant`` and ``mb_controller`` (``magbearing.h``) and knows none of them.
A kit's C (its plant model, and anything else it compiles) is built into a library of its
own by :func:`load_kit_library`, from the sources the kit names; adding or changing a kit
therefore never rebuilds the core or another kit. Every library is cached under
``$MAGBEARING_CACHE`` (default ``~/.cache/magbearing``), keyed by a hash of every input
text and of the compiler flags, so it is rebuilt exactly when one of them changes.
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

CORE_SOURCES = ("engine.c",)
CORE_HEADER = "magbearing.h"
# -ffp-contract=off: no fused multiply-add, so the compiled code rounds as its Python twin
CFLAGS = ("-O3", "-march=native", "-ffp-contract=off", "-fPIC", "-shared", "-std=gnu99",
          "-Wall", "-Wextra")


class BuildError(RuntimeError):
    """The C compiler is missing or failed."""


def _core_file(name: str) -> Path:
    return Path(str(resources.files("magbearing._core").joinpath(name)))


def cache_dir() -> Path:
    root = os.environ.get("MAGBEARING_CACHE") or os.path.join(Path.home(), ".cache", "magbearing")
    return Path(root)


def cdef_of(text: str) -> str:
    """A header without its preprocessor lines, for cffi (headers hold plain declarations)."""
    return "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#"))


def compile_shared(sources: list[Path], out: Path, include_dirs: list[Path],
                   flags: tuple[str, ...] = CFLAGS) -> None:
    """Compile C sources into a shared library with the system C compiler."""
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise BuildError(f"C compiler '{cc}' not found; install gcc or set CC")
    cmd = [cc, *flags, *(f"-I{d}" for d in include_dirs), *map(str, sources), "-o", str(out), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"compiling C failed: {proc.stderr.strip()[:2000]}")


def _load(tag: str, headers: dict[str, str], sources: dict[str, str]):
    """(ffi, lib) of the library made of ``sources`` (file name -> text), declared by
    ``headers`` (file name -> text, also written beside the sources), built on first use."""
    h = hashlib.sha256()
    for group in (headers, sources):
        for name in sorted(group):
            h.update(name.encode() + b"\0" + group[name].encode() + b"\0")
    h.update(" ".join(CFLAGS).encode())
    target = cache_dir() / f"{tag}-{h.hexdigest()[:20]}"
    lib_path = target / f"lib{tag}.so"
    if not lib_path.exists():
        target.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=target) as tmp:
            tmpdir = Path(tmp)
            for name, text in {**headers, **sources}.items():
                (tmpdir / name).write_text(text)
            tmp_lib = tmpdir / lib_path.name
            compile_shared([tmpdir / n for n in sources if n.endswith(".c")], tmp_lib, [tmpdir])
            os.replace(tmp_lib, lib_path)
    ffi = FFI()
    ffi.cdef("\n".join(cdef_of(t) for t in headers.values()))
    return ffi, ffi.dlopen(str(lib_path))


@functools.lru_cache(maxsize=1)
def load_core():
    """Return (ffi, lib) of the compiled engine, building it on first use."""
    return _load("magbearing_core", {CORE_HEADER: _core_file(CORE_HEADER).read_text()},
                 {n: _core_file(n).read_text() for n in CORE_SOURCES})


@functools.lru_cache(maxsize=None)
def load_kit_library(package: str, headers: tuple[str, ...], sources: tuple[str, ...],
                     generated: tuple[tuple[str, str], ...] = ()):
    """(ffi, lib) of a kit's C: ``headers`` and ``sources`` are file names in the kit's
    package folder, ``generated`` (file name, text) pairs made by the kit (for example by a
    sympy code printer). ``magbearing.h`` is available to include; the cffi declarations
    are the kit's headers."""
    folder = resources.files(package)
    tag = package.replace(".", "_")
    head = {n: folder.joinpath(n).read_text() for n in headers}
    src = {n: folder.joinpath(n).read_text() for n in sources}
    src.update(dict(generated))
    src[CORE_HEADER] = _core_file(CORE_HEADER).read_text()
    return _load(tag, head, src)


def plant_descriptor(ffi, kit_ffi, kit_lib, *, prefix: str, params, nx: int, nu: int, ny: int,
                     event: bool = True):
    """The core's ``mb_plant`` pointing at a kit library's ``PREFIX_rhs``, ``PREFIX_output``
    and (``event``) ``PREFIX_event``, with ``params`` (a struct of the kit's ffi)."""

    def address(obj) -> int:
        return int(kit_ffi.cast("uintptr_t", obj))

    plant = ffi.new("mb_plant *")
    plant.nx, plant.nu, plant.ny = nx, nu, ny
    plant.rhs = ffi.cast("mb_rhs_fn", address(getattr(kit_lib, f"{prefix}_rhs")))
    plant.output = ffi.cast("mb_output_fn", address(getattr(kit_lib, f"{prefix}_output")))
    plant.event = (ffi.cast("mb_event_fn", address(getattr(kit_lib, f"{prefix}_event")))
                   if event else ffi.NULL)
    plant.params = ffi.cast("void *", address(params))
    return plant
