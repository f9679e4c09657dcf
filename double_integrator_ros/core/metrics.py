"""Baselines and evaluation metrics for integrated IMU estimates against ground truth.

Pure numpy/scipy/numba (no ROS import).  Everything works on world-frame arrays:

* estimates: sample times ``t_s`` (N,) in s, ``position_m`` and ``velocity_mps`` (N, 3);
* ground truth: :class:`TruthArrays` (times, world position, world velocity).

Baselines (same input, the gravity-removed world acceleration of the pipeline):

* :func:`naive_integration` - trapezoidal double integration, no drift handling;
* :func:`highpass_integration` - the usual practical fix: a causal first-order high-pass
  filter (cut-off ``fc``) on the acceleration, after the first integration and after the
  second one (three identical RC stages, each ``y[k] = c (y[k-1] + u[k] - u[k-1])`` with
  ``c = tau / (tau + dt[k])``, ``tau = 1 / (2 pi fc)``, so unequal steps are handled).

Metrics (defined in ``docs/evaluation.md``):

* :func:`bandpass_errors` - velocity/position error inside an evaluation band: estimate and
  truth are resampled to one uniform grid, both zero-phase Butterworth band-pass filtered
  to ``[lo, hi]`` Hz and compared (RMS of the 3-D error norm, and relative to the RMS of
  the band-passed truth);
* :func:`dead_reckoning_errors` - restart every ``step_s`` from the true position and
  velocity and report the error norm after each horizon (5, 10, 20 s by default);
* :func:`boundedness` - long-horizon growth of the estimate itself (max |x| and its growth
  from the first to the second half of the run).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numba as nb
import numpy as np
import numpy.typing as npt
from scipy import signal

from .errors import ConfigError, InputError
from .integrator import simulate
from .params import IntegratorParams

FloatArray = npt.NDArray[np.float64]

#: Estimator for dead-reckoning windows: ``f(t_s (n,), accel (n, 3), p0 (3,), v0 (3,))``
#: returns ``(position, velocity)`` of shape ``batch + (n, 3)`` (batch may be empty).
WindowEstimator = Callable[[FloatArray, FloatArray, FloatArray, FloatArray],
                           tuple[FloatArray, FloatArray]]

DEFAULT_HORIZONS_S: tuple[float, ...] = (5.0, 10.0, 20.0)
DEFAULT_WINDOW_STEP_S = 2.0
DEFAULT_HIGHPASS_HZ = 0.1


@dataclass(frozen=True)
class TruthArrays:
    """World-frame ground truth: ``t_s`` (M,) s, ``position_m`` and ``velocity_mps`` (M, 3)."""

    t_s: FloatArray
    position_m: FloatArray
    velocity_mps: FloatArray

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=np.float64)
        p = np.asarray(self.position_m, dtype=np.float64)
        v = np.asarray(self.velocity_mps, dtype=np.float64)
        _check_series('ground truth', t, p, v)
        object.__setattr__(self, 't_s', t)
        object.__setattr__(self, 'position_m', p)
        object.__setattr__(self, 'velocity_mps', v)

    def at(self, t_s: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Linearly interpolated (position, velocity) at times ``t_s`` (inside the span)."""
        t = np.asarray(t_s, dtype=np.float64)
        return _interp3(t, self.t_s, self.position_m), _interp3(t, self.t_s, self.velocity_mps)


@dataclass(frozen=True)
class Band:
    """Evaluation band ``[lo_hz, hi_hz]`` in Hz (0 < lo < hi)."""

    lo_hz: float
    hi_hz: float

    def __post_init__(self) -> None:
        lo, hi = float(self.lo_hz), float(self.hi_hz)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
            msg = f'band must satisfy 0 < lo_hz < hi_hz, got lo_hz={lo!r}, hi_hz={hi!r}'
            raise ConfigError(msg)
        object.__setattr__(self, 'lo_hz', lo)
        object.__setattr__(self, 'hi_hz', hi)


def _check_series(what: str, t: FloatArray, *arrays: FloatArray) -> None:
    if t.ndim != 1 or t.size < 2:
        msg = f'{what}: times must be a 1-D array of >= 2 samples, got shape {t.shape}'
        raise InputError(msg)
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
        bad = int(np.flatnonzero(~np.isfinite(t) | np.r_[False, np.diff(t) <= 0.0])[0])
        msg = f'{what}: times must be finite and strictly increasing, got t[{bad}]={t[bad]!r}'
        raise InputError(msg)
    for arr in arrays:
        if arr.shape[-2:] != (t.size, 3):
            msg = f'{what}: arrays must have shape (..., {t.size}, 3), got {arr.shape}'
            raise InputError(msg)
        if not np.all(np.isfinite(arr)):
            msg = f'{what}: values must be finite (found NaN/Inf in an array of {arr.shape})'
            raise InputError(msg)


def _interp3(t: FloatArray, tp: FloatArray, yp: FloatArray) -> FloatArray:
    """Interpolate ``yp`` (batch + (n, 3)) from times ``tp`` to ``t`` along axis -2."""
    flat = yp.reshape(-1, tp.size, 3)
    out = np.empty((flat.shape[0], t.size, 3))
    for b in range(flat.shape[0]):
        for i in range(3):
            out[b, :, i] = np.interp(t, tp, flat[b, :, i])
    return out.reshape(yp.shape[:-2] + (t.size, 3))


def _cumtrapz(t: FloatArray, y: FloatArray) -> FloatArray:
    """Cumulative trapezoid along axis -2 (time), starting at 0."""
    dt = np.diff(t)[:, None]
    inc = 0.5 * (y[..., 1:, :] + y[..., :-1, :]) * dt
    out = np.zeros_like(y)
    np.cumsum(inc, axis=-2, out=out[..., 1:, :])
    return out


def naive_integration(t_s: npt.ArrayLike, accel_mps2: npt.ArrayLike,
                      p0: npt.ArrayLike | None = None,
                      v0: npt.ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
    """Double integration by the trapezoid rule, no drift handling.

    Parameters
    ----------
    t_s
        (N,) strictly increasing times in s.
    accel_mps2
        (N, 3) gravity-removed world acceleration in m/s^2.
    p0, v0
        Initial position (m) and velocity (m/s), default zeros.

    Returns
    -------
    position_m, velocity_mps
        (N, 3) each.
    """
    t = np.asarray(t_s, dtype=np.float64)
    a = np.asarray(accel_mps2, dtype=np.float64)
    _check_series('naive_integration', t, a)
    p0_ = np.zeros(3) if p0 is None else np.asarray(p0, dtype=np.float64)
    v0_ = np.zeros(3) if v0 is None else np.asarray(v0, dtype=np.float64)
    v = v0_ + _cumtrapz(t, a)
    p = p0_ + _cumtrapz(t, v)
    return p, v


@nb.njit(cache=True, nogil=True)
def _rc_highpass(t: np.ndarray, u: np.ndarray, tau: float, y0: np.ndarray) -> np.ndarray:
    """Causal first-order RC high-pass per column, unequal steps (y[0] = y0)."""
    n, m = u.shape
    y = np.empty((n, m))
    for j in range(m):
        y[0, j] = y0[j]
    for k in range(1, n):
        c = tau / (tau + (t[k] - t[k - 1]))
        for j in range(m):
            y[k, j] = c * (y[k - 1, j] + u[k, j] - u[k - 1, j])
    return y


@nb.njit(cache=True, nogil=True)
def _trapz_from(t: np.ndarray, y: np.ndarray, y0: np.ndarray) -> np.ndarray:
    n, m = y.shape
    out = np.empty((n, m))
    for j in range(m):
        out[0, j] = y0[j]
    for k in range(1, n):
        h = 0.5 * (t[k] - t[k - 1])
        for j in range(m):
            out[k, j] = out[k - 1, j] + h * (y[k, j] + y[k - 1, j])
    return out


def highpass_integration(t_s: npt.ArrayLike, accel_mps2: npt.ArrayLike,
                         cutoff_hz: float = DEFAULT_HIGHPASS_HZ,
                         p0: npt.ArrayLike | None = None,
                         v0: npt.ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
    """Causal high-pass-filtered double integration (the usual practical method).

    acceleration -> HP -> trapezoid -> HP -> velocity -> trapezoid -> HP -> position, each
    HP a first-order RC stage with cut-off ``cutoff_hz`` (time constant
    ``tau = 1/(2 pi fc)``), exact for unequal sample steps.  The initial velocity ``v0``
    is the velocity filter's initial output (it then decays with ``tau``, as a leaky
    integrator does); position is integrated as a displacement and offset by ``p0``.

    Parameters
    ----------
    t_s
        (N,) strictly increasing times in s.
    accel_mps2
        (N, 3) gravity-removed world acceleration in m/s^2.
    cutoff_hz
        High-pass cut-off in Hz (> 0).
    p0, v0
        Initial position (m) and velocity (m/s), default zeros.
    """
    fc = float(cutoff_hz)
    if not (math.isfinite(fc) and fc > 0.0):
        msg = f'cutoff_hz must be a finite number > 0 Hz, got {cutoff_hz!r}'
        raise ConfigError(msg)
    t = np.asarray(t_s, dtype=np.float64)
    a = np.ascontiguousarray(accel_mps2, dtype=np.float64)
    _check_series('highpass_integration', t, a)
    p0_ = np.zeros(3) if p0 is None else np.asarray(p0, dtype=np.float64)
    v0_ = np.zeros(3) if v0 is None else np.asarray(v0, dtype=np.float64)
    tau = 1.0 / (2.0 * math.pi * fc)
    zero = np.zeros(3)
    a_hp = _rc_highpass(t, a, tau, zero)
    v_raw = _trapz_from(t, a_hp, zero)
    v = _rc_highpass(t, v_raw, tau, v0_)
    p_raw = _trapz_from(t, v, zero)
    p = _rc_highpass(t, p_raw, tau, zero) + p0_
    return p, v


# --------------------------------------------------------------------------- metrics


def _rms(x: FloatArray) -> float:
    return float(np.sqrt(np.mean(x * x))) if x.size else float('nan')


def bandpass_errors(t_s: npt.ArrayLike, position_m: npt.ArrayLike, velocity_mps: npt.ArrayLike,
                    truth: TruthArrays, band: Band, *, order: int = 2,
                    trim_s: float | None = None) -> dict[str, float]:
    """Velocity and position error inside ``band`` (both signals band-passed the same way).

    The estimate is interpolated to a uniform grid at the truth's median rate over the
    common time span; estimate and truth are zero-phase Butterworth band-pass filtered
    (``order`` per edge, ``sosfiltfilt``); ``trim_s`` at each end is dropped against
    filter edge effects (default ``min(0.5 / lo_hz, 0.15 * span)``).

    Returns
    -------
    dict
        ``velocity_rms_mps``, ``position_rms_m``: RMS over time of the 3-D error norm of the
        band-passed signals; ``velocity_rel``, ``position_rel``: those divided by the RMS
        norm of the band-passed truth (1.0 = no better than reporting zero motion);
        ``lo_hz``, ``hi_hz``, ``span_s`` (evaluated span after trimming).
    """
    t = np.asarray(t_s, dtype=np.float64)
    p = np.asarray(position_m, dtype=np.float64)
    v = np.asarray(velocity_mps, dtype=np.float64)
    _check_series('estimate', t, p, v)
    t0 = max(t[0], truth.t_s[0])
    t1 = min(t[-1], truth.t_s[-1])
    rate = 1.0 / float(np.median(np.diff(truth.t_s)))
    nyq = 0.5 * rate
    if band.hi_hz >= nyq:
        msg = (f'band hi_hz={band.hi_hz!r} must be below the ground truth Nyquist '
               f'frequency {nyq:.4g} Hz')
        raise ConfigError(msg)
    n = int(math.floor((t1 - t0) * rate)) + 1
    if t1 <= t0 or n < 16:
        msg = (f'estimate and ground truth overlap for {max(t1 - t0, 0.0):.3g} s only; '
               f'need at least 16 truth samples')
        raise InputError(msg)
    grid = t0 + np.arange(n) / rate
    sos = signal.butter(order, [band.lo_hz, band.hi_hz], btype='bandpass', fs=rate,
                        output='sos')
    span = grid[-1] - grid[0]
    trim = min(0.5 / band.lo_hz, 0.15 * span) if trim_s is None else float(trim_s)
    keep = (grid >= grid[0] + trim) & (grid <= grid[-1] - trim)
    if keep.sum() < 8:
        msg = f'trim_s={trim!r} leaves fewer than 8 samples of a {span:.3g} s overlap'
        raise InputError(msg)
    tp, tv = truth.at(grid)
    ep, ev = _interp3(grid, t, p), _interp3(grid, t, v)
    out: dict[str, float] = {'lo_hz': band.lo_hz, 'hi_hz': band.hi_hz,
                             'span_s': float(grid[keep][-1] - grid[keep][0])}
    for name, est, ref, unit in (('velocity', ev, tv, 'mps'), ('position', ep, tp, 'm')):
        fe = signal.sosfiltfilt(sos, est, axis=0)[keep]
        fr = signal.sosfiltfilt(sos, ref, axis=0)[keep]
        err = _rms(np.linalg.norm(fe - fr, axis=1))
        scale = _rms(np.linalg.norm(fr, axis=1))
        out[f'{name}_rms_{unit}'] = err
        out[f'{name}_rel'] = err / scale if scale > 0.0 else float('nan')
    return out


def full_run_errors(t_s: npt.ArrayLike, position_m: npt.ArrayLike,
                    velocity_mps: npt.ArrayLike, truth: TruthArrays) -> dict[str, float]:
    """Plain (unfiltered) RMS and final error norms over the common span of one run."""
    t = np.asarray(t_s, dtype=np.float64)
    p = np.asarray(position_m, dtype=np.float64)
    v = np.asarray(velocity_mps, dtype=np.float64)
    _check_series('estimate', t, p, v)
    keep = (t >= truth.t_s[0]) & (t <= truth.t_s[-1])
    if keep.sum() < 2:
        msg = 'estimate and ground truth do not overlap in time'
        raise InputError(msg)
    tp, tv = truth.at(t[keep])
    ep = np.linalg.norm(p[keep] - tp, axis=1)
    ev = np.linalg.norm(v[keep] - tv, axis=1)
    return {'velocity_rms_mps': _rms(ev), 'position_rms_m': _rms(ep),
            'velocity_final_mps': float(ev[-1]), 'position_final_m': float(ep[-1])}


@dataclass(frozen=True)
class Windows:
    """Dead-reckoning window starts: sample index, time, and the truth there."""

    start_index: npt.NDArray[np.int64]
    start_s: FloatArray
    p0_m: FloatArray
    v0_mps: FloatArray


def window_starts(t_s: npt.ArrayLike, truth: TruthArrays,
                  step_s: float = DEFAULT_WINDOW_STEP_S) -> Windows:
    """Dead-reckoning window starts every ``step_s`` over the common span of both series.

    Starts are estimate sample indices (the first sample at or after each nominal start),
    with the interpolated truth at that sample.  :func:`dead_reckoning_errors` uses a
    window for every horizon it reaches before the end of the data.
    """
    step = float(step_s)
    if not (math.isfinite(step) and step > 0.0):
        msg = f'window step_s must be a finite number > 0 s, got {step_s!r}'
        raise ConfigError(msg)
    t = np.asarray(t_s, dtype=np.float64)
    t0 = max(t[0], truth.t_s[0])
    t_end = min(t[-1], truth.t_s[-1])
    nominal = np.arange(t0, t_end, step)
    idx = np.unique(np.searchsorted(t, nominal, side='left'))
    idx = idx[idx < t.size - 1]
    starts = t[idx]
    p0, v0 = truth.at(starts)
    return Windows(idx.astype(np.int64), starts, p0.reshape(-1, 3), v0.reshape(-1, 3))


def dead_reckoning_errors(t_s: npt.ArrayLike, accel_mps2: npt.ArrayLike, truth: TruthArrays,
                          estimators: dict[str, WindowEstimator], *,
                          horizons_s: Sequence[float] = DEFAULT_HORIZONS_S,
                          step_s: float = DEFAULT_WINDOW_STEP_S,
                          ) -> dict[str, list[dict[str, float]]]:
    """Windowed dead-reckoning errors of several estimators on the same windows.

    Every ``step_s`` a window starts at an estimate sample with the truth's position and
    velocity there; each estimator integrates the acceleration from that sample on, and its
    3-D position/velocity error norm is taken ``h`` seconds later (estimate and truth
    interpolated to ``start + h``) for each horizon ``h`` the window reaches.

    Parameters
    ----------
    t_s, accel_mps2
        (N,) times in s and (N, 3) gravity-removed world acceleration.
    truth
        World-frame ground truth.
    estimators
        name -> :data:`WindowEstimator`; an estimator may return a leading batch axis of
        B variants (e.g. a parameter grid): its result then has B entries in order.
    horizons_s, step_s
        Horizons and spacing of the window starts, in s.

    Returns
    -------
    dict
        name -> list (one entry per batch variant, 1 without batch) of
        ``{'h{h}_position_median_m', 'h{h}_position_p90_m', 'h{h}_velocity_median_mps',
        'h{h}_velocity_p90_mps', 'h{h}_windows'}`` for each horizon ``h`` (as ``%g``).
    """
    t = np.asarray(t_s, dtype=np.float64)
    a = np.ascontiguousarray(accel_mps2, dtype=np.float64)
    _check_series('dead_reckoning_errors', t, a)
    hs = [float(h) for h in horizons_s]
    if not hs or any(not (math.isfinite(h) and h > 0.0) for h in hs):
        msg = f'horizons_s must be finite numbers > 0 s, got {list(horizons_s)!r}'
        raise ConfigError(msg)
    win = window_starts(t, truth, step_s)
    t_last = min(t[-1], truth.t_s[-1])
    # per estimator, per window: errors (B, n_h) of position and velocity
    perr: dict[str, list[FloatArray]] = {name: [] for name in estimators}
    verr: dict[str, list[FloatArray]] = {name: [] for name in estimators}
    reach: list[FloatArray] = []
    for w, i0 in enumerate(win.start_index):
        ts = win.start_s[w]
        ok = np.array([ts + h <= t_last for h in hs])
        if not ok.any():
            continue
        t_need = ts + max(h for h, o in zip(hs, ok, strict=True) if o)
        i1 = min(int(np.searchsorted(t, t_need, side='right')) + 1, t.size)
        seg_t = t[i0:i1]
        seg_a = a[i0:i1]
        th = np.array([ts + h if o else ts for h, o in zip(hs, ok, strict=True)])
        tp, tv = truth.at(th)
        reach.append(ok)
        for name, fn in estimators.items():
            pos, vel = fn(seg_t, seg_a, win.p0_m[w], win.v0_mps[w])
            pos = pos.reshape(-1, seg_t.size, 3)
            vel = vel.reshape(-1, seg_t.size, 3)
            ep = np.linalg.norm(_interp3(th, seg_t, pos) - tp, axis=-1)
            ev = np.linalg.norm(_interp3(th, seg_t, vel) - tv, axis=-1)
            ep[:, ~ok] = np.nan
            ev[:, ~ok] = np.nan
            perr[name].append(ep)
            verr[name].append(ev)
    result: dict[str, list[dict[str, float]]] = {}
    for name in estimators:
        if not perr[name]:
            result[name] = [{f'h{h:g}_windows': 0.0 for h in hs}]
            continue
        pe = np.stack(perr[name], axis=0)  # (W, B, n_h)
        ve = np.stack(verr[name], axis=0)
        rows = []
        for b in range(pe.shape[1]):
            row: dict[str, float] = {}
            for j, h in enumerate(hs):
                col_p = pe[:, b, j][np.isfinite(pe[:, b, j])]
                col_v = ve[:, b, j][np.isfinite(ve[:, b, j])]
                row[f'h{h:g}_windows'] = float(col_p.size)
                if col_p.size:
                    row[f'h{h:g}_position_median_m'] = float(np.median(col_p))
                    row[f'h{h:g}_position_p90_m'] = float(np.percentile(col_p, 90))
                    row[f'h{h:g}_velocity_median_mps'] = float(np.median(col_v))
                    row[f'h{h:g}_velocity_p90_mps'] = float(np.percentile(col_v, 90))
            rows.append(row)
        result[name] = rows
    return result


def boundedness(t_s: npt.ArrayLike, position_m: npt.ArrayLike,
                velocity_mps: npt.ArrayLike) -> dict[str, float]:
    """Long-horizon boundedness of an estimate (no ground truth needed).

    Returns ``max_position_m`` and ``max_velocity_mps`` (max 3-D norm over the run) and
    ``position_growth`` / ``velocity_growth``: max norm over the second half of the run
    divided by the max norm over the first half (about 1 or less for a bounded estimate,
    about 2-4 or more for a drifting one: a constant bias grows position by ~4x).
    """
    t = np.asarray(t_s, dtype=np.float64)
    p = np.asarray(position_m, dtype=np.float64)
    v = np.asarray(velocity_mps, dtype=np.float64)
    _check_series('boundedness', t, p, v)
    half = t <= t[0] + 0.5 * (t[-1] - t[0])
    out: dict[str, float] = {}
    for name, x, unit in (('position', p, 'm'), ('velocity', v, 'mps')):
        nrm = np.linalg.norm(x, axis=1)
        first = float(nrm[half].max())
        second = float(nrm[~half].max()) if (~half).any() else first
        out[f'max_{name}_{unit}'] = float(nrm.max())
        out[f'{name}_growth'] = second / first if first > 0.0 else float('inf')
    return out


def best_per_metric(rows: Sequence[dict[str, float]],
                    metric_names: Sequence[str]) -> dict[str, int]:
    """Index of the row with the smallest finite value of each metric (missing -> skipped)."""
    best: dict[str, int] = {}
    for m in metric_names:
        vals = np.array([r.get(m, np.nan) for r in rows], dtype=np.float64)
        if np.isfinite(vals).any():
            best[m] = int(np.nanargmin(np.where(np.isfinite(vals), vals, np.nan)))
    return best


# --------------------------------------------------------------------------- evaluation

DEFAULT_BAND_HZ: tuple[float, float] = (0.1, 1.0)


@dataclass(frozen=True)
class Estimator:
    """One row of the comparison: a baseline or an integrator parameter set."""

    name: str
    kind: str                            #: 'naive', 'highpass', 'integrator' or 'node'
    params: IntegratorParams | None = None
    cutoff_hz: float | None = None

    def describe(self) -> dict[str, object]:
        """JSON-able description (parameters by the node's names)."""
        out: dict[str, object] = {'name': self.name, 'kind': self.kind}
        if self.params is not None:
            p = self.params
            out['params'] = {'epsilon': p.epsilon, 'k1': p.k1, 'k2': p.k2, 'k3': p.k3,
                             'alpha3': p.alpha3}
        if self.cutoff_hz is not None:
            out['cutoff_hz'] = self.cutoff_hz
        return out


@dataclass(frozen=True)
class RowResult:
    """Metrics of one estimator plus its full-run estimate (for plots)."""

    estimator: Estimator
    metrics: dict[str, float]
    t_s: FloatArray
    position_m: FloatArray
    velocity_mps: FloatArray


@dataclass(frozen=True)
class Evaluation:
    """Everything :func:`evaluate` computed; ``to_json()`` gives ``metrics.json``'s body."""

    rows: list[RowResult]
    grid: list[RowResult]
    best_per_metric: dict[str, int]
    tuned: dict[str, int]
    settings: dict[str, object]

    def to_json(self) -> dict[str, object]:
        """JSON-able summary (no arrays)."""
        def row(r: RowResult) -> dict[str, object]:
            d = r.estimator.describe()
            d['metrics'] = {k: _json_float(v) for k, v in r.metrics.items()}
            return d
        best = {m: {'index': i, 'name': self.grid[i].estimator.name,
                    'value': _json_float(self.grid[i].metrics[m]),
                    **{k: v for k, v in self.grid[i].estimator.describe().items()
                       if k == 'params'}}
                for m, i in self.best_per_metric.items()}
        tuned = {k: self.grid[i].estimator.describe() for k, i in self.tuned.items()}
        return {'settings': self.settings, 'rows': [row(r) for r in self.rows],
                'grid': [row(r) for r in self.grid], 'best_per_metric': best,
                'tuned': tuned}


def _json_float(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def ranked_metrics(horizons_s: Sequence[float] = DEFAULT_HORIZONS_S) -> tuple[str, ...]:
    """Metrics where smaller is better (the grid's best-per-metric ranking) for these horizons."""
    out = ['band_velocity_rms_mps', 'band_position_rms_m']
    out += [f'dr{float(h):g}_position_median_m' for h in horizons_s]
    out += [f'dr{float(h):g}_velocity_median_mps' for h in horizons_s]
    out += ['full_velocity_rms_mps', 'full_position_rms_m']
    return tuple(out)


#: :func:`ranked_metrics` of the default horizons.
RANKED_METRICS: tuple[str, ...] = ranked_metrics()


def default_tune_metric(horizons_s: Sequence[float] = DEFAULT_HORIZONS_S) -> str:
    """``dr10_position_median_m`` when 10 s is a horizon, else the middle horizon's."""
    hs = sorted(float(h) for h in horizons_s)
    h = 10.0 if 10.0 in hs else hs[len(hs) // 2]
    return f'dr{h:g}_position_median_m'


def row_method(method: str, params: IntegratorParams) -> str:
    """Discretisation of an integrator row.

    The node's method, except that 'exact' (linear only) becomes 'implicit' for the
    nonlinear rows.
    """
    return 'implicit' if method == 'exact' and not params.is_linear else method


def _integrator_runner(plist: list[IntegratorParams], method: str,
                       max_step: float) -> WindowEstimator:
    groups: dict[str, list[int]] = {}
    for i, p in enumerate(plist):
        groups.setdefault(row_method(method, p), []).append(i)

    def run(ts: FloatArray, a: FloatArray, p0: FloatArray,
            v0: FloatArray) -> tuple[FloatArray, FloatArray]:
        # displacement form: x1 starts at 0 and is offset by the true start position,
        # x2 starts at the true velocity, x3 at the first acceleration sample
        x0 = np.stack([np.zeros(3), v0, a[0]], axis=-1)  # (3 axes, 3)
        pos = np.empty((len(plist), ts.size, 3))
        vel = np.empty((len(plist), ts.size, 3))
        for m, idx in groups.items():
            # explicit leading parameter axis: (P, 3 axes, n) is never ambiguous
            a_p = np.broadcast_to(a.T, (len(idx),) + a.T.shape)
            tr = simulate([plist[i] for i in idx], ts, a_p, method=m, max_step=max_step,
                          x0=x0, per_set=True)
            pos[idx] = np.swapaxes(tr.x1, -1, -2) + p0  # (P, n, 3)
            vel[idx] = np.swapaxes(tr.x2, -1, -2)
        return pos, vel
    return run


def _baseline_runner(est: Estimator) -> WindowEstimator:
    def run(ts: FloatArray, a: FloatArray, p0: FloatArray,
            v0: FloatArray) -> tuple[FloatArray, FloatArray]:
        if est.kind == 'naive':
            return naive_integration(ts, a, p0, v0)
        return highpass_integration(ts, a, float(est.cutoff_hz or DEFAULT_HIGHPASS_HZ), p0, v0)
    return run


def _dr_flat(row: dict[str, float]) -> dict[str, float]:
    return {'dr' + k[1:]: v for k, v in row.items()}


def evaluate(t_s: npt.ArrayLike, accel_world_mps2: npt.ArrayLike, truth: TruthArrays, *,
             baselines: Sequence[Estimator], integrators: Sequence[Estimator],
             grid: Sequence[IntegratorParams] = (), method: str = 'implicit',
             max_step: float = 1e-3, node: tuple[FloatArray, FloatArray, FloatArray] | None = None,
             node_params: IntegratorParams | None = None,
             band: Band | None = None, horizons_s: Sequence[float] = DEFAULT_HORIZONS_S,
             step_s: float = DEFAULT_WINDOW_STEP_S,
             tune_metric: str | None = None) -> Evaluation:
    """Run every estimator on the same world acceleration and compute every metric.

    Parameters
    ----------
    t_s, accel_world_mps2
        (N,) times (s) and (N, 3) gravity-removed world acceleration of the accepted samples
        (the pipeline's integrator input).
    truth
        World-frame ground truth in the same frame and time base.
    baselines
        ``naive`` / ``highpass`` estimators.
    integrators
        Integrator rows with fixed parameters (e.g. the paper's linear and nonlinear).
    grid
        Parameter sets searched: each gets all metrics; the best linear (alpha3 = 1) and
        nonlinear set by ``tune_metric`` become the rows ``linear (tuned)`` and
        ``nonlinear (tuned)``.
    method, max_step
        Discretisation of every integrator row (the node's).
    node, node_params
        The pipeline's own estimate ``(t_s, position, velocity)`` as published (initial
        state from the node's parameters) and its parameters (windows are run with them).
    band, horizons_s, step_s
        Evaluation band (default :data:`DEFAULT_BAND_HZ` capped below 0.8 x the truth's
        Nyquist frequency), dead-reckoning horizons and window spacing, s.
    tune_metric
        One of :func:`ranked_metrics` (default :func:`default_tune_metric`); picks the
        tuned rows.  When no grid row has a finite value of it (data shorter than the
        horizon) ``band_velocity_rms_mps`` is used instead, recorded in ``settings``.

    All rows except ``node`` start from the truth at the first sample (displacement form
    for position, see :func:`dead_reckoning_errors`).
    """
    t = np.asarray(t_s, dtype=np.float64)
    a = np.ascontiguousarray(accel_world_mps2, dtype=np.float64)
    _check_series('evaluate', t, a)
    ranked = ranked_metrics(horizons_s)
    tune_metric = default_tune_metric(horizons_s) if tune_metric is None else tune_metric
    if tune_metric not in ranked:
        msg = f'tune_metric must be one of {", ".join(ranked)}, got {tune_metric!r}'
        raise ConfigError(msg)
    if band is None:
        nyq = 0.5 / float(np.median(np.diff(truth.t_s)))
        lo, hi = DEFAULT_BAND_HZ
        band = Band(lo, min(hi, 0.8 * nyq))
    # every integrator parameter set, deduplicated, in one batched run
    sets: list[IntegratorParams] = []
    for p in [e.params for e in integrators] + list(grid) + (
            [node_params] if node_params is not None else []):
        if p is not None and p not in sets:
            sets.append(p)
    runners: dict[str, WindowEstimator] = {e.name: _baseline_runner(e) for e in baselines}
    if sets:
        runners['__integrators__'] = _integrator_runner(sets, method, max_step)
    dr = dead_reckoning_errors(t, a, truth, runners, horizons_s=horizons_s, step_s=step_s)
    p0, v0 = truth.at(t[:1])
    full: dict[str, tuple[FloatArray, FloatArray]] = {}
    for name, fn in runners.items():
        pos, vel = fn(t, a, p0[0], v0[0])
        if name == '__integrators__':
            for i in range(len(sets)):
                full[f'__set{i}'] = (pos[i], vel[i])
        else:
            full[name] = (pos, vel)

    def metrics_of(pos: FloatArray, vel: FloatArray, dr_row: dict[str, float] | None,
                   tt: FloatArray = t) -> dict[str, float]:
        m: dict[str, float] = {}
        m.update({f'band_{k}': v for k, v in
                  bandpass_errors(tt, pos, vel, truth, band).items()
                  if k not in ('lo_hz', 'hi_hz', 'span_s')})
        if dr_row is not None:
            m.update(_dr_flat(dr_row))
        m.update({f'full_{k}': v for k, v in full_run_errors(tt, pos, vel, truth).items()})
        m.update(boundedness(tt, pos, vel))
        return m

    def set_row(est: Estimator) -> RowResult:
        i = sets.index(est.params)  # type: ignore[arg-type]
        pos, vel = full[f'__set{i}']
        return RowResult(est, metrics_of(pos, vel, dr['__integrators__'][i]), t, pos, vel)

    rows: list[RowResult] = []
    if node is not None:
        nt, npos, nvel = (np.asarray(x, dtype=np.float64) for x in node)
        ndr = dr['__integrators__'][sets.index(node_params)] if node_params else None
        rows.append(RowResult(Estimator('node (as configured)', 'node', node_params),
                              metrics_of(npos, nvel, ndr, nt), nt, npos, nvel))
    for e in baselines:
        pos, vel = full[e.name]
        rows.append(RowResult(e, metrics_of(pos, vel, dr[e.name][0]), t, pos, vel))
    rows.extend(set_row(e) for e in integrators)
    grid_rows = [set_row(Estimator(_set_name(p), 'integrator', p)) for p in grid]
    best = best_per_metric([r.metrics for r in grid_rows], ranked)
    if grid_rows and tune_metric not in best:
        tune_metric = 'band_velocity_rms_mps'
    tuned: dict[str, int] = {}
    for label, linear in (('linear', True), ('nonlinear', False)):
        idx = [i for i, r in enumerate(grid_rows)
               if r.estimator.params is not None and r.estimator.params.is_linear == linear]
        sub = best_per_metric([grid_rows[i].metrics for i in idx], [tune_metric])
        if tune_metric in sub:
            k = idx[sub[tune_metric]]
            tuned[label] = k
            g = grid_rows[k]
            est = Estimator(f'{label} (tuned: {_set_name(g.estimator.params)})', 'integrator',
                            g.estimator.params)
            rows.append(RowResult(est, g.metrics, g.t_s, g.position_m, g.velocity_mps))
    settings: dict[str, object] = {
        'band_hz': [band.lo_hz, band.hi_hz], 'horizons_s': [float(h) for h in horizons_s],
        'window_step_s': float(step_s), 'method': method, 'max_step_s': float(max_step),
        'tune_metric': tune_metric, 'n_samples': int(t.size),
        'duration_s': float(t[-1] - t[0]), 'truth_samples': int(truth.t_s.size)}
    return Evaluation(rows, grid_rows, best, tuned, settings)


def _set_name(p: IntegratorParams | None) -> str:
    if p is None:
        return ''
    return f'eps={p.epsilon:g} k1={p.k1:g} k2={p.k2:g} k3={p.k3:g} a3={p.alpha3:g}'
