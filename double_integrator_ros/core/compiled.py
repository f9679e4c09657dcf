"""What the compiled (numba) modules of the core share: jit options and named layouts.

The kernels keep their state in packed float64/int64 arrays (one array argument costs a
reference-count update per compiled call; a structured dtype or a jitclass would cost more
per sample).  Their rows and offsets get names here, defined once from an ordered list of
fields: :func:`layout` returns a named tuple of ints, and numba freezes a module-level
tuple as a compile-time constant, so ``fs[F.AW + i]`` compiles to the same machine code as
a literal offset.  :func:`int_codes` does the same for the values of an ``IntEnum``, which
compiled code returns as plain ints.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Iterable
from enum import IntEnum
from typing import Any

#: Options of every ``nb.njit`` of the package: cached on disk, no GIL, numpy's error model
#: (a division by zero gives inf/nan as in numpy, no exception check per division).
JIT: dict[str, Any] = {'cache': True, 'nogil': True, 'error_model': 'numpy'}


def layout(name: str, *fields: tuple[str, int]) -> Any:
    """Offsets of consecutive fields of a packed array, as a named tuple of ints.

    ``layout('Row', ('X', 9), ('Q', 4))`` is ``Row(X=0, Q=9, SIZE=13)``: each field starts
    where the one before ends, and ``SIZE`` is the length of the whole array.
    """
    names = [n for n, _ in fields]
    offsets = []
    end = 0
    for field, size in fields:
        if size < 1:
            msg = f'layout {name}: field {field} must have a size >= 1, got {size!r}'
            raise ValueError(msg)
        offsets.append(end)
        end += size
    return namedtuple(name, [*names, 'SIZE'])(*offsets, end)


def rows(name: str, *names: str) -> Any:
    """:func:`layout` of single rows: ``rows('R', 'A', 'B')`` is ``R(A=0, B=1, SIZE=2)``."""
    return layout(name, *((n, 1) for n in names))


def field_names(lay: Any) -> tuple[str, ...]:
    """The field names of a :func:`layout`, in order (without ``SIZE``)."""
    return tuple(f for f in lay._fields if f != 'SIZE')


def int_codes(enum: type[IntEnum]) -> Any:
    """The values of an ``IntEnum`` as a named tuple of ints (constants for compiled code)."""
    members: Iterable[IntEnum] = list(enum)
    return namedtuple(f'{enum.__name__}Codes', [m.name for m in members])(
        *(int(m) for m in members))
