"""Output folders written safely: a run (or a study) writes into a fresh temporary folder
beside ``--out`` and the finished folder is moved into place; a lock beside ``--out``
refuses a second writer at the same time (docs/exit-codes.md).

Policy for an ``--out`` that exists:

* an empty folder, or a folder written by magbearing before (it holds ``summary.json``
  or ``comparison.json``), is **replaced as a whole** by the new run: nothing of the
  previous run (figures, reports, time series of another format) survives;
* a folder holding other files is refused (exit 2) unless ``force=True``
  (``--force`` on the command line), so that a typing error never deletes a user's data;
* a file, or a place that cannot be written, is refused with one line (exit 2 for a file,
  3 for a folder that cannot be created or written).

When the writer is interrupted (Ctrl-C) or fails, the temporary folder is removed and
``--out`` is left exactly as it was: a reader sees the previous complete run or the new
complete run, never a part of one.
"""

from __future__ import annotations

import errno
import os
import secrets
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

__all__ = ["OutputError", "RUN_FILES", "check_target", "output_folder"]

RUN_FILES = ("summary.json", "comparison.json")
"""A folder holding one of these was written by magbearing (run, demo, compare)."""

EXIT_BAD_INPUT, EXIT_ENVIRONMENT = 2, 3


class OutputError(Exception):
    """``--out`` cannot be used; ``code`` is the exit status (2 bad input, 3 environment),
    the message one line."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


def _why(exc: OSError) -> str:
    return exc.strerror or errno.errorcode.get(exc.errno or 0, str(exc))


def check_target(out: Path, *, force: bool = False) -> None:
    """Raise :class:`OutputError` when ``out`` may not be written (see the module)."""
    if out.is_symlink() and not out.exists():
        raise OutputError(f"--out {out}: a broken symbolic link; allowed: a folder", 2)
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {out}: is a file, not a folder; allowed: a new folder or "
                          "one written by magbearing", EXIT_BAD_INPUT)
    if out.is_dir():
        try:
            entries = [p.name for p in out.iterdir()]
        except OSError as exc:
            raise OutputError(f"--out {out}: cannot be read ({_why(exc)})",
                              EXIT_ENVIRONMENT) from None
        ours = any(name in entries for name in RUN_FILES)
        if entries and not ours and not force:
            shown = ", ".join(sorted(entries)[:3]) + (", ..." if len(entries) > 3 else "")
            raise OutputError(f"--out {out}: holds files not written by magbearing ({shown}); "
                              "allowed: a new or empty folder, a folder of a previous run, or "
                              "--force to replace it", EXIT_BAD_INPUT)


class FolderLock:
    """An exclusive, non-blocking ``flock`` on ``path`` (created if needed, removed on
    release); the lock is on the file that is at ``path`` when it is taken."""

    def __init__(self, path: Path, what: Path) -> None:
        import fcntl

        self.path = path
        while True:
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise OutputError(f"--out {what}: cannot create the lock {path.name} in "
                                  f"{path.parent} ({_why(exc)})", EXIT_ENVIRONMENT) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = os.read(fd, 64).decode(errors="replace").strip() or "?"
                os.close(fd)
                raise OutputError(f"--out {what}: another magbearing run (pid {holder}) is "
                                  "writing there; allowed: one run per output folder at a "
                                  "time (wait for it, or choose another --out)",
                                  EXIT_ENVIRONMENT) from None
            try:
                same = os.stat(path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:                   # not a lock file removed by its previous holder
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self.fd = fd

    def release(self) -> None:
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self.fd)


def _remove(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)


@contextmanager
def output_folder(out: str | Path, *, force: bool = False) -> Iterator[Path]:
    """A fresh temporary folder beside ``out`` to write a run into; on a normal exit it
    becomes ``out`` (replacing a previous run's folder as a whole), on an exception
    (KeyboardInterrupt included) it is removed and ``out`` is left as it was.

    Raises :class:`OutputError` (one line, with the exit status) for an ``out`` that may
    not be written and while another process holds the lock ``.NAME.lock`` beside it."""
    out = Path(out)
    check_target(out, force=force)
    full = Path(os.path.abspath(out))
    if not full.name:
        raise OutputError(f"--out {out}: the root folder; allowed: a folder below it",
                          EXIT_BAD_INPUT)
    parent = full.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"--out {out}: cannot create the folder {parent} ({_why(exc)})",
                          EXIT_ENVIRONMENT) from None
    if not parent.is_dir():
        raise OutputError(f"--out {out}: {parent} is not a folder", EXIT_BAD_INPUT)
    lock = FolderLock(parent / f".{full.name}.lock", out)
    try:
        check_target(out, force=force)          # again, now that no one else writes
        tmp = parent / f".{full.name}.tmp-{os.getpid()}-{secrets.token_hex(3)}"
        try:
            tmp.mkdir()
        except OSError as exc:
            raise OutputError(f"--out {out}: cannot write in {parent} ({_why(exc)})",
                              EXIT_ENVIRONMENT) from None
        try:
            yield tmp
            if full.is_dir():
                old = parent / f".{full.name}.old-{os.getpid()}-{secrets.token_hex(3)}"
                os.rename(full, old)
                os.rename(tmp, full)
                _remove(old)
            else:
                os.rename(tmp, full)
        except BaseException:
            _remove(tmp)
            raise
    finally:
        lock.release()
