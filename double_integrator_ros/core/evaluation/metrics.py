"""Evaluation metrics of integrated IMU estimates against ground truth.

Pure numpy/scipy (no ROS import).  Everything works on world-frame arrays:

* estimates: sample times ``t_s`` (N,) in s, ``position_m`` and ``velocity_mps`` (N, 3);
* ground truth: :class:`TruthArrays` (times, world position, world velocity).

Metrics (defined in ``docs/evaluation.md``):

* :func:`bandpass_errors` - velocity/position error inside an evaluation band: estimate and
  truth are resampled to one uniform grid, both zero-phase Butterworth band-pass filtered
  to ``[lo, hi]`` Hz and compared (RMS of the 3-D error norm, and relative to the RMS of
  the band-passed truth);
* :func:`dead_reckoning_errors` - restart every ``step_s`` from the true position and
  velocity and report the error norm after each horizon (5, 10, 20 s by default);
* :func:`boundedness` - long-horizon growth of the estimate itself (max |x| and its growth
  from the first to the second half of the run).

The baselines these metrics compare live in :mod:`.baselines`; :mod:`.evaluation` runs
every row on the same data and collects these metrics.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import signal

from ..errors import ConfigError, InputError
from .timeseries import FloatArray, check_series, interp3

#: Estimator for dead-reckoning windows: ``f(t_s (n,), accel (n, 3), p0 (3,), v0 (3,))``
#: returns ``(position, velocity)`` of shape ``batch + (n, 3)`` (batch may be empty).
WindowEstimator = Callable[[FloatArray, FloatArray, FloatArray, FloatArray],
                           tuple[FloatArray, FloatArray]]

DEFAULT_HORIZONS_S: tuple[float, ...] = (5.0, 10.0, 20.0)
DEFAULT_WINDOW_STEP_S = 2.0
DEFAULT_BAND_HZ: tuple[float, float] = (0.1, 1.0)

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
        check_series('ground truth', t, p, v)
        object.__setattr__(self, 't_s', t)
        object.__setattr__(self, 'position_m', p)
        object.__setattr__(self, 'velocity_mps', v)

    def at(self, t_s: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Linearly interpolated (position, velocity) at times ``t_s`` (inside the span)."""
        t = np.asarray(t_s, dtype=np.float64)
        return interp3(t, self.t_s, self.position_m), interp3(t, self.t_s, self.velocity_mps)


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
    check_series('estimate', t, p, v)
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
    ep, ev = interp3(grid, t, p), interp3(grid, t, v)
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
    check_series('estimate', t, p, v)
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
    check_series('dead_reckoning_errors', t, a)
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
            ep = np.linalg.norm(interp3(th, seg_t, pos) - tp, axis=-1)
            ev = np.linalg.norm(interp3(th, seg_t, vel) - tv, axis=-1)
            ep[:, ~ok] = np.nan
            ev[:, ~ok] = np.nan
            perr[name].append(ep)
            verr[name].append(ev)
    result: dict[str, list[dict[str, float]]] = {}
    for name in estimators:
        if not perr[name]:
            # no window fits (data shorter than every horizon): one empty row per batch
            # member, as many as the estimator returns for any segment
            pos = estimators[name](t[:2], a[:2], np.zeros(3), np.zeros(3))[0]
            n_batch = pos.reshape(-1, 2, 3).shape[0]
            result[name] = [{f'h{h:g}_windows': 0.0 for h in hs} for _ in range(n_batch)]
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
    check_series('boundedness', t, p, v)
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
