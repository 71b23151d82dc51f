"""What the emulators and the report need from a target ELF: its loadable segments, its
symbols (``arm-none-eabi-nm``) and its sizes (``arm-none-eabi-size``)."""

from __future__ import annotations

import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Segment:
    address: int      # physical (load) address
    data: bytes       # file bytes; memory beyond them is zero
    mem_size: int


@dataclass(frozen=True)
class Symbol:
    address: int
    size: int
    kind: str         # nm type letter: T/t code, R/r read-only data, B/b/D/d data


def segments(elf: Path) -> list[Segment]:
    """PT_LOAD segments of a little-endian ELF32 file."""
    raw = elf.read_bytes()
    if raw[:4] != b"\x7fELF" or raw[4] != 1 or raw[5] != 1:
        raise ValueError(f"{elf.name}: not a little-endian ELF32 file")
    phoff, = struct.unpack_from("<I", raw, 28)
    phentsize, phnum = struct.unpack_from("<HH", raw, 42)
    out = []
    for i in range(phnum):
        p_type, p_offset, _vaddr, p_paddr, p_filesz, p_memsz, _flags, _align = \
            struct.unpack_from("<8I", raw, phoff + i * phentsize)
        if p_type == 1 and p_memsz > 0:
            out.append(Segment(p_paddr, raw[p_offset:p_offset + p_filesz], p_memsz))
    return out


def symbols(elf: Path, nm: str) -> dict[str, Symbol]:
    """Every symbol with its address, size and kind (``nm -S``)."""
    text = subprocess.run([nm, "-S", str(elf)], capture_output=True, text=True,
                          check=True).stdout
    out = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) == 4:
            out[parts[3]] = Symbol(int(parts[0], 16), int(parts[1], 16), parts[2])
        elif len(parts) == 3:
            out.setdefault(parts[2], Symbol(int(parts[0], 16), 0, parts[1]))
    return out


def section_sizes(elf: Path, size: str) -> dict[str, int]:
    """text, data, bss of the whole image (``size`` in Berkeley format)."""
    text = subprocess.run([size, str(elf)], capture_output=True, text=True, check=True).stdout
    t, d, b = (int(v) for v in text.splitlines()[1].split()[:3])
    return {"text": t, "data": d, "bss": b}


def code_and_tables(syms: dict[str, Symbol], name: str) -> dict[str, int]:
    """Bytes of the generated code's own functions and constant tables (symbols with the
    prefix ``name`` that are not the test adapter's ``name_sil_*``)."""
    own = {k: s for k, s in syms.items()
           if k.startswith(f"{name}_") and not k.startswith(f"{name}_sil")}
    return {"code_bytes": sum(s.size for s in own.values() if s.kind in "Tt"),
            "table_bytes": sum(s.size for s in own.values() if s.kind in "Rr"),
            "functions": sorted(k for k, s in own.items() if s.kind in "Tt"),
            "tables": {k: s.size for k, s in sorted(own.items()) if s.kind in "Rr"}}
