"""Substep counting: how many substeps of at most ``max_step`` one sample interval takes.

:func:`substep_count` is the one count of every method with substeps (compiled, inlined
into the kernels); :func:`checked_substeps` is its front for Python callers.
"""

from __future__ import annotations

import math

import numba as nb

from ..compiled import JIT
from ..errors import InputError
from ..params import MAX_SUBSTEPS


@nb.njit(inline='always', **JIT)
def substep_count(dt: float, max_step: float) -> int:
    """Substeps over one sample interval: ceil(dt / max_step), at least 1; 0 if none fits.

    An interval within 1e-6 of a multiple of max_step is not split further: float stamps
    (k*h) jitter in their last bits, and the count must not depend on that rounding.  More
    than :data:`~.params.MAX_SUBSTEPS` substeps, or a non-finite ratio, gives 0 ("no valid
    count", checked before the float is converted, so it cannot overflow): the entry points
    refuse such an interval (:func:`checked_substeps`) or treat it as a gap (the pipeline),
    and a kernel called with one anyway leaves the state where it was.
    """
    q = dt / max_step * (1.0 - 1e-6)
    if not q <= MAX_SUBSTEPS:
        return 0
    n = int(math.ceil(q))
    return n if n > 1 else 1


def checked_substeps(dt_s: float, max_step: float, what: str = 'a sample interval') -> int:
    """:func:`substep_count` for Python callers: an :class:`InputError` instead of 0."""
    n = int(substep_count(float(dt_s), float(max_step)))
    if n == 0:
        msg = (f'{what} = {dt_s!r} s needs {dt_s / max_step:.6g} substeps of '
               f'max_step={max_step!r} s, more than MAX_SUBSTEPS={MAX_SUBSTEPS}; raise '
               'max_step or sample more often')
        raise InputError(msg)
    return n
