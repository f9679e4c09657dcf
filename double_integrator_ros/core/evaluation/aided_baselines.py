"""Baselines of aided navigation without the IMU, or with the IMU and no aiding in outages.

What an aided estimate is compared against on the same references and outages (ROS-free;
numpy and scipy, through :mod:`.baselines`); each gives its position and velocity at the
IMU-sample stamps, NaN where it has none:

* :func:`gnss_held` - the references alone, each axis holding its last row that has arrived
  (``stamp_ns <= t``: causal, what a user without an IMU has);
* :func:`gnss_interpolated` - the references alone, linearly interpolated between the rows'
  measurement times (``time_ns``; non-causal, across an outage too: the best a position
  source can do without an IMU);
* :func:`naive_from_aided` - inside each outage, naive (trapezoid) double integration of
  the world acceleration from a given estimate's state at the outage's first sample; the
  estimate itself elsewhere (the "free inertial" bridging of INS/GNSS outage tables).

The loosely coupled Kalman filter is :mod:`.kalman_baseline`.  Position rows give the
position; velocity rows (``Kind.VELOCITY``, world frame) the velocity; ``VELOCITY_BODY``
rows need an attitude and are not used.  Pass ``meas.of_source(SourceId.GNSS)`` (and the
GNSS velocity source) for "GNSS alone".
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ..aiding.measurements import Kind, Measurements
from ..arrays import as_vectors
from .baselines import naive_integration
from .outages import OutageWindows, check_stamps

__all__ = ['Track', 'gnss_held', 'gnss_interpolated', 'naive_from_aided']

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class Track(NamedTuple):
    """A baseline's world-frame estimate at the IMU-sample stamps, ``(N, 3)`` each."""

    position_m: FloatArray
    velocity_mps: FloatArray


def _axis_rows(meas: Measurements, kind: Kind, axis: int,
               stamp: bool) -> tuple[IntArray, FloatArray]:
    """Stamps (or measurement times) and values of the rows of ``kind`` measuring ``axis``.

    Sorted by that time (stable); of rows with equal times the last one is kept.
    """
    m = (meas.kind == int(kind)) & meas.measured[:, axis]
    t = (meas.stamp_ns if stamp else meas.time_ns)[m]
    val = meas.value[m, axis]
    order = np.argsort(t, kind='stable')
    t, val = t[order], val[order]
    last = np.r_[t[1:] != t[:-1], True] if t.size else np.zeros(0, dtype=np.bool_)
    return t[last], val[last]


def _held(t: IntArray, tm: IntArray, val: FloatArray) -> FloatArray:
    i = np.searchsorted(tm, t, side='right') - 1
    return np.where(i >= 0, val[np.maximum(i, 0)] if val.size else np.nan, np.nan)


def gnss_held(t_ns: npt.ArrayLike, meas: Measurements) -> Track:
    """Each axis holds the last row that has arrived by each IMU stamp (``stamp_ns <= t``).

    Position from the position rows, velocity from the velocity rows, per axis (a row that
    does not measure an axis leaves its held value); NaN before an axis's first row.
    """
    t = check_stamps('gnss_held t_ns', t_ns)
    out = (np.full((t.size, 3), np.nan), np.full((t.size, 3), np.nan))
    for kind, arr in zip((Kind.POSITION, Kind.VELOCITY), out, strict=True):
        for i in range(3):
            arr[:, i] = _held(t, *_axis_rows(meas, kind, i, stamp=True))
    return Track(*out)


def _interp(t: IntArray, tm: IntArray, val: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Linear interpolation and its slope (per s) at ``t``; NaN outside ``[tm[0], tm[-1]]``."""
    nan = np.full(t.size, np.nan)
    if tm.size == 0:
        return nan, nan.copy()
    x = (t - tm[0]).astype(np.float64) * 1e-9
    xp = (tm - tm[0]).astype(np.float64) * 1e-9
    inside = (t >= tm[0]) & (t <= tm[-1])
    y = np.where(inside, np.interp(x, xp, val), np.nan)
    if tm.size < 2:
        return y, nan
    seg = np.clip(np.searchsorted(xp, x, side='right') - 1, 0, tm.size - 2)
    slope = np.diff(val)[seg] / np.diff(xp)[seg]
    return y, np.where(inside, slope, np.nan)


def gnss_interpolated(t_ns: npt.ArrayLike, meas: Measurements) -> Track:
    """Each axis linearly interpolated between the rows' measurement times (``time_ns``).

    Position from the position rows; velocity from the velocity rows where an axis has any,
    else the slope of the interpolated position. NaN outside an axis's first and last row.
    """
    t = check_stamps('gnss_interpolated t_ns', t_ns)
    p = np.full((t.size, 3), np.nan)
    v = np.full((t.size, 3), np.nan)
    for i in range(3):
        p[:, i], slope = _interp(t, *_axis_rows(meas, Kind.POSITION, i, stamp=False))
        tv, vv = _axis_rows(meas, Kind.VELOCITY, i, stamp=False)
        v[:, i] = _interp(t, tv, vv)[0] if tv.size else slope
    return Track(p, v)


def naive_from_aided(t_ns: npt.ArrayLike, accel_mps2: npt.ArrayLike,
                     position_m: npt.ArrayLike, velocity_mps: npt.ArrayLike,
                     windows: OutageWindows) -> Track:
    """Naive double integration inside each outage, restarted from an aided estimate.

    Inside each window (complete or not) the samples ``k0..k1`` it holds are integrated by
    the trapezoid rule (:func:`.baselines.naive_integration`) from the estimate's position
    and velocity at ``k0``, its first sample (the last state the aiding shaped: rows
    measured at or after the window's start are dropped); every other sample is the
    estimate.

    Parameters
    ----------
    t_ns
        ``(N,)`` int64 IMU-sample stamps, ns.
    accel_mps2
        ``(N, 3)`` gravity-removed world acceleration, m/s^2 (finite).
    position_m, velocity_mps
        ``(N, 3)`` the aided estimate (the Kalman baseline's, the observer's).
    windows
        The outages.
    """
    t = check_stamps('naive_from_aided t_ns', t_ns)
    n = t.size
    a = as_vectors('accel_mps2', accel_mps2, n, finite=True)
    p = as_vectors('position_m', position_m, n).copy()
    v = as_vectors('velocity_mps', velocity_mps, n).copy()
    win = windows.index_of(t)
    ts = (t - t[0]).astype(np.float64) * 1e-9
    for w in np.unique(win[win >= 0]):
        k = np.flatnonzero(win == w)
        if k.size < 2:
            continue
        p[k], v[k] = naive_integration(ts[k], a[k], p0=p[k[0]], v0=v[k[0]])
    return Track(p, v)
