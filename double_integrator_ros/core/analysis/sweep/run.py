"""The sweep itself: simulate the lanes of a :class:`~.grid.LanePlan`, fit them, one result.

:func:`run_sweep` simulates every lane in one batched
:func:`~double_integrator_ros.core.kernels.run_lanes` call per chunk of lanes and fits it;
:func:`fit_records` fits records that were measured elsewhere (the sweep node's) with the
very same fits.  Both go through :class:`LaneFits` and :func:`sweep_result`, so the
offline and the end-to-end sweep share one start/settle/fit path.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from ... import kernels
from ...errors import ConfigError
from ...params import IntegratorParams
from .. import analytic
from .fit import fit_lanes, fit_window
from .grid import LanePlan, SweepOptions
from .result import SweepResult

FloatArray = npt.NDArray[np.float64]

_FIELDS = ('gain_db', 'phase_deg', 'thd', 'r2', 'resid_rms', 'offset', 'tr_db', 'tr_deg')


class LaneFits:
    """The fit arrays of every lane of a plan, NaN (``n_fit`` 0) until a lane is fitted."""

    def __init__(self, lanes: LanePlan) -> None:
        self.lanes = lanes
        n = lanes.n_lanes
        self.values = {k: np.full((n, 3), np.nan) for k in _FIELDS}
        self.n_fit = np.zeros((n, 3), dtype=np.int64)
        self.harmonic_amp = np.full((n, 3, lanes.options.harmonics), np.nan)

    def fit(self, sel: slice | npt.NDArray[np.int64], y: FloatArray) -> None:
        """Fit the lanes ``sel`` from their records ``y`` (len(sel), N, 3) on ``times_s``.

        Each lane's fit starts after its settling (``lanes.settle``); ``steady`` then fits
        whole periods from there.
        """
        lp = self.lanes
        opt = lp.options
        t = lp.times_s
        f = lp.lane_freq[sel]
        i0 = lp.settle[sel]
        if opt.estimator == 'steady':
            i0 = fit_window(t, f, i0, opt.dt_s, True)
        fit = fit_lanes(t, y, f, lp.lane_amp[sel], np.zeros(len(f)), i0, opt.estimator,
                        opt.harmonics, opt.trend, opt.dt_s)
        for k in _FIELDS:
            self.values[k][sel] = fit[k]
        self.n_fit[sel] = fit['n_fit']
        self.harmonic_amp[sel] = fit['harmonic_amp']


def sweep_result(fits: LaneFits) -> SweepResult:
    """The :class:`SweepResult` of fitted lanes, with the analytic columns of linear sets."""
    lp = fits.lanes
    opt = lp.options
    shape = lp.shape + (3,)
    ana_g = np.full(shape, np.nan)
    ana_p = np.full(shape, np.nan)
    c_g = np.full(shape, np.nan)
    c_p = np.full(shape, np.nan)
    for ip, p in enumerate(lp.params):
        if p.is_linear:
            g, ph = analytic.gain_phase(analytic.discrete_response(
                p, lp.freq_hz, opt.dt_s, opt.method, opt.max_step))
            ana_g[ip], ana_p[ip] = g[None], ph[None]
            g, ph = analytic.gain_phase(analytic.continuous_response(p, lp.freq_hz))
            c_g[ip], c_p[ip] = g[None], ph[None]

    def rs(x: np.ndarray) -> np.ndarray:
        return x.reshape(lp.shape + x.shape[1:])

    v = fits.values
    return SweepResult(
        params=lp.params, amplitudes=lp.amplitudes, freq_hz=lp.freq_hz, method=opt.method,
        estimator=opt.estimator, dt_s=opt.dt_s, n_samples=opt.n_samples,
        max_step=opt.max_step, start=lp.start, gain_db=rs(v['gain_db']),
        phase_deg=rs(v['phase_deg']), thd=rs(v['thd']), r2=rs(v['r2']),
        resid_rms=rs(v['resid_rms']), offset=rs(v['offset']), n_fit=rs(fits.n_fit),
        transient_db=rs(v['tr_db']), transient_deg=rs(v['tr_deg']), analytic_gain_db=ana_g,
        analytic_phase_deg=ana_p, eq12_gain_db=c_g, eq12_phase_deg=c_p,
        harmonic_amp=rs(fits.harmonic_amp))


def fit_records(lanes: LanePlan, records: npt.ArrayLike,
                valid: npt.ArrayLike | None = None) -> SweepResult:
    """Fit measured records of the lanes of ``lanes`` exactly as :func:`run_sweep` fits.

    Parameters
    ----------
    lanes
        The plan the records follow (each lane began from ``lanes.x0`` at ``t = 0``).
    records
        ``(L, N, 3)`` states ``[x1, x2, x3]`` of each lane, sample k at ``times_s[k]``.
    valid
        ``(L,)`` booleans; lanes marked False (lost samples) get NaN everywhere and are
        never fitted.

    Returns
    -------
    SweepResult
        With the same records as the simulation, identical to :func:`run_sweep`'s.
    """
    y = np.ascontiguousarray(records, dtype=np.float64)
    n_lanes, n = lanes.n_lanes, lanes.options.n_samples
    if y.shape != (n_lanes, n, 3):
        msg = f'records must have shape ({n_lanes}, {n}, 3), got {y.shape}'
        raise ConfigError(msg)
    ok = (np.ones(n_lanes, dtype=np.bool_) if valid is None
          else np.asarray(valid, dtype=np.bool_).reshape(n_lanes))
    sel = np.flatnonzero(ok)
    if sel.size and not np.all(np.isfinite(y[sel])):
        msg = 'records of valid frequencies must be finite'
        raise ConfigError(msg)
    fits = LaneFits(lanes)
    if sel.size:
        fits.fit(sel, np.ascontiguousarray(y[sel]))
    return sweep_result(fits)


def run_sweep(params_list: IntegratorParams | Sequence[IntegratorParams],
              amplitudes: npt.ArrayLike, freqs_hz: str | npt.ArrayLike,
              options: SweepOptions | None = None, **fields: Any) -> SweepResult:
    """Frequency sweep: every (parameter set, amplitude, frequency) in one batched run.

    Parameters
    ----------
    params_list
        One or more parameter sets (P).
    amplitudes
        Input amplitudes A_m (A values, input unit, > 0).
    freqs_hz
        Frequency grid (F values, Hz) or a spec for :func:`~.grid.parse_freq_grid`.
    options
        The settings (:class:`~.grid.SweepOptions`; default ``SweepOptions()``).
    **fields
        Fields of :class:`~.grid.SweepOptions` that replace those of ``options``
        (``run_sweep(p, [1.0], f, method='euler')``).

    Returns
    -------
    SweepResult
        Arrays of shape ``(P, A, F, 3)``.
    """
    opt = dataclasses.replace(options or SweepOptions(), **fields)
    lp = LanePlan.build(params_list, amplitudes, freqs_hz, opt)
    nyq = 0.5 / opt.dt_s
    if np.any(lp.freq_hz >= nyq):
        msg = (f'frequency {float(lp.freq_hz[lp.freq_hz >= nyq][0])!r} Hz is at or above the '
               f'Nyquist frequency {nyq!r} Hz of dt_s={opt.dt_s!r}')
        warnings.warn(msg, RuntimeWarning, stacklevel=2)
    n = opt.n_samples
    n_lanes = lp.n_lanes
    table = lp.table
    t = lp.times_s
    dts = np.full(n, opt.dt_s)
    chunk = max(1, int(opt.max_chunk_mb * 1e6 // (n * 8 * 4)))
    fits = LaneFits(lp)
    for c0 in range(0, n_lanes, chunk):
        c1 = min(n_lanes, c0 + chunk)
        sl = slice(c0, c1)
        w = 2.0 * np.pi * lp.lane_freq[sl]
        a = np.ascontiguousarray(lp.lane_amp[sl, None] * np.sin(w[:, None] * t[None, :]))
        out = np.empty((c1 - c0, n, 3))
        kernels.run_lanes(table, np.ascontiguousarray(lp.lane_param[sl]), dts, a,
                          np.ascontiguousarray(lp.x0[sl]), lp.method_code, opt.max_step, out)
        del a
        fits.fit(sl, out)
        del out
        if opt.progress is not None:
            opt.progress(c1 - c0)
    return sweep_result(fits)
