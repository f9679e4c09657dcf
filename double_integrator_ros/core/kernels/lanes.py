"""Batch integration of many independent lanes: :func:`run_lanes` (parallel over lanes)."""

from __future__ import annotations

import numba as nb
import numpy as np

from ..compiled import JIT
from ..params import MC
from ..params import PARAM_ROW as PR
from .explicit import EXACT_BLOCK
from .implicit import SR, lane_params, lanes_interval, work_array
from .step import advance

#: Lanes per group in :func:`run_lanes`: two vector power calls per stage, enough to
#: hide the latency of one lane's chain of powers (4 was ~10 % slower here, 16 no faster).
LANE_GROUP = 8


@nb.njit(**JIT)
def linear_last(P: np.ndarray, lane_param: np.ndarray) -> tuple[np.ndarray, int]:  # noqa: N803
    """The lanes in group order: the nonlinear ones (alpha3 != 1), then the linear ones.

    Returns ``(order, n_nonlinear)``; each class keeps the lanes' own order.  A group of
    :func:`run_lanes` takes the vector powers of all its lanes whenever one lane needs
    them, so a linear lane (a closed-form substep, no power) grouped with nonlinear ones
    costs as much as they do; kept apart, a group of linear lanes costs ~10x less.
    """
    n = lane_param.size
    order = np.empty(n, dtype=np.int64)
    k = 0
    for lane in range(n):
        if P[lane_param[lane], PR.AL3] != 1.0:
            order[k] = lane
            k += 1
    n_nonlinear = k
    for lane in range(n):
        if P[lane_param[lane], PR.AL3] == 1.0:
            order[k] = lane
            k += 1
    return order, n_nonlinear


@nb.njit(**JIT)
def _run_group(P: np.ndarray, lane_param: np.ndarray, dts: np.ndarray,  # noqa: N803
               a: np.ndarray, x0: np.ndarray, max_step: float, out: np.ndarray,
               order: np.ndarray, g0: int, w: int) -> None:
    """Lanes order[g0..g0+w-1] of :func:`run_lanes` with the implicit method, as one group."""
    S = work_array(w)  # noqa: N806
    for j in range(w):
        lane = order[g0 + j]
        lane_params(S, j, P, lane_param[lane])
        S[SR.X1, j] = x0[lane, 0]
        S[SR.X2, j] = x0[lane, 1]
        S[SR.X3, j] = x0[lane, 2]
        for i in range(3):
            out[lane, 0, i] = x0[lane, i]
    for k in range(1, a.shape[1]):
        for j in range(w):
            lane = order[g0 + j]
            S[SR.A0, j] = a[lane, k - 1]
            S[SR.A1, j] = a[lane, k]
        lanes_interval(S, w, dts[k], max_step)
        for j in range(w):
            lane = order[g0 + j]
            out[lane, k, 0] = S[SR.X1, j]
            out[lane, k, 1] = S[SR.X2, j]
            out[lane, k, 2] = S[SR.X3, j]


@nb.njit(**JIT)
def _run_lane(P: np.ndarray, dts: np.ndarray, a: np.ndarray,  # noqa: N803
              x0: np.ndarray, method: int, max_step: float, out: np.ndarray, lane: int) -> None:
    """Lane ``lane`` of :func:`run_lanes` with the method ``method``, one sample at a time."""
    x = x0[lane].copy()
    z = np.zeros(EXACT_BLOCK)
    out[lane, 0, 0] = x[0]
    out[lane, 0, 1] = x[1]
    out[lane, 0, 2] = x[2]
    for k in range(1, a.shape[1]):
        advance(x, a[lane, k - 1], a[lane, k], dts[k], P, method, max_step, z)
        out[lane, k, 0] = x[0]
        out[lane, k, 1] = x[1]
        out[lane, k, 2] = x[2]


@nb.njit(parallel=True, **JIT)
def run_lanes(P: np.ndarray, lane_param: np.ndarray, dts: np.ndarray,  # noqa: N803
              a: np.ndarray, x0: np.ndarray, method: int, max_step: float,
              out: np.ndarray) -> None:
    """Integrate L independent lanes over N samples (parallel over lanes).

    P: (M, 7) parameter table; lane_param: (L,) row of P for each lane; dts: (N,) sample
    intervals (dts[0] unused); a: (L, N) input; x0: (L, 3); out: (L, N, 3) states, with
    out[:, 0] = x0 (the state at the first sample).  The implicit method takes groups of
    :data:`LANE_GROUP` lanes per :func:`implicit_lanes` stage (the same bits as one lane at
    a time), the nonlinear lanes and the linear ones in separate groups
    (:func:`linear_last`), each class its own parallel loop (so that the threads share the
    costly groups evenly).
    """
    L = a.shape[0]  # noqa: N806
    if method == MC.IMPLICIT:
        G = LANE_GROUP  # noqa: N806
        order, n_non = linear_last(P, lane_param)
        for g in nb.prange((n_non + G - 1) // G):
            _run_group(P, lane_param, dts, a, x0, max_step, out, order, g * G,
                       min(G, n_non - g * G))
        n_lin = L - n_non
        for g in nb.prange((n_lin + G - 1) // G):
            _run_group(P, lane_param, dts, a, x0, max_step, out, order, n_non + g * G,
                       min(G, n_lin - g * G))
        return
    for lane in nb.prange(L):
        _run_lane(P[lane_param[lane]], dts, a, x0, method, max_step, out, lane)
