"""Processor in the loop without hardware: the generated controller cross-built for a
Cortex-M4F, run on an emulator (unicorn; QEMU ``mps2-an386`` as the cross-check), compared
bit for bit with the host build, run as the controller of a simulation, and measured.
See ``docs/pil.md``."""

from magbearing.pil.toolchain import PILEnvironmentError

__all__ = ["PILEnvironmentError", "run_pil"]


def run_pil(*args, **kwargs):
    from magbearing.pil.session import run_pil as _run

    return _run(*args, **kwargs)
