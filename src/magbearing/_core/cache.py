"""Cached builds of every kind (the core, a kit's C, a controller's software-in-the-loop
library, the processor-in-the-loop host library and target image) handled alike:

* the key folder names a hash of every input (sources, flags, compiler identity, CPU:
  :func:`magbearing._core.build.cpu_identity`), chosen by the caller;
* every product has its SHA-256 recorded beside it when it is built and checked before it
  is used (:func:`magbearing._core.build.verified`): a truncated, flipped, empty or
  foreign file is rebuilt with a one-line notice, never used;
* a cache that cannot be written falls back to a private temporary cache for the process
  (a one-line notice; :func:`magbearing._core.build._writable_cache`);
* a library whose hash matches but that cannot be loaded or lacks a symbol (a foreign
  library whose record was replaced with it) is closed, removed and rebuilt once, with a
  notice (:func:`load_library`); only a fresh build that still fails is a
  :class:`~magbearing._core.build.BuildError` (exit 3).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable, TypeVar

from magbearing._core.build import (BuildError, _writable_cache, install_library, notice,
                                    verified)

T = TypeVar("T")


def build_cached(folder: Path, products: tuple[str, ...], build: Callable[[Path], None]
                 ) -> Path:
    """The folder holding ``products`` built by ``build(tmpdir)`` (which writes them, and
    may write companions, into a temporary folder): ``folder`` when every product there
    matches its recorded hash, else rebuilt there (or in the private fallback cache when
    ``folder`` cannot be written); the first product is installed last."""
    if all(verified(folder / p) for p in products):
        return folder
    folder = _writable_cache(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=folder) as tmp:
            tmpdir = Path(tmp)
            build(tmpdir)
            for p in products[1:] + products[:1]:
                install_library(tmpdir / p, folder / p)
    except OSError as exc:
        raise BuildError(f"cache {folder}: cannot write the build ({exc.strerror or exc})"
                         ) from None
    return folder


def discard(path: Path) -> None:
    """Remove a cached product and its hash record."""
    for p in (path, path.with_name(path.name + ".sha256")):
        try:
            os.unlink(p)
        except OSError:
            pass


def load_library(locate: Callable[[], Path], load: Callable[[Path], T]) -> T:
    """``load(path)`` of the library ``locate()`` builds or finds. When it raises OSError
    (dlopen refused the file) or AttributeError (a symbol is missing; ``load`` closes the
    handle before it raises, so that the same path can be opened afresh), the library is
    a foreign one whose record matches: it is discarded and rebuilt once, with a notice."""
    path = locate()
    try:
        return load(path)
    except (OSError, AttributeError) as exc:
        reason = " ".join(str(exc).split())[:200]
        notice(f"cached library {path} matches its recorded hash but cannot be used "
               f"({reason}); rebuilding it")
        discard(path)
    path = locate()
    try:
        return load(path)
    except (OSError, AttributeError) as exc:
        raise BuildError(f"library {path}, built afresh, cannot be loaded: "
                         + " ".join(str(exc).split())[:300]) from None


def dlopen_checked(ffi, path: Path, symbols: tuple[str, ...]):
    """``ffi.dlopen(path)`` with every name of ``symbols`` looked up (AttributeError, the
    handle closed, when one is missing)."""
    lib = ffi.dlopen(str(path))
    try:
        for name in symbols:
            getattr(lib, name)
    except AttributeError:
        ffi.dlclose(lib)
        raise
    return lib
