"""Baseline double integrations of a world acceleration, to compare the integrators with.

Pure numpy/scipy/numba (no ROS import).  Both take the gravity-removed world acceleration
the pipeline feeds its integrators:

* :func:`naive_integration` - trapezoidal double integration, no drift handling;
* :func:`highpass_integration` - the usual practical fix: a causal first-order high-pass
  filter (cut-off ``fc``) on the acceleration, after the first integration and after the
  second one (three identical RC stages, each ``y[k] = c (y[k-1] + u[k] - u[k-1])`` with
  ``c = tau / (tau + dt[k])``, ``tau = 1 / (2 pi fc)``, so unequal steps are handled).

The trapezoid integrals are :func:`scipy.integrate.cumulative_trapezoid`; only the RC
stage, a recursion over time-varying steps that scipy's filters do not take, is compiled.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
import numpy.typing as npt
from scipy.integrate import cumulative_trapezoid

from ..errors import ConfigError
from .timeseries import FloatArray, check_series

DEFAULT_HIGHPASS_HZ = 0.1


def _cumtrapz(t: FloatArray, y: FloatArray) -> FloatArray:
    """Cumulative trapezoid along axis -2 (time), starting at 0."""
    return cumulative_trapezoid(y, t, axis=-2, initial=0)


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
    check_series('naive_integration', t, a)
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
    ``cutoff_hz`` > 0; the other arguments and the result as :func:`naive_integration`.
    """
    fc = float(cutoff_hz)
    if not (math.isfinite(fc) and fc > 0.0):
        msg = f'cutoff_hz must be a finite number > 0 Hz, got {cutoff_hz!r}'
        raise ConfigError(msg)
    t = np.asarray(t_s, dtype=np.float64)
    a = np.ascontiguousarray(accel_mps2, dtype=np.float64)
    check_series('highpass_integration', t, a)
    p0_ = np.zeros(3) if p0 is None else np.asarray(p0, dtype=np.float64)
    v0_ = np.zeros(3) if v0 is None else np.asarray(v0, dtype=np.float64)
    tau = 1.0 / (2.0 * math.pi * fc)
    zero = np.zeros(3)
    a_hp = _rc_highpass(t, a, tau, zero)
    v = _rc_highpass(t, _cumtrapz(t, a_hp), tau, v0_)
    p = _rc_highpass(t, _cumtrapz(t, v), tau, zero) + p0_
    return p, v
