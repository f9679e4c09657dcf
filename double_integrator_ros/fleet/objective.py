"""Objectives of ``tune-bags``: a per-bag score from the metrics, and how bags combine.

Smaller is better everywhere.  Per bag ``b`` and setting ``x``:

* moving bag: ``s_b(x) = mean over h in H of dr{h}_position_median(x) / dr{h}_position_median(
  naive)``, with ``H = {5 s, 10 s}`` restricted to the horizons the bag reaches (1 = as good
  as naive double integration on the same input, 0.9 = 10 % better);
* bag at rest: ``s_b(x) = (v_rms(x) / 0.05 m/s + drift(x) / 0.1 m) / 2``, ``v_rms`` the RMS
  velocity error over the bag and ``drift`` the final position error (1 = exactly at the
  at-rest goals of issue 12: 0.05 m/s, 0.1 m).

``combined`` is ``J = (mean_moving + mean_rest) / 2`` over the bags of each regime present
(one regime's mean when the other has no bag), so one setting has to be good in both;
``moving`` and ``rest`` use one regime only; ``dr5`` / ``dr10`` a single horizon on moving
bags; ``metric:NAME`` the plain mean of any metric of :func:`.bagdata.score` over the bags
that have it finite.

``worst`` (the default, :data:`DEFAULT_OBJECTIVE`) scores each bag against issue 12's
per-bag goals, so that 1 = the goal just met on that bag, and takes the worst bag:

* moving bag: ``g_b(x) = max over h in H of (dr{h}(x) / dr{h}(naive)) / 1.05`` (the goal
  "median DR position error after 5 s and 10 s <= 1.05x naive's" at the worse horizon);
* bag at rest: ``g_b(x) = max(v_rms(x) / 0.05 m/s, drift(x) / 0.1 m)`` (both at-rest goals);
* ``J = max over bags of g_b(x)``; points with equal ``J`` are ordered by ``combined``
  (:attr:`Objective.tie_break`).

A mean can hide one bad bag behind several good ones; the goal is per bag, and the worst
bag is what a user of the chosen setting risks.  Over the 14 shared bags (docs/evaluation.md,
*Tuning across bags*) the held-out choices of ``combined`` fail the flight goal on 5 of 11
flights, those of ``worst`` on none; that is why ``worst`` is the default.

``outage`` tunes the aided observer (``tune-bags --outages``; the metrics
``outage.<row>.end_drift_h_median_m`` of :func:`.bagdata.outage_metrics`: the median over
the outage windows of the horizontal position error at each window's end).  Per bag, with
``d_aided`` the aided observer's and ``d_naive`` that of naive integration restarted from
the observer's state at each outage start (the same acceleration):

* ``g_b(x) = (d_aided(x) / d_naive(x)) / 0.5`` (1 = the goal "at most half of naive
  integration restarted from the last aided state" just met, 2 = no better than naive);
* ``J = max over bags of g_b(x)``; points with equal ``J`` are ordered by ``outage_mean``,
  the mean over bags of ``d_aided / d_naive`` (``bench/aided.py``'s criterion);
* a bag without a complete outage window (shorter than START + DURATION) has no
  ``d_aided`` and is left out (NaN), as are bags at rest without truth.

For these two the column *goal* of report.md is ``g_b`` of the held-out setting, and the
baseline columns are naive from the aided state (2 by definition) and the loosely coupled
Kalman filter on the same rows (``(d_kalman / d_naive) / 0.5``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from ..core.errors import ConfigError
from .bagdata import REST_DRIFT, REST_VELOCITY

REST_VELOCITY_REF_MPS = 0.05
REST_DRIFT_REF_M = 0.1
#: Issue 12's flight goal: DR error at 5 s and 10 s at most this times naive's, per bag.
MOVING_GOAL_RATIO = 1.05
DR_HORIZONS_S = (5.0, 10.0)
#: The outage goal: the aided drift at the end of an outage at most this times naive
#: integration's restarted from the last aided state, per bag.
OUTAGE_GOAL_RATIO = 0.5
OUTAGE_DRIFT = 'end_drift_h_median_m'
DEFAULT_OBJECTIVE = 'worst'
Metrics = Mapping[str, float]


def _finite(v: float | None) -> bool:
    return v is not None and math.isfinite(v)


def _dr_ratios(m: Metrics, horizons: Sequence[float], prefix: str) -> list[float]:
    ratios = []
    for h in horizons:
        key = f'dr{h:g}_position_median_m'
        num, den = m.get(prefix + key), m.get('naive.' + key)
        if _finite(num) and _finite(den) and den > 0.0:
            ratios.append(num / den)
    return ratios


def dr_ratio(m: Metrics, horizons: Sequence[float], prefix: str = '') -> float:
    """Mean over horizons of the setting's median DR position error relative to naive's."""
    ratios = _dr_ratios(m, horizons, prefix)
    return sum(ratios) / len(ratios) if ratios else math.nan


def moving_goal_score(m: Metrics, prefix: str = '') -> float:
    """``max over 5 s, 10 s of (DR error / naive's) / 1.05`` of a moving bag (1 = the goal)."""
    ratios = _dr_ratios(m, DR_HORIZONS_S, prefix)
    return max(ratios) / MOVING_GOAL_RATIO if ratios else math.nan


def outage_ratio(m: Metrics, prefix: str = '') -> float:
    """``d / d_naive``: median end-of-outage horizontal drift over naive-from-aided's.

    ``prefix`` picks the row: '' the aided observer, ``'kalman.'`` the Kalman filter,
    ``'naive.'`` naive from the aided state itself (1); NaN when either is missing.
    """
    row = prefix.rstrip('.') or 'aided'
    num, den = m.get(f'outage.{row}.{OUTAGE_DRIFT}'), m.get(f'outage.naive.{OUTAGE_DRIFT}')
    if _finite(num) and _finite(den) and den > 0.0:
        return num / den
    return math.nan


def outage_goal_score(m: Metrics, prefix: str = '') -> float:
    """``(d / d_naive) / 0.5``: 1 = the outage goal just met (NaN: no outage scored)."""
    return outage_ratio(m, prefix) / OUTAGE_GOAL_RATIO


def _rest_ratios(m: Metrics, prefix: str) -> tuple[float, float] | None:
    """``(v_rms / 0.05 m/s, drift / 0.1 m)`` of a bag at rest, None if either is missing."""
    v, d = m.get(prefix + REST_VELOCITY), m.get(prefix + REST_DRIFT)
    if not (_finite(v) and _finite(d)):
        return None
    return v / REST_VELOCITY_REF_MPS, d / REST_DRIFT_REF_M


def rest_score(m: Metrics, prefix: str = '') -> float:
    """``(v_rms / 0.05 m/s + drift / 0.1 m) / 2`` of a bag at rest."""
    r = _rest_ratios(m, prefix)
    return math.nan if r is None else 0.5 * (r[0] + r[1])


def rest_goal_score(m: Metrics, prefix: str = '') -> float:
    """``max(v_rms / 0.05 m/s, drift / 0.1 m)`` of a bag at rest (1 = both goals just met)."""
    r = _rest_ratios(m, prefix)
    return math.nan if r is None else max(r)


@dataclass(frozen=True)
class Objective:
    """A named objective: per-bag score and the aggregation over bags."""

    name: str
    description: str
    per_bag: str                               #: what one bag's score means (report.md)
    regimes: tuple[bool, ...]                  #: at_rest values that count (False = moving)
    bag_score: Callable[[Metrics, bool, str], float]
    balanced: bool = False                     #: mean of the regime means
    worst: bool = False                        #: the largest bag score instead of a mean
    tie_break: str | None = None               #: objective ordering points of equal value
    #: a bag's score against the goal of report.md's column *goal* (None: goal_score)
    goal: Callable[[Metrics, bool, str], float] | None = None
    goal_name: str = "issue 12's goal"
    goal_text: str = (
        "the held-out setting against issue 12's per-bag goals (at most 1 = met: median "
        "dead-reckoning error after 5 s and 10 s at most 1.05x naive's; at rest velocity RMS "
        "at most 0.05 m/s and drift at most 0.1 m), whatever the objective")
    #: reference columns of the held-out table: (metric prefix, column title); the score
    #: of the reference point's metrics under that prefix
    baselines: tuple[tuple[str, str], ...] = (('naive', 'naive'), ('highpass', 'high-pass'))
    needs_outages: bool = False                #: scores ``outage.*`` metrics (--outages)

    def goal_bag(self, m: Metrics, at_rest: bool) -> float:
        """A bag's score against the goal (<= 1: met) of column *goal*."""
        return (self.goal or goal_score)(m, at_rest, '')

    def score_bag(self, m: Metrics, at_rest: bool, prefix: str = '') -> float:
        """Score of one bag (NaN if the bag does not count for this objective)."""
        if at_rest not in self.regimes:
            return math.nan
        return self.bag_score(m, at_rest, prefix)

    def aggregate(self, scores: Sequence[tuple[float, bool]]) -> float:
        """Combine ``(score, at_rest)`` of several bags (NaN scores ignored)."""
        if self.worst:
            finite = [s for s, _ in scores if _finite(s)]
            return max(finite) if finite else math.nan
        groups: dict[bool, list[float]] = {}
        for s, rest in scores:
            if _finite(s):
                groups.setdefault(rest if self.balanced else False, []).append(s)
        if not groups:
            return math.nan
        means = [sum(v) / len(v) for v in groups.values()]
        return sum(means) / len(means)

    def tie_breaker(self) -> Objective | None:
        """The objective that orders points of equal value (None: grid order)."""
        return OBJECTIVES[self.tie_break] if self.tie_break else None


def goal_score(m: Metrics, at_rest: bool, prefix: str = '') -> float:
    """A bag's score against issue 12's per-bag goals, whatever the objective (<= 1: met)."""
    return rest_goal_score(m, prefix) if at_rest else moving_goal_score(m, prefix)


def _combined(m: Metrics, at_rest: bool, prefix: str) -> float:
    return rest_score(m, prefix) if at_rest else dr_ratio(m, DR_HORIZONS_S, prefix)


def _metric(name: str) -> Callable[[Metrics, bool, str], float]:
    def f(m: Metrics, at_rest: bool, prefix: str) -> float:
        v = m.get(prefix + name)
        return float(v) if _finite(v) else math.nan
    return f


_PER_BAG_MEAN = ('a moving bag: the mean over 5 s and 10 s of its median dead-reckoning '
                 'position error / naive double integration\'s on the same input (1 = naive); '
                 'a bag at rest: (velocity RMS / 0.05 m/s + final position drift / 0.1 m) / 2 '
                 '(1 = the at-rest goal)')
_PER_BAG_GOAL = ('a moving bag: the larger of its 5 s and 10 s median dead-reckoning position '
                 'errors / naive\'s, divided by 1.05; a bag at rest: max(velocity RMS / 0.05 '
                 'm/s, final position drift / 0.1 m); 1 = issue 12\'s goal just met')
_PER_BAG_MOVING = 'a moving bag: the DR position error / naive\'s (1 = naive)'
_PER_BAG_OUTAGE = ('(aided / naive-from-aided median horizontal drift at the end of an outage) '
                   '/ 0.5; 1 = the goal "at most half of naive integration restarted from the '
                   'last aided state" just met, 2 = naive; bags without a complete outage '
                   'window are left out')
_OUTAGE_GOAL_TEXT = (
    'the held-out setting against the outage goal, (aided / naive-from-aided median '
    'end-of-outage horizontal drift) / 0.5 (at most 1 = met); baseline columns: naive from '
    'the last aided state (2 by definition) and the loosely coupled Kalman filter on the same '
    'rows, in the same units')


def _outage_objective(name: str, description: str, per_bag: str,
                      bag_score: Callable[[Metrics, str], float], worst: bool,
                      tie_break: str | None = None) -> Objective:
    """An objective over the ``outage.*`` metrics (goal column: the outage goal)."""
    return Objective(name, description, per_bag, (False, True),
                     lambda m, r, p: bag_score(m, p), worst=worst, tie_break=tie_break,
                     goal=lambda m, r, p: outage_goal_score(m, p),
                     goal_name='the outage goal', goal_text=_OUTAGE_GOAL_TEXT,
                     baselines=(('naive', 'naive from aided'), ('kalman', 'Kalman filter')),
                     needs_outages=True)


OBJECTIVES: dict[str, Objective] = {o.name: o for o in (
    Objective('worst', 'per bag against issue 12\'s goals (1 = goal just met): a moving bag '
              'max over 5 s and 10 s of (DR position error / naive\'s) / 1.05, a bag at rest '
              'max(velocity RMS / 0.05 m/s, position drift / 0.1 m); J = the largest bag '
              'score, ties broken by combined', _PER_BAG_GOAL, (False, True), goal_score,
              worst=True, tie_break='combined'),
    Objective('combined', 'moving bags: mean over 5 s and 10 s of the median dead-reckoning '
              'position error / naive\'s; bags at rest: (velocity RMS / 0.05 m/s + position '
              'drift / 0.1 m) / 2; J = mean of the two regime means', _PER_BAG_MEAN,
              (False, True), _combined, balanced=True),
    Objective('moving', 'moving bags only: DR position error at 5 s and 10 s relative to '
              'naive (mean of the two ratios, mean over bags)', _PER_BAG_MEAN, (False,),
              lambda m, r, p: dr_ratio(m, DR_HORIZONS_S, p)),
    Objective('dr5', 'moving bags only: DR position error at 5 s / naive\'s',
              _PER_BAG_MOVING, (False,), lambda m, r, p: dr_ratio(m, (5.0,), p)),
    Objective('dr10', 'moving bags only: DR position error at 10 s / naive\'s',
              _PER_BAG_MOVING, (False,), lambda m, r, p: dr_ratio(m, (10.0,), p)),
    Objective('rest', 'bags at rest only: (velocity RMS / 0.05 m/s + position drift / 0.1 m)'
              ' / 2', _PER_BAG_MEAN, (True,), lambda m, r, p: rest_score(m, p)),
    _outage_objective(
        'outage', 'aided observer over GNSS outages (--outages): per bag (aided / '
        'naive-from-aided median horizontal drift at the end of an outage) / 0.5, 1 = the goal '
        '"at most half of naive restarted from the last aided state" just met; J = the largest '
        'bag score, ties broken by outage_mean', _PER_BAG_OUTAGE, outage_goal_score,
        worst=True, tie_break='outage_mean'),
    _outage_objective(
        'outage_mean', 'aided observer over GNSS outages (--outages): the mean over bags of '
        'aided / naive-from-aided median horizontal drift at the end of an outage',
        'aided / naive-from-aided median end-of-outage horizontal drift (1 = naive)',
        outage_ratio, worst=False),
)}


def get_objective(spec: str) -> Objective:
    """An objective by name, or ``metric:NAME`` (plain mean of a metric over all bags)."""
    if spec in OBJECTIVES:
        return OBJECTIVES[spec]
    if spec.startswith('metric:') and len(spec) > len('metric:'):
        name = spec[len('metric:'):]
        return Objective(spec, f'mean of the metric {name} over the bags that have it',
                         f'the metric {name}', (False, True), _metric(name))
    msg = (f'unknown objective {spec!r} (one of {", ".join(OBJECTIVES)}, or metric:NAME)')
    raise ConfigError(msg)


def help_text() -> str:
    """The objectives for ``--help``."""
    return '; '.join(f'{o.name}: {o.description}' for o in OBJECTIVES.values())
