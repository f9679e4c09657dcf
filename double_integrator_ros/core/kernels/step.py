"""The step function: :func:`advance` (and :func:`advance_s`) over one sample interval.

Every method of :data:`~..params.METHODS` for one lane, scalars in and out: the implicit
method as a group of one lane of :func:`~.implicit.implicit_lanes`, forward Euler on
substeps, the exact method with its cached ZOH matrices.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..compiled import JIT
from ..params import MC
from ..params import PARAM_ROW as PR
from .explicit import EXACT, euler_substep, zoh_matrices
from .implicit import implicit_lanes, work_array
from .substeps import substep_count


@nb.njit(inline='always', **JIT)
def advance_s(x1: float, x2: float, x3: float, a0: float, a1: float, dt: float,
              P: np.ndarray, method: int, max_step: float,  # noqa: N803
              z: np.ndarray) -> tuple[float, float, float]:
    """Advance (x1, x2, x3) from a sample (t0, a0) to the next (t0 + dt, a1); return it.

    ``z`` (length :data:`EXACT_BLOCK`) holds the exact method's matrices for the last dt, so
    that a steady sample rate costs no matrix exponential per step.  Scalars in and out.
    The implicit method goes through :func:`implicit_lanes` as a group of one lane (small
    allocations); the per-sample paths (pipeline, streaming, batch) call that directly.
    """
    if dt <= 0.0:
        return x1, x2, x3
    if method == MC.EXACT:
        # reuse the matrices while dt stays within rounding of the cached one (1e-10
        # relative = 0.1 ps at 1 kHz): float stamps such as k*h jitter in the last bits
        if z[EXACT.VALID] == 0.0 or abs(dt - z[EXACT.DT]) > 1e-10 * dt:
            phi = np.empty((3, 3))
            gam = np.empty(3)
            zoh_matrices(P, dt, phi, gam)
            for i in range(3):
                for j in range(3):
                    z[EXACT.PHI + 3 * i + j] = phi[i, j]
                z[EXACT.GAM + i] = gam[i]
            z[EXACT.DT] = dt
            z[EXACT.VALID] = 1.0
        ph = EXACT.PHI            # phi row major
        g = EXACT.GAM
        y0 = z[ph] * x1 + z[ph + 1] * x2 + z[ph + 2] * x3 + z[g] * a0
        y1 = z[ph + 3] * x1 + z[ph + 4] * x2 + z[ph + 5] * x3 + z[g + 1] * a0
        y2 = z[ph + 6] * x1 + z[ph + 7] * x2 + z[ph + 8] * x3 + z[g + 2] * a0
        return y0, y1, y2
    if method == MC.IMPLICIT:
        # the implicit step of every caller, here on one lane: the same bits
        xs = np.empty(3)
        xs[0] = x1
        xs[1] = x2
        xs[2] = x3
        a0s = np.empty(2)
        a0s[0] = a0
        a0s[1] = a1
        pt = np.empty((1, PR.SIZE))
        for i in range(PR.SIZE):
            pt[0, i] = P[i]
        implicit_lanes(xs, 0, a0s, 0, a0s, 1, 1, dt, pt, np.zeros(1, np.int64), max_step,
                       work_array(1))
        return xs[0], xs[1], xs[2]
    n = substep_count(dt, max_step)
    h = dt / n
    for _ in range(n):
        x1, x2, x3 = euler_substep(x1, x2, x3, a0, h, P)
    return x1, x2, x3


@nb.njit(inline='always', **JIT)
def advance(x: np.ndarray, a0: float, a1: float, dt: float, P: np.ndarray,  # noqa: N803
            method: int, max_step: float, z: np.ndarray) -> None:
    """:func:`advance_s` in place on x = [x1, x2, x3]."""
    x[0], x[1], x[2] = advance_s(x[0], x[1], x[2], a0, a1, dt, P, method, max_step, z)
