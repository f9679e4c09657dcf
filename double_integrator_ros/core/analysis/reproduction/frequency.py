"""Figs. 1-2 of the paper, twice: the paper's sweep procedure against the converged answer.

* **paper**: explicit Euler at h = 1 ms (the recursion x[k+1] = x[k] + h f(x[k], a[k])), the
  ``paper`` estimator (zero initial state, sine from t = 0, least-squares sin/cos fit over
  the whole record, eqs. 14-21);
* **converged**: the periodic steady state of eq. 1 itself (``orbit`` estimator,
  :func:`~..sweep.orbit_sweep`): Newton on the period map of the implicit method, the
  harmonic over one period, the step refined until the result moves by less than
  0.001 dB / 0.01 deg (the move is the evidence); the orbit's Floquet multipliers say
  whether a long simulation would stay on it.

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
from ..sweep import (
    ORBIT_COLUMNS,
    OrbitOptions,
    OrbitSweep,
    SweepResult,
    orbit_sweep,
    run_sweep,
    wrap_deg,
)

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
#: Invisible on a Bode plot.
VISIBLE_DB = 0.05
VISIBLE_DEG = 0.5
#: What the converged column is held to: within this of the periodic orbit everywhere.
GOAL_DB = 0.01
GOAL_DEG = 0.1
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
    """Grids and settings of one figures run (full or quick)."""

    paper_grid: str
    paper_samples: int
    conv_freqs_hz: FloatArray
    orbit: OrbitOptions            # the converged column's estimator

    @property
    def paper_record_s(self) -> float:
        """Length (s) of the paper column's record at every frequency."""
        return self.paper_samples * PAPER_H_S


def freq_plan(quick: bool) -> FreqPlan:
    """The full plan (paper grid, 50,000 samples) or the quick one for tests.

    Both converge the orbit to the same tolerance (it costs little); the quick plan has
    4 frequencies and 5,000 paper samples.
    """
    if quick:
        return FreqPlan(paper_grid='0.1,1.1,10.1,99.6', paper_samples=5000,
                        conv_freqs_hz=np.array([0.1, 1.1, 10.1, 99.6]),
                        orbit=OrbitOptions())
    grid = np.unique(np.round(np.r_[np.logspace(-1.0, 2.0, 31), KEY_FREQS_HZ], 6))
    return FreqPlan(paper_grid='0.1:0.5:100', paper_samples=PAPER_SAMPLES,
                    conv_freqs_hz=grid, orbit=OrbitOptions())


#: Columns of the ``fig*_converged.csv`` files (:meth:`OrbitSweep.to_rows`).
CONVERGED_COLUMNS: tuple[str, ...] = ORBIT_COLUMNS


def converged_sweep(params: Sequence[IntegratorParams], amps: Sequence[float],
                    plan: FreqPlan) -> OrbitSweep:
    """The converged column: the periodic orbit of every point, refined to h -> 0.

    :func:`~..sweep.orbit_sweep` with the plan's options: Newton on the implicit method's
    period map, the harmonic over one period, the step halved (Romberg-extrapolated) until
    the estimate moves by less than 0.001 dB / 0.01 deg.
    """
    return orbit_sweep(list(params), list(amps), plan.conv_freqs_hz, plan.orbit)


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
class UnstableCurve:
    """One curve (set, amplitude) with unstable orbits: where, and how unstable."""

    alpha3: float
    R: float   # noqa: N815 - the paper's symbol
    amplitude: float
    n_unstable: int
    min_freq_hz: float
    floquet_max: float

    def to_json(self) -> dict[str, float]:
        """The row as summary.json stores it."""
        return {'alpha3': self.alpha3, 'R': self.R, 'amplitude': self.amplitude,
                'n_unstable': self.n_unstable, 'min_freq_hz': self.min_freq_hz,
                'floquet_max': self.floquet_max}


@dataclass(frozen=True)
class OrbitEvidence:
    """The converged column's evidence: refinement checks and the orbits' stability."""

    n_points: int                  # (set, amplitude, frequency) orbits
    n_not_converged: int           # whose last refinement move exceeds the tolerance
    check_max_db: float
    check_max_deg: float
    check_max_db_to_10hz: float
    check_max_deg_to_10hz: float
    halving_max_db: float          # plain change of backward Euler on the last halving
    halving_max_deg: float
    samples_per_period_max: int
    unstable: tuple[UnstableCurve, ...]

    @property
    def n_unstable(self) -> int:
        """Orbits with a Floquet multiplier of modulus above 1."""
        return sum(u.n_unstable for u in self.unstable)

    def to_json(self) -> dict[str, object]:
        """As summary.json stores it."""
        return {'n_points': self.n_points, 'n_not_converged': self.n_not_converged,
                'check_max_db': self.check_max_db, 'check_max_deg': self.check_max_deg,
                'check_max_db_to_10hz': self.check_max_db_to_10hz,
                'check_max_deg_to_10hz': self.check_max_deg_to_10hz,
                'halving_max_db': self.halving_max_db,
                'halving_max_deg': self.halving_max_deg,
                'samples_per_period_max': self.samples_per_period_max,
                'n_unstable': self.n_unstable,
                'unstable': [u.to_json() for u in self.unstable]}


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


def compare_columns(paper: SweepResult, cs: OrbitSweep) -> list[ColumnDiff]:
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


def orbit_evidence(cs: OrbitSweep) -> OrbitEvidence:
    """The refinement checks and the unstable orbits of a converged column."""
    band = cs.freq_hz <= PASS_BAND_HZ
    unstable = []
    for ip, p in enumerate(cs.params):
        for ia, amp in enumerate(cs.amplitudes):
            sel = cs.unstable[ip, ia]
            if np.any(sel):
                unstable.append(UnstableCurve(
                    p.alpha3, p.R, float(amp), int(np.count_nonzero(sel)),
                    float(cs.freq_hz[sel].min()), float(np.nanmax(cs.floquet_max[ip, ia]))))
    return OrbitEvidence(
        n_points=int(cs.converged.size), n_not_converged=int(np.count_nonzero(~cs.converged)),
        check_max_db=float(np.nanmax(np.abs(cs.check_db))),
        check_max_deg=float(np.nanmax(np.abs(cs.check_deg))),
        check_max_db_to_10hz=float(np.nanmax(np.abs(cs.check_db[:, :, band]))),
        check_max_deg_to_10hz=float(np.nanmax(np.abs(cs.check_deg[:, :, band]))),
        halving_max_db=float(np.nanmax(np.abs(cs.halving_db))),
        halving_max_deg=float(np.nanmax(np.abs(cs.halving_deg))),
        samples_per_period_max=int(cs.samples_per_period.max()), unstable=tuple(unstable))


@dataclass(frozen=True)
class FigureComparison:
    """One Bode figure (Fig. 1 or 2): both columns and the numbers the findings quote."""

    plan: FreqPlan
    paper: SweepResult
    converged: OrbitSweep
    converged_vs_eq12_db_deg: tuple[float, float] | None   # linear sets, max |difference|
    evidence: OrbitEvidence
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
            'orbit': {'samples0': cs.options.samples0, 'levels': cs.options.levels,
                      'order': cs.options.order, 'tol_db': cs.options.tol_db,
                      'tol_deg': cs.options.tol_deg},
            'converged': bool(np.all(cs.converged)),
            'converged_vs_eq12': None if eq is None else {'gain_db': eq[0], 'phase_deg': eq[1]},
            'evidence': self.evidence.to_json(),
            'periods': int(cs.periods.sum()), 'steps': int(cs.steps.sum()),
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
        evidence=orbit_evidence(cs), compare=tuple(compare_columns(paper, cs)),
        chatter=tuple(chatter_rows([p for p in params if not p.is_linear], amps)),
        euler_vs_eq12=tuple(euler_vs_eq12(params, KEY_FREQS_HZ[-1])),
        seconds_paper=t_paper, seconds_converged=t_conv)
