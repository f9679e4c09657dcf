"""Frozen results of the sweep: sine fits, Bode curves, whole sweeps, and their rows.

:class:`FitResult` is one batch of sine fits (:func:`~.fit.fit_sine`); :class:`SweepResult`
a whole sweep with arrays of shape ``(P, A, F, 3)``; :class:`Curve` one Bode curve of it.
:meth:`SweepResult.to_rows` gives one dict per (parameter set, amplitude, frequency,
signal) with the keys :data:`CSV_COLUMNS`; writing them to a file is the I/O side's job
(:func:`double_integrator_ros.csvio.write_sweep_csv`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ...errors import ConfigError
from ...params import IntegratorParams
from ..analytic import SIGNALS

FloatArray = npt.NDArray[np.float64]

#: Keys of :meth:`SweepResult.to_rows` (the columns of the sweep CSV), in order.
CSV_COLUMNS: tuple[str, ...] = (
    'alpha3', 'epsilon', 'amplitude', 'k1', 'k2', 'k3', 'method', 'estimator', 'freq_hz',
    'signal', 'gain_db', 'phase_deg', 'thd', 'r2', 'resid_rms', 'gain_rel_db',
    'phase_rel_deg', 'transient_db', 'transient_deg', 'offset', 'n_fit', 'dt_s',
    'max_step', 'start', 'analytic_gain_db', 'analytic_phase_deg', 'eq12_gain_db',
    'eq12_phase_deg')
#: Ideal phase (deg) of each signal: x1 ~ 1/s^2, x2 ~ 1/s, x3 ~ 1.
IDEAL_PHASE_DEG: FloatArray = np.array([-180.0, -90.0, 0.0])


def wrap_deg(phase: npt.ArrayLike) -> FloatArray:
    """Wrap angles in degrees to (-180, 180]."""
    p = np.asarray(phase, dtype=np.float64)
    return 180.0 - np.mod(180.0 - p, 360.0)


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
    """Result of a sweep (``run_sweep``, ``fit_records``); arrays have shape ``(P, A, F, 3)``.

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

    def to_rows(self) -> list[dict[str, Any]]:
        """One dict per (parameter set, amplitude, frequency, signal), keys CSV_COLUMNS.

        In the order of the arrays (parameter set, amplitude, frequency, signal); floats
        are Python floats, so a writer can store them exactly (``repr``).
        """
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
