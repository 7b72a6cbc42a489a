"""Access to pybullet: new physics clients and their broadphase margin.

Every client softsim opens goes through :func:`connect`, which also sets Bullet's broadphase
margin (:data:`BROADPHASE_MARGIN_M`, :func:`use_broadphase_margin`). pybullet's own C output
(its banner, b3 warnings, V-HACD's log) is kept off softsim's streams by
:mod:`softsim.quiet_output`.
"""

from __future__ import annotations

import ctypes
import functools
import os

import numpy as np
import pybullet as p

BROADPHASE_MARGIN_M = 0.005
"""How far Bullet fattens a moving collider's box in its broadphase tree (``gDbvtMargin``), m.

pybullet sets it to 0 whenever it makes a world, so every moving collider leaves its box at every
step and is re-inserted into the tree and queried against both of Bullet's trees (39 re-insertions
per step in a default trial). With 5 mm a finger segment moving 1-2 mm per step is re-inserted
every few steps (4.7 re-insertions per step): collision detection takes 27 % fewer instructions
over one trial per object (callgrind; 19, 23, 20 and 18 % fewer at 1, 2, 10 and 20 mm, where
the larger boxes hand more pairs to the narrow phase), 8.7 % of the whole step. The margin only
decides which pairs of colliders reach the narrow phase; every pair within the contact breaking
threshold (20 mm) reaches it either way, so no contact is missed or added.
Pairs live longer, though, so Bullet's contact manifolds come and go in another order and its
solver, stopped at the scenario's iterations, visits the contacts in another order. A trial's
chaotic last digits move, and so does what that unconverged solve leaves loose (the dwarf's
creep at 10 iterations: a mean 1.04 -> 1.28 mm, against 0.27 converged either way); outcomes do
not (docs/speed.md, change 16)."""

_ELF64_SYMBOL = np.dtype([("name", "<u4"), ("info", "u1"), ("other", "u1"), ("section", "<u2"),
                          ("value", "<u8"), ("size", "<u8")])


def connect() -> int:
    """A new headless (DIRECT) pybullet client with softsim's broadphase margin."""
    client = p.connect(p.DIRECT)
    use_broadphase_margin()
    return client


def use_broadphase_margin(margin_m: float = BROADPHASE_MARGIN_M) -> bool:
    """Set Bullet's broadphase margin (m; softsim's :data:`BROADPHASE_MARGIN_M` unless another is
    asked for, as a comparison with pybullet's own 0 does); whether that could be done.

    pybullet has no call for it: ``gDbvtMargin`` is a variable of its library, one for the whole
    process, which pybullet zeroes whenever it makes a world (``connect``, ``resetSimulation``),
    for every client. So call this after either. Where the variable cannot be found (not Linux,
    a pybullet build without its symbol table, not the double-precision variable softsim's
    pinned pybullet has), nothing is written and pybullet runs with its own margin, as fast as
    before this setting and with the same contacts.
    """
    address = _broadphase_margin_address()
    if address is None:
        return False
    ctypes.c_double.from_address(address).value = margin_m
    return True


def broadphase_margin_m() -> float | None:
    """Bullet's broadphase margin in this process now, m (None where it cannot be found)."""
    address = _broadphase_margin_address()
    return None if address is None else ctypes.c_double.from_address(address).value


@functools.cache
def _broadphase_margin_address() -> int | None:
    """Where ``gDbvtMargin`` is in this process: its offset in pybullet's symbol table plus the
    address the library is loaded at (from /proc/self/maps)."""
    library = os.path.realpath(p.__file__)
    offset = _symbol_offset(library, "gDbvtMargin", size=8)
    if offset is None or not os.path.exists("/proc/self/maps"):
        return None
    with open("/proc/self/maps") as maps:
        for line in maps:
            fields = line.split()
            if len(fields) >= 6 and fields[5] == library and int(fields[2], 16) == 0:
                return int(fields[0].split("-")[0], 16) + offset
    return None


def _symbol_offset(library: str, name: str, size: int) -> int | None:
    """The offset of data symbol ``name`` of ``size`` bytes in a 64-bit little-endian ELF library's
    symbol table, or None. (The table is scanned with numpy: pyelftools' own symbol lookup
    takes 0.8 s on pybullet's 16 000 symbols.)"""
    from elftools.common.exceptions import ELFError
    from elftools.elf.elffile import ELFFile

    try:
        with open(library, "rb") as file:
            elf = ELFFile(file)
            symbols = elf.get_section_by_name(".symtab")
            if elf.elfclass != 64 or not elf.little_endian or symbols is None:
                return None
            names = elf.get_section(symbols["sh_link"]).data()
            table = np.frombuffer(symbols.data(), dtype=_ELF64_SYMBOL)
    except (OSError, ELFError):
        return None
    start = names.find(b"\0" + name.encode() + b"\0") + 1
    hits = table[(table["name"] == start) & (table["size"] == size)] if start > 0 else table[:0]
    return int(hits["value"][0]) if len(hits) == 1 else None
