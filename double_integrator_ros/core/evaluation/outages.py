"""Aiding outages: when the references are dropped, and how an estimate bridges them.

The protocol of INS/GNSS evaluations (NaveGo's GNSS-outage test, the outage tables of the
loosely coupled INS/GNSS literature): the whole bag is run with its references, except
inside outage windows, where every reference row is removed; the score is the drift the
estimate accumulates by the end of each outage, against ground truth, beside how well it
follows the truth while aided. ``docs/evaluation_aided.md`` gives the formulae.

* :class:`OutageSpec` - ``DURATION:PERIOD[:START]`` in s: outages of ``DURATION``, the first
  ``START`` (default ``PERIOD``) after the first IMU stamp, then one every ``PERIOD``;
* :class:`OutageWindows` - the ``(K, 2)`` int64 ns windows ``[start, end)`` of one bag, each
  flagged complete or cut by the end of the bag (cut: dropped from the aiding, not scored);
* :func:`drop_in_windows` - the reference rows measured (``time_ns``) outside every window;
* :func:`score_outages` - :class:`OutageScore`, the outage drift and the aided accuracy of
  one estimate (one ``metrics.json`` ``evaluation.outages.rows[]`` entry).

Horizontal is the world x, y plane, vertical the z axis (ENU and NED alike).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ..aiding.measurements import Measurements
from ..arrays import as_vectors
from ..errors import ConfigError, InputError
from ..params import Range, check_range
from .consistency import normalised_errors

__all__ = ['DEFAULT_SETTLE_S', 'Dropped', 'OutageScore', 'OutageSpec', 'OutageWindows',
           'check_stamps', 'drop_in_windows', 'score_outages']

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Samples earlier than this after the first one are left out of the aided metrics, s.
DEFAULT_SETTLE_S = 5.0
#: Longest accepted duration, period or start of an outage spec, s (about 11.6 days).
_MAX_S = 1e6


def check_stamps(name: str, t_ns: npt.ArrayLike) -> IntArray:
    """``t_ns`` as a 1-D int64 array of >= 1 strictly increasing stamps, or an InputError."""
    t = np.ascontiguousarray(t_ns)
    if t.ndim != 1 or t.size < 1 or not np.issubdtype(t.dtype, np.integer):
        msg = f'{name} must be a 1-D integer array of >= 1 stamps (ns), got {t.dtype} {t.shape}'
        raise InputError(msg)
    t = t.astype(np.int64, copy=False)
    step = np.diff(t)
    if np.any(step <= 0):
        bad = int(np.flatnonzero(step <= 0)[0]) + 1
        msg = f'{name} must be strictly increasing, got {name}[{bad}]={int(t[bad])}'
        raise InputError(msg)
    return t


@dataclass(frozen=True)
class OutageSpec:
    """Outages of ``duration_s`` every ``period_s``, the first ``start_s`` after the bag's start.

    ``duration_s`` > 0, ``period_s`` >= ``duration_s`` (equal: one outage from ``start_s`` to
    the end), ``start_s`` >= 0 (``None``: ``period_s``).
    """

    duration_s: float
    period_s: float
    start_s: float | None = None

    def __post_init__(self) -> None:
        """Range checks (ConfigError naming the field and the value)."""
        d = check_range('outage duration', self.duration_s, Range(0.0, _MAX_S, unit='s'))
        p = check_range('outage period', self.period_s, Range(0.0, _MAX_S, unit='s'))
        if p < d:
            msg = f'outage period must be >= the duration {d:g} s, got {self.period_s!r}'
            raise ConfigError(msg)
        s = p if self.start_s is None else check_range(
            'outage start', self.start_s, Range(0.0, _MAX_S, True, 's'))
        object.__setattr__(self, 'duration_s', d)
        object.__setattr__(self, 'period_s', p)
        object.__setattr__(self, 'start_s', s)

    @classmethod
    def parse(cls, text: str) -> OutageSpec:
        """``'DURATION:PERIOD[:START]'`` in s, e.g. ``'10:20:15'`` (15-25 s, 35-45 s, ...)."""
        parts = str(text).split(':')
        try:
            if len(parts) not in (2, 3):
                raise ValueError('two or three fields')
            values = [float(x) for x in parts]
            return cls(*values)
        except (ValueError, ConfigError) as err:
            msg = f'outage spec {text!r} (DURATION:PERIOD[:START] in s): {err}'
            raise ConfigError(msg) from err

    def windows(self, t0_ns: int, t_end_ns: int) -> OutageWindows:
        """The windows of a bag whose IMU stamps span ``[t0_ns, t_end_ns]``.

        Every window that starts before ``t_end_ns`` is listed (all of them are dropped from
        the aiding); the ones that also end by ``t_end_ns`` are flagged complete (scored).
        """
        t0, t1 = int(t0_ns), int(t_end_ns)
        if t1 < t0:
            msg = f'outage windows: t_end_ns must be >= t0_ns={t0}, got {t1}'
            raise InputError(msg)
        start = float(self.start_s)  # type: ignore[arg-type]  # set by __post_init__
        count = max(0, math.ceil(((t1 - t0) * 1e-9 - start) / self.period_s)) + 1
        offsets = start + self.period_s * np.arange(count)
        starts = t0 + np.round(offsets * 1e9).astype(np.int64)
        ends = t0 + np.round((offsets + self.duration_s) * 1e9).astype(np.int64)
        keep = starts < t1
        ns = np.stack([starts[keep], ends[keep]], axis=1)
        return OutageWindows(ns, ns[:, 1] <= t1)

    def describe(self) -> str:
        """The spec as parse() reads it."""
        return f'{self.duration_s:g}:{self.period_s:g}:{self.start_s:g}'


@dataclass(frozen=True)
class OutageWindows:
    """Outage windows ``[start, end)`` in ns, sorted and disjoint.

    Attributes
    ----------
    ns
        ``(K, 2)`` int64: start and end stamp of each window, ns (the bag's clock).
    complete
        ``(K,)`` bool: the window ends inside the bag (scored); False: cut by the end of the
        bag (its rows are dropped all the same, its drift is not scored).
    """

    ns: IntArray
    complete: npt.NDArray[np.bool_]

    def __post_init__(self) -> None:
        """Shapes, order and disjointness (InputError naming the window)."""
        ns = np.ascontiguousarray(self.ns, dtype=np.int64).reshape(-1, 2)
        done = np.ascontiguousarray(self.complete, dtype=np.bool_)
        if done.shape != (ns.shape[0],):
            msg = f'OutageWindows.complete must have shape ({ns.shape[0]},), got {done.shape}'
            raise InputError(msg)
        bad = np.flatnonzero((ns[:, 1] <= ns[:, 0])
                             | np.r_[False, ns[1:, 0] < ns[:-1, 1]])
        if bad.size:
            i = int(bad[0])
            msg = (f'outage window {i} [{ns[i, 0]}, {ns[i, 1]}) ns must be non-empty and after '
                   f'the previous one')
            raise InputError(msg)
        object.__setattr__(self, 'ns', ns)
        object.__setattr__(self, 'complete', done)

    def __len__(self) -> int:
        """Number of windows (complete or not)."""
        return int(self.ns.shape[0])

    def index_of(self, t_ns: npt.ArrayLike) -> IntArray:
        """For each stamp, the index of the window holding it, -1 outside every window."""
        t = np.asarray(t_ns, dtype=np.int64)
        i = np.searchsorted(self.ns[:, 0], t, side='right') - 1
        inside = (i >= 0) & (t < self.ns[np.maximum(i, 0), 1]) if len(self) else i >= 0
        return np.where(inside, i, -1).astype(np.int64)

    def contains(self, t_ns: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """For each stamp, whether it lies inside a window."""
        return self.index_of(t_ns) >= 0


class Dropped(NamedTuple):
    """:func:`drop_in_windows`: the rows kept and how many were removed."""

    measurements: Measurements
    dropped: int


def drop_in_windows(meas: Measurements, windows: OutageWindows) -> Dropped:
    """The rows of ``meas`` measured outside every window (``time_ns`` decides, not the stamp).

    A row measured inside an outage is gone even if its message would arrive after it
    (``stamp_ns`` past the window's end): a receiver without signal measures nothing.
    """
    inside = windows.contains(meas.time_ns)
    return Dropped(meas.select(~inside), int(np.count_nonzero(inside)))


def _j(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


@dataclass(frozen=True)
class OutageScore:
    """:func:`score_outages` of one estimate (m, m/s; NaN where nothing could be scored).

    Attributes
    ----------
    end_drift_h_median_m, end_drift_h_p95_m, end_drift_v_median_m, end_drift_v_p95_m
        Median and 95th percentile over the scored windows of the horizontal (x, y) norm and
        the vertical (|z|) position error at the last IMU sample inside each window.
    count
        Complete windows scored (a window with no sample inside, or whose last sample's
        estimate is not finite, is not).
    end_drift_h_m, end_drift_v_m
        Those errors per scored window, in window order.
    aided_position_h_rms_m, aided_position_v_rms_m, aided_velocity_h_rms_mps
        RMS over the samples outside every window (after the settling time) of the
        horizontal position error norm, the vertical one and the horizontal velocity one.
    aided_samples
        Samples in the aided RMS of the position.
    position_2sigma_fraction_outages
        With a variance: fraction of the samples inside the scored windows whose position
        error is within 2 sigma on x, y, z, and ``..._overall`` the mean of the three
        (a consistent covariance gives 0.9545); None without a variance.
    position_nees_per_dof_outages
        Mean e^2 / sigma^2 per axis over those samples (1 when consistent); None without.
    """

    end_drift_h_median_m: float
    end_drift_h_p95_m: float
    end_drift_v_median_m: float
    end_drift_v_p95_m: float
    count: int
    end_drift_h_m: tuple[float, ...]
    end_drift_v_m: tuple[float, ...]
    aided_position_h_rms_m: float
    aided_position_v_rms_m: float
    aided_velocity_h_rms_mps: float
    aided_samples: int
    position_2sigma_fraction_outages: tuple[float, float, float] | None = None
    position_nees_per_dof_outages: tuple[float, float, float] | None = None

    @property
    def position_2sigma_fraction_outages_overall(self) -> float | None:
        """Mean of the per-axis fractions inside 2 sigma (None without a variance)."""
        f = self.position_2sigma_fraction_outages
        return None if f is None else float(np.mean(f))

    def to_json(self) -> dict[str, object]:
        """The ``metrics`` of an ``evaluation.outages.rows[]`` entry (NaN: None)."""
        out: dict[str, object] = {
            'end_drift_h_median_m': _j(self.end_drift_h_median_m),
            'end_drift_h_p95_m': _j(self.end_drift_h_p95_m),
            'end_drift_v_median_m': _j(self.end_drift_v_median_m),
            'end_drift_v_p95_m': _j(self.end_drift_v_p95_m),
            'count': self.count,
            'end_drift_h_m': [_j(v) for v in self.end_drift_h_m],
            'end_drift_v_m': [_j(v) for v in self.end_drift_v_m],
            'aided_position_h_rms_m': _j(self.aided_position_h_rms_m),
            'aided_position_v_rms_m': _j(self.aided_position_v_rms_m),
            'aided_velocity_h_rms_mps': _j(self.aided_velocity_h_rms_mps),
            'aided_samples': self.aided_samples}
        f, nees = self.position_2sigma_fraction_outages, self.position_nees_per_dof_outages
        if f is not None:
            out['position_2sigma_fraction_outages'] = [_j(v) for v in f]
            out['position_2sigma_fraction_outages_overall'] = _j(
                self.position_2sigma_fraction_outages_overall or math.nan)
        if nees is not None:
            out['position_nees_per_dof_outages'] = [_j(v) for v in nees]
        return out


def _rms(x: FloatArray) -> float:
    return float(np.sqrt(np.mean(x))) if x.size else math.nan


def _pct(x: FloatArray, q: float) -> float:
    return float(np.percentile(x, q)) if x.size else math.nan


def score_outages(t_ns: npt.ArrayLike, position_m: npt.ArrayLike, velocity_mps: npt.ArrayLike,
                  truth_position_m: npt.ArrayLike, truth_velocity_mps: npt.ArrayLike,
                  windows: OutageWindows, *,
                  position_variance_m2: npt.ArrayLike | None = None,
                  settle_s: float = DEFAULT_SETTLE_S) -> OutageScore:
    """Outage drift and aided accuracy of one estimate against the truth (module doc).

    Parameters
    ----------
    t_ns
        ``(N,)`` int64 IMU-sample stamps, strictly increasing, ns.
    position_m, velocity_mps
        ``(N, 3)`` the estimate in the world frame; NaN where it has none (a baseline before
        its first fix): such samples are left out.
    truth_position_m, truth_velocity_mps
        ``(N, 3)`` the truth interpolated at ``t_ns``, finite.
    windows
        The outages that were applied to the aiding; only the complete ones are scored.
    position_variance_m2
        ``(N, 3)`` (or ``(N,)``) per-axis position variance of the estimate, optional.
    settle_s
        Aided samples earlier than this after ``t_ns[0]`` are left out, s (>= 0).
    """
    t = check_stamps('score_outages t_ns', t_ns)
    n = t.size
    p = as_vectors('position_m', position_m, n)
    v = as_vectors('velocity_mps', velocity_mps, n)
    tp = as_vectors('truth_position_m', truth_position_m, n, finite=True)
    tv = as_vectors('truth_velocity_mps', truth_velocity_mps, n, finite=True)
    settle = check_range('settle_s', settle_s, Range(0.0, _MAX_S, True, 's'))
    ep, ev = p - tp, v - tv
    eh2 = ep[:, 0] ** 2 + ep[:, 1] ** 2
    ok_p = np.all(np.isfinite(ep), axis=1)
    win = windows.index_of(t)
    last = np.full(len(windows), -1, dtype=np.int64)
    inside = win >= 0
    np.maximum.at(last, win[inside], np.flatnonzero(inside))
    scored = [int(k) for k in last[windows.complete] if k >= 0 and ok_p[k]]
    dh = np.sqrt(eh2[scored])
    dv = np.abs(ep[scored, 2])
    aided = ~inside & (t - t[0] >= round(settle * 1e9))
    ap = aided & ok_p
    evh2 = ev[:, 0] ** 2 + ev[:, 1] ** 2
    av = aided & np.isfinite(evh2)
    frac = nees = None
    if position_variance_m2 is not None:
        var = np.asarray(position_variance_m2, dtype=np.float64)
        if var.shape not in ((n,), (n, 3)):
            msg = f'position_variance_m2 must have shape ({n},) or ({n}, 3), got {var.shape}'
            raise InputError(msg)
        var = np.broadcast_to(var.reshape(n, -1), (n, 3))
        complete = (windows.complete[np.maximum(win, 0)] if len(windows)
                    else np.zeros(n, dtype=np.bool_))
        in_scored = inside & complete & ok_p
        in_scored &= np.all(np.isfinite(var), axis=1)
        if in_scored.any():
            c = normalised_errors(ep[in_scored], var[in_scored])
            frac, nees = c.inside_2sigma, c.nees_per_dof
    return OutageScore(
        end_drift_h_median_m=_pct(dh, 50.0), end_drift_h_p95_m=_pct(dh, 95.0),
        end_drift_v_median_m=_pct(dv, 50.0), end_drift_v_p95_m=_pct(dv, 95.0),
        count=len(scored), end_drift_h_m=tuple(float(x) for x in dh),
        end_drift_v_m=tuple(float(x) for x in dv),
        aided_position_h_rms_m=_rms(eh2[ap]), aided_position_v_rms_m=_rms(ep[ap, 2] ** 2),
        aided_velocity_h_rms_mps=_rms(evh2[av]), aided_samples=int(np.count_nonzero(ap)),
        position_2sigma_fraction_outages=frac, position_nees_per_dof_outages=nees)
