"""The frozen result of the orbit estimator: :class:`OrbitSweep`, its rows and sweep view.

Arrays are ``(P, A, F, 3)`` (parameter set, amplitude, frequency, signal x1..x3) or
``(P, A, F)`` per lane.  :meth:`OrbitSweep.to_rows` gives the rows of ``orbit.csv`` (and of
the ``figures`` converged CSVs) with the keys :data:`ORBIT_COLUMNS`;
:meth:`OrbitSweep.to_sweep_result` the same numbers as a
:class:`~.result.SweepResult`, for the sweep CSV and the Bode plots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ...params import IntegratorParams
from .. import analytic
from .result import IDEAL_PHASE_DEG, SweepResult, wrap_deg

if TYPE_CHECKING:
    from .orbit import OrbitOptions

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Keys of :meth:`OrbitSweep.to_rows`, in order.
ORBIT_COLUMNS: tuple[str, ...] = (
    'alpha3', 'epsilon', 'amplitude', 'k1', 'k2', 'k3', 'method', 'estimator', 'freq_hz',
    'signal', 'gain_db', 'phase_deg', 'gain_rel_db', 'phase_rel_deg', 'thd', 'check_db',
    'check_deg', 'halving_db', 'halving_deg', 'samples_per_period', 'floquet_max',
    'eq12_gain_db', 'eq12_phase_deg')
#: ``method`` of the rows: the implicit method's periodic orbit, extrapolated to h -> 0.
ORBIT_METHOD = 'implicit-orbit'


@dataclass(frozen=True)
class OrbitSweep:
    """Periodic steady states of a sweep, Richardson-extrapolated to h -> 0.

    Attributes
    ----------
    params, amplitudes, freq_hz, options
        The swept sets (P), amplitudes (A), frequencies (F, Hz) and the settings.
    harmonic
        ``(P, A, F, 3)`` complex first harmonic relative to the input (``X/A``: gain
        ``|X/A|``, phase ``angle``); its dB/deg views are ``gain_db``/``phase_deg``.
    check_db, check_deg
        The estimate's move on the last refinement (its convergence evidence).
    halving_db, halving_deg
        The plain (un-extrapolated) change of the harmonic on the last halving of h.
    thd, r2, resid_rms, offset, harmonic_amp
        Of the finest level's period of samples (THD of harmonics 2..H over the
        fundamental; ``harmonic_amp`` ``(P, A, F, 3, H)``).
    samples_per_period, periods, steps
        ``(P, A, F)``: N of the finest level, period maps and implicit steps simulated.
    floquet_max
        ``(P, A, F)`` largest modulus of the orbit's Floquet multipliers (eigenvalues of
        the monodromy matrix) at the finest level: above 1 the orbit is unstable.
    x0
        ``(P, A, F, 3)`` the orbit's state at ``t = 0`` (finest level).
    eq12_gain_db, eq12_phase_deg
        The closed form eq. 12 on linear sets (NaN on nonlinear ones).
    """

    params: tuple[IntegratorParams, ...]
    amplitudes: FloatArray
    freq_hz: FloatArray
    options: OrbitOptions
    harmonic: npt.NDArray[np.complex128]
    check_db: FloatArray
    check_deg: FloatArray
    halving_db: FloatArray
    halving_deg: FloatArray
    thd: FloatArray
    r2: FloatArray
    resid_rms: FloatArray
    offset: FloatArray
    samples_per_period: IntArray
    periods: IntArray
    steps: IntArray
    floquet_max: FloatArray
    x0: FloatArray
    eq12_gain_db: FloatArray
    eq12_phase_deg: FloatArray
    harmonic_amp: FloatArray = field(repr=False)

    @classmethod
    def build(cls, *, params: tuple[IntegratorParams, ...], amplitudes: FloatArray,
              freq_hz: FloatArray, options: OrbitOptions,
              harmonic: npt.NDArray[np.complex128], check_db: FloatArray,
              check_deg: FloatArray, halving_db: FloatArray, halving_deg: FloatArray,
              sums: FloatArray, floquet: FloatArray, samples: IntArray, periods: IntArray,
              steps: IntArray, x0: FloatArray) -> OrbitSweep:
        """Shape the per-lane arrays of :func:`~.orbit.orbit_sweep` and derive the rest.

        ``sums`` ``(L, 3, 2H + 2)`` are the finest level's period sums (mean, mean square,
        sine and cosine coefficients of harmonics 1..H) in the input's unit.
        """
        shape = (len(params), amplitudes.size, freq_hz.size)
        mean, ms = sums[..., 0], sums[..., 1]
        hs, hc = sums[..., 2::2], sums[..., 3::2]
        hamp = np.hypot(hs, hc)                          # (L, 3, H)
        var = np.maximum(ms - mean ** 2, 0.0)
        resid2 = np.maximum(var - 0.5 * np.sum(hamp ** 2, axis=-1), 0.0)
        with np.errstate(divide='ignore', invalid='ignore'):
            thd = np.sqrt(np.sum(hamp[..., 1:] ** 2, axis=-1)) / hamp[..., 0]
            r2 = np.where(var > 0.0, 1.0 - resid2 / np.where(var > 0.0, var, 1.0), 1.0)
        eq_g = np.full(shape + (3,), np.nan)
        eq_p = np.full(shape + (3,), np.nan)
        for ip, p in enumerate(params):
            if p.is_linear:
                g, ph = analytic.gain_phase(analytic.continuous_response(p, freq_hz))
                eq_g[ip], eq_p[ip] = g[None], ph[None]

        def rs(a: np.ndarray) -> np.ndarray:
            return np.asarray(a).reshape(shape + np.asarray(a).shape[1:])

        return cls(params=params, amplitudes=amplitudes, freq_hz=freq_hz, options=options,
                   harmonic=rs(harmonic), check_db=rs(check_db), check_deg=rs(check_deg),
                   halving_db=rs(halving_db), halving_deg=rs(halving_deg), thd=rs(thd),
                   r2=rs(r2), resid_rms=rs(np.sqrt(resid2)), offset=rs(mean),
                   samples_per_period=rs(samples), periods=rs(periods), steps=rs(steps),
                   floquet_max=rs(floquet), x0=rs(x0), eq12_gain_db=eq_g,
                   eq12_phase_deg=eq_p, harmonic_amp=rs(hamp))

    @property
    def gain_db(self) -> FloatArray:
        """``20 lg |X/A|`` of the first harmonic (dB)."""
        with np.errstate(divide='ignore', invalid='ignore'):
            return 20.0 * np.log10(np.abs(self.harmonic))

    @property
    def phase_deg(self) -> FloatArray:
        """Phase of the first harmonic relative to the input, in (-180, 180] degrees."""
        return wrap_deg(np.degrees(np.angle(self.harmonic)))

    @property
    def converged(self) -> npt.NDArray[np.bool_]:
        """``(P, A, F)``: the last move is within the tolerances on every signal."""
        o = self.options
        return np.all((np.abs(self.check_db) < o.tol_db)
                      & (np.abs(self.check_deg) < o.tol_deg), axis=-1)

    @property
    def unstable(self) -> npt.NDArray[np.bool_]:
        """``(P, A, F)``: the orbit has a Floquet multiplier of modulus above 1."""
        return np.asarray(self.floquet_max > 1.0)

    def to_rows(self) -> list[dict[str, object]]:
        """One row per (set, amplitude, frequency, signal), keyed by :data:`ORBIT_COLUMNS`.

        Measured values are formatted to 6 significant digits, so that a CSV of them is
        stable across platforms.
        """
        w = 2.0 * np.pi * self.freq_hz
        ideal_g = -20.0 * np.log10(w)[:, None] * np.array([2.0, 1.0, 0.0])
        gain, phase = self.gain_db, self.phase_deg
        rows: list[dict[str, object]] = []
        for ip, p in enumerate(self.params):
            for ia, amp in enumerate(self.amplitudes):
                for jf, f in enumerate(self.freq_hz):
                    lane = (ip, ia, jf)
                    for js, sig in enumerate(analytic.SIGNALS):
                        ix = lane + (js,)
                        values = (p.alpha3, p.epsilon, float(amp), p.k1, p.k2, p.k3,
                                  ORBIT_METHOD, 'orbit', float(f), sig,
                                  *(f'{v:.6g}' for v in (
                                      gain[ix], phase[ix], gain[ix] - ideal_g[jf, js],
                                      float(wrap_deg(phase[ix] - IDEAL_PHASE_DEG[js])),
                                      self.thd[ix], self.check_db[ix], self.check_deg[ix],
                                      self.halving_db[ix], self.halving_deg[ix])),
                                  int(self.samples_per_period[lane]),
                                  f'{self.floquet_max[lane]:.6g}',
                                  f'{self.eq12_gain_db[ix]:.6g}',
                                  f'{self.eq12_phase_deg[ix]:.6g}')
                        rows.append(dict(zip(ORBIT_COLUMNS, values, strict=True)))
        return rows

    def to_sweep_result(self) -> SweepResult:
        """The same numbers as a :class:`SweepResult` (estimator ``orbit``).

        Its step columns are NaN (each lane's step is ``1/(f N)``, N in
        ``samples_per_period``), ``n_fit`` is N, ``start`` is ``'orbit'``, the transient
        columns are NaN (there is none; the refinement check is in :meth:`to_rows`), and
        the analytic columns are eq. 12 (the result is the h -> 0 limit, not one
        discretisation).
        """
        n_fit = np.broadcast_to(self.samples_per_period[..., None],
                                self.harmonic.shape).astype(np.int64)
        nan = np.full(self.harmonic.shape, np.nan)
        return SweepResult(
            params=self.params, amplitudes=self.amplitudes, freq_hz=self.freq_hz,
            method=ORBIT_METHOD, estimator='orbit', dt_s=math.nan,
            n_samples=int(self.samples_per_period.max(initial=0)), max_step=math.nan,
            start=('orbit',) * len(self.params), gain_db=self.gain_db,
            phase_deg=self.phase_deg, thd=self.thd, r2=self.r2, resid_rms=self.resid_rms,
            offset=self.offset, n_fit=n_fit, transient_db=nan, transient_deg=nan,
            analytic_gain_db=self.eq12_gain_db, analytic_phase_deg=self.eq12_phase_deg,
            eq12_gain_db=self.eq12_gain_db, eq12_phase_deg=self.eq12_phase_deg,
            harmonic_amp=self.harmonic_amp)

    def to_json(self) -> dict[str, Any]:
        """Headline numbers: worst check, lanes over the tolerance, unstable orbits, cost."""
        return {
            'tol_db': self.options.tol_db, 'tol_deg': self.options.tol_deg,
            'check_max_db': float(np.nanmax(np.abs(self.check_db))),
            'check_max_deg': float(np.nanmax(np.abs(self.check_deg))),
            'n_lanes': int(self.converged.size),
            'n_not_converged': int(np.count_nonzero(~self.converged)),
            'n_unstable': int(np.count_nonzero(self.unstable)),
            'floquet_max': float(np.nanmax(self.floquet_max)),
            'samples_per_period_max': int(self.samples_per_period.max(initial=0)),
            'periods': int(self.periods.sum()), 'steps': int(self.steps.sum()),
        }
