"""Figs. 1-2 of the paper, twice: the paper's sweep procedure against the converged answer.

* **paper**: explicit Euler at h = 1 ms (the recursion x[k+1] = x[k] + h f(x[k], a[k])), the
  ``paper`` estimator (zero initial state, sine from t = 0, least-squares sin/cos fit over
  the whole record, eqs. 14-21);
* **converged**: backward Euler (``implicit``) sweeps at h, h/2, h/4 with the ``steady``
  estimator (transient removed, harmonics fitted), Richardson-extrapolated to h -> 0, with
  the extrapolation's own change as the evidence.

:func:`compare_figure` runs both for a list of parameter sets and amplitudes and returns a
:class:`FigureComparison`: the two sweeps and every number the written findings quote.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ...integrator import simulate
from ...params import IntegratorParams
from .. import analytic
from ..signals import chatter_amplitude, chatter_prediction
from ..sweep import SweepResult, run_sweep, wrap_deg

FloatArray = npt.NDArray[np.float64]

#: The paper's sample period (s) and samples per frequency (Section III).
PAPER_H_S = 1e-3
PAPER_SAMPLES = 50000
#: Fig. 1 parameter sets (alpha3, R), k = (0.1, 0.1, 1), A_m = 1.
FIG1_SETS: tuple[tuple[float, float], ...] = tuple(
    (a3, r) for a3 in (0.3, 0.5, 1.0) for r in (3.0, 4.0, 5.0))
#: Fig. 2: alpha3 = 0.3, R = 3, these amplitudes A_m.
FIG2_AMPS: tuple[float, ...] = (5.0, 1.0, 0.5)
#: The gains k = (k1, k2, k3) of every Fig. 1-6 set.
PAPER_K: dict[str, float] = {'k1': 0.1, 'k2': 0.1, 'k3': 1.0}
#: Frequencies (Hz, on the paper's grid) at which the summary compares the two columns.
KEY_FREQS_HZ: tuple[float, ...] = (0.1, 1.1, 10.1, 50.1, 99.6)
#: Invisible on a Bode plot (and the issue's accuracy target of the steady estimator).
VISIBLE_DB = 0.05
VISIBLE_DEG = 0.5
#: Upper end (Hz) of the band the summary calls the pass band of the Fig. 1-2 sets.
PASS_BAND_HZ = 10.0
#: Frequency (Hz) and record (s) of the Euler chattering measurement; fit window (s).
CHATTER_FREQ_HZ = 1.0
CHATTER_RECORD_S = 10.0
CHATTER_WINDOW_S = (5.0, 10.0)
SIG_NAMES = ('x1', 'x2', 'x3')


def fig1_params() -> list[IntegratorParams]:
    """The nine parameter sets of Fig. 1 (alpha3 x R, k = PAPER_K)."""
    return [IntegratorParams.from_R(r, alpha3=a3, **PAPER_K) for a3, r in FIG1_SETS]


def fig2_params() -> list[IntegratorParams]:
    """The parameter set of Fig. 2 (alpha3 = 0.3, R = 3, k = PAPER_K)."""
    return [IntegratorParams.from_R(3.0, alpha3=0.3, **PAPER_K)]


def ideal_gain_db(freq_hz: FloatArray) -> FloatArray:
    """Gains of 1/s^2, 1/s, 1 (dB), shape ``(F, 3)``."""
    return -20.0 * np.log10(2.0 * np.pi * freq_hz)[:, None] * np.array([2.0, 1.0, 0.0])


@dataclass(frozen=True)
class FreqPlan:
    """Grids and steps of one figures run (full or quick)."""

    paper_grid: str
    paper_samples: int
    conv_freqs_hz: FloatArray
    bands: tuple[tuple[float, float, float], ...]   # (f_lo Hz, f_hi Hz, record seconds)
    levels_s: tuple[float, float, float]             # h, h/2, h/4 for the implicit runs

    @property
    def paper_record_s(self) -> float:
        """Length (s) of the paper column's record at every frequency."""
        return self.paper_samples * PAPER_H_S


def freq_plan(quick: bool) -> FreqPlan:
    """The full plan (paper grid, 50,000 samples) or the quick one for tests."""
    if quick:
        return FreqPlan(paper_grid='0.1,1.1,10.1,99.6', paper_samples=5000,
                        conv_freqs_hz=np.array([0.1, 1.1, 10.1, 99.6]),
                        bands=((0.0, 1.0, 20.0), (1.0, 10.0, 4.0), (10.0, np.inf, 1.0)),
                        levels_s=(1e-3, 5e-4, 2.5e-4))
    grid = np.unique(np.round(np.r_[np.logspace(-1.0, 2.0, 31), KEY_FREQS_HZ], 6))
    return FreqPlan(paper_grid='0.1:0.5:100', paper_samples=PAPER_SAMPLES,
                    conv_freqs_hz=grid,
                    bands=((0.0, 1.0, 40.0), (1.0, 10.0, 10.0), (10.0, np.inf, 2.0)),
                    levels_s=(5e-4, 2.5e-4, 1.25e-4))


#: Columns of :meth:`ConvergedSweep.to_rows` (the ``fig*_converged.csv`` header).
CONVERGED_COLUMNS: tuple[str, ...] = (
    'alpha3', 'epsilon', 'amplitude', 'k1', 'k2', 'k3', 'method', 'estimator', 'freq_hz',
    'signal', 'gain_db', 'phase_deg', 'gain_rel_db', 'phase_rel_deg', 'thd', 'check_db',
    'check_deg', 'halving_db', 'halving_deg', 'eq12_gain_db', 'eq12_phase_deg')


@dataclass(frozen=True)
class ConvergedSweep:
    """Richardson-extrapolated implicit sweep and its convergence evidence.

    Arrays are ``(P, A, F, 3)``; ``gain_db``/``phase_deg`` are the first-order Richardson
    extrapolations ``2 G(h/4) - G(h/2)``; ``check_*`` their change against
    ``2 G(h/2) - G(h)``; ``raw_*`` the plain change from h/2 to h/4 (first order in h).
    """

    params: tuple[IntegratorParams, ...]
    amplitudes: FloatArray
    freq_hz: FloatArray
    levels_s: tuple[float, float, float]
    gain_db: FloatArray
    phase_deg: FloatArray
    check_db: FloatArray
    check_deg: FloatArray
    raw_db: FloatArray
    raw_deg: FloatArray
    thd: FloatArray
    eq12_gain_db: FloatArray
    eq12_phase_deg: FloatArray

    @property
    def converged(self) -> bool:
        """Whether the extrapolation check is invisible everywhere."""
        return bool(np.nanmax(np.abs(self.check_db)) < VISIBLE_DB
                    and np.nanmax(np.abs(self.check_deg)) < VISIBLE_DEG)

    def to_rows(self) -> list[dict[str, object]]:
        """One row per (set, amplitude, frequency, signal), keyed by :data:`CONVERGED_COLUMNS`.

        The measured values are already formatted (6 significant digits), so a CSV of them
        (``csvio.write_rows``) is stable across platforms.
        """
        ideal_g = ideal_gain_db(self.freq_hz)
        ideal_p = np.array([-180.0, -90.0, 0.0])
        rows: list[dict[str, object]] = []
        for ip, p in enumerate(self.params):
            for ia, amp in enumerate(self.amplitudes):
                for jf, f in enumerate(self.freq_hz):
                    for js, sig in enumerate(SIG_NAMES):
                        ix = (ip, ia, jf, js)
                        values = (p.alpha3, p.epsilon, float(amp), p.k1, p.k2, p.k3,
                                  'implicit-richardson', 'steady', float(f), sig,
                                  *(f'{v:.6g}' for v in (
                                      self.gain_db[ix], self.phase_deg[ix],
                                      self.gain_db[ix] - ideal_g[jf, js],
                                      float(wrap_deg(self.phase_deg[ix] - ideal_p[js])),
                                      self.thd[ix], self.check_db[ix], self.check_deg[ix],
                                      self.raw_db[ix], self.raw_deg[ix],
                                      self.eq12_gain_db[ix], self.eq12_phase_deg[ix])))
                        rows.append(dict(zip(CONVERGED_COLUMNS, values, strict=True)))
        return rows


def _sweep_level(params: Sequence[IntegratorParams], amps: Sequence[float],
                 plan: FreqPlan, h: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Steady implicit sweep at dt = max_step = h over the plan's bands, merged."""
    f = plan.conv_freqs_hz
    shape = (len(params), len(amps), f.size, 3)
    g = np.full(shape, np.nan)
    ph = np.full(shape, np.nan)
    thd = np.full(shape, np.nan)
    for lo, hi, rec in plan.bands:
        sel = (f >= lo) & (f < hi)
        if not np.any(sel):
            continue
        r = run_sweep(list(params), list(amps), f[sel], dt_s=h, max_step=h,
                      n_samples=int(round(rec / h)), method='implicit', estimator='steady')
        g[:, :, sel] = r.gain_db
        ph[:, :, sel] = r.phase_deg
        thd[:, :, sel] = r.thd
    return g, ph, thd


def converged_sweep(params: Sequence[IntegratorParams], amps: Sequence[float],
                    plan: FreqPlan) -> ConvergedSweep:
    """Implicit sweeps at h, h/2, h/4 (dt = max_step), Richardson-extrapolated to h -> 0.

    Backward Euler is first order: halving h halves the error (measured: the change from
    h/2 to h/4 is half the change from h to h/2, to 1 %), so at 100 Hz plain halving needs
    h ~ 1e-5 s before the phase stops moving visibly; the extrapolation removes the
    first-order term and the check shows what is left.
    """
    lv = [_sweep_level(params, amps, plan, h) for h in plan.levels_s]
    (g0, p0, _), (g1, p1, _), (g2, p2, thd) = lv
    r01_g, r01_p = 2.0 * g1 - g0, p1 + wrap_deg(p1 - p0)
    r12_g, r12_p = 2.0 * g2 - g1, p2 + wrap_deg(p2 - p1)
    eq_g = np.full(g2.shape, np.nan)
    eq_p = np.full(g2.shape, np.nan)
    for ip, p in enumerate(params):
        if p.is_linear:
            gg, pp = analytic.gain_phase(analytic.continuous_response(p, plan.conv_freqs_hz))
            eq_g[ip], eq_p[ip] = gg[None], pp[None]
    return ConvergedSweep(
        params=tuple(params), amplitudes=np.asarray(amps, dtype=np.float64),
        freq_hz=plan.conv_freqs_hz, levels_s=plan.levels_s, gain_db=r12_g,
        phase_deg=wrap_deg(r12_p), check_db=r12_g - r01_g,
        check_deg=wrap_deg(r12_p - r01_p), raw_db=g2 - g1, raw_deg=wrap_deg(p2 - p1),
        thd=thd, eq12_gain_db=eq_g, eq12_phase_deg=eq_p)


# --------------------------------------------------------------------------- findings
@dataclass(frozen=True)
class ChatterRow:
    """Euler (h = PAPER_H_S) chattering of x3 - a on a sine of CHATTER_FREQ_HZ vs theory."""

    alpha3: float
    R: float   # noqa: N815 - the paper's symbol
    amplitude: float
    predicted_mps2: float
    measured_mps2: float

    def to_json(self) -> dict[str, float]:
        """The row as summary.json stores it."""
        return {'alpha3': self.alpha3, 'R': self.R, 'amplitude': self.amplitude,
                'predicted': self.predicted_mps2, 'measured': self.measured_mps2}


@dataclass(frozen=True)
class ColumnDiff:
    """Paper minus converged at one key frequency: gain (dB) and phase (deg) of x1, x2, x3."""

    freq_hz: float
    alpha3: float
    R: float   # noqa: N815 - the paper's symbol
    amplitude: float
    d_gain_db: tuple[float, float, float]
    d_phase_deg: tuple[float, float, float]

    def to_json(self) -> dict[str, object]:
        """The row as summary.json stores it."""
        return {'freq_hz': self.freq_hz, 'alpha3': self.alpha3, 'R': self.R,
                'amplitude': self.amplitude, 'd_gain_db': list(self.d_gain_db),
                'd_phase_deg': list(self.d_phase_deg)}


@dataclass(frozen=True)
class DiscreteVsEq12:
    """A linear set: exact Euler (h = PAPER_H_S) discrete response minus eq. 12 at one f."""

    R: float   # noqa: N815 - the paper's symbol
    freq_hz: float
    d_gain_db: tuple[float, float, float]
    d_phase_deg: tuple[float, float, float]

    def to_json(self) -> dict[str, object]:
        """The row as summary.json stores it."""
        return {'R': self.R, 'freq_hz': self.freq_hz, 'd_gain_db': list(self.d_gain_db),
                'd_phase_deg': list(self.d_phase_deg)}


@dataclass(frozen=True)
class CheckFailures:
    """Where the extrapolation check exceeds VISIBLE_DB / VISIBLE_DEG (fail_* None: nowhere)."""

    n_points: int
    n_fail: int
    check_max_db_to_10hz: float
    check_max_deg_to_10hz: float
    fail_min_freq_hz: float | None = None
    fail_max_gain_rel_db: float | None = None
    fail_signals: tuple[str, ...] = ()
    n_fail_linear: int = 0
    fail_max_thd: float | None = None

    def to_json(self) -> dict[str, object]:
        """As summary.json stores it (the fail_* keys only where the check fails)."""
        out: dict[str, object] = {
            'n_points': self.n_points, 'n_fail': self.n_fail,
            'check_max_db_to_10hz': self.check_max_db_to_10hz,
            'check_max_deg_to_10hz': self.check_max_deg_to_10hz}
        if self.n_fail:
            out.update({'fail_min_freq_hz': self.fail_min_freq_hz,
                        'fail_max_gain_rel_db': self.fail_max_gain_rel_db,
                        'fail_signals': list(self.fail_signals),
                        'n_fail_linear': self.n_fail_linear,
                        'fail_max_thd': self.fail_max_thd})
        return out


def chatter_rows(params: Sequence[IntegratorParams], amps: Sequence[float]
                 ) -> list[ChatterRow]:
    """Euler (h = 1 ms) chattering of x3 - a on a 1 Hz sine of each amplitude, vs theory."""
    rows = []
    t = np.arange(int(round(CHATTER_RECORD_S / PAPER_H_S)) + 1) * PAPER_H_S
    w = 2.0 * np.pi * CHATTER_FREQ_HZ
    for p in params:
        for amp in amps:
            a = amp * np.sin(w * t)
            tr = simulate(p, t, a, method='euler', max_step=PAPER_H_S,
                          x0=(0.0, -amp / w, 0.0))
            rows.append(ChatterRow(p.alpha3, p.R, float(amp), chatter_prediction(p, PAPER_H_S),
                                   chatter_amplitude(t, tr.x3, a, CHATTER_WINDOW_S)))
    return rows


def _triple(v: npt.ArrayLike) -> tuple[float, float, float]:
    a, b, c = (float(x) for x in np.asarray(v))
    return a, b, c


def compare_columns(paper: SweepResult, cs: ConvergedSweep) -> list[ColumnDiff]:
    """Paper minus converged (relative gain dB / phase deg) at the key frequencies."""
    rows = []
    for f in KEY_FREQS_HZ:
        jp = int(np.argmin(np.abs(paper.freq_hz - f)))
        jc = int(np.argmin(np.abs(cs.freq_hz - f)))
        if abs(paper.freq_hz[jp] - f) > 1e-6 or abs(cs.freq_hz[jc] - f) > 1e-6:
            continue
        for ip, p in enumerate(cs.params):
            for ia, amp in enumerate(cs.amplitudes):
                dg = paper.gain_db[ip, ia, jp] - cs.gain_db[ip, ia, jc]
                dp = wrap_deg(paper.phase_deg[ip, ia, jp] - cs.phase_deg[ip, ia, jc])
                rows.append(ColumnDiff(f, p.alpha3, p.R, float(amp), _triple(dg), _triple(dp)))
    return rows


def euler_vs_eq12(params: Sequence[IntegratorParams], f_hz: float) -> list[DiscreteVsEq12]:
    """Linear sets: exact Euler (h = 1 ms) discrete response minus eq. 12 at ``f_hz``."""
    rows = []
    for p in params:
        if not p.is_linear:
            continue
        ge, pe = analytic.gain_phase(analytic.discrete_response(p, [f_hz], PAPER_H_S, 'euler',
                                                                PAPER_H_S))
        gc, pc = analytic.gain_phase(analytic.continuous_response(p, [f_hz]))
        rows.append(DiscreteVsEq12(p.R, f_hz, _triple(ge[0] - gc[0]),
                                   _triple(wrap_deg(pe[0] - pc[0]))))
    return rows


def _check_failures(cs: ConvergedSweep) -> CheckFailures:
    bad = (np.abs(cs.check_db) >= VISIBLE_DB) | (np.abs(cs.check_deg) >= VISIBLE_DEG)
    band = cs.freq_hz <= PASS_BAND_HZ
    base = {'n_points': int(bad.size), 'n_fail': int(np.count_nonzero(bad)),
            'check_max_db_to_10hz': float(np.nanmax(np.abs(cs.check_db[:, :, band]))),
            'check_max_deg_to_10hz': float(np.nanmax(np.abs(cs.check_deg[:, :, band])))}
    if not np.any(bad):
        return CheckFailures(**base)
    ib = np.nonzero(bad)
    rel = cs.gain_db - ideal_gain_db(cs.freq_hz)[None, None]
    return CheckFailures(
        **base, fail_min_freq_hz=float(cs.freq_hz[ib[2]].min()),
        fail_max_gain_rel_db=float(np.max(rel[bad])),
        fail_signals=tuple(sorted({SIG_NAMES[j] for j in ib[3]})),
        n_fail_linear=int(sum(cs.params[i].is_linear for i in ib[0])),
        fail_max_thd=float(np.nanmax(cs.thd[:, :, ib[2]])))


@dataclass(frozen=True)
class FigureComparison:
    """One Bode figure (Fig. 1 or 2): both columns and the numbers the findings quote."""

    plan: FreqPlan
    paper: SweepResult
    converged: ConvergedSweep
    converged_vs_eq12_db_deg: tuple[float, float] | None   # linear sets, max |difference|
    check_failures: CheckFailures
    compare: tuple[ColumnDiff, ...]
    chatter: tuple[ChatterRow, ...]
    euler_vs_eq12: tuple[DiscreteVsEq12, ...]     # at KEY_FREQS_HZ[-1]
    seconds_paper: float
    seconds_converged: float

    @property
    def params(self) -> tuple[IntegratorParams, ...]:
        """The parameter sets of the figure."""
        return self.converged.params

    def to_json(self) -> dict[str, Any]:
        """The numbers as summary.json stores them."""
        cs = self.converged
        eq = self.converged_vs_eq12_db_deg
        return {
            'paper_grid': self.plan.paper_grid, 'paper_samples': self.plan.paper_samples,
            'n_paper_freqs': int(self.paper.freq_hz.size), 'n_conv_freqs': int(cs.freq_hz.size),
            'levels_s': list(self.plan.levels_s), 'converged': cs.converged,
            'check_max_db': float(np.nanmax(np.abs(cs.check_db))),
            'check_max_deg': float(np.nanmax(np.abs(cs.check_deg))),
            'halving_max_db': float(np.nanmax(np.abs(cs.raw_db))),
            'halving_max_deg': float(np.nanmax(np.abs(cs.raw_deg))),
            'converged_vs_eq12': None if eq is None else {'gain_db': eq[0], 'phase_deg': eq[1]},
            'check_failures': self.check_failures.to_json(),
            'compare': [r.to_json() for r in self.compare],
            'chatter': [r.to_json() for r in self.chatter],
            f'euler_vs_eq12_{KEY_FREQS_HZ[-1]:g}Hz': [r.to_json() for r in self.euler_vs_eq12],
            'max_thd_x3_converged': float(np.nanmax(cs.thd[..., 2])),
            'seconds_paper': self.seconds_paper, 'seconds_converged': self.seconds_converged,
        }


def compare_figure(params: Sequence[IntegratorParams], amps: Sequence[float],
                   plan: FreqPlan) -> FigureComparison:
    """The paper's sweep and the converged sweep of ``params`` x ``amps``, and their findings."""
    params = list(params)
    amps = list(amps)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)
        paper = run_sweep(params, amps, plan.paper_grid, dt_s=PAPER_H_S,
                          n_samples=plan.paper_samples, method='euler',
                          max_step=PAPER_H_S, estimator='paper')
    t_paper = time.perf_counter() - t0
    t1 = time.perf_counter()
    cs = converged_sweep(params, amps, plan)
    t_conv = time.perf_counter() - t1
    lin = [ip for ip, p in enumerate(params) if p.is_linear]
    eq12 = None
    if lin:
        eq12 = (float(np.nanmax(np.abs(cs.gain_db[lin] - cs.eq12_gain_db[lin]))),
                float(np.nanmax(np.abs(wrap_deg(cs.phase_deg[lin] - cs.eq12_phase_deg[lin])))))
    return FigureComparison(
        plan=plan, paper=paper, converged=cs, converged_vs_eq12_db_deg=eq12,
        check_failures=_check_failures(cs), compare=tuple(compare_columns(paper, cs)),
        chatter=tuple(chatter_rows([p for p in params if not p.is_linear], amps)),
        euler_vs_eq12=tuple(euler_vs_eq12(params, KEY_FREQS_HZ[-1])),
        seconds_paper=t_paper, seconds_converged=t_conv)
