"""Build and load compiled C (through cffi in ABI mode): the engine core, and the C of each
plant kit.

The core is ``engine.c`` alone; it calls plants and controllers through the function
pointers of ``mb_plant`` and ``mb_controller`` (``magbearing.h``) and knows none of them.
A kit's C (its plant model, and anything else it compiles) is built into a library of its
own by :func:`load_kit_library`, from the sources the kit names; adding or changing a kit
therefore never rebuilds the core or another kit. Every library is cached under
``$MAGBEARING_CACHE`` (default ``~/.cache/magbearing``), keyed by a hash of every input
text, of the compiler (its resolved path and its ``--version`` text) and of the compiler
flags, so it is rebuilt exactly when one of them changes.

The SHA-256 of each built library is recorded beside it (``libNAME.so.sha256``) and checked
before the library is loaded: a library that is truncated, empty, replaced by a foreign
file or has no record is rebuilt, with a one-line notice on stderr, and never loaded as it
is (a truncated shared object would crash the process with a bus error). A cache folder
that cannot be written falls back to a private temporary cache for the process, also with
a one-line notice; only when that fails too is it a :class:`BuildError` (exit 3).
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import platform
from importlib import resources
from pathlib import Path

from cffi import FFI

CORE_SOURCES = ("engine.c", "quantize.h", "mb_advance.h")   # .h: beside the sources
CORE_HEADER = "magbearing.h"
# -ffp-contract=off: no fused multiply-add, so the compiled code rounds as its Python twin.
# On x86-64, -mprefer-vector-width=256: some -march=native tunings (AMD Zen 1) default to
# 128-bit vectors, and the loops over a block of runs are faster at 256 bits (the batch
# floor measured 490 -> 390 us per run); it changes no value (no reassociation).
CFLAGS = ("-O3", "-march=native", "-ffp-contract=off", "-fPIC", "-shared", "-std=gnu99",
          "-Wall", "-Wextra") + (("-mprefer-vector-width=256",)
                                 if platform.machine().lower() in ("x86_64", "amd64") else ())


class BuildError(RuntimeError):
    """The C compiler is missing or failed."""


def _core_file(name: str) -> Path:
    return Path(str(resources.files("magbearing._core").joinpath(name)))


_FALLBACK: dict[str, Path] = {}


def cache_dir() -> Path:
    """The cache folder: ``$MAGBEARING_CACHE``, else ``~/.cache/magbearing``; for the rest
    of the process a private temporary folder once the configured one proved unwritable."""
    root = os.environ.get("MAGBEARING_CACHE") or os.path.join(Path.home(), ".cache", "magbearing")
    return _FALLBACK.get(root, Path(root))


def notice(text: str) -> None:
    """A one-line notice on stderr (the cache rebuilt or moved)."""
    print(f"notice: {text}", file=sys.stderr, flush=True)


def _writable_cache(folder: Path) -> Path:
    """``folder`` created if needed, or (unwritable) the private fallback cache."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
        return folder
    except OSError as exc:
        root = os.environ.get("MAGBEARING_CACHE") or os.path.join(Path.home(), ".cache",
                                                                  "magbearing")
        if root in _FALLBACK:
            raise BuildError(f"cache {folder}: cannot be written ({exc.strerror or exc}); "
                             "set MAGBEARING_CACHE to a writable folder") from None
        try:
            private = Path(tempfile.mkdtemp(prefix="magbearing-cache-"))
        except OSError as exc2:
            raise BuildError(f"cache {folder}: cannot be written ({exc.strerror or exc}), nor "
                             f"a temporary cache ({exc2.strerror or exc2}); set "
                             "MAGBEARING_CACHE to a writable folder") from None
        _FALLBACK[root] = private
        import atexit

        atexit.register(shutil.rmtree, private, ignore_errors=True)
        notice(f"cache {root} cannot be written ({exc.strerror or exc}); using the private "
               f"temporary cache {private} for this run (set MAGBEARING_CACHE to keep builds)")
        return private / folder.relative_to(root) if folder.is_relative_to(root) else private


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _record_of(lib: Path) -> Path:
    return lib.with_name(lib.name + ".sha256")


def verified(lib: Path) -> bool:
    """True when ``lib`` exists and its content hash equals the one recorded beside it
    when it was built. False (with a one-line notice naming the reason) for a library
    that is missing its record, truncated, empty or replaced."""
    if not lib.exists():
        return False
    try:
        want = _record_of(lib).read_text(encoding="ascii").strip()
        got = _sha256(lib)
    except (OSError, UnicodeDecodeError):
        notice(f"cached library {lib} has no readable content hash; rebuilding it")
        return False
    if got != want:
        size = lib.stat().st_size
        notice(f"cached library {lib} ({size} bytes) does not match its recorded content "
               "hash (truncated, empty or replaced); rebuilding it")
        return False
    return True


def install_library(built: Path, lib: Path) -> None:
    """Move a freshly built library into its cache place with its content-hash record
    (the record first, so that a library is never found without one)."""
    record = built.with_name(_record_of(lib).name)
    record.write_text(_sha256(built) + "\n", encoding="ascii")
    os.replace(record, _record_of(lib))
    os.replace(built, lib)


@functools.lru_cache(maxsize=None)
def compiler_identity(cc: str) -> tuple[str, str]:
    """(resolved path, first line of ``--version``) of the C compiler ``cc`` (part of the
    cache key); BuildError when it is missing or cannot be started."""
    path = shutil.which(cc)
    if path is None:
        raise BuildError(f"C compiler '{cc}' not found; install gcc or set CC")
    try:
        proc = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise BuildError(f"C compiler '{cc}' ({path}) cannot be run: {exc}") from None
    text = (proc.stdout or proc.stderr or "").strip()
    first = text.splitlines()[0] if text else f"(no --version text, exit {proc.returncode})"
    return os.path.realpath(path), first


def _reason(proc: subprocess.CompletedProcess) -> str:
    text = " ".join((proc.stderr or proc.stdout or "").split())
    return text[:600] + (f"...({len(text) - 600} more characters)" if len(text) > 600 else "")


def cdef_of(text: str) -> str:
    """A header without its preprocessor lines, for cffi (headers hold plain declarations)."""
    return "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#"))


def compile_shared(sources: list[Path], out: Path, include_dirs: list[Path],
                   flags: tuple[str, ...] = CFLAGS) -> None:
    """Compile C sources into a shared library with the system C compiler."""
    cc = os.environ.get("CC", "gcc")
    path, _ = compiler_identity(cc)
    cmd = [path, *flags, *(f"-I{d}" for d in include_dirs), *map(str, sources), "-o", str(out),
           "-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        raise BuildError(f"C compiler '{cc}' cannot be run: {exc}") from None
    if proc.returncode != 0:
        raise BuildError(f"compiling C with '{cc}' failed (exit {proc.returncode}): "
                         + (_reason(proc) or "the compiler printed nothing"))
    if not out.exists() or out.stat().st_size == 0:
        raise BuildError(f"compiling C with '{cc}' wrote no library ({out.name}): "
                         + (_reason(proc) or "the compiler printed nothing"))


def _load(tag: str, headers: dict[str, str], sources: dict[str, str]):
    """(ffi, lib) of the library made of ``sources`` (file name -> text), declared by
    ``headers`` (file name -> text, also written beside the sources), built on first use."""
    h = hashlib.sha256()
    for group in (headers, sources):
        for name in sorted(group):
            h.update(name.encode() + b"\0" + group[name].encode() + b"\0")
    h.update(" ".join(CFLAGS).encode())
    for part in compiler_identity(os.environ.get("CC", "gcc")):
        h.update(b"\0" + part.encode())
    target = cache_dir() / f"{tag}-{h.hexdigest()[:20]}"
    lib_path = target / f"lib{tag}.so"
    if not verified(lib_path):
        target = _writable_cache(target)
        lib_path = target / lib_path.name
        target.mkdir(parents=True, exist_ok=True)
        try:
            with tempfile.TemporaryDirectory(dir=target) as tmp:
                tmpdir = Path(tmp)
                for name, text in {**headers, **sources}.items():
                    (tmpdir / name).write_text(text)
                tmp_lib = tmpdir / lib_path.name
                compile_shared([tmpdir / n for n in sources if n.endswith(".c")], tmp_lib,
                               [tmpdir])
                install_library(tmp_lib, lib_path)
        except OSError as exc:
            raise BuildError(f"cache {target}: cannot write the library ({exc.strerror or exc})"
                             ) from None
    ffi = FFI()
    ffi.cdef("\n".join(cdef_of(t) for t in headers.values()))
    try:
        return ffi, ffi.dlopen(str(lib_path))
    except OSError as exc:
        raise BuildError(f"cached library {lib_path} cannot be loaded ({' '.join(str(exc).split())[:300]}); "
                         "delete it to rebuild") from None


@functools.lru_cache(maxsize=1)
def load_core():
    """Return (ffi, lib) of the compiled engine, building it on first use."""
    return _load("magbearing_core", {CORE_HEADER: _core_file(CORE_HEADER).read_text()},
                 {n: _core_file(n).read_text() for n in CORE_SOURCES})


@functools.lru_cache(maxsize=None)
def load_kit_library(package: str, headers: tuple[str, ...], sources: tuple[str, ...],
                     generated: tuple[tuple[str, str], ...] = ()):
    """(ffi, lib) of a kit's C, built on first use and cached by the hash of every input.

    ``magbearing.h`` is available to include; the cffi declarations are the kit's headers.

    Parameters
    ----------
    package : str
        The kit's package; ``headers`` and ``sources`` are file names in its folder.
    headers : tuple of str
        The headers cffi reads (plain declarations).
    sources : tuple of str
        The C files.
    generated : tuple of (str, str)
        (file name, text) pairs made by the kit (for example by a sympy code printer).

    Returns
    -------
    tuple
        (ffi, lib) of the library.

    Raises
    ------
    BuildError
        The compiler is missing or failed, or the cache cannot be written.
    """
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
    and (``event``) ``PREFIX_event``; also at ``PREFIX_advance`` where the kit has one (the
    fused loop of ``mb_advance.h``).

    Parameters
    ----------
    ffi : cffi.FFI
        The core's ffi.
    kit_ffi, kit_lib : cffi objects
        The kit's library (``load_kit_library``).
    prefix : str
        The prefix of the kit's C functions.
    params : cdata
        The kit's parameter struct (in the kit's ffi), kept alive by the caller.
    nx, nu, ny : int
        The plant's numbers of states, inputs and outputs.
    event : bool
        Whether the kit has ``PREFIX_event``.

    Returns
    -------
    cdata
        ``mb_plant *`` for the compiled engine.
    """

    def address(obj) -> int:
        return int(kit_ffi.cast("uintptr_t", obj))

    plant = ffi.new("mb_plant *")
    plant.nx, plant.nu, plant.ny = nx, nu, ny
    plant.rhs = ffi.cast("mb_rhs_fn", address(getattr(kit_lib, f"{prefix}_rhs")))
    plant.output = ffi.cast("mb_output_fn", address(getattr(kit_lib, f"{prefix}_output")))
    plant.event = (ffi.cast("mb_event_fn", address(getattr(kit_lib, f"{prefix}_event")))
                   if event else ffi.NULL)
    plant.params = ffi.cast("void *", address(params))
    if hasattr(kit_lib, f"{prefix}_advance"):
        plant.advance = ffi.cast("mb_advance_fn", address(getattr(kit_lib, f"{prefix}_advance")))
    return plant
