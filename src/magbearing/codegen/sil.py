"""Compile generated controller code and run it in the simulation loop (software in the loop).

The generated files and the SIL adapter are compiled with the system C compiler into a
shared library (cached by a hash of the text); the adapter's step has the engine's
controller signature, so the compiled engine calls the generated controller exactly where
it calls the built-in one.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from cffi import FFI

from magbearing._core.build import cache_dir, compile_shared
from magbearing.codegen.render import GeneratedCode

STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
SIL_FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off", "-std=c99", "-Wall", "-Wextra")


def write_sources(code: GeneratedCode, folder: Path) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for fname, text in code.files.items():
        (folder / fname).write_text(text)
        if fname.endswith(".c"):
            out.append(folder / fname)
    return out


def build_sil_library(code: GeneratedCode, *, flags=SIL_FLAGS) -> Path:
    h = hashlib.sha256()
    for fname, text in sorted(code.files.items()):
        h.update(fname.encode() + text.encode())
    h.update(code.sil_source.encode() + " ".join(flags).encode())
    target = cache_dir() / "sil" / h.hexdigest()[:20]
    lib = target / f"lib{code.name}_sil.so"
    if not lib.exists():
        target.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=target) as tmp:
            tmpdir = Path(tmp)
            sources = write_sources(code, tmpdir)
            (tmpdir / f"{code.name}_sil.c").write_text(code.sil_source)
            tmp_lib = tmpdir / lib.name
            compile_shared(sources + [tmpdir / f"{code.name}_sil.c"], tmp_lib, [tmpdir], flags)
            os.replace(tmp_lib, lib)
    return lib


class SILController:
    """The generated controller as an engine controller (compiled engine only)."""

    def __init__(self, code: GeneratedCode, *, profile_code: int, profile_values, regulator_off_time):
        self.code = code
        self.profile_code = profile_code
        self.profile_values = list(profile_values) + [0.0] * (4 - len(profile_values))
        self.regulator_off_time = float(regulator_off_time)
        n = code.name
        self.ffi = FFI()
        self.ffi.cdef(f"""
            unsigned long {n}_sil_state_size(void);
            unsigned long {n}_sil_config_size(void);
            void {n}_sil_init(void *s, void *c, int profile, const double *prof, double t_off);
            int {n}_sil_step(void *s, const void *c, double t, const double *y, double *u);
        """)
        self.lib = self.ffi.dlopen(str(build_sil_library(code)))
        self._state = None

    def reset(self) -> None:
        pass

    def step(self, t, y):
        raise RuntimeError("controller c: the generated controller runs in the compiled engine "
                           "only (simulation.engine = \"compiled\")")

    def c_binding(self, ffi, lib):
        n, sl, sf = self.code.name, self.lib, self.ffi
        state = ffi.new("char[]", int(getattr(sl, f"{n}_sil_state_size")()))
        config = ffi.new("char[]", int(getattr(sl, f"{n}_sil_config_size")()))
        getattr(sl, f"{n}_sil_init")(sf.cast("void *", ffi.cast("uintptr_t", state)),
                                     sf.cast("void *", ffi.cast("uintptr_t", config)),
                                     self.profile_code, self.profile_values,
                                     self.regulator_off_time)
        step_addr = int(sf.cast("uintptr_t", getattr(sl, f"{n}_sil_step")))
        ctrl = ffi.new("mb_controller *")
        ctrl.step = ffi.cast("mb_step_fn", step_addr)
        ctrl.state = state
        ctrl.config = config
        self._state = state
        return ctrl, (state, config, self.lib)

    def c_counters(self) -> dict:
        return {"controller": "generated C", "precision": self.code.precision}

    def counters(self, engine=None) -> dict:
        """Counters of the generated controller live in its own state; not read back."""
        return self.c_counters()
