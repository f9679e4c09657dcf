"""Streaming state in one flat buffer: :func:`stream_step`, one cheap call per sample.

The buffer has the :data:`STREAM` header, then the state rows (x1, x2, x3) of the n axes
(3n) and the previous input (n).
"""

from __future__ import annotations

import math
from enum import IntEnum

import numba as nb
import numpy as np

from ..compiled import JIT, int_codes, layout
from ..params import MC
from ..params import PARAM_ROW as PR
from .explicit import EXACT
from .implicit import implicit_lanes
from .step import advance
from .substeps import substep_count

#: Header of the streaming buffer: axes n, method code, max_step (s), stamp of the last
#: sample (s), whether there is one, the parameter row and the exact method's block; the
#: state rows (x1, x2, x3) of the n axes follow (3n), then the previous input (n).
STREAM = layout('StreamHeader', ('N_AXES', 1), ('METHOD', 1), ('MAX_STEP', 1), ('T_PREV', 1),
                ('HAS_PREV', 1), ('PARAMS', PR.SIZE), ('EXACT', EXACT.SIZE))
#: Length of the streaming buffer's header (the state rows start here).
STREAM_HEADER = STREAM.SIZE


class StepStatus(IntEnum):
    """What :func:`stream_step` did with a sample (nothing changes unless TAKEN)."""

    TAKEN = 0               #: integrated (or recorded, the first sample)
    NONFINITE = 1           #: NaN/Inf stamp or input
    NOT_INCREASING = 2      #: stamp not after the last one
    TOO_MANY_SUBSTEPS = 3   #: the interval needs more than MAX_SUBSTEPS substeps


_STEP = int_codes(StepStatus)


@nb.njit(**JIT)
def stream_step(buf: np.ndarray, a: np.ndarray, stamp_s: float, prow: np.ndarray,
                S: np.ndarray) -> int:  # noqa: N803
    """Take one sample for every axis; return its :class:`StepStatus` value.

    ``buf`` has the :data:`STREAM` header.  ``prow`` (n zeros, int64) and ``S`` (a
    :func:`work_array` for n lanes) belong to the caller and are passed to
    :func:`implicit_lanes`.  Unless the sample is taken nothing in ``buf`` changes.
    """
    n = int(buf[STREAM.N_AXES])
    if not math.isfinite(stamp_s):
        return _STEP.NONFINITE
    for i in range(n):
        if not math.isfinite(a[i]):
            return _STEP.NONFINITE
    xs = buf[STREAM_HEADER:STREAM_HEADER + 3 * n].reshape((n, 3))
    ap = buf[STREAM_HEADER + 3 * n:STREAM_HEADER + 4 * n]
    if buf[STREAM.HAS_PREV] != 0.0:
        dt = stamp_s - buf[STREAM.T_PREV]
        if not dt > 0.0:
            return _STEP.NOT_INCREASING
        method = int(buf[STREAM.METHOD])
        max_step = buf[STREAM.MAX_STEP]
        if method != MC.EXACT and substep_count(dt, max_step) == 0:
            return _STEP.TOO_MANY_SUBSTEPS
        p = buf[STREAM.PARAMS:STREAM.PARAMS + PR.SIZE]
        z = buf[STREAM.EXACT:STREAM.EXACT + EXACT.SIZE]
        if method == MC.IMPLICIT:
            implicit_lanes(buf, STREAM_HEADER, buf, STREAM_HEADER + 3 * n, a, 0, n, dt,
                           p.reshape((1, PR.SIZE)), prow, max_step, S)
        else:
            for i in range(n):
                advance(xs[i], ap[i], a[i], dt, p, method, max_step, z)
    for i in range(n):
        ap[i] = a[i]
    buf[STREAM.T_PREV] = stamp_s
    buf[STREAM.HAS_PREV] = 1.0
    return _STEP.TAKEN
