"""Least-squares sine fits of sampled records: the ``paper`` and ``steady`` estimators.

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
    start state and by discarding a settling time (:mod:`.grid` chooses both for a sweep):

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
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import numpy.typing as npt

from ...errors import ConfigError, InputError
from . import lsq
from .result import FitResult, wrap_deg

FloatArray = npt.NDArray[np.float64]

#: Estimator names accepted by :func:`fit_sine` and the sweeps.
ESTIMATORS: tuple[str, ...] = ('steady', 'paper')


def check_estimator(estimator: str) -> str:
    """Return ``estimator`` if it is one of :data:`ESTIMATORS`, else raise ConfigError."""
    if estimator not in ESTIMATORS:
        msg = f'estimator must be one of {", ".join(ESTIMATORS)}, got {estimator!r}'
        raise ConfigError(msg)
    return estimator


def check_harmonics(harmonics: int) -> int:
    """Return the number of harmonics as an int in 1..50, else raise ConfigError."""
    if isinstance(harmonics, bool) or int(harmonics) != harmonics or not 1 <= harmonics <= 50:
        msg = f'harmonics must be an integer in 1..50, got {harmonics!r}'
        raise ConfigError(msg)
    return int(harmonics)


def fit_window(t: FloatArray, f: FloatArray, i_start: npt.NDArray[np.int64], dt_med: float,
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


def fit_lanes(t: FloatArray, y: FloatArray, f: FloatArray, amp: FloatArray, ph: FloatArray,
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
    lsq.normal_equations(t, y, w, phs, i0, imid, i1, tmid, thalf, ncon, ntr, nh, gram, rhs)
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
    lsq.residuals(t, y, w, phs, i0, i1, tmid, thalf, ncon, ntr, nh, np.ascontiguousarray(coef),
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
    est = check_estimator(estimator)
    nh = check_harmonics(harmonics)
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
        i0 = fit_window(t, fl, i_start, dt_med, whole_periods)
    out = fit_lanes(t, lanes_y, fl, np.ascontiguousarray(amp.reshape(-1)),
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
