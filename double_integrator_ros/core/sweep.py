"""Frequency sweep of the double integrators: grid parsing, sine fits, one batched sweep.

Public API (stable; the figures/tune commands and the ROS sweep node build on it)
-------------------------------------------------------------------------------
``parse_freq_grid(spec) -> ndarray``
    ``'0.1:0.5:100'`` (MATLAB ``start:step:stop``, inclusive: 0.1, 0.6, ..., 99.6),
    ``'1,2,5'``, a single number, or any sequence of numbers; Hz, > 0.  Bad specs raise
    :class:`ConfigError` naming the spec.
``fit_sine(t_s, y, freq_hz, amplitude, *, estimator='steady', harmonics=5, ...) -> FitResult``
    Fit a sampled record (any sampling, e.g. messages received over ROS) against the input
    ``a(t) = amplitude * sin(2 pi freq_hz t + input_phase_rad)`` on the same clock as ``t_s``.
    ``y`` has time last and any leading batch shape (and optionally a trailing signal axis
    with ``signal_axis=True``); ``freq_hz`` and ``amplitude`` broadcast to the batch shape.
``run_sweep(params_list, amplitudes, freqs_hz, *, dt_s=1e-3, n_samples=50000,
method='implicit', max_step=1e-3, estimator='steady', ...) -> SweepResult``
    Every (parameter set, amplitude, frequency) is one lane of one batched simulation
    (:func:`double_integrator_ros.core.kernels.run_lanes`), in chunks of lanes that bound
    memory; then every lane is fitted for x1, x2 and x3.
``SweepResult``
    Arrays of shape ``(P, A, F, 3)`` (parameter set, amplitude, frequency, signal x1/x2/x3);
    ``curve(...)`` selects one Bode curve, ``rows()`` / ``to_csv(path)`` give one row per
    (parameter set, amplitude, frequency, signal) with the columns :data:`CSV_COLUMNS`.

Estimators
----------
``paper`` - exactly the paper's eqs. 14-21: zero initial state, sine from t = 0 sampled at
    ``t_k = k dt`` (k = 0..n-1), regressors ``sin(w t), cos(w t)`` only, least squares
    over all samples, ``gain = 20 lg(A_f/A_m)``, phase from ``atan2(c2, c1)``.  The paper
    writes ``arctan(c2/c1)`` (eqs. 19, 21), which folds every phase into (-90, 90]
    degrees: it is wrong by 180 degrees whenever ``c1 < 0``, i.e. wherever the true phase is
    beyond +-90 degrees - which is x2 (near -90) on one side and x1 (near -180) everywhere.
    ``atan2`` keeps the quadrant; phases are reported in (-180, 180].  The paper's own
    procedure is this estimator on ``method='euler'`` at ``dt = max_step = 0.001``.
    No THD (NaN): there are no harmonic regressors.
``steady`` (default) - the steady-state (periodic) response.  Transients are removed by the
    start state and by discarding a settling time:

    * linear sets (``alpha3 = 1``) start from the exact periodic steady state of the
      discretisation (:func:`analytic.periodic_state`, from its discrete transfer
      function), so there is no transient to remove; this matters because the slow mode
      (0.14 rad/s, zeta 0.014 at eps = 0.2) lasts hundreds of seconds, far longer than a
      50 s record;
    * nonlinear sets start from the zero-mean ideal integrals of the sine
      (``x = (-A/w^2 sin 0, -A/w cos 0, A sin 0) = (0, -A/w, 0)``), the state the
      integrator tracks in its pass band, and the first ``settle_fraction`` (default 1/2)
      of the record is discarded; the fit then uses a whole number of periods at the end.
      The remaining transient is measured, not assumed: ``transient_db`` and
      ``transient_deg`` are the change in gain and phase between fits over the first and
      the second half of the fit window.

    Regressors: a constant, harmonics 1..``harmonics`` (5) below the Nyquist frequency,
    optionally a linear trend.  Reported per fit: gain, phase, THD (harmonics 2..H over the
    fundamental), R^2 and the residual RMS.

Relative columns compare x2 with the ideal ``1/s`` and x1 with ``1/s^2`` (as the paper's
Figs. 1(b), 1(c)), x3 with the input: ``gain_rel_db = gain_db - 20 lg|ideal|``,
``phase_rel_deg = phase_deg - angle(ideal)`` wrapped to (-180, 180].

Homogeneity law (amplitude dependence, the paper's Fig. 2)
----------------------------------------------------------
With eps and k fixed, scale eq. 1 by ``a -> lam a``, ``x3 -> lam x3``, ``x2 -> (lam/mu) x2``,
``x1 -> (lam/mu^2) x1`` and time ``t -> t/mu`` (frequency ``w -> mu w``).  The x3 equation
``eps^4 x3' = ... - k3 |x3 - a|^a3 sgn`` keeps its form iff ``mu lam = lam^a3``, i.e.
``mu = lam^(a3 - 1)``; then the x2 term scales as ``(lam/mu)^a2 = lam^((2 - a3) a2)`` and the
x1 term as ``(lam/mu^2)^a1 = lam^((3 - 2 a3) a1)``, both equal to ``lam^a3`` exactly because
of eq. 3 (``a2 = a3/(2 - a3)``, ``a1 = a3/(3 - 2 a3)``).  So the response to
``(lam A, lam^(a3-1) w)`` is the scaled response to ``(A, w)``: the gains and phases relative
to the ideal operators (x3/A, x2 w/A, x1 w^2/A) depend on ``w A^(1 - a3)`` only
(:func:`homogeneous_frequency`; a larger amplitude moves the cut-off down, as Fig. 2 shows).
Backward Euler inherits the law exactly when the step scales with ``1/mu`` too; at a fixed
sample rate it holds to discretisation and fit accuracy (tests in test/core/test_sweep.py).
The linear case (a3 = 1) is amplitude independent.
"""

from __future__ import annotations

import csv
import math
import os
import re
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numba as nb
import numpy as np
import numpy.typing as npt

from . import analytic, kernels
from .errors import ConfigError, InputError
from .params import IntegratorParams, check_max_step, check_method, params_table

FloatArray = npt.NDArray[np.float64]

#: Estimator names accepted by :func:`fit_sine` and :func:`run_sweep`.
ESTIMATORS: tuple[str, ...] = ('steady', 'paper')
#: Signal names, in the order of the last axis of every result.
SIGNALS: tuple[str, ...] = ('x1', 'x2', 'x3')
#: Start states accepted by :func:`run_sweep`.
STARTS: tuple[str, ...] = ('zero', 'periodic', 'ideal')
#: Columns of :meth:`SweepResult.rows` / :meth:`SweepResult.to_csv`, in order.
CSV_COLUMNS: tuple[str, ...] = (
    'alpha3', 'epsilon', 'amplitude', 'k1', 'k2', 'k3', 'method', 'estimator', 'freq_hz',
    'signal', 'gain_db', 'phase_deg', 'thd', 'r2', 'resid_rms', 'gain_rel_db',
    'phase_rel_deg', 'transient_db', 'transient_deg', 'offset', 'n_fit', 'dt_s',
    'max_step', 'start', 'analytic_gain_db', 'analytic_phase_deg', 'eq12_gain_db',
    'eq12_phase_deg')
#: Ideal phase (deg) of each signal: x1 ~ 1/s^2, x2 ~ 1/s, x3 ~ 1.
IDEAL_PHASE_DEG: FloatArray = np.array([-180.0, -90.0, 0.0])

_NUM = r'[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?'
_RANGE = re.compile(rf'^\s*({_NUM})\s*:\s*({_NUM})\s*:\s*({_NUM})\s*$')


# ---------------------------------------------------------------------------------------
# frequency grid
# ---------------------------------------------------------------------------------------
def parse_freq_grid(spec: str | float | Iterable[float]) -> FloatArray:
    """Parse a frequency grid in Hz.

    Parameters
    ----------
    spec
        ``'start:step:stop'`` (MATLAB colon notation, inclusive of ``stop`` when it is hit
        within rounding: ``'0.1:0.5:100'`` gives 0.1, 0.6, ..., 99.6, 200 points), a comma
        list ``'1,2,5'``, one number, or a sequence of numbers.

    Returns
    -------
    ndarray
        1-D float64 array of frequencies in Hz, each finite and > 0.

    Raises
    ------
    ConfigError
        For an unparsable spec, a zero or negative step, an empty range, or a frequency
        that is not finite and > 0 (the message names the spec).
    """
    if isinstance(spec, str):
        text = spec.strip()
        m = _RANGE.match(text)
        if m:
            start, step, stop = (float(g) for g in m.groups())
            if not step > 0.0:
                msg = f'frequency grid step must be > 0, got {step!r} in {spec!r}'
                raise ConfigError(msg)
            if stop < start:
                msg = f'frequency grid stop < start gives an empty grid: {spec!r}'
                raise ConfigError(msg)
            n = int(math.floor((stop - start) / step * (1.0 + 1e-12) + 1e-9)) + 1
            freqs = start + step * np.arange(n)
        else:
            parts = [p for p in re.split(r'[,\s]+', text) if p]
            if not parts:
                msg = f'frequency grid is empty: {spec!r}'
                raise ConfigError(msg)
            try:
                freqs = np.array([float(p) for p in parts])
            except ValueError as err:
                msg = (f"frequency grid must be 'start:step:stop' or a comma list of numbers,"
                       f' got {spec!r}')
                raise ConfigError(msg) from err
    else:
        try:
            freqs = np.atleast_1d(np.asarray(spec, dtype=np.float64))
        except (TypeError, ValueError) as err:
            msg = f'frequency grid must be numbers, got {spec!r}'
            raise ConfigError(msg) from err
        if freqs.ndim != 1 or freqs.size == 0:
            msg = f'frequency grid must be a non-empty 1-D sequence, got {spec!r}'
            raise ConfigError(msg)
    bad = ~(np.isfinite(freqs) & (freqs > 0.0))
    if np.any(bad):
        msg = f'frequencies must be finite and > 0 Hz, got {float(freqs[bad][0])!r} in {spec!r}'
        raise ConfigError(msg)
    return np.ascontiguousarray(freqs, dtype=np.float64)


# ---------------------------------------------------------------------------------------
# least-squares sine fit (compiled; one pass for the normal equations, one for residuals)
# ---------------------------------------------------------------------------------------
_JIT = {'cache': True, 'nogil': True, 'error_model': 'numpy'}


@nb.njit(inline='always', **_JIT)
def _regressors(r: np.ndarray, th: float, tn: float, ncon: int, ntr: int, nh: int) -> None:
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


@nb.njit(parallel=True, **_JIT)
def _normal_equations(t: np.ndarray, y: np.ndarray, w: np.ndarray, ph: np.ndarray,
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
                    _regressors(row, w[lane] * t[kk] + ph[lane],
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


@nb.njit(parallel=True, **_JIT)
def _residuals(t: np.ndarray, y: np.ndarray, w: np.ndarray, ph: np.ndarray, i0: np.ndarray,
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
                _regressors(r, w[lane] * t[k] + ph[lane], (t[k] - tmid[lane]) / thalf[lane],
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


@dataclass(frozen=True)
class FitResult:
    """Sine fits of sampled records against ``a(t) = A sin(2 pi f t + phase_in)``.

    Every field has the batch shape of the fitted records (``y.shape[:-1]``, or with
    ``signal_axis=True`` the batch shape plus the signal axis).

    Attributes
    ----------
    freq_hz, amplitude
        Input frequency (Hz) and amplitude (input unit) of each fit.
    gain_db
        ``20 lg(A_f / A_m)`` of the fundamental (dB).
    phase_deg
        Phase of the fundamental relative to the input, ``atan2(c2, c1)``, in (-180, 180].
    amp_out
        ``A_f``, amplitude of the fundamental (output unit).
    offset
        Fitted constant (output unit; 0 for the ``paper`` estimator, which has none).
    thd
        Total harmonic distortion ``sqrt(sum_{k>=2} A_k^2) / A_1`` over the harmonics used
        (NaN for ``paper``).
    r2
        Coefficient of determination of the whole fit (1 = perfect).
    resid_rms
        RMS of the fit residual (output unit).
    n_fit
        Number of samples fitted.
    harmonics_used
        Number of harmonic regressors (1 = fundamental only) kept below Nyquist.
    harmonic_amp
        Amplitudes ``A_1..A_H`` of the harmonics (shape ``batch + (H,)``; NaN where not
        fitted).
    """

    freq_hz: FloatArray
    amplitude: FloatArray
    gain_db: FloatArray
    phase_deg: FloatArray
    amp_out: FloatArray
    offset: FloatArray
    thd: FloatArray
    r2: FloatArray
    resid_rms: FloatArray
    n_fit: npt.NDArray[np.int64]
    harmonics_used: npt.NDArray[np.int64]
    harmonic_amp: FloatArray


def _check_estimator(estimator: str) -> str:
    if estimator not in ESTIMATORS:
        msg = f'estimator must be one of {", ".join(ESTIMATORS)}, got {estimator!r}'
        raise ConfigError(msg)
    return estimator


def _check_harmonics(harmonics: int) -> int:
    if isinstance(harmonics, bool) or int(harmonics) != harmonics or not 1 <= harmonics <= 50:
        msg = f'harmonics must be an integer in 1..50, got {harmonics!r}'
        raise ConfigError(msg)
    return int(harmonics)


def _window(t: FloatArray, f: FloatArray, i_start: npt.NDArray[np.int64], dt_med: float,
            whole_periods: bool) -> npt.NDArray[np.int64]:
    """Start index per lane so that [i0, N) spans a whole number of periods if possible."""
    n = t.shape[0]
    if not whole_periods:
        return i_start
    t_end = t[-1] + dt_med
    span = t_end - t[np.minimum(i_start, n - 1)]
    periods = np.floor(span * f * (1.0 + 1e-9))
    start_t = t_end - periods / f
    i0 = np.searchsorted(t, start_t - 0.5 * dt_med).astype(np.int64)
    short = periods < 1.0
    if np.any(short):
        fs = f[short].ravel()
        msg = (f'fit window ({span.ravel()[0]:.6g} s) is shorter than one period at '
               f'{float(fs[0])!r} Hz; fitting the whole window')
        warnings.warn(msg, RuntimeWarning, stacklevel=3)
    return np.where(short, i_start, np.maximum(i0, i_start))


def _solve(gram: FloatArray, rhs: FloatArray) -> FloatArray:
    try:
        return np.linalg.solve(gram, rhs)
    except np.linalg.LinAlgError:
        out = np.empty_like(rhs)
        for lane in range(gram.shape[0]):
            out[lane] = np.linalg.lstsq(gram[lane], rhs[lane], rcond=None)[0]
        return out


def _mask_harmonics(gram: FloatArray, rhs: FloatArray, used: npt.NDArray[np.bool_],
                    first_h: int) -> None:
    """Replace the regressors of unused harmonics by a dummy unit row (coefficient 0)."""
    for hk in range(1, used.shape[1]):
        lanes = ~used[:, hk]
        if np.any(lanes):
            for col in (first_h + 2 * hk, first_h + 2 * hk + 1):
                gram[lanes, ..., col, :] = 0.0
                gram[lanes, ..., :, col] = 0.0
                gram[lanes, ..., col, col] = 1.0
                rhs[lanes, ..., col, :] = 0.0


def _fundamental(coef: FloatArray, first_h: int) -> tuple[FloatArray, FloatArray]:
    """Amplitude and phase (deg, atan2) of the fundamental from coefficients (..., m, S)."""
    c1 = coef[..., first_h, :]
    c2 = coef[..., first_h + 1, :]
    return np.hypot(c1, c2), np.degrees(np.arctan2(c2, c1))


def _fit_lanes(t: FloatArray, y: FloatArray, f: FloatArray, amp: FloatArray, ph: FloatArray,
               i0: npt.NDArray[np.int64], estimator: str, harmonics: int, trend: bool,
               dt_med: float) -> dict[str, FloatArray]:
    """Fit lanes y (L, N, S) over samples [i0, N); per-(lane, signal) arrays.

    For ``steady`` the window's first and second halves (whole periods each when the
    window has at least two) are also fitted apart: ``tr_db``, ``tr_deg`` are the change
    of gain and phase from the first to the second half (NaN for ``paper``).
    """
    n_lanes, n, n_sig = y.shape
    paper = estimator == 'paper'
    ncon = 0 if paper else 1
    ntr = 1 if (trend and not paper) else 0
    nh = 1 if paper else harmonics
    m = ncon + ntr + 2 * nh
    i1 = np.full(n_lanes, n, dtype=np.int64)
    i0 = np.ascontiguousarray(i0, dtype=np.int64)
    w = np.ascontiguousarray(2.0 * np.pi * f, dtype=np.float64)
    phs = np.ascontiguousarray(ph, dtype=np.float64)
    t0 = t[np.minimum(i0, n - 1)]
    t1 = t[n - 1]
    tmid = np.ascontiguousarray(0.5 * (t0 + t1))
    thalf = np.ascontiguousarray(np.maximum(0.5 * (t1 - t0), 1e-300))
    if paper:
        imid = i1.copy()
        halves = np.zeros(n_lanes, dtype=bool)
    else:
        # whole periods of the window, split in two halves of whole periods
        periods = np.floor((t1 + dt_med - t0) * f * (1.0 + 1e-9))
        halves = periods >= 2.0
        mid_t = t0 + np.floor(periods / 2.0) / f
        imid = np.searchsorted(t, mid_t - 0.5 * dt_med).astype(np.int64)
        imid = np.ascontiguousarray(np.where(halves, np.clip(imid, i0, i1), i0 + (n - i0) // 2))
    gram = np.empty((n_lanes, 2, m, m))
    rhs = np.empty((n_lanes, 2, m, n_sig))
    _normal_equations(t, y, w, phs, i0, imid, i1, tmid, thalf, ncon, ntr, nh, gram, rhs)
    # harmonics at or above Nyquist alias onto lower ones: they are not fitted
    nyq = 0.5 / dt_med
    k = np.arange(1, nh + 1)
    used = (k[None, :] * f[:, None]) < nyq * (1.0 - 1e-9)
    used[:, 0] = True
    nused = used.sum(axis=1)
    first_h = ncon + ntr
    gfull = gram.sum(axis=1)
    bfull = rhs.sum(axis=1)
    _mask_harmonics(gfull, bfull, used, first_h)
    coef = _solve(gfull, bfull)
    tr_db = np.full((n_lanes, n_sig), np.nan)
    tr_deg = np.full((n_lanes, n_sig), np.nan)
    if np.any(halves):
        _mask_harmonics(gram, rhs, used, first_h)
        sel = np.flatnonzero(halves)
        ah, phh = _fundamental(_solve(gram[sel, 0], rhs[sel, 0]), first_h)
        at, pht = _fundamental(_solve(gram[sel, 1], rhs[sel, 1]), first_h)
        with np.errstate(divide='ignore', invalid='ignore'):
            tr_db[sel] = 20.0 * np.log10(at / ah)
        tr_deg[sel] = wrap_deg(pht - phh)
    ss_res = np.empty((n_lanes, n_sig))
    ss_tot = np.empty((n_lanes, n_sig))
    _residuals(t, y, w, phs, i0, i1, tmid, thalf, ncon, ntr, nh, np.ascontiguousarray(coef),
               ss_res, ss_tot)
    hs = coef[:, first_h::2, :][:, :nh, :]
    hc = coef[:, first_h + 1::2, :][:, :nh, :]
    hamp = np.where(used[:, :, None], np.hypot(hs, hc), np.nan)   # (L, H, S)
    a_f, phase = _fundamental(coef, first_h)
    n_fit = (i1 - i0)[:, None] * np.ones((1, n_sig), dtype=np.int64)
    with np.errstate(divide='ignore', invalid='ignore'):
        gain = 20.0 * np.log10(a_f / amp[:, None])
        if paper:
            thd = np.full_like(a_f, np.nan)
        else:
            thd = np.sqrt(np.nansum(hamp[:, 1:, :] ** 2, axis=1)) / a_f
        r2 = np.where(ss_tot > 0.0, 1.0 - ss_res / np.where(ss_tot > 0.0, ss_tot, 1.0),
                      np.where(ss_res > 0.0, 0.0, 1.0))
    return {
        'gain_db': gain,
        'phase_deg': phase,
        'amp_out': a_f,
        'offset': coef[:, 0, :] if ncon else np.zeros_like(a_f),
        'thd': thd,
        'r2': r2,
        'resid_rms': np.sqrt(ss_res / np.maximum(n_fit, 1)),
        'n_fit': n_fit,
        'harmonics_used': nused[:, None] * np.ones((1, n_sig), dtype=np.int64),
        'harmonic_amp': np.moveaxis(hamp, 1, 2),         # (L, S, H)
        'tr_db': tr_db,
        'tr_deg': tr_deg,
    }


def fit_sine(t_s: npt.ArrayLike, y: npt.ArrayLike, freq_hz: npt.ArrayLike,
             amplitude: npt.ArrayLike = 1.0, *, estimator: str = 'steady',
             harmonics: int = 5, trend: bool = False, settle_s: float = 0.0,
             whole_periods: bool = True, input_phase_rad: npt.ArrayLike = 0.0,
             signal_axis: bool = False) -> FitResult:
    """Least-squares sine fit of sampled responses to ``a(t) = A sin(2 pi f t + phi_in)``.

    Parameters
    ----------
    t_s
        ``(N,)`` strictly increasing sample times in s, on the clock of the input sine
        (``t = 0`` where its phase is ``input_phase_rad``); unequal steps are allowed.
    y
        Responses, time last: shape ``batch + (N,)``, or ``batch + (N, S)`` with
        ``signal_axis=True`` (e.g. S = 3 states of one lane sharing one frequency).
    freq_hz, amplitude, input_phase_rad
        Input frequency (Hz, > 0), amplitude (> 0, input unit) and phase (rad); broadcast
        to ``batch``.
    estimator
        ``'paper'``: eqs. 14-21, ``sin, cos`` over all samples (the four options below do
        not apply).  ``'steady'``: constant + harmonics + optional trend, see below.
    harmonics
        ``steady``: harmonics 1..``harmonics`` fitted (those below the Nyquist frequency
        of the median sample step; the others are dropped).
    trend
        ``steady``: add a linear-in-time regressor (absorbs a slow drift).
    settle_s
        ``steady``: fit only the samples with ``t >= t_s[0] + settle_s`` (s).
    whole_periods
        ``steady``: shorten the window at its front to a whole number of periods.
    signal_axis
        Whether ``y`` has a trailing signal axis after time.

    Returns
    -------
    FitResult
        Fields of shape ``batch`` (``batch + (S,)`` with a signal axis).

    Raises
    ------
    InputError
        Bad times, non-finite data or shapes that do not broadcast.
    ConfigError
        Unknown estimator, bad harmonics, non-positive frequency or amplitude.
    """
    est = _check_estimator(estimator)
    nh = _check_harmonics(harmonics)
    t = np.ascontiguousarray(t_s, dtype=np.float64)
    if t.ndim != 1 or t.size < 3:
        msg = f't_s must be a 1-D array of at least 3 sample times, got shape {t.shape}'
        raise InputError(msg)
    dts = np.diff(t)
    if not np.all(np.isfinite(t)) or np.any(dts <= 0.0):
        msg = 't_s must be finite and strictly increasing'
        raise InputError(msg)
    yy = np.asarray(y, dtype=np.float64)
    time_axis = -2 if signal_axis else -1
    if yy.ndim < (2 if signal_axis else 1) or yy.shape[time_axis] != t.size:
        msg = (f'y must have {t.size} samples on its time axis '
               f'({"second to last" if signal_axis else "last"}), got shape {yy.shape}')
        raise InputError(msg)
    if not np.all(np.isfinite(yy)):
        msg = 'y must be finite (a NaN or inf sample was given)'
        raise InputError(msg)
    batch = yy.shape[:-2] if signal_axis else yy.shape[:-1]
    try:
        f = np.broadcast_to(np.asarray(freq_hz, dtype=np.float64), batch)
        amp = np.broadcast_to(np.asarray(amplitude, dtype=np.float64), batch)
        ph = np.broadcast_to(np.asarray(input_phase_rad, dtype=np.float64), batch)
    except ValueError as err:
        msg = f'freq_hz, amplitude and input_phase_rad must broadcast to {batch}'
        raise InputError(msg) from err
    if not np.all(np.isfinite(f) & (f > 0.0)):
        msg = f'freq_hz must be finite and > 0, got {np.asarray(freq_hz)!r}'
        raise ConfigError(msg)
    if not np.all(np.isfinite(amp) & (amp > 0.0)):
        msg = f'amplitude must be finite and > 0, got {np.asarray(amplitude)!r}'
        raise ConfigError(msg)
    settle = float(settle_s)
    if not (math.isfinite(settle) and settle >= 0.0):
        msg = f'settle_s must be finite and >= 0 s, got {settle_s!r}'
        raise ConfigError(msg)
    dt_med = float(np.median(dts))
    fl = np.ascontiguousarray(f.reshape(-1))
    nyq = 0.5 / dt_med
    if np.any(fl >= nyq):
        msg = (f'frequency {float(fl[fl >= nyq][0])!r} Hz is at or above the Nyquist frequency '
               f'{nyq!r} Hz of the record; the fit sees an alias')
        warnings.warn(msg, RuntimeWarning, stacklevel=2)
    n_sig = yy.shape[-1] if signal_axis else 1
    lanes_y = np.ascontiguousarray(yy.reshape((-1, t.size, n_sig)))
    if est == 'paper':
        i0 = np.zeros(fl.size, dtype=np.int64)
    else:
        i_start = np.full(fl.size, int(np.searchsorted(t, t[0] + settle - 1e-9 * dt_med)),
                          dtype=np.int64)
        if i_start[0] >= t.size - 2:
            msg = f'settle_s={settle_s!r} leaves fewer than 3 samples of the record'
            raise ConfigError(msg)
        i0 = _window(t, fl, i_start, dt_med, whole_periods)
    out = _fit_lanes(t, lanes_y, fl, np.ascontiguousarray(amp.reshape(-1)),
                     np.ascontiguousarray(ph.reshape(-1)), i0, est, nh, trend, dt_med)
    shape = batch + ((n_sig,) if signal_axis else ())

    def rs(a: np.ndarray) -> np.ndarray:
        return a.reshape(shape) if signal_axis else a[:, 0].reshape(shape)

    hamp = out['harmonic_amp']
    hshape = shape + (hamp.shape[-1],)
    return FitResult(
        freq_hz=np.broadcast_to(f[..., None] if signal_axis else f, shape).copy(),
        amplitude=np.broadcast_to(amp[..., None] if signal_axis else amp, shape).copy(),
        gain_db=rs(out['gain_db']), phase_deg=rs(out['phase_deg']),
        amp_out=rs(out['amp_out']), offset=rs(out['offset']), thd=rs(out['thd']),
        r2=rs(out['r2']), resid_rms=rs(out['resid_rms']), n_fit=rs(out['n_fit']),
        harmonics_used=rs(out['harmonics_used']),
        harmonic_amp=(hamp.reshape(hshape) if signal_axis
                      else hamp[:, 0, :].reshape(hshape)))


# ---------------------------------------------------------------------------------------
# batched sweep
# ---------------------------------------------------------------------------------------
def homogeneous_frequency(freq_hz: npt.ArrayLike, amplitude: npt.ArrayLike,
                          alpha3: float) -> FloatArray:
    """The homogeneity variable ``f A^(1 - alpha3)`` (Hz times input unit^(1 - alpha3)).

    Relative gains and phases of the nonlinear integrator (eps, k fixed) are functions of
    this one number (module docstring); for alpha3 = 1 it is the frequency itself.
    """
    f = np.asarray(freq_hz, dtype=np.float64)
    a = np.asarray(amplitude, dtype=np.float64)
    return np.asarray(f * a ** (1.0 - float(alpha3)), dtype=np.float64)


def homogeneity_scale(alpha3: float, lam: float) -> float:
    """Frequency factor ``mu = lam^(alpha3 - 1)`` that goes with amplitude factor ``lam``."""
    return float(lam) ** (float(alpha3) - 1.0)


def wrap_deg(phase: npt.ArrayLike) -> FloatArray:
    """Wrap angles in degrees to (-180, 180]."""
    p = np.asarray(phase, dtype=np.float64)
    return 180.0 - np.mod(180.0 - p, 360.0)


@dataclass(frozen=True)
class Curve:
    """One Bode curve of a sweep (arrays over frequency)."""

    params: IntegratorParams
    amplitude: float
    signal: str
    freq_hz: FloatArray
    gain_db: FloatArray
    phase_deg: FloatArray
    gain_rel_db: FloatArray
    phase_rel_deg: FloatArray
    thd: FloatArray
    r2: FloatArray
    resid_rms: FloatArray
    analytic_gain_db: FloatArray
    analytic_phase_deg: FloatArray
    eq12_gain_db: FloatArray
    eq12_phase_deg: FloatArray


@dataclass(frozen=True)
class SweepResult:
    """Result of :func:`run_sweep`; arrays have shape ``(P, A, F, 3)``.

    Axes: parameter set (``params``), amplitude (``amplitudes``), frequency (``freq_hz``),
    signal (``SIGNALS`` = x1, x2, x3).  ``analytic_*`` is the discrete-time response of the
    discretisation used (linear sets; NaN for nonlinear ones), ``eq12_*`` the
    continuous-time eq. 12.  ``transient_*`` (``steady`` only) is the change of the fit
    between the first and the second half of its window (NaN for ``paper``).
    """

    params: tuple[IntegratorParams, ...]
    amplitudes: FloatArray
    freq_hz: FloatArray
    method: str
    estimator: str
    dt_s: float
    n_samples: int
    max_step: float
    start: tuple[str, ...]
    gain_db: FloatArray
    phase_deg: FloatArray
    thd: FloatArray
    r2: FloatArray
    resid_rms: FloatArray
    offset: FloatArray
    n_fit: npt.NDArray[np.int64]
    transient_db: FloatArray
    transient_deg: FloatArray
    analytic_gain_db: FloatArray
    analytic_phase_deg: FloatArray
    eq12_gain_db: FloatArray
    eq12_phase_deg: FloatArray
    harmonic_amp: FloatArray = field(repr=False)

    @property
    def ideal_gain_db(self) -> FloatArray:
        """Gain of the ideal operators 1/s^2, 1/s, 1, shape ``(F, 3)``."""
        w = 2.0 * np.pi * self.freq_hz[:, None]
        return -20.0 * np.log10(w) * np.array([2.0, 1.0, 0.0])

    @property
    def gain_rel_db(self) -> FloatArray:
        """Gain relative to the ideal operator (x1 vs 1/s^2, x2 vs 1/s, x3 vs 1), dB."""
        return self.gain_db - self.ideal_gain_db

    @property
    def phase_rel_deg(self) -> FloatArray:
        """Phase relative to the ideal operator, wrapped to (-180, 180] degrees."""
        return wrap_deg(self.phase_deg - IDEAL_PHASE_DEG)

    def index(self, *, alpha3: float | None = None, epsilon: float | None = None,
              R: float | None = None, k1: float | None = None,  # noqa: N803
              k2: float | None = None, k3: float | None = None) -> int:
        """Index of the one parameter set matching the given values (rel. tol. 1e-9)."""
        want = {'alpha3': alpha3, 'epsilon': epsilon, 'R': R, 'k1': k1, 'k2': k2, 'k3': k3}
        hits = [i for i, p in enumerate(self.params)
                if all(v is None or math.isclose(getattr(p, k), v, rel_tol=1e-9)
                       for k, v in want.items())]
        if len(hits) != 1:
            given = {k: v for k, v in want.items() if v is not None}
            msg = f'{len(hits)} parameter sets match {given!r} (need exactly one)'
            raise ConfigError(msg)
        return hits[0]

    def curve(self, params: int | IntegratorParams = 0, amplitude: int | float = 0,
              signal: str = 'x3') -> Curve:
        """One Bode curve: parameter set (index or equal object), amplitude, signal.

        An integer ``amplitude`` is an index into ``amplitudes``, a float its value.
        """
        if isinstance(params, IntegratorParams):
            if params not in self.params:
                msg = f'parameter set {params!r} is not in this sweep'
                raise ConfigError(msg)
            ip = self.params.index(params)
        else:
            ip = int(params)
        if isinstance(amplitude, (int, np.integer)) and not isinstance(amplitude, bool):
            ia = int(amplitude)
        else:
            close = np.flatnonzero(np.isclose(self.amplitudes, float(amplitude), rtol=1e-9))
            if close.size != 1:
                msg = f'amplitude {amplitude!r} is not in this sweep ({self.amplitudes!r})'
                raise ConfigError(msg)
            ia = int(close[0])
        if signal not in SIGNALS:
            msg = f'signal must be one of {", ".join(SIGNALS)}, got {signal!r}'
            raise ConfigError(msg)
        js = SIGNALS.index(signal)
        sel = (ip, ia, slice(None), js)
        return Curve(params=self.params[ip], amplitude=float(self.amplitudes[ia]),
                     signal=signal, freq_hz=self.freq_hz, gain_db=self.gain_db[sel],
                     phase_deg=self.phase_deg[sel], gain_rel_db=self.gain_rel_db[sel],
                     phase_rel_deg=self.phase_rel_deg[sel], thd=self.thd[sel],
                     r2=self.r2[sel], resid_rms=self.resid_rms[sel],
                     analytic_gain_db=self.analytic_gain_db[sel],
                     analytic_phase_deg=self.analytic_phase_deg[sel],
                     eq12_gain_db=self.eq12_gain_db[sel],
                     eq12_phase_deg=self.eq12_phase_deg[sel])

    def rows(self) -> list[dict[str, Any]]:
        """One dict per (parameter set, amplitude, frequency, signal), keys CSV_COLUMNS."""
        out: list[dict[str, Any]] = []
        grel = self.gain_rel_db
        prel = self.phase_rel_deg
        for ip, p in enumerate(self.params):
            for ia, amp in enumerate(self.amplitudes):
                for jf, f in enumerate(self.freq_hz):
                    for js, sig in enumerate(SIGNALS):
                        ix = (ip, ia, jf, js)
                        out.append({
                            'alpha3': p.alpha3, 'epsilon': p.epsilon, 'amplitude': float(amp),
                            'k1': p.k1, 'k2': p.k2, 'k3': p.k3, 'method': self.method,
                            'estimator': self.estimator, 'freq_hz': float(f), 'signal': sig,
                            'gain_db': float(self.gain_db[ix]),
                            'phase_deg': float(self.phase_deg[ix]),
                            'thd': float(self.thd[ix]), 'r2': float(self.r2[ix]),
                            'resid_rms': float(self.resid_rms[ix]),
                            'gain_rel_db': float(grel[ix]), 'phase_rel_deg': float(prel[ix]),
                            'transient_db': float(self.transient_db[ix]),
                            'transient_deg': float(self.transient_deg[ix]),
                            'offset': float(self.offset[ix]), 'n_fit': int(self.n_fit[ix]),
                            'dt_s': self.dt_s, 'max_step': self.max_step,
                            'start': self.start[ip],
                            'analytic_gain_db': float(self.analytic_gain_db[ix]),
                            'analytic_phase_deg': float(self.analytic_phase_deg[ix]),
                            'eq12_gain_db': float(self.eq12_gain_db[ix]),
                            'eq12_phase_deg': float(self.eq12_phase_deg[ix]),
                        })
        return out

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Write :meth:`rows` as CSV with the header :data:`CSV_COLUMNS` (floats as repr)."""
        try:
            with open(path, 'w', newline='', encoding='utf-8') as fh:
                wr = csv.DictWriter(fh, fieldnames=list(CSV_COLUMNS))
                wr.writeheader()
                for row in self.rows():
                    wr.writerow({k: (repr(v) if isinstance(v, float) else v)
                                 for k, v in row.items()})
        except OSError as err:
            msg = f'cannot write sweep CSV {os.fspath(path)!r}: {err}'
            raise InputError(msg) from err


def _as_params(params_list: IntegratorParams | Sequence[IntegratorParams]
               ) -> tuple[IntegratorParams, ...]:
    plist = (params_list,) if isinstance(params_list, IntegratorParams) else tuple(params_list)
    if not plist:
        msg = 'run_sweep needs at least one parameter set, got none'
        raise ConfigError(msg)
    for p in plist:
        if not isinstance(p, IntegratorParams):
            msg = f'parameter sets must be IntegratorParams, got {p!r}'
            raise ConfigError(msg)
    return plist


def _positive_list(name: str, values: npt.ArrayLike) -> FloatArray:
    arr = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr) & (arr > 0.0)):
        msg = f'{name} must be a non-empty list of finite values > 0, got {values!r}'
        raise ConfigError(msg)
    return arr


def fit_lanes_into(res: dict[str, Any], n_fit: npt.NDArray[Any], hamp: npt.NDArray[Any],
                   sel: Any, t: FloatArray, y: FloatArray, freq_hz: FloatArray,
                   amplitude: FloatArray, i0: npt.NDArray[np.int64], estimator: str,
                   harmonics: int, trend: bool, dt: float) -> None:
    """Fit lanes ``y`` (L, N, 3) and store the results at ``sel`` of the result arrays.

    The fitting block of :func:`run_sweep`, shared with the ROS sweep node
    (``core/sweep_plan.py``) so that both fit recorded samples the same way.  ``i0`` is the
    first sample of each lane's fit (the settling discarded); ``steady`` then fits whole
    periods from there.
    """
    zeros = np.zeros(len(freq_hz))
    if estimator == 'steady':
        i0 = _window(t, freq_hz, i0, dt, True)
    fit = _fit_lanes(t, y, freq_hz, amplitude, zeros, i0, estimator, harmonics, trend, dt)
    for k in ('gain_db', 'phase_deg', 'thd', 'r2', 'resid_rms', 'offset'):
        res[k][sel] = fit[k]
    n_fit[sel] = fit['n_fit']
    hamp[sel] = fit['harmonic_amp']
    res['tr_db'][sel] = fit['tr_db']
    res['tr_deg'][sel] = fit['tr_deg']


def run_sweep(params_list: IntegratorParams | Sequence[IntegratorParams],
              amplitudes: npt.ArrayLike, freqs_hz: str | npt.ArrayLike, *,
              dt_s: float = 1e-3, n_samples: int = 50000, method: str = 'implicit',
              max_step: float = 1e-3, estimator: str = 'steady', harmonics: int = 5,
              trend: bool = False, start: str | None = None,
              settle_fraction: float | None = None, max_chunk_mb: float = 256.0,
              progress: bool = False) -> SweepResult:
    """Frequency sweep: every (parameter set, amplitude, frequency) in one batched run.

    Parameters
    ----------
    params_list
        One or more parameter sets (P).
    amplitudes
        Input amplitudes A_m (A values, input unit, > 0).
    freqs_hz
        Frequency grid (F values, Hz) or a spec for :func:`parse_freq_grid`.
    dt_s, n_samples
        Sample period (s) and samples per frequency; input ``a_k = A sin(2 pi f k dt)``,
        ``k = 0..n_samples-1``.
    method, max_step
        Discretisation and longest substep (s) of the kernels.
    estimator, harmonics, trend
        See :func:`fit_sine` and the module docstring.
    start
        ``'zero'``, ``'periodic'`` (exact periodic steady state of the discretisation,
        linear sets only) or ``'ideal'`` (zero-mean ideal integrals ``(0, -A/w, 0)``).
        Default: ``'zero'`` for ``paper``; for ``steady`` ``'periodic'`` on linear sets and
        ``'ideal'`` on nonlinear ones.
    settle_fraction
        Fraction of the record discarded before a ``steady`` fit.  Default 0 for a
        periodic start, 1/2 otherwise.
    max_chunk_mb
        Memory bound of one chunk of lanes (input + states), MB.
    progress
        Show a tqdm progress bar over chunks.

    Returns
    -------
    SweepResult
    """
    plist = _as_params(params_list)
    amps = _positive_list('amplitudes', amplitudes)
    freqs = parse_freq_grid(freqs_hz)
    est = _check_estimator(estimator)
    nh = _check_harmonics(harmonics)
    code = check_method(method, plist)
    h = check_max_step(max_step)
    dt = float(dt_s)
    if not (math.isfinite(dt) and dt > 0.0):
        msg = f'dt_s must be finite and > 0 s, got {dt_s!r}'
        raise ConfigError(msg)
    if isinstance(n_samples, bool) or int(n_samples) != n_samples or n_samples < 16:
        msg = f'n_samples must be an integer >= 16, got {n_samples!r}'
        raise ConfigError(msg)
    n = int(n_samples)
    if start is not None and start not in STARTS:
        msg = f'start must be one of {", ".join(STARTS)}, got {start!r}'
        raise ConfigError(msg)
    starts = []
    for p in plist:
        s = start or ('zero' if est == 'paper' else ('periodic' if p.is_linear else 'ideal'))
        if s == 'periodic' and not p.is_linear:
            msg = (f"start 'periodic' needs a linear parameter set (alpha3 = 1), "
                   f'got alpha3={p.alpha3!r}')
            raise ConfigError(msg)
        starts.append(s)
    if settle_fraction is not None:
        sf = float(settle_fraction)
        if not (math.isfinite(sf) and 0.0 <= sf < 1.0):
            msg = f'settle_fraction must be in [0, 1), got {settle_fraction!r}'
            raise ConfigError(msg)
    nyq = 0.5 / dt
    if np.any(freqs >= nyq):
        msg = (f'frequency {float(freqs[freqs >= nyq][0])!r} Hz is at or above the Nyquist '
               f'frequency {nyq!r} Hz of dt_s={dt!r}')
        warnings.warn(msg, RuntimeWarning, stacklevel=2)

    n_p, n_a, n_f = len(plist), amps.size, freqs.size
    shape = (n_p, n_a, n_f)
    lane_p = np.repeat(np.arange(n_p, dtype=np.int64), n_a * n_f)
    lane_a = np.tile(np.repeat(amps, n_f), n_p)
    lane_f = np.tile(freqs, n_p * n_a)
    n_lanes = lane_p.size
    table = params_table(list(plist))
    t = np.arange(n, dtype=np.float64) * dt
    dts = np.full(n, dt)

    # start states per lane
    x0 = np.zeros((n_lanes, 3))
    for ip, p in enumerate(plist):
        sel = lane_p == ip
        if starts[ip] == 'periodic':
            x0[sel] = analytic.periodic_state(p, lane_f[sel], lane_a[sel], dt, method, h)
        elif starts[ip] == 'ideal':
            x0[sel, 1] = -lane_a[sel] / (2.0 * np.pi * lane_f[sel])
    settle_i = np.zeros(n_lanes, dtype=np.int64)
    for ip in range(n_p):
        sf = settle_fraction if settle_fraction is not None else (
            0.0 if starts[ip] == 'periodic' else 0.5)
        settle_i[lane_p == ip] = 0 if est == 'paper' else int(round(sf * n))

    chunk = max(1, int(max_chunk_mb * 1e6 // (n * 8 * 4)))
    res = {k: np.full((n_lanes, 3), np.nan) for k in
           ('gain_db', 'phase_deg', 'thd', 'r2', 'resid_rms', 'offset', 'tr_db', 'tr_deg')}
    n_fit = np.zeros((n_lanes, 3), dtype=np.int64)
    hamp = np.full((n_lanes, 3, nh), np.nan)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=n_lanes, unit='lane', desc=f'sweep {method}/{est}')
    for c0 in range(0, n_lanes, chunk):
        c1 = min(n_lanes, c0 + chunk)
        sl = slice(c0, c1)
        w = 2.0 * np.pi * lane_f[sl]
        a = np.ascontiguousarray(lane_a[sl, None] * np.sin(w[:, None] * t[None, :]))
        out = np.empty((c1 - c0, n, 3))
        kernels.run_lanes(table, np.ascontiguousarray(lane_p[sl]), dts, a,
                          np.ascontiguousarray(x0[sl]), code, h, out)
        del a
        fit_lanes_into(res, n_fit, hamp, sl, t, out, lane_f[sl], lane_a[sl], settle_i[sl],
                       est, nh, trend, dt)
        del out
        if bar is not None:
            bar.update(c1 - c0)
    if bar is not None:
        bar.close()

    ana_g = np.full(shape + (3,), np.nan)
    ana_p = np.full(shape + (3,), np.nan)
    c_g = np.full(shape + (3,), np.nan)
    c_p = np.full(shape + (3,), np.nan)
    for ip, p in enumerate(plist):
        if p.is_linear:
            g, ph = analytic.gain_phase(analytic.discrete_response(p, freqs, dt, method, h))
            ana_g[ip], ana_p[ip] = g[None], ph[None]
            g, ph = analytic.gain_phase(analytic.continuous_response(p, freqs))
            c_g[ip], c_p[ip] = g[None], ph[None]

    def rs(x: np.ndarray) -> np.ndarray:
        return x.reshape(shape + x.shape[1:])

    return SweepResult(
        params=plist, amplitudes=amps, freq_hz=freqs, method=method, estimator=est,
        dt_s=dt, n_samples=n, max_step=h, start=tuple(starts),
        gain_db=rs(res['gain_db']), phase_deg=rs(res['phase_deg']), thd=rs(res['thd']),
        r2=rs(res['r2']), resid_rms=rs(res['resid_rms']), offset=rs(res['offset']),
        n_fit=rs(n_fit), transient_db=rs(res['tr_db']), transient_deg=rs(res['tr_deg']),
        analytic_gain_db=ana_g, analytic_phase_deg=ana_p, eq12_gain_db=c_g,
        eq12_phase_deg=c_p, harmonic_amp=rs(hamp))
