"""Compiled least squares of sine fits: regressor rows, normal equations, residual sums.

One pass over each lane's samples builds the normal equations of its two half windows
(their sum is the whole window's); a second pass gives the residual and total sums of
squares of the solved fit.  Regressors: optional constant, optional linear trend, then
``sin k th, cos k th`` for the harmonics ``k = 1..nh`` (angle-addition recurrence).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ...compiled import JIT


@nb.njit(inline='always', **JIT)
def regressors(r: np.ndarray, th: float, tn: float, ncon: int, ntr: int, nh: int) -> None:
    """Fill r = [1]? [tn]? sin th, cos th, sin 2th, cos 2th, ... (nh harmonics)."""
    j = 0
    if ncon:
        r[j] = 1.0
        j += 1
    if ntr:
        r[j] = tn
        j += 1
    s1 = math.sin(th)
    c1 = math.cos(th)
    s = s1
    c = c1
    for _ in range(nh):
        r[j] = s
        r[j + 1] = c
        j += 2
        s, c = s * c1 + c * s1, c * c1 - s * s1


_BLOCK = 2048


@nb.njit(parallel=True, **JIT)
def normal_equations(t: np.ndarray, y: np.ndarray, w: np.ndarray, ph: np.ndarray,
                      i0: np.ndarray, imid: np.ndarray, i1: np.ndarray, tmid: np.ndarray,
                      thalf: np.ndarray, ncon: int, ntr: int, nh: int, gram: np.ndarray,
                      rhs: np.ndarray) -> None:
    """Normal equations of each lane's two half windows [i0, imid) and [imid, i1).

    ``gram[l, h] = R^T R`` and ``rhs[l, h] = R^T y`` (y: (L, N, S)); the whole window's
    equations are their sum.  Regressor rows are built in blocks and multiplied with BLAS.
    """
    n_lanes = y.shape[0]
    n_sig = y.shape[2]
    m = ncon + ntr + 2 * nh
    for lane in nb.prange(n_lanes):
        rr = np.empty((_BLOCK, m))
        yy = np.empty((_BLOCK, n_sig))
        row = np.empty(m)
        for part in range(2):
            lo = i0[lane] if part == 0 else imid[lane]
            hi = imid[lane] if part == 0 else i1[lane]
            g = np.zeros((m, m))
            b = np.zeros((m, n_sig))
            k = lo
            while k < hi:
                cnt = min(_BLOCK, hi - k)
                for q in range(cnt):
                    kk = k + q
                    regressors(row, w[lane] * t[kk] + ph[lane],
                                (t[kk] - tmid[lane]) / thalf[lane], ncon, ntr, nh)
                    for i in range(m):
                        rr[q, i] = row[i]
                    for s in range(n_sig):
                        yy[q, s] = y[lane, kk, s]
                if cnt < _BLOCK:
                    rb = np.ascontiguousarray(rr[:cnt])
                    yb = np.ascontiguousarray(yy[:cnt])
                    g += rb.T @ rb
                    b += rb.T @ yb
                else:
                    g += rr.T @ rr
                    b += rr.T @ yy
                k += cnt
            gram[lane, part] = g
            rhs[lane, part] = b


@nb.njit(parallel=True, **JIT)
def residuals(t: np.ndarray, y: np.ndarray, w: np.ndarray, ph: np.ndarray, i0: np.ndarray,
               i1: np.ndarray, tmid: np.ndarray, thalf: np.ndarray, ncon: int, ntr: int,
               nh: int, coef: np.ndarray, ss_res: np.ndarray, ss_tot: np.ndarray) -> None:
    """Residual and total (about the mean) sums of squares of each fit (coef: (L, m, S))."""
    n_lanes = y.shape[0]
    n_sig = y.shape[2]
    m = ncon + ntr + 2 * nh
    for lane in nb.prange(n_lanes):
        r = np.empty(m)
        n = i1[lane] - i0[lane]
        for s in range(n_sig):
            mean = 0.0
            for k in range(i0[lane], i1[lane]):
                mean += y[lane, k, s]
            mean /= max(n, 1)
            acc_res = 0.0
            acc_tot = 0.0
            for k in range(i0[lane], i1[lane]):
                regressors(r, w[lane] * t[k] + ph[lane], (t[k] - tmid[lane]) / thalf[lane],
                            ncon, ntr, nh)
                fit = 0.0
                for i in range(m):
                    fit += r[i] * coef[lane, i, s]
                d = y[lane, k, s] - fit
                acc_res += d * d
                e = y[lane, k, s] - mean
                acc_tot += e * e
            ss_res[lane, s] = acc_res
            ss_tot[lane, s] = acc_tot
