"""The written findings of a figures run: markdown whose every number comes from the run.

:class:`FiguresRun` gathers the results of one run (:class:`~.frequency.FigureComparison`
per Bode figure, :class:`~.time_domain.TimeComparison` per alpha3 of Section IV);
:func:`render_summary` writes ``summary.md`` from it and :meth:`FiguresRun.to_json` gives
``summary.json``.  Numbers that are not measured come from the closed forms
(:mod:`..analytic`: the slow mode's frequency and decay time from the poles) or from the
run's own settings (step, record length, key frequencies, the scenario's signals).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...params import IntegratorParams
from .. import analytic
from .frequency import (
    CHATTER_FREQ_HZ,
    KEY_FREQS_HZ,
    PAPER_H_S,
    PASS_BAND_HZ,
    ColumnDiff,
    FigureComparison,
)
from .time_domain import DRIFT_WINDOW_S, TimeComparison


@dataclass(frozen=True)
class FiguresRun:
    """Everything one ``figures`` run computed (empty dicts: that part was not run)."""

    quick: bool
    frequency: dict[str, FigureComparison] = field(default_factory=dict)   # 'fig1', 'fig2'
    time: dict[str, TimeComparison] = field(default_factory=dict)   # 'alpha3=0.3', ...
    seconds_total: float = float('nan')
    cpu_seconds: float = float('nan')      # CPU time of the process (all threads)
    load_average: float | None = None      # 1-minute load average at the end of the run
    n_cpus: int | None = None
    tune_seconds: float | None = None      # the tuning example of the docs page, if run
    refine_seconds: float | None = None    # the refinement cross-check of the docs page

    def to_json(self) -> dict[str, Any]:
        """The numbers as ``summary.json`` stores them."""
        out: dict[str, Any] = {'quick': self.quick}
        if self.frequency:
            out['frequency'] = {k: v.to_json() for k, v in self.frequency.items()}
        if self.time:
            out['time'] = {k: v.to_json() for k, v in self.time.items()}
        out['seconds_total'] = self.seconds_total
        out['cpu_seconds'] = self.cpu_seconds
        out['load_average'] = self.load_average
        return out


def _fmt(v: float, nd: int = 3) -> str:
    return 'nan' if not np.isfinite(v) else f'{v:.{nd}g}'


def _ms(h_s: float) -> str:
    return f'{h_s * 1e3:g} ms'


def freq_section(name: str, fig: FigureComparison) -> list[str]:
    """Markdown lines of one Bode figure: both columns, the evidence, the tables."""
    js = fig.to_json()
    ev = fig.evidence
    orb = js['orbit']
    lines = [f'### {name}', '']
    lines += [
        f"- paper column: Euler h = {_ms(PAPER_H_S)}, `paper` fit over {js['paper_samples']} "
        f"samples, grid `{js['paper_grid']}` ({js['n_paper_freqs']} frequencies), "
        f"{fig.seconds_paper:.1f} s.",
        f"- converged column: the periodic orbit of eq. 1 at each of {js['n_conv_freqs']} "
        f"frequencies (`orbit` estimator: Newton on the period map of `implicit` at N "
        f"samples per period, the first harmonic over one period, N doubled from "
        f"{orb['samples0']} and Romberg-extrapolated in h = T/N until the estimate moves by "
        f"less than {orb['tol_db']:g} dB / {orb['tol_deg']:g} deg; no transient, no record), "
        f"{fig.seconds_converged:.1f} s, N up to {ev.samples_per_period_max}, "
        f"{js['periods']} period maps.  The last refinement moved the curves by at most "
        f"{_fmt(ev.check_max_db)} dB / {_fmt(ev.check_max_deg)} deg "
        f"({ev.n_not_converged} of {ev.n_points} orbits above the tolerance; "
        f"`{name}_convergence.png`, the `check_*` columns of `{name}_converged.csv`); plain "
        f"halving of the finest step still moves them by up to {_fmt(ev.halving_max_db)} dB "
        f"/ {_fmt(ev.halving_max_deg)} deg (backward Euler is first order: that is what the "
        f"extrapolation removes).",
        f"- up to {PASS_BAND_HZ:g} Hz the last move is at most "
        f"{_fmt(ev.check_max_db_to_10hz)} dB / {_fmt(ev.check_max_deg_to_10hz)} deg."]
    if ev.unstable:
        curves = '; '.join(
            f"alpha3 = {u.alpha3:g}, R = {u.R:g}, A_m = {u.amplitude:g}: {u.n_unstable} from "
            f"{_fmt(u.min_freq_hz)} Hz (largest {_fmt(u.floquet_max, 4)})" for u in ev.unstable)
        lines.append(
            f"- {ev.n_unstable} of {ev.n_points} orbits are unstable (a Floquet multiplier of "
            f"modulus above 1; `floquet_max` in the CSV): {curves}.  There a long simulation "
            f"leaves the orbit (a perturbation grows by that factor per period), so the "
            f"converged curve is the periodic response, not what a long record settles to.")
    else:
        lines.append(f"- every orbit is stable (largest Floquet multiplier modulus "
                     f"{_fmt(float(np.nanmax(fig.converged.floquet_max)), 6)}).")
    if fig.converged_vs_eq12_db_deg is not None:
        g, p = fig.converged_vs_eq12_db_deg
        lines.append(f"- linear sets, converged vs eq. 12 (independent, analytic): at most "
                     f"{_fmt(g)} dB / {_fmt(p)} deg.")
    lines += ['', '| alpha3 | R | A_m | predicted chatter (h k3/(2 eps^4))^(1/(1-a3)) '
              f'| measured (median half-step of x3 - a, Euler, {CHATTER_FREQ_HZ:g} Hz) |',
              '|---|---|---|---|---|']
    for c in fig.chatter:
        lines.append(f"| {c.alpha3:g} | {c.R:g} | {c.amplitude:g} | "
                     f"{_fmt(c.predicted_mps2)} | {_fmt(c.measured_mps2)} |")
    lines += ['', 'Paper minus converged (gain dB / phase deg) for x3, x2, x1:', '',
              '| f [Hz] | alpha3 | R | A_m | x3 | x2 | x1 |', '|---|---|---|---|---|---|---|']
    for r in fig.compare:
        cells = [f"{_fmt(r.d_gain_db[j], 2)} / {_fmt(r.d_phase_deg[j], 2)}" for j in (2, 1, 0)]
        lines.append(f"| {r.freq_hz:g} | {r.alpha3:g} | {r.R:g} | "
                     f"{r.amplitude:g} | " + ' | '.join(cells) + ' |')
    lines.append('')
    return lines


def _slowest_linear(params: Sequence[IntegratorParams]) -> tuple[IntegratorParams,
                                                                 analytic.Mode]:
    """The set whose linear case (alpha3 = 1, same eps and k) has the slowest mode."""
    modes = [(p, analytic.slow_mode(IntegratorParams(epsilon=p.epsilon, k1=p.k1, k2=p.k2,
                                                      k3=p.k3, alpha3=1.0)))
             for p in params]
    return max(modes, key=lambda pm: pm[1].time_constant_s)


def _item_chatter(f1: FigureComparison) -> str | None:
    ch = [c for c in f1.chatter if c.predicted_mps2 > 0]
    if not ch:
        return None
    worst = max(ch, key=lambda c: c.predicted_mps2)
    ratio = [c.measured_mps2 / c.predicted_mps2 for c in ch]
    step = 2.0 * math.pi * CHATTER_FREQ_HZ * PAPER_H_S     # A w h at A = 1
    return (
        f"1. **Euler chattering (alpha3 < 1).**  Explicit Euler on the fast coordinate "
        f"e = x3 - a is e' = e - (h k3/eps^4)|e|^a3 sgn e, whose 2-cycle e -> -e has "
        f"amplitude (h k3/(2 eps^4))^(1/(1-a3)): up to {_fmt(worst.predicted_mps2)} "
        f"(alpha3 = {worst.alpha3:g}, R = {worst.R:g}) at h = {_ms(PAPER_H_S)}.  Measured on "
        f"a {CHATTER_FREQ_HZ:g} Hz sine: measured/predicted = "
        f"{', '.join(_fmt(r, 2) for r in ratio)}; the cycle is clean where the "
        f"prediction is well above the input's own change per step A w h ({_fmt(step, 2)} at "
        f"{CHATTER_FREQ_HZ:g} Hz, A = 1) and the k1, k2 terms are small; below that the "
        f"measurement is swamped (see the table).  The continuous-time integrator does not "
        f"chatter; its x3 follows the input within the invariant band of the fast "
        f"dynamics.")


def _item_fit_window(f1: FigureComparison) -> str | None:
    comp = f1.compare
    f_lo = KEY_FREQS_HZ[0]
    lo = [r for r in comp if r.freq_hz == f_lo]
    if not lo:
        return None
    w = max(lo, key=lambda r: abs(r.d_gain_db[0]))
    lin = [r for r in lo if r.alpha3 == 1.0]
    band_rows = [r for r in comp if r.freq_hz <= PASS_BAND_HZ + 0.1]
    f_band = max(r.freq_hz for r in band_rows)
    x1_band = max(abs(r.d_gain_db[0]) for r in band_rows)
    x23_band = max(abs(v) for r in band_rows for v in r.d_gain_db[1:])
    txt = ''
    if lin:
        txt = (f' For the linear sets the x1 gain error of the paper fit at {f_lo:g} Hz is ' +
               ', '.join(f"{_fmt(r.d_gain_db[0], 2)} dB (R = {r.R:g})" for r in lin) + '.')
    slow_p, mode = _slowest_linear(f1.params)
    record_s = f1.plan.paper_record_s
    than = 'longer' if mode.time_constant_s > record_s else 'not longer'
    return (
        f"2. **Fit window vs the slow mode.**  The paper starts from x = 0 with the sine "
        f"from t = 0 and fits sin/cos over the whole record, so the start transient stays "
        f"in the fit.  The integral of A sin(w t) from 0 has the mean A/w (x2) and so a "
        f"ramp A t/w (x1); the integrator removes them only with its slow pair (about "
        f"{_fmt(mode.wn_hz, 1)} Hz, decay time {_fmt(mode.time_constant_s)} s at "
        f"R = {slow_p.R:g}, {than} than the {record_s:g} s record), and the "
        f"sin/cos projection of that ramp corrupts the x1 (and at low f the x2) fit.  At "
        f"{f_lo:g} Hz the largest x1 gain difference is {_fmt(w.d_gain_db[0], 2)} dB "
        f"(alpha3 = {w.alpha3:g}, R = {w.R:g}).{txt}  Up to {f_band:g} Hz the x1 gain of "
        f"the two columns differs by up to {_fmt(x1_band, 2)} dB while x2 and x3 agree "
        f"within {_fmt(x23_band, 2)} dB: the ramp's projection, not the integrator.")


def _item_sampling(f1: FigureComparison) -> str | None:
    f_hi = KEY_FREQS_HZ[-1]
    hi = [r for r in f1.compare if r.freq_hz == f_hi]
    if not hi:
        return None
    mx = max(abs(r.d_phase_deg[2]) for r in hi)
    txt = ''
    if f1.euler_vs_eq12:
        txt = (f' The exact discrete response of Euler (h = {_ms(PAPER_H_S)}, input held at '
               f'the older sample) differs from eq. 12 at {f_hi:g} Hz by ' +
               ', '.join(f"{_fmt(e.d_gain_db[2], 2)} dB / "
                         f"{_fmt(e.d_phase_deg[2], 3)} deg (R = {e.R:g})"
                         for e in f1.euler_vs_eq12) +
               f" in x3: the hold delay alone is 360 f h/2 = {180 * f_hi * PAPER_H_S:.1f} deg, "
               "and x2 and x1 add one more h/2 lag each.")
    near = round(f_hi, -1)      # the grid's top, in round numbers
    return (
        f"3. **Sampling near {near:g} Hz.**  At {near:g} Hz there are only "
        f"{1.0 / (near * PAPER_H_S):.0f} samples per period (Nyquist is "
        f"{0.5 / PAPER_H_S:g} Hz, so nothing aliases), but Euler's error grows like w h: "
        f"the x3 phase of the two columns differs by up to {_fmt(mx, 3)} deg at "
        f"{f_hi:g} Hz.{txt}")


def _item_in_band(f1: FigureComparison) -> str | None:
    f_mid = KEY_FREQS_HZ[1:3]
    mid = [r for r in f1.compare if r.freq_hz in f_mid]
    if not mid:
        return None
    lin_mid = [r for r in mid if r.alpha3 == 1.0]
    nl_mid = [r for r in mid if r.alpha3 != 1.0]

    def _mx(rows: list[ColumnDiff], key: str) -> float:
        # x3 and x2 only (x1 of the paper column is the fit-window artefact of item 2)
        return max((abs(v) for r in rows for v in getattr(r, key)[1:]), default=float('nan'))

    return (
        f"4. **In band ({' and '.join(f'{f:g}' for f in f_mid)} Hz), x3 and x2** agree to "
        f"{_fmt(_mx(lin_mid, 'd_gain_db'), 2)} dB / {_fmt(_mx(lin_mid, 'd_phase_deg'), 2)} "
        f"deg on the linear sets (Euler's w h error); on the nonlinear sets by up to "
        f"{_fmt(_mx(nl_mid, 'd_gain_db'), 2)} dB / {_fmt(_mx(nl_mid, 'd_phase_deg'), 2)} "
        f"deg, the effect of the chattering on the averaged dynamics.")


def freq_findings(figs: dict[str, FigureComparison]) -> list[str]:
    """Markdown lines of the numbered findings: where and why the two columns differ."""
    f1 = figs.get('fig1') or figs.get('fig2')
    assert f1 is not None
    out = ['### Where and why the columns differ', '']
    for item in (_item_chatter, _item_fit_window, _item_sampling, _item_in_band):
        text = item(f1)
        if text is not None:
            out.append(text)
    out.append('')
    return out


def scenario_intro(r: TimeComparison) -> str:
    """The Section IV scenario in one paragraph: input, start, truth, initial x2 error."""
    sc = r.paper.scenario
    p = sc.params
    (ref,) = sc.reference.components
    a, w = ref.amplitude, ref.omega_rad_s
    _, x2_0, _ = (float(v[0]) for v in sc.truth(np.zeros(1)))
    return (
        f"Input a = a03 + delta, a03 = {_fmt(a, 4)} sin({w:g} t), x(0) = "
        f"({', '.join(f'{v:g}' for v in sc.x0)}), R = {p.R:g}, "
        f"k = ({p.k1:g}, {p.k2:g}, {p.k3:g}).  Truth: the zero-mean integrals a02 = "
        f"{_fmt(-a / w)} cos({w:g} t), a01 = {_fmt(-a / w ** 2)} sin({w:g} t) (what a "
        f"band-pass integrator converges to; the integrals from 0 would add {_fmt(a / w)} "
        f"and {_fmt(a / w)} t).  a02(0) = {_fmt(x2_0)} while x2(0) = {sc.x0[1]:g}: x2 starts "
        f"{_fmt(r.x2_error_start_mps)} m/s off.")


def time_section(res: dict[str, TimeComparison], intro: bool = True) -> list[str]:
    """Markdown lines of Figs. 3-6: RMS table, step halving, drift, chattering.

    ``intro``: open with the scenario's paragraph (:func:`scenario_intro`).
    """
    first = next(iter(res.values()))
    lines = ['## Figs. 3-6: Section IV time-domain scenario', '',
             *([scenario_intro(first), ''] if intro else []),
             '| alpha3 | column | window [s] | RMS x1 [m] | RMS x2 [m/s] | RMS x3 [m/s^2] |',
             '|---|---|---|---|---|---|']
    for r in res.values():
        for w in (r.rms_early, r.rms_late):
            for col, v in (('paper', w.paper), ('converged', w.converged)):
                lines.append(f"| {r.alpha3:g} | {col} | {w.window_s[0]:g}-"
                             f"{w.window_s[1]:g} | {_fmt(v['x1'])} | {_fmt(v['x2'])} | "
                             f"{_fmt(v['x3'])} |")
    lines.append('')
    d0, d1 = DRIFT_WINDOW_S
    for r in res.values():
        hc = r.halving.changes[-1]
        lines.append(
            f"- alpha3 = {r.alpha3:g} ({', '.join(r.figures)}): converged step "
            f"h = {r.converged.max_step_s:g} s; halving it last moved x1, x2, x3 by "
            f"{_fmt(hc['x1'], 2)}, {_fmt(hc['x2'], 2)}, {_fmt(hc['x3'], 2)} of their plotted "
            f"range ({'invisible' if r.halving.converged else 'NOT converged'}, "
            f"`{r.figures[1]}_halving.png`).  Euler chattering of x3 - a at the end: "
            f"{_fmt(r.chatter_measured_mps2)} measured, {_fmt(r.chatter_predicted_mps2)} "
            f"predicted (converged run: {_fmt(r.chatter_converged_mps2, 2)}).  Mean of x3 - a "
            f"over {d0:g}-{d1:g} s (the rate at which x2's initial error is removed): paper "
            f"{_fmt(r.mean_x3_minus_a_mps2['paper'])}, converged "
            f"{_fmt(r.mean_x3_minus_a_mps2['converged'])} m/s^2.  max|x1|: paper "
            f"{_fmt(r.max_abs_x1_paper_m)} m, converged {_fmt(r.max_abs_x1_converged_m)} m.")
    lines.append('')
    nl = next((r for r in res.values() if r.alpha3 < 1.0), None)
    lin = next((r for r in res.values() if r.alpha3 == 1.0), None)
    h = _ms(PAPER_H_S)
    if nl is not None:
        p_late, c_late = nl.rms_late.paper, nl.rms_late.converged
        drift = nl.mean_x3_minus_a_mps2
        ratio = abs(drift['paper'] / drift['converged'])
        e0, e_end = nl.x2_error_start_mps, nl.x2_error_end_mps['converged']
        share = 'most' if abs(e_end) > 0.5 * abs(e0) else 'part'
        ew = nl.rms_early.window_s
        lines.append(
            f"**alpha3 = {nl.alpha3:g} (Figs. {', '.join(f[3:] for f in nl.figures)}).**  The "
            f"paper's Euler run removes the initial x2 error (x2 - a02 = "
            f"{_fmt(nl.x2_error_end_mps['paper'], 2)} m/s at t = {nl.long_s:g} s, late RMS x2 "
            f"{_fmt(p_late['x2'])} m/s, x1 {_fmt(p_late['x1'])} m) because the chattering "
            f"(amplitude ~{_fmt(nl.chatter_predicted_mps2, 2)}) averages the "
            f"|e|^{nl.alpha3:g} law into a much stiffer correction: its mean x3 - a is "
            f"{_fmt(ratio, 2)} times the continuous-time value.  The converged "
            f"continuous-time integrator keeps x3 - a ~ "
            f"-((k1|eps x1|^a1 + k2|eps^2 x2|^a2)/k3)^(1/a3), {_fmt(drift['converged'], 2)} "
            f"m/s^2 over {d0:g}-{d1:g} s, so x2 keeps {share} of its initial error "
            f"({_fmt(e_end, 2)} of {_fmt(e0, 3)} m/s left at t = {nl.long_s:g} s; RMS x2 error "
            f"{_fmt(nl.rms_early.converged['x2'])} m/s at {ew[0]:g}-{ew[1]:g} s) and x1 "
            f"drifts to {_fmt(nl.max_abs_x1_converged_m)} m (late RMS x1 "
            f"{_fmt(c_late['x1'])} m, x2 {_fmt(c_late['x2'])} m/s).  The paper's 'no drift' "
            f"(Fig. {nl.figures[1][3:]}) is a property of its Euler discretisation at h = {h}, "
            f"not of eq. 1.  In both runs x3 follows the noisy input (RMS x3 - a03 "
            f"{_fmt(c_late['x3'], 2)}, RMS of delta {_fmt(nl.noise_rms_mps2, 2)}): eq. 1's x3 "
            f"does not filter delta; x2 and x1 attenuate it by 1/w and 1/w^2.")
    if lin is not None:
        d = {k: abs(lin.rms_late.paper[k] - lin.rms_late.converged[k])
             for k in ('x1', 'x2', 'x3')}
        p = lin.paper.scenario.params
        gain = PAPER_H_S * p.k3 / p.epsilon ** 4
        lines.append('')
        lines.append(
            f"**alpha3 = 1 (Figs. {', '.join(f[3:] for f in lin.figures)}).**  Euler at h = {h} "
            f"is accurate here (h k3/eps^4 = {_fmt(gain)} {'<' if gain < 2 else '>='} 2, "
            f"{'no chattering' if gain < 2 else 'unstable fast mode'}): the late RMS errors "
            f"of the two columns differ by {_fmt(d['x1'], 2)} m, {_fmt(d['x2'], 2)} m/s, "
            f"{_fmt(d['x3'], 2)} m/s^2.  Both show the paper's 'slow convergence': the "
            f"initial x2 error decays with the slow pair, time constant "
            f"{_fmt(lin.slow_mode_time_constant_s)} s.")
    lines.append('')
    return lines


def render_summary(run: FiguresRun) -> str:
    """Markdown summary of a figures run (every number comes from ``run``)."""
    kind = 'QUICK coarse grid: not the full run' if run.quick else 'full grid'
    lines = ['# Paper figures: paper procedure vs converged answer', '',
             f"Generated by `python -m double_integrator_ros figures` "
             f"({kind}), total {run.seconds_total:.0f} s.  "
             'Numbers below are computed in this run (see summary.json).', '']
    if run.frequency:
        lines += ['## Figs. 1-2: frequency sweeps', '']
        for name in ('fig1', 'fig2'):
            if name in run.frequency:
                lines += freq_section(name, run.frequency[name])
        lines += freq_findings(run.frequency)
    if run.time:
        lines += time_section(run.time)
    return '\n'.join(lines) + '\n'
