"""Figs. 3-6 of the paper (Section IV), twice: Euler at h = 1 ms against the converged run.

The converged run is backward Euler (``implicit``) with a substep halved until halving it
again moves nothing visible (:func:`converge_time`); :func:`compare_time` runs both columns
and returns a :class:`TimeComparison` with every number the written findings quote.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..signals import (
    ScenarioRun,
    chatter_amplitude,
    chatter_prediction,
    paper_scenario,
    run_scenario,
    slow_mode_time_constant_s,
)
from .frequency import PAPER_H_S

#: "Nothing visible": a change below this fraction of a curve's plotted range (about a
#: pixel of a 1000-pixel axis).
VISIBLE_FRACTION = 1e-3
MAX_HALVINGS = 5
#: The paper's figures of the Section IV scenario: alpha3 -> (short run, long run).
TIME_FIGURES: dict[float, tuple[str, str]] = {0.3: ('fig3', 'fig4'), 1.0: ('fig5', 'fig6')}
#: Window (s) over which the mean of x3 - a gives the rate at which x2's initial error is
#: removed.
DRIFT_WINDOW_S = (1.0, 5.0)
STATES = ('x1', 'x2', 'x3')


@dataclass(frozen=True)
class Converged:
    """Result of the step-halving search: the accepted run and the evidence."""

    run: ScenarioRun
    runs: tuple[ScenarioRun, ...]
    changes: tuple[dict[str, float], ...]  # per halving: state -> max|diff| / range
    converged: bool


def _relative_change(coarse: ScenarioRun, fine: ScenarioRun) -> dict[str, float]:
    out = {}
    for key in STATES:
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


@dataclass(frozen=True)
class RmsWindow:
    """RMS errors (x1 m, x2 m/s, x3 m/s^2) of both columns over one window of the run."""

    window_s: tuple[float, float]
    paper: dict[str, float]
    converged: dict[str, float]

    def to_json(self) -> dict[str, object]:
        """As summary.json stores it."""
        return {'window_s': self.window_s, 'paper': self.paper, 'converged': self.converged}


def _rms_row(run: ScenarioRun, window: tuple[float, float]) -> dict[str, float]:
    r = run.rms([window])
    return {k: v[0] for k, v in r.items()}


def _rms_window(paper: ScenarioRun, conv: ScenarioRun, window: tuple[float, float]
                ) -> RmsWindow:
    return RmsWindow(window, _rms_row(paper, window), _rms_row(conv, window))


@dataclass(frozen=True)
class TimeComparison:
    """One alpha3 of Section IV (two figures): both columns and the numbers of the findings.

    Chattering amplitudes are of x3 - a (m/s^2) over the run's last seconds; the drift is
    the mean of x3 - a over :data:`DRIFT_WINDOW_S` (m/s^2).
    """

    figures: tuple[str, str]
    paper: ScenarioRun
    halving: Converged
    short_s: float
    rms_early: RmsWindow
    rms_late: RmsWindow
    chatter_measured_mps2: float
    chatter_converged_mps2: float
    chatter_predicted_mps2: float
    mean_x3_minus_a_mps2: dict[str, float]          # 'paper', 'converged'
    x2_error_start_mps: float                       # x2(0) - a02(0)
    x2_error_end_mps: dict[str, float]              # at the end of the run, by column
    noise_rms_mps2: float                           # RMS of the input noise delta
    slow_mode_time_constant_s: float
    max_abs_x1_converged_m: float
    max_abs_x1_paper_m: float
    seconds: float

    @property
    def converged(self) -> ScenarioRun:
        """The accepted (converged) implicit run."""
        return self.halving.run

    @property
    def alpha3(self) -> float:
        """alpha3 of the scenario."""
        return self.paper.scenario.params.alpha3

    @property
    def long_s(self) -> float:
        """Length of the run (s)."""
        return self.paper.scenario.duration_s

    def to_json(self) -> dict[str, Any]:
        """The numbers as summary.json stores them."""
        conv = self.halving
        return {
            'figures': list(self.figures),
            'alpha3': self.alpha3, 'R': self.paper.scenario.params.R,
            'converged_max_step_s': conv.run.max_step_s, 'converged': conv.converged,
            'halving_changes': [dict(c, h_fine_s=r.max_step_s)
                                for c, r in zip(conv.changes, conv.runs[1:], strict=True)],
            'rms_early': self.rms_early.to_json(), 'rms_late': self.rms_late.to_json(),
            'chatter_measured': self.chatter_measured_mps2,
            'chatter_converged': self.chatter_converged_mps2,
            'chatter_predicted': self.chatter_predicted_mps2,
            'mean_x3_minus_a_1_5s': self.mean_x3_minus_a_mps2,
            'slow_mode_time_constant_s': self.slow_mode_time_constant_s,
            'max_abs_x1_converged': self.max_abs_x1_converged_m,
            'max_abs_x1_paper': self.max_abs_x1_paper_m,
            'seconds': self.seconds,
        }


def compare_time(alpha3: float, long_s: float, short_s: float = 20.0) -> TimeComparison:
    """Section IV at ``alpha3`` for ``long_s`` s: Euler (h = 1 ms) vs the converged run."""
    t0 = time.perf_counter()
    sc = paper_scenario(alpha3, long_s)
    paper = run_scenario(sc, method='euler', max_step=PAPER_H_S)
    conv = converge_time(alpha3, long_s)
    best = conv.run
    p = sc.params
    late = (max(short_s, long_s - 0.5 * long_s), long_s)
    early = (0.5 * short_s, short_s)
    tail = (long_s - min(10.0, 0.5 * long_s), long_s)
    drift = {}
    for lab, run in (('paper', paper), ('converged', best)):
        sel = (run.t_s >= DRIFT_WINDOW_S[0]) & (run.t_s <= DRIFT_WINDOW_S[1])
        drift[lab] = float(np.mean((run.x3 - run.a)[sel]))
    return TimeComparison(
        figures=TIME_FIGURES.get(alpha3, ('', '')), paper=paper, halving=conv,
        short_s=short_s, rms_early=_rms_window(paper, best, early),
        rms_late=_rms_window(paper, best, late),
        chatter_measured_mps2=chatter_amplitude(paper.t_s, paper.x3, paper.a, tail),
        chatter_converged_mps2=chatter_amplitude(best.t_s, best.x3, best.a, tail),
        chatter_predicted_mps2=chatter_prediction(p, PAPER_H_S),
        mean_x3_minus_a_mps2=drift,
        x2_error_start_mps=float(sc.x0[1] - sc.truth(np.zeros(1))[1][0]),
        x2_error_end_mps={'paper': float(paper.x2[-1] - paper.true_x2[-1]),
                          'converged': float(best.x2[-1] - best.true_x2[-1])},
        noise_rms_mps2=sc.noise.rms(),
        slow_mode_time_constant_s=slow_mode_time_constant_s(p),
        max_abs_x1_converged_m=float(np.max(np.abs(best.x1))),
        max_abs_x1_paper_m=float(np.max(np.abs(paper.x1))),
        seconds=time.perf_counter() - t0)
