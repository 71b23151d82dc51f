"""The tools processor-in-the-loop needs and the one-line error when one is missing.

The cross compiler (``arm-none-eabi-gcc`` with its ``-size`` and ``-nm``), an emulator
(the Python package ``unicorn`` or the program ``qemu-system-arm``) and the host C
compiler. A missing tool is an environment problem (exit 3), reported in one line naming
what to install."""

from __future__ import annotations

import shutil

from magbearing._core.build import BuildError

TARGETS = ("cortex-m4f",)
EMULATORS = ("unicorn", "qemu")
# Cortex-M4F with its single-precision FPU, hard-float calling convention; no contraction
# of a * b + c into a fused operation, so that target and host round every operation alike
TARGET_FLAGS = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard",
                "-ffp-contract=off", "-O2", "-std=c99", "-ffunction-sections",
                "-fdata-sections")
HOST_FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off", "-std=c99")
QEMU_MACHINE = "mps2-an386"


class PILEnvironmentError(BuildError):
    """A tool processor-in-the-loop needs is missing or failed (exit 3, one line)."""


def cross_tools() -> dict[str, str]:
    """Paths of arm-none-eabi-gcc, -size and -nm, or PILEnvironmentError."""
    out = {}
    for tool in ("gcc", "size", "nm"):
        path = shutil.which(f"arm-none-eabi-{tool}")
        if path is None:
            raise PILEnvironmentError(
                f"arm-none-eabi-{tool} not found: install the Cortex-M cross compiler "
                "(Debian/Ubuntu: apt-get install gcc-arm-none-eabi)")
        out[tool] = path
    return out


def emulator_available(emulator: str) -> None:
    """PILEnvironmentError unless ``emulator`` (unicorn | qemu) can be used."""
    if emulator == "unicorn":
        try:
            import unicorn  # noqa: F401
        except ImportError:
            raise PILEnvironmentError("the emulator unicorn is not installed: "
                                      "pip install 'unicorn>=2.0,<3'") from None
    elif emulator == "qemu":
        if shutil.which("qemu-system-arm") is None:
            raise PILEnvironmentError("qemu-system-arm not found: install QEMU's ARM "
                                      "system emulator (Debian/Ubuntu: apt-get install "
                                      "qemu-system-arm)")
    else:
        raise ValueError(f"--emulator: {emulator!r}; allowed: {', '.join(EMULATORS)}")


def check_environment(emulator: str) -> dict[str, str]:
    """Every tool of a run on ``emulator``: the cross tools' paths, or the one-line error."""
    tools = cross_tools()
    emulator_available(emulator)
    if shutil.which("gcc") is None:
        raise PILEnvironmentError("gcc not found: the host build of the generated code needs "
                                  "a C compiler (apt-get install gcc)")
    return tools
