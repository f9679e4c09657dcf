"""One period of the implicit method with its tangent: the period map of the orbit estimator.

:func:`period_lanes` advances lanes over exactly one period of a sine input,
``a_k = A sin(2 pi k / N)``, ``k = 0..N``, with the implicit method at one substep per
sample (``dt = max_step = T / N``), through the very stages every other caller uses
(:func:`~.implicit.lanes_interval`): the end state is the bits of
``simulate(params, k T/N, a, method='implicit', max_step=T/N)``.  Beside the state it
carries

* the tangent of the step map (the variational equation of backward Euler): with
  ``x' = x + h f(x', a')``, ``dx' = (I - h J_f(x', a'))^-1 dx``, which for eq. 1 is the
  scalar solve of :func:`_tangent_column`; the product over the period is the monodromy
  matrix ``d x_N / d x_0`` (Newton's matrix, and its eigenvalues are the Floquet
  multipliers);
* the sums of one period of samples ``x_0..x_{N-1}``: the mean, the mean square and the
  discrete Fourier coefficients of harmonics 1..H, which for a whole period are the
  least-squares sine/cosine fit of those samples;
* the derivative of the fundamental's coefficients with respect to the start state (the
  same sums over the tangent), so that a Newton step's effect on the harmonic is known
  before the step is taken.

A group of lanes shares its period and N (one frequency); the groups run in parallel.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..compiled import JIT
from ..vecpow import padded, pow_rows
from .implicit import SR, lane_params, lanes_interval, work_array

#: Floor of ``|z|`` in the slopes ``a |z|^(a-1)`` of the tangent: a slope at an exact zero
#: is infinite; 1e-300 keeps it finite (the solve then sends that coordinate to ~0).
SLOPE_FLOOR = 1e-300
# rows of the tangent's power array: |z| of the three terms, exponents a - 1, the powers
_TZ, _TA, _TP = 0, 3, 6


@nb.njit(inline='always', **JIT)
def _tangent_column(d1: float, d2: float, d3: float, h: float, c: float, g1: float,
                    g2: float, g3: float) -> tuple[float, float, float]:
    """One backward-Euler tangent step of a column (d1, d2, d3) of the monodromy matrix.

    ``dx3' (c + g3 + h g2 + h^2 g1) = c dx3 - g1 (dx1 + h dx2) - g2 dx2`` with
    ``c = eps^4/h`` and ``g_i`` the slopes of the three terms of eq. 1 at the new state
    (``g1 = k1 eps phi1'(eps x1')``, ``g2 = k2 eps^2 phi2'(eps^2 x2')``,
    ``g3 = k3 phi3'(x3' - a')``); then ``dx2' = dx2 + h dx3'``, ``dx1' = dx1 + h dx2'``.
    """
    y = (c * d3 - g1 * (d1 + h * d2) - g2 * d2) / (c + g3 + h * g2 + h * h * g1)
    d2n = d2 + h * y
    return d1 + h * d2n, d2n, y


@nb.njit(**JIT)
def _period_group(P: np.ndarray, lane_param: np.ndarray, lanes: np.ndarray,  # noqa: N803
                  n: int, h: float, amp: np.ndarray, x0: np.ndarray, nh: int,
                  x_end: np.ndarray, mono: np.ndarray, sums: np.ndarray,
                  dfund: np.ndarray) -> None:
    """The lanes ``lanes`` (one frequency: N samples of step h) over one period."""
    W = lanes.size  # noqa: N806
    S = work_array(W)  # noqa: N806
    tz = np.ones((9, padded(W)))
    m = np.zeros((W, 3, 3))
    acc = np.zeros((W, 3, 2 * nh + 2))
    dacc = np.zeros((W, 3, 3, 2))
    linear = True
    for j in range(W):
        lane = lanes[j]
        lane_params(S, j, P, lane_param[lane])
        for i in range(3):
            S[SR.X1 + i, j] = x0[lane, i]
            m[j, i, i] = 1.0
        tz[_TA, j] = S[SR.AL1, j] - 1.0
        tz[_TA + 1, j] = S[SR.AL2, j] - 1.0
        tz[_TA + 2, j] = S[SR.AL3, j] - 1.0
        if S[SR.AL3, j] != 1.0:
            linear = False
    sn = np.empty(n)
    cs = np.empty(n)
    for k in range(n):
        sn[k] = math.sin(2.0 * math.pi * k / n)
        cs[k] = math.cos(2.0 * math.pi * k / n)
    for k in range(n):
        for j in range(W):
            for i in range(3):
                x = S[SR.X1 + i, j]
                acc[j, i, 0] += x
                acc[j, i, 1] += x * x
                for hm in range(1, nh + 1):
                    q = (hm * k) % n
                    acc[j, i, 2 * hm] += x * sn[q]
                    acc[j, i, 2 * hm + 1] += x * cs[q]
                for col in range(3):
                    dacc[j, i, col, 0] += m[j, i, col] * sn[k]
                    dacc[j, i, col, 1] += m[j, i, col] * cs[k]
        s0 = sn[k]
        s1 = sn[(k + 1) % n]
        for j in range(W):
            a = amp[lanes[j]]
            S[SR.A0, j] = a * s0
            S[SR.A1, j] = a * s1
        lanes_interval(S, W, h, h)
        if not linear:
            for j in range(W):
                eps = S[SR.EPS, j]
                tz[_TZ, j] = max(abs(eps * S[SR.X1, j]), SLOPE_FLOOR)
                tz[_TZ + 1, j] = max(abs(eps * eps * S[SR.X2, j]), SLOPE_FLOOR)
                tz[_TZ + 2, j] = max(abs(S[SR.X3, j] - S[SR.A1, j]), SLOPE_FLOOR)
            pow_rows(tz, _TZ, _TP, _TA, W)
            pow_rows(tz, _TZ + 1, _TP + 1, _TA + 1, W)
            pow_rows(tz, _TZ + 2, _TP + 2, _TA + 2, W)
        for j in range(W):
            eps = S[SR.EPS, j]
            c = eps * eps * eps * eps / h
            g1 = S[SR.K1, j] * eps * S[SR.AL1, j] * tz[_TP, j]
            g2 = S[SR.K2, j] * eps * eps * S[SR.AL2, j] * tz[_TP + 1, j]
            g3 = S[SR.K3, j] * S[SR.AL3, j] * tz[_TP + 2, j]
            for col in range(3):
                m[j, 0, col], m[j, 1, col], m[j, 2, col] = _tangent_column(
                    m[j, 0, col], m[j, 1, col], m[j, 2, col], h, c, g1, g2, g3)
    for j in range(W):
        lane = lanes[j]
        for i in range(3):
            x_end[lane, i] = S[SR.X1 + i, j]
            for col in range(3):
                mono[lane, i, col] = m[j, i, col]
                dfund[lane, i, col, 0] = 2.0 * dacc[j, i, col, 0] / n
                dfund[lane, i, col, 1] = 2.0 * dacc[j, i, col, 1] / n
            sums[lane, i, 0] = acc[j, i, 0] / n
            sums[lane, i, 1] = acc[j, i, 1] / n
            for q in range(2, 2 * nh + 2):
                sums[lane, i, q] = 2.0 * acc[j, i, q] / n


@nb.njit(parallel=True, **JIT)
def period_lanes(P: np.ndarray, lane_param: np.ndarray, group_start: np.ndarray,  # noqa: N803
                 order: np.ndarray, group_n: np.ndarray, amp: np.ndarray, x0: np.ndarray,
                 freq_hz: np.ndarray, nh: int, x_end: np.ndarray, mono: np.ndarray,
                 sums: np.ndarray, dfund: np.ndarray) -> None:
    """One period of the implicit method for every lane, with tangent and Fourier sums.

    Parameters
    ----------
    P, lane_param
        ``(M, 7)`` parameter table and the row of each of the L lanes.
    group_start, order, group_n
        Group g is the lanes ``order[group_start[g]:group_start[g + 1]]`` (one frequency,
        at most :data:`~.lanes.LANE_GROUP` lanes, linear and nonlinear lanes apart); it
        takes ``group_n[g]`` samples per period.
    amp, x0, freq_hz
        ``(L,)`` input amplitudes, ``(L, 3)`` start states at ``t = 0`` and ``(L,)``
        frequencies (Hz): lane l is driven by ``amp[l] sin(2 pi freq_hz[l] t)`` sampled at
        ``t_k = k / (freq_hz[l] N)``.
    nh
        Number of harmonics of the Fourier sums (>= 1, below N/2).
    x_end, mono, sums, dfund
        Outputs: ``(L, 3)`` state after one period, ``(L, 3, 3)`` monodromy matrix
        ``d x_end / d x0``, ``(L, 3, 2 nh + 2)`` per signal: mean, mean square, then
        ``(2/N) sum x_k sin(2 pi m k/N)``, ``(2/N) sum x_k cos(2 pi m k/N)`` for
        m = 1..nh (the fit ``x ~ mean + sum_m s_m sin + c_m cos``); ``(L, 3, 3, 2)``
        ``d s_1 / d x0`` and ``d c_1 / d x0`` (signal, start coordinate, sin/cos).
    """
    for g in nb.prange(group_n.size):
        lanes = order[group_start[g]:group_start[g + 1]]
        n = group_n[g]
        h = 1.0 / (freq_hz[lanes[0]] * n)
        _period_group(P, lane_param, lanes, n, h, amp, x0, nh, x_end, mono, sums, dfund)
