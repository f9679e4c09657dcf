"""``python -m double_integrator_ros figures --out DIR``: the paper's figures, twice.

Every figure is drawn twice, side by side:

* **paper**: the paper's procedure - explicit Euler at h = 0.001 s (the recursion
  x[k+1] = x[k] + h f(x[k], a[k])), and for Figs. 1-2 the ``paper`` estimator (zero initial
  state, sine from t = 0, least-squares sin/cos fit over all 50,000 samples, eqs. 14-21);
* **converged**: the continuous-time answer - backward Euler (``implicit``) with a substep
  halved until halving it again moves nothing visible (the check is shown), and for
  Figs. 1-2 the ``steady`` estimator (transient removed, harmonics fitted).

Figures: Fig. 1 (alpha3 in {0.3, 0.5, 1} x R in {3, 4, 5}, k = (0.1, 0.1, 1), A_m = 1),
Fig. 2 (alpha3 = 0.3, R = 3, A_m in {5, 1, 0.5}), Figs. 3-6 (Section IV, 20 s and 2000 s,
alpha3 = 0.3 and 1).  ``summary.md`` (and ``summary.json``) give the numbers of the run
and where and why the two columns differ.  ``--quick`` runs a coarse grid (for tests).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..core import analytic
from ..core.errors import ConfigError, IntegratorError
from ..core.integrator import simulate
from ..core.params import IntegratorParams
from ..core.signals import (
    ScenarioRun,
    chatter_amplitude,
    chatter_prediction,
    paper_scenario,
    run_scenario,
    slow_mode_time_constant_s,
)
from ..core.sweep import SweepResult, run_sweep, wrap_deg
from ..csvio import write_sweep_csv

FloatArray = npt.NDArray[np.float64]

#: The paper's sample period (s) and samples per frequency (Section III).
PAPER_H_S = 1e-3
PAPER_SAMPLES = 50000
#: "Nothing visible": a change below this fraction of a curve's plotted range (about a
#: pixel of a 1000-pixel axis).
VISIBLE_FRACTION = 1e-3
MAX_HALVINGS = 5


@dataclass(frozen=True)
class Converged:
    """Result of the step-halving search: the accepted run and the evidence."""

    run: ScenarioRun
    runs: tuple[ScenarioRun, ...]
    changes: tuple[dict[str, float], ...]  # per halving: state -> max|diff| / range
    converged: bool


def _relative_change(coarse: ScenarioRun, fine: ScenarioRun) -> dict[str, float]:
    out = {}
    for key in ('x1', 'x2', 'x3'):
        f = getattr(fine, key)
        span = float(f.max() - f.min()) or 1.0
        out[key] = float(np.max(np.abs(getattr(coarse, key) - f)) / span)
    return out


def converge_time(scenario_alpha3: float, duration_s: float, *,
                  h0: float = PAPER_H_S) -> Converged:
    """Implicit runs of the Section IV scenario at h0, h0/2, ... until halving is invisible.

    Accepts the finer run of the first pair whose largest change (over x1, x2, x3, relative
    to the finer curve's range) is below :data:`VISIBLE_FRACTION`.
    """
    sc = paper_scenario(scenario_alpha3, duration_s)
    runs = [run_scenario(sc, method='implicit', max_step=h0)]
    changes: list[dict[str, float]] = []
    for i in range(1, MAX_HALVINGS + 1):
        runs.append(run_scenario(sc, method='implicit', max_step=h0 / 2 ** i))
        changes.append(_relative_change(runs[-2], runs[-1]))
        if max(changes[-1].values()) < VISIBLE_FRACTION:
            return Converged(runs[-1], tuple(runs), tuple(changes), True)
    return Converged(runs[-1], tuple(runs), tuple(changes), False)


def _rms_row(run: ScenarioRun, window: tuple[float, float]) -> dict[str, float]:
    r = run.rms([window])
    return {k: v[0] for k, v in r.items()}


def time_figures(out: Path, *, long_s: float, short_s: float = 20.0,
                 log: bool = True) -> dict[str, object]:
    """Figs. 3-6: paper (Euler, h = 1 ms) vs converged, PNGs in ``out``; returns numbers."""
    from ..plots.time import plot_halving, plot_pair

    results: dict[str, object] = {}
    figs = {0.3: ('fig3', 'fig4'), 1.0: ('fig5', 'fig6')}
    for a3, (f_short, f_long) in figs.items():
        t0 = time.perf_counter()
        sc = paper_scenario(a3, long_s)
        paper = run_scenario(sc, method='euler', max_step=PAPER_H_S)
        conv = converge_time(a3, long_s)
        best = conv.run
        for name, dur in ((f_short, short_s), (f_long, long_s)):
            plot_pair(paper.until(dur), best.until(dur), out / f'{name}.png',
                      title=(f'Fig. {name[3:]}: Section IV, alpha3={a3:g}, R=5, '
                             f'x(0)=(0,1,0), {dur:g} s'),
                      left_title='paper: explicit Euler, h = 0.001 s',
                      right_title=(f'converged: implicit, h = {best.max_step_s:g} s'))
        plot_halving(conv.runs[-2:], out / f'{f_long}_halving.png',
                     title=(f'step-halving check, alpha3={a3:g}, {long_s:g} s: change '
                            f'{max(conv.changes[-1].values()):.2g} of the plotted range'))
        p = sc.params
        late = (max(short_s, long_s - 0.5 * long_s), long_s)
        early = (0.5 * short_s, short_s)
        tail = (long_s - min(10.0, 0.5 * long_s), long_s)
        # mean of x3 - a over 1..5 s: the rate (m/s^2) at which x2's initial error is removed
        drift = {}
        for lab, run in (('paper', paper), ('converged', best)):
            sel = (run.t_s >= 1.0) & (run.t_s <= 5.0)
            drift[lab] = float(np.mean((run.x3 - run.a)[sel]))
        results[f'alpha3={a3:g}'] = {
            'figures': [f_short, f_long],
            'alpha3': a3, 'R': p.R,
            'converged_max_step_s': best.max_step_s, 'converged': conv.converged,
            'halving_changes': [dict(c, h_fine_s=r.max_step_s)
                                for c, r in zip(conv.changes, conv.runs[1:], strict=True)],
            'rms_early': {'window_s': early, 'paper': _rms_row(paper, early),
                          'converged': _rms_row(best, early)},
            'rms_late': {'window_s': late, 'paper': _rms_row(paper, late),
                         'converged': _rms_row(best, late)},
            'chatter_measured': chatter_amplitude(paper.t_s, paper.x3, paper.a, tail),
            'chatter_converged': chatter_amplitude(best.t_s, best.x3, best.a, tail),
            'chatter_predicted': chatter_prediction(p, PAPER_H_S),
            'mean_x3_minus_a_1_5s': drift,
            'slow_mode_time_constant_s': slow_mode_time_constant_s(p),
            'max_abs_x1_converged': float(np.max(np.abs(best.x1))),
            'max_abs_x1_paper': float(np.max(np.abs(paper.x1))),
            'seconds': time.perf_counter() - t0,
        }
        if log:
            print(f'figures: Figs. {f_short[3:]}/{f_long[3:]} done in '
                  f'{time.perf_counter() - t0:.1f} s', flush=True)
    return results


# ---------------------------------------------------------------------------------------
# Figs. 1-2: frequency sweeps
# ---------------------------------------------------------------------------------------
#: Fig. 1 parameter sets (alpha3, R), k = (0.1, 0.1, 1), A_m = 1.
FIG1_SETS: tuple[tuple[float, float], ...] = tuple(
    (a3, r) for a3 in (0.3, 0.5, 1.0) for r in (3.0, 4.0, 5.0))
#: Fig. 2: alpha3 = 0.3, R = 3, these amplitudes A_m.
FIG2_AMPS: tuple[float, ...] = (5.0, 1.0, 0.5)
#: Frequencies (Hz, on the paper's grid) at which the summary compares the two columns.
KEY_FREQS_HZ: tuple[float, ...] = (0.1, 1.1, 10.1, 50.1, 99.6)
#: Invisible on a Bode plot (and the issue's accuracy target of the steady estimator).
VISIBLE_DB = 0.05
VISIBLE_DEG = 0.5
#: Upper end (Hz) of the band the summary calls the pass band of the Fig. 1-2 sets.
PASS_BAND_HZ = 10.0
SIG_NAMES = ('x1', 'x2', 'x3')


def _ideal_gain_db(freq_hz: FloatArray) -> FloatArray:
    """Gains of 1/s^2, 1/s, 1 (dB), shape ``(F, 3)``."""
    return -20.0 * np.log10(2.0 * np.pi * freq_hz)[:, None] * np.array([2.0, 1.0, 0.0])


@dataclass(frozen=True)
class FreqPlan:
    """Grids and steps of one figures run (full or quick)."""

    paper_grid: str
    paper_samples: int
    conv_freqs_hz: FloatArray
    bands: tuple[tuple[float, float, float], ...]   # (f_lo, f_hi, record seconds)
    levels_s: tuple[float, float, float]             # h, h/2, h/4 for the implicit runs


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


def write_converged_csv(cs: ConvergedSweep, path: Path) -> Path:
    """One row per (set, amplitude, frequency, signal) of a converged sweep."""
    cols = ('alpha3', 'epsilon', 'amplitude', 'k1', 'k2', 'k3', 'method', 'estimator',
            'freq_hz', 'signal', 'gain_db', 'phase_deg', 'gain_rel_db', 'phase_rel_deg',
            'thd', 'check_db', 'check_deg', 'halving_db', 'halving_deg', 'eq12_gain_db',
            'eq12_phase_deg')
    ideal_g = _ideal_gain_db(cs.freq_hz)
    ideal_p = np.array([-180.0, -90.0, 0.0])
    with open(path, 'w', newline='', encoding='utf-8') as fh:
        wr = csv.writer(fh)
        wr.writerow(cols)
        for ip, p in enumerate(cs.params):
            for ia, amp in enumerate(cs.amplitudes):
                for jf, f in enumerate(cs.freq_hz):
                    for js, sig in enumerate(('x1', 'x2', 'x3')):
                        ix = (ip, ia, jf, js)
                        wr.writerow([
                            p.alpha3, p.epsilon, amp, p.k1, p.k2, p.k3,
                            'implicit-richardson', 'steady', f, sig,
                            *(f'{v:.6g}' for v in (
                                cs.gain_db[ix], cs.phase_deg[ix],
                                cs.gain_db[ix] - ideal_g[jf, js],
                                float(wrap_deg(cs.phase_deg[ix] - ideal_p[js])),
                                cs.thd[ix], cs.check_db[ix], cs.check_deg[ix],
                                cs.raw_db[ix], cs.raw_deg[ix], cs.eq12_gain_db[ix],
                                cs.eq12_phase_deg[ix]))])
    return path


def _labels(params: Sequence[IntegratorParams], amps: Sequence[float]) -> list[str]:
    return [f'a3={p.alpha3:g} R={p.R:g} A={a:g}' for p in params for a in amps]


def _flat(x: FloatArray) -> FloatArray:
    return x.reshape((-1,) + x.shape[2:])


def _chatter_rows(params: Sequence[IntegratorParams], amps: Sequence[float]
                  ) -> list[dict[str, float]]:
    """Euler (h = 1 ms) chattering of x3 - a on a 1 Hz sine of each amplitude, vs theory."""
    rows = []
    t = np.arange(10001) * PAPER_H_S
    for p in params:
        for amp in amps:
            a = amp * np.sin(2.0 * np.pi * t)
            tr = simulate(p, t, a, method='euler', max_step=PAPER_H_S,
                          x0=(0.0, -amp / (2.0 * np.pi), 0.0))
            rows.append({'alpha3': p.alpha3, 'R': p.R, 'amplitude': float(amp),
                         'predicted': chatter_prediction(p, PAPER_H_S),
                         'measured': chatter_amplitude(t, tr.x3, a, (5.0, 10.0))})
    return rows


def _compare(paper: SweepResult, cs: ConvergedSweep) -> list[dict[str, object]]:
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
                rows.append({'freq_hz': f, 'alpha3': p.alpha3, 'R': p.R,
                             'amplitude': float(amp),
                             'd_gain_db': [float(v) for v in dg],
                             'd_phase_deg': [float(v) for v in dp]})
    return rows


def _euler_vs_eq12(params: Sequence[IntegratorParams], f_hz: float) -> list[dict[str, object]]:
    """Linear sets: exact Euler (h = 1 ms) discrete response minus eq. 12 at ``f_hz``."""
    rows = []
    for p in params:
        if not p.is_linear:
            continue
        ge, pe = analytic.gain_phase(analytic.discrete_response(p, [f_hz], PAPER_H_S, 'euler',
                                                                PAPER_H_S))
        gc, pc = analytic.gain_phase(analytic.continuous_response(p, [f_hz]))
        rows.append({'R': p.R, 'freq_hz': f_hz, 'd_gain_db': [float(v) for v in ge[0] - gc[0]],
                     'd_phase_deg': [float(v) for v in wrap_deg(pe[0] - pc[0])]})
    return rows


def _one_figure(name: str, title: str, params: list[IntegratorParams], amps: list[float],
                plan: FreqPlan, out: Path, log: bool) -> dict[str, object]:
    from ..plots.figures import BodeSet, plot_bode_pair, plot_richardson_check

    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)
        paper = run_sweep(params, amps, plan.paper_grid, dt_s=PAPER_H_S,
                          n_samples=plan.paper_samples, method='euler',
                          max_step=PAPER_H_S, estimator='paper')
    t_paper = time.perf_counter() - t0
    write_sweep_csv(paper, out / f'{name}_paper.csv')
    t1 = time.perf_counter()
    cs = converged_sweep(params, amps, plan)
    t_conv = time.perf_counter() - t1
    write_converged_csv(cs, out / f'{name}_converged.csv')
    labels = tuple(_labels(params, amps))
    left = BodeSet('paper: Euler h=1 ms, paper fit', paper.freq_hz, labels,
                   _flat(paper.gain_db), _flat(paper.phase_deg))
    right = BodeSet(f'converged: implicit h->0 (Richardson of {plan.levels_s[1]:g}, '
                    f'{plan.levels_s[2]:g} s), steady fit', cs.freq_hz, labels,
                    _flat(cs.gain_db), _flat(cs.phase_deg), _flat(cs.eq12_gain_db),
                    _flat(cs.eq12_phase_deg))
    plot_bode_pair(left, right, out / f'{name}.png', title)
    plot_richardson_check(cs.freq_hz, labels, _flat(cs.check_db), _flat(cs.check_deg),
                          out / f'{name}_convergence.png',
                          f'{name}: change of the h->0 extrapolation between step pairs '
                          f'(visible: {VISIBLE_DB} dB / {VISIBLE_DEG} deg)')
    lin = [ip for ip, p in enumerate(params) if p.is_linear]
    eq12_err = None
    if lin:
        eq12_err = {'gain_db': float(np.nanmax(np.abs(cs.gain_db[lin] - cs.eq12_gain_db[lin]))),
                    'phase_deg': float(np.nanmax(np.abs(wrap_deg(
                        cs.phase_deg[lin] - cs.eq12_phase_deg[lin]))))}
    bad = (np.abs(cs.check_db) >= VISIBLE_DB) | (np.abs(cs.check_deg) >= VISIBLE_DEG)
    band = cs.freq_hz <= PASS_BAND_HZ
    fails = {
        'n_points': int(bad.size), 'n_fail': int(np.count_nonzero(bad)),
        'check_max_db_to_10hz': float(np.nanmax(np.abs(cs.check_db[:, :, band]))),
        'check_max_deg_to_10hz': float(np.nanmax(np.abs(cs.check_deg[:, :, band]))),
    }
    if np.any(bad):
        ib = np.nonzero(bad)
        fails.update({
            'fail_min_freq_hz': float(cs.freq_hz[ib[2]].min()),
            'fail_max_gain_rel_db': float(np.max(cs.gain_db[bad] - np.broadcast_to(
                _ideal_gain_db(cs.freq_hz)[None, None], cs.gain_db.shape)[bad])),
            'fail_signals': sorted({SIG_NAMES[j] for j in ib[3]}),
            'n_fail_linear': int(sum(cs.params[i].is_linear for i in ib[0])),
            'fail_max_thd': float(np.nanmax(cs.thd[:, :, ib[2]])),
        })
    if log:
        print(f'figures: {name} paper {t_paper:.1f} s, converged {t_conv:.1f} s', flush=True)
    return {
        'paper_grid': plan.paper_grid, 'paper_samples': plan.paper_samples,
        'n_paper_freqs': int(paper.freq_hz.size), 'n_conv_freqs': int(cs.freq_hz.size),
        'levels_s': list(plan.levels_s), 'converged': cs.converged,
        'check_max_db': float(np.nanmax(np.abs(cs.check_db))),
        'check_max_deg': float(np.nanmax(np.abs(cs.check_deg))),
        'halving_max_db': float(np.nanmax(np.abs(cs.raw_db))),
        'halving_max_deg': float(np.nanmax(np.abs(cs.raw_deg))),
        'converged_vs_eq12': eq12_err, 'check_failures': fails,
        'compare': _compare(paper, cs),
        'chatter': _chatter_rows([p for p in params if not p.is_linear], amps),
        'euler_vs_eq12_99.6Hz': _euler_vs_eq12(params, 99.6),
        'max_thd_x3_converged': float(np.nanmax(cs.thd[..., 2])),
        'seconds_paper': t_paper, 'seconds_converged': t_conv,
    }


def freq_figures(out: Path, *, quick: bool = False, log: bool = True) -> dict[str, object]:
    """Figs. 1 and 2 (paper vs converged Bode plots, CSVs, convergence evidence)."""
    plan = freq_plan(quick)
    k = {'k1': 0.1, 'k2': 0.1, 'k3': 1.0}
    fig1 = [IntegratorParams.from_R(r, alpha3=a3, **k) for a3, r in FIG1_SETS]
    fig2 = [IntegratorParams.from_R(3.0, alpha3=0.3, **k)]
    return {
        'fig1': _one_figure('fig1', 'Fig. 1: alpha3 in {0.3, 0.5, 1} x R in {3, 4, 5}, A_m = 1',
                            fig1, [1.0], plan, out, log),
        'fig2': _one_figure('fig2', 'Fig. 2: alpha3 = 0.3, R = 3, A_m in {5, 1, 0.5}',
                            fig2, list(FIG2_AMPS), plan, out, log),
    }


# ---------------------------------------------------------------------------------------
# generated summary
# ---------------------------------------------------------------------------------------
def _fmt(v: float, nd: int = 3) -> str:
    return 'nan' if not np.isfinite(v) else f'{v:.{nd}g}'


def _freq_section(name: str, fig: dict[str, Any]) -> list[str]:
    lines = [f'### {name}', '']
    lines += [
        f"- paper column: Euler h = 1 ms, `paper` fit over {fig['paper_samples']} samples, "
        f"grid `{fig['paper_grid']}` ({fig['n_paper_freqs']} frequencies), "
        f"{fig['seconds_paper']:.1f} s.",
        f"- converged column: `implicit` at dt = max_step = {fig['levels_s']} s, `steady` fit, "
        f"Richardson-extrapolated to h -> 0 ({fig['n_conv_freqs']} frequencies), "
        f"{fig['seconds_converged']:.1f} s.  Plain halving of the finest step still moves the "
        f"curves by up to {_fmt(fig['halving_max_db'])} dB / {_fmt(fig['halving_max_deg'])} deg "
        f"(backward Euler is first order); the extrapolations of the two step pairs differ by "
        f"at most {_fmt(fig['check_max_db'])} dB / {_fmt(fig['check_max_deg'])} deg "
        f"({'invisible' if fig['converged'] else 'NOT below'} the {VISIBLE_DB} dB / "
        f"{VISIBLE_DEG} deg threshold; see `{name}_convergence.png` and the `check_*` "
        f'columns of `{name}_converged.csv`).']
    cf = fig['check_failures']
    lines.append(
        f"- up to {PASS_BAND_HZ:g} Hz the check is at most {_fmt(cf['check_max_db_to_10hz'])} dB "
        f"/ {_fmt(cf['check_max_deg_to_10hz'])} deg; {cf['n_fail']} of {cf['n_points']} "
        f"(set, frequency, signal) points exceed the threshold.")
    if cf['n_fail']:
        lines.append(
            f"  They lie at f >= {_fmt(cf['fail_min_freq_hz'])} Hz (above the pass band) in "
            f"{', '.join(cf['fail_signals'])}, "
            f"{cf['n_fail_linear']} of them on linear sets; the largest response there is "
            f"{_fmt(cf['fail_max_gain_rel_db'])} dB relative "
            f"to the ideal operator and the THD reaches {_fmt(cf['fail_max_thd'], 2)}.  Above "
            f"the cut-off the non-smooth |e|^a3 law makes the response depend on the step "
            f"less regularly than first order, so the converged column is accurate there only "
            f"to the per-point `check_db`/`check_deg` of the CSV.")
    if fig['converged_vs_eq12'] is not None:
        e = fig['converged_vs_eq12']
        lines.append(f"- linear sets, converged vs eq. 12 (independent, analytic): at most "
                     f"{_fmt(e['gain_db'])} dB / {_fmt(e['phase_deg'])} deg.")
    lines += ['', '| alpha3 | R | A_m | predicted chatter (h k3/(2 eps^4))^(1/(1-a3)) '
              '| measured (median half-step of x3 - a, Euler, 1 Hz) |',
              '|---|---|---|---|---|']
    for c in fig['chatter']:
        lines.append(f"| {c['alpha3']:g} | {c['R']:g} | {c['amplitude']:g} | "
                     f"{_fmt(c['predicted'])} | {_fmt(c['measured'])} |")
    lines += ['', 'Paper minus converged (gain dB / phase deg) for x3, x2, x1:', '',
              '| f [Hz] | alpha3 | R | A_m | x3 | x2 | x1 |', '|---|---|---|---|---|---|---|']
    for r in fig['compare']:
        cells = [f"{_fmt(r['d_gain_db'][j], 2)} / {_fmt(r['d_phase_deg'][j], 2)}"
                 for j in (2, 1, 0)]
        lines.append(f"| {r['freq_hz']:g} | {r['alpha3']:g} | {r['R']:g} | "
                     f"{r['amplitude']:g} | " + ' | '.join(cells) + ' |')
    lines.append('')
    return lines


def _freq_findings(figs: dict[str, Any]) -> list[str]:
    f1 = figs.get('fig1') or figs.get('fig2')
    assert f1 is not None
    comp = f1['compare']
    out = ['### Where and why the columns differ', '']
    ch = [c for c in f1['chatter'] if c['predicted'] > 0]
    if ch:
        worst = max(ch, key=lambda c: c['predicted'])
        ratio = [c['measured'] / c['predicted'] for c in ch]
        out.append(
            f"1. **Euler chattering (alpha3 < 1).**  Explicit Euler on the fast coordinate "
            f"e = x3 - a is e' = e - (h k3/eps^4)|e|^a3 sgn e, whose 2-cycle e -> -e has "
            f"amplitude (h k3/(2 eps^4))^(1/(1-a3)): up to {_fmt(worst['predicted'])} "
            f"(alpha3 = {worst['alpha3']:g}, R = {worst['R']:g}) at h = 1 ms.  Measured on "
            f"a 1 Hz sine: measured/predicted = "
            f"{', '.join(_fmt(r, 2) for r in ratio)}; the cycle is clean where the "
            f"prediction is well above the input's own change per step A w h (6.3e-3 at "
            f"1 Hz, A = 1) and the k1, k2 terms are small; below that the measurement is "
            f"swamped (see the table).  The continuous-time integrator does not "
            f"chatter; its x3 follows the input within the invariant band of the fast "
            f"dynamics.")
    lo = [r for r in comp if r['freq_hz'] == KEY_FREQS_HZ[0]]
    if lo:
        w = max(lo, key=lambda r: abs(r['d_gain_db'][0]))
        lin = [r for r in lo if r['alpha3'] == 1.0]
        band_rows = [r for r in comp if r['freq_hz'] <= PASS_BAND_HZ + 0.1]
        x1_band = max(abs(r['d_gain_db'][0]) for r in band_rows)
        x23_band = max(abs(v) for r in band_rows for v in r['d_gain_db'][1:])
        txt = ''
        if lin:
            txt = (' For the linear sets the x1 gain error of the paper fit at 0.1 Hz is ' +
                   ', '.join(f"{_fmt(r['d_gain_db'][0], 2)} dB (R = {r['R']:g})"
                             for r in lin) + '.')
        out.append(
            f"2. **Fit window vs the slow mode.**  The paper starts from x = 0 with the sine "
            f"from t = 0 and fits sin/cos over the whole record, so the start transient stays "
            f"in the fit.  The integral of A sin(w t) from 0 has the mean A/w (x2) and so a "
            f"ramp A t/w (x1); the integrator removes them only with its slow pair (about "
            f"0.02 Hz, decay time ~500 s at R = 5, longer than the 50 s record), and the "
            f"sin/cos projection of that ramp corrupts the x1 (and at low f the x2) fit.  At "
            f"0.1 Hz the largest x1 gain difference is {_fmt(w['d_gain_db'][0], 2)} dB "
            f"(alpha3 = {w['alpha3']:g}, R = {w['R']:g}).{txt}  Up to 10.1 Hz the x1 gain of "
            f"the two columns differs by up to {_fmt(x1_band, 2)} dB while x2 and x3 agree "
            f"within {_fmt(x23_band, 2)} dB: the ramp's projection, not the integrator.")
    hi = [r for r in comp if r['freq_hz'] == KEY_FREQS_HZ[-1]]
    ev = f1.get('euler_vs_eq12_99.6Hz') or []
    if hi:
        mx = max(abs(r['d_phase_deg'][2]) for r in hi)
        txt = ''
        if ev:
            txt = (' The exact discrete response of Euler (h = 1 ms, input held at the older '
                   'sample) differs from eq. 12 at 99.6 Hz by ' +
                   ', '.join(f"{_fmt(e['d_gain_db'][2], 2)} dB / "
                             f"{_fmt(e['d_phase_deg'][2], 3)} deg (R = {e['R']:g})"
                             for e in ev) +
                   f" in x3: the hold delay alone is 360 f h/2 = {180 * 99.6e-3:.1f} deg, and "
                   "x2 and x1 add one more h/2 lag each.")
        out.append(
            f"3. **Sampling near 100 Hz.**  At 100 Hz there are only 10 samples per period "
            f"(Nyquist is 500 Hz, so nothing aliases), but Euler's error grows like w h: "
            f"the x3 phase of the two columns differs by up to {_fmt(mx, 3)} deg at "
            f"99.6 Hz.{txt}")
    mid = [r for r in comp if r['freq_hz'] in (1.1, 10.1)]
    if mid:
        lin_mid = [r for r in mid if r['alpha3'] == 1.0]
        nl_mid = [r for r in mid if r['alpha3'] != 1.0]

        def _mx(rows: list[dict[str, Any]], key: str) -> float:
            # x3 and x2 only (x1 of the paper column is the fit-window artefact of item 2)
            return max((abs(v) for r in rows for v in r[key][1:]), default=float('nan'))

        out.append(
            f"4. **In band (1.1 and 10.1 Hz), x3 and x2** agree to "
            f"{_fmt(_mx(lin_mid, 'd_gain_db'), 2)} dB / {_fmt(_mx(lin_mid, 'd_phase_deg'), 2)} "
            f"deg on the linear sets (Euler's w h error); on the nonlinear sets by up to "
            f"{_fmt(_mx(nl_mid, 'd_gain_db'), 2)} dB / {_fmt(_mx(nl_mid, 'd_phase_deg'), 2)} "
            f"deg, the effect of the chattering on the averaged dynamics.")
    out.append('')
    return out


def _time_section(res: dict[str, Any]) -> list[str]:
    lines = ['## Figs. 3-6: Section IV time-domain scenario', '',
             'Input a = a03 + delta, a03 = -0.1*3.14^2 sin(3.14 t), x(0) = (0, 1, 0), R = 5, '
             'k = (0.1, 0.1, 1).  Truth: the zero-mean integrals a02 = 0.314 cos(3.14 t), '
             'a01 = 0.1 sin(3.14 t) (what a band-pass integrator converges to; the integrals '
             'from 0 would add -0.314 and -0.314 t).  a02(0) = 0.314 while x2(0) = 1: x2 '
             'starts 0.686 m/s off.', '',
             '| alpha3 | column | window [s] | RMS x1 [m] | RMS x2 [m/s] | RMS x3 [m/s^2] |',
             '|---|---|---|---|---|---|']
    for key, r in res.items():
        for win in ('rms_early', 'rms_late'):
            w = r[win]
            for col in ('paper', 'converged'):
                v = w[col]
                lines.append(f"| {r['alpha3']:g} | {col} | {w['window_s'][0]:g}-"
                             f"{w['window_s'][1]:g} | {_fmt(v['x1'])} | {_fmt(v['x2'])} | "
                             f"{_fmt(v['x3'])} |")
        del key
    lines.append('')
    for r in res.values():
        hc = r['halving_changes'][-1]
        lines.append(
            f"- alpha3 = {r['alpha3']:g} ({', '.join(r['figures'])}): converged step "
            f"h = {r['converged_max_step_s']:g} s; halving it last moved x1, x2, x3 by "
            f"{_fmt(hc['x1'], 2)}, {_fmt(hc['x2'], 2)}, {_fmt(hc['x3'], 2)} of their plotted "
            f"range ({'invisible' if r['converged'] else 'NOT converged'}, "
            f"`{r['figures'][1]}_halving.png`).  Euler chattering of x3 - a at the end: "
            f"{_fmt(r['chatter_measured'])} measured, {_fmt(r['chatter_predicted'])} "
            f"predicted (converged run: {_fmt(r['chatter_converged'], 2)}).  Mean of x3 - a "
            f"over 1-5 s (the rate at which x2's initial error is removed): paper "
            f"{_fmt(r['mean_x3_minus_a_1_5s']['paper'])}, converged "
            f"{_fmt(r['mean_x3_minus_a_1_5s']['converged'])} m/s^2.  max|x1|: paper "
            f"{_fmt(r['max_abs_x1_paper'])} m, converged {_fmt(r['max_abs_x1_converged'])} m.")
    nl = res.get('alpha3=0.3')
    lin = res.get('alpha3=1')
    lines.append('')
    if nl is not None:
        p_late = nl['rms_late']['paper']
        c_late = nl['rms_late']['converged']
        drift = nl['mean_x3_minus_a_1_5s']
        ratio = abs(drift['paper'] / drift['converged'])
        lines.append(
            f"**alpha3 = 0.3 (Figs. 3, 4).**  The paper's Euler run removes the initial x2 "
            f"error within tens of seconds (late RMS x2 {_fmt(p_late['x2'])} m/s, x1 "
            f"{_fmt(p_late['x1'])} m) because the chattering (amplitude "
            f"~{_fmt(nl['chatter_predicted'], 2)}) averages the |e|^0.3 law into a much "
            f"stiffer correction: its mean x3 - a is "
            f"{_fmt(ratio, 2)} times the continuous-time value.  The converged "
            f"continuous-time integrator "
            f"keeps x3 - a ~ -((k1|eps x1|^a1 + k2|eps^2 x2|^a2)/k3)^(1/a3), a few 1e-3, so "
            f"x2 keeps most of its initial error for hundreds of seconds (RMS x2 error "
            f"{_fmt(nl['rms_early']['converged']['x2'])} m/s at "
            f"{nl['rms_early']['window_s'][0]:g}-{nl['rms_early']['window_s'][1]:g} s) and x1 "
            f"drifts to "
            f"{_fmt(nl['max_abs_x1_converged'])} m (late RMS x1 {_fmt(c_late['x1'])} m, "
            f"x2 {_fmt(c_late['x2'])} m/s).  The paper's 'no drift' (Fig. 4) is a property "
            f"of its Euler discretisation at h = 1 ms, not of eq. 1.  In both runs x3 follows "
            f"the noisy input (RMS x3 - a03 ~ 0.11 = RMS of delta): eq. 1's x3 does not "
            f"filter delta; x2 and x1 attenuate it by 1/w and 1/w^2.")
    if lin is not None:
        d = {k: abs(lin['rms_late']['paper'][k] - lin['rms_late']['converged'][k])
             for k in ('x1', 'x2', 'x3')}
        lines.append('')
        lines.append(
            f"**alpha3 = 1 (Figs. 5, 6).**  Euler at h = 1 ms is accurate here (h k3/eps^4 = "
            f"0.625 < 2, no chattering): the late RMS errors of the two columns differ by "
            f"{_fmt(d['x1'], 2)} m, {_fmt(d['x2'], 2)} m/s, {_fmt(d['x3'], 2)} m/s^2.  Both "
            f"show the paper's 'slow convergence': the initial x2 error decays with the slow "
            f"pair, time constant {_fmt(lin['slow_mode_time_constant_s'])} s.")
    lines.append('')
    return lines


def render_summary(summary: dict[str, Any]) -> str:
    """Markdown summary of a figures run (every number comes from ``summary``)."""
    kind = 'QUICK coarse grid: not the full run' if summary['quick'] else 'full grid'
    lines = ['# Paper figures: paper procedure vs converged answer', '',
             f"Generated by `python -m double_integrator_ros figures` "
             f"({kind}), total {summary.get('seconds_total', float('nan')):.0f} s.  "
             'Numbers below are computed in this run (see summary.json).', '']
    if 'frequency' in summary:
        figs = summary['frequency']
        lines += ['## Figs. 1-2: frequency sweeps', '']
        for name in ('fig1', 'fig2'):
            if name in figs:
                lines += _freq_section(name, figs[name])
        lines += _freq_findings(figs)
    if 'time' in summary:
        lines += _time_section(summary['time'])
    return '\n'.join(lines) + '\n'


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``figures``."""
    ap = argparse.ArgumentParser(
        prog='figures', description=__doc__.split('\n\n')[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('--out', type=Path, required=True, help='output directory')
    ap.add_argument('--quick', action='store_true',
                    help='coarse grid for tests: few frequencies, short records, 100 s '
                         'instead of 2000 s (numbers then differ from the full run)')
    ap.add_argument('--only', choices=('freq', 'time'), default=None,
                    help='only the frequency (1-2) or the time (3-6) figures')
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status."""
    args = build_parser().parse_args(argv)
    out: Path = args.out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        print(f'figures: error: cannot create {out}: {err}', file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    summary: dict[str, object] = {'quick': bool(args.quick)}
    try:
        if args.only in (None, 'freq'):
            summary['frequency'] = freq_figures(out, quick=args.quick)
        if args.only in (None, 'time'):
            summary['time'] = time_figures(out, long_s=100.0 if args.quick else 2000.0)
    except (IntegratorError, ConfigError) as err:
        print(f'figures: error: {err}', file=sys.stderr)
        return 2
    summary['seconds_total'] = time.perf_counter() - t0
    (out / 'summary.json').write_text(json.dumps(summary, indent=2, default=float) + '\n')
    (out / 'summary.md').write_text(render_summary(summary))
    print(f'figures: wrote {out}/summary.md in {summary["seconds_total"]:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
