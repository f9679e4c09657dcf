"""Checks and interpolation of sampled 3-D series (ROS-free; numpy only).

A series is sample times ``t_s`` (N,) in s and values of shape ``batch + (N, 3)`` (time on
axis -2, the three world axes last), as the baselines and the metrics use them.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..errors import InputError

FloatArray = npt.NDArray[np.float64]


def check_series(what: str, t: FloatArray, *arrays: FloatArray) -> None:
    """Check a series at a public entry point; raise :class:`InputError` naming ``what``.

    ``t`` must be 1-D with >= 2 finite, strictly increasing times; every array must have
    shape ``(..., t.size, 3)`` and finite values.
    """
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


def interp3(t: FloatArray, tp: FloatArray, yp: FloatArray) -> FloatArray:
    """Interpolate ``yp`` (batch + (n, 3)) from times ``tp`` to ``t`` along axis -2."""
    flat = yp.reshape(-1, tp.size, 3)
    out = np.empty((flat.shape[0], t.size, 3))
    for b in range(flat.shape[0]):
        for i in range(3):
            out[b, :, i] = np.interp(t, tp, flat[b, :, i])
    return out.reshape(yp.shape[:-2] + (t.size, 3))
