"""The cross-check on a second emulator: QEMU's ``mps2-an386`` board (Cortex-M4F) runs a
whole replay without a debugger link. The inputs are loaded into RAM beside the image
(``-device loader``); the harness's reset handler steps through them and writes the
outputs to a host file through ARM semihosting, then exits."""

from __future__ import annotations

import struct
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from magbearing.pil.harness import BATCH_BASE, BATCH_SIZE, MAX_VALUES
from magbearing.pil.toolchain import QEMU_MACHINE, PILEnvironmentError

HEADER = 64 + 8 * MAX_VALUES        # n, nvalues, path[56], values


def batch_capacity(ny: int, nu: int) -> int:
    """Samples that fit the replay block."""
    return (BATCH_SIZE - HEADER) // (8 * (1 + ny + nu + 1))


def replay(elf: Path, values, t, Y, nu: int, *, timeout: float = 600.0):
    """(U, flags, fault) of the replay of inputs (t[k], Y[k]) on QEMU."""
    t = np.asarray(t, float)
    Y = np.asarray(Y, float)
    n, ny = Y.shape
    if n > batch_capacity(ny, nu):
        raise ValueError(f"qemu replay: {n} samples; allowed at most {batch_capacity(ny, nu)}")
    vals = np.zeros(MAX_VALUES)
    vals[:len(values)] = values
    blob = (struct.pack("<II", n, len(values)) + b"out.bin".ljust(56, b"\0") + vals.tobytes()
            + np.column_stack([t, Y]).astype("<f8").tobytes())
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "in.bin").write_bytes(blob)
        cmd = ["qemu-system-arm", "-M", QEMU_MACHINE, "-cpu", "cortex-m4", "-nographic",
               "-monitor", "none", "-serial", "none",
               "-semihosting-config", "enable=on,target=native", "-kernel", str(elf),
               "-device", f"loader,file=in.bin,addr=0x{BATCH_BASE:08x}"]
        try:
            proc = subprocess.run(cmd, cwd=tmp, capture_output=True, text=True, timeout=timeout)
        except FileNotFoundError:
            raise PILEnvironmentError("qemu-system-arm not found: apt-get install "
                                      "qemu-system-arm") from None
        except subprocess.TimeoutExpired:
            raise PILEnvironmentError(f"qemu-system-arm did not finish the replay within "
                                      f"{timeout:g} s") from None
        out = Path(tmp) / "out.bin"
        if proc.returncode != 0 or not out.exists():
            msg = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[0]
            raise PILEnvironmentError(f"qemu-system-arm replay failed: {msg[:300]}")
        raw = np.frombuffer(out.read_bytes(), "<f8").reshape(n, nu + 1)
    U = raw[:, :nu].copy()
    words = raw[:, nu].copy().view("<i4").reshape(n, 2)
    return U, words[:, 0].astype(int), words[:, 1].view("<u4").astype(int)
