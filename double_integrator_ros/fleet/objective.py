"""Objectives of ``tune-bags``: a per-bag score from the metrics, and how bags combine.

Smaller is better everywhere.  Per bag ``b`` and setting ``x``:

* moving bag: ``s_b(x) = mean over h in H of dr{h}_position_median(x) / dr{h}_position_median(
  naive)``, with ``H = {5 s, 10 s}`` restricted to the horizons the bag reaches (1 = as good
  as naive double integration on the same input, 0.9 = 10 % better);
* bag at rest: ``s_b(x) = (v_rms(x) / 0.05 m/s + drift(x) / 0.1 m) / 2``, ``v_rms`` the RMS
  velocity error over the bag and ``drift`` the final position error (1 = exactly at the
  at-rest goals of issue 12: 0.05 m/s, 0.1 m).

``combined`` (the default) is ``J = (mean_moving + mean_rest) / 2`` over the bags of each
regime present (one regime's mean when the other has no bag), so one setting has to be good
in both; ``moving`` and ``rest`` use one regime only; ``dr5`` / ``dr10`` a single horizon on
moving bags; ``metric:NAME`` the plain mean of any metric of :func:`.bagdata.score` over
the bags that have it finite.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from ..core.errors import ConfigError
from .bagdata import REST_DRIFT, REST_VELOCITY

REST_VELOCITY_REF_MPS = 0.05
REST_DRIFT_REF_M = 0.1
Metrics = Mapping[str, float]


def _finite(v: float | None) -> bool:
    return v is not None and math.isfinite(v)


def dr_ratio(m: Metrics, horizons: Sequence[float], prefix: str = '') -> float:
    """Mean over horizons of the setting's median DR position error relative to naive's."""
    ratios = []
    for h in horizons:
        key = f'dr{h:g}_position_median_m'
        num, den = m.get(prefix + key), m.get('naive.' + key)
        if _finite(num) and _finite(den) and den > 0.0:
            ratios.append(num / den)
    return sum(ratios) / len(ratios) if ratios else math.nan


def rest_score(m: Metrics, prefix: str = '') -> float:
    """``(v_rms / 0.05 m/s + drift / 0.1 m) / 2`` of a bag at rest."""
    v, d = m.get(prefix + REST_VELOCITY), m.get(prefix + REST_DRIFT)
    if not (_finite(v) and _finite(d)):
        return math.nan
    return 0.5 * (v / REST_VELOCITY_REF_MPS + d / REST_DRIFT_REF_M)


@dataclass(frozen=True)
class Objective:
    """A named objective: per-bag score and the aggregation over bags."""

    name: str
    description: str
    regimes: tuple[bool, ...]                  #: at_rest values that count (False = moving)
    bag_score: Callable[[Metrics, bool, str], float]
    balanced: bool = False                     #: mean of the regime means

    def score_bag(self, m: Metrics, at_rest: bool, prefix: str = '') -> float:
        """Score of one bag (NaN if the bag does not count for this objective)."""
        if at_rest not in self.regimes:
            return math.nan
        return self.bag_score(m, at_rest, prefix)

    def aggregate(self, scores: Sequence[tuple[float, bool]]) -> float:
        """Combine ``(score, at_rest)`` of several bags (NaN scores ignored)."""
        groups: dict[bool, list[float]] = {}
        for s, rest in scores:
            if _finite(s):
                groups.setdefault(rest if self.balanced else False, []).append(s)
        if not groups:
            return math.nan
        means = [sum(v) / len(v) for v in groups.values()]
        return sum(means) / len(means)


def _combined(m: Metrics, at_rest: bool, prefix: str) -> float:
    return rest_score(m, prefix) if at_rest else dr_ratio(m, (5.0, 10.0), prefix)


def _metric(name: str) -> Callable[[Metrics, bool, str], float]:
    def f(m: Metrics, at_rest: bool, prefix: str) -> float:
        v = m.get(prefix + name)
        return float(v) if _finite(v) else math.nan
    return f


OBJECTIVES: dict[str, Objective] = {o.name: o for o in (
    Objective('combined', 'moving bags: mean over 5 s and 10 s of the median dead-reckoning '
              'position error / naive\'s; bags at rest: (velocity RMS / 0.05 m/s + position '
              'drift / 0.1 m) / 2; J = mean of the two regime means', (False, True),
              _combined, balanced=True),
    Objective('moving', 'moving bags only: DR position error at 5 s and 10 s relative to '
              'naive (mean of the two ratios, mean over bags)', (False,),
              lambda m, r, p: dr_ratio(m, (5.0, 10.0), p)),
    Objective('dr5', 'moving bags only: DR position error at 5 s / naive\'s', (False,),
              lambda m, r, p: dr_ratio(m, (5.0,), p)),
    Objective('dr10', 'moving bags only: DR position error at 10 s / naive\'s', (False,),
              lambda m, r, p: dr_ratio(m, (10.0,), p)),
    Objective('rest', 'bags at rest only: (velocity RMS / 0.05 m/s + position drift / 0.1 m)'
              ' / 2', (True,), lambda m, r, p: rest_score(m, p)),
)}


def get_objective(spec: str) -> Objective:
    """An objective by name, or ``metric:NAME`` (plain mean of a metric over all bags)."""
    if spec in OBJECTIVES:
        return OBJECTIVES[spec]
    if spec.startswith('metric:') and len(spec) > len('metric:'):
        name = spec[len('metric:'):]
        return Objective(spec, f'mean of the metric {name} over the bags that have it',
                         (False, True), _metric(name))
    msg = (f'unknown objective {spec!r} (one of {", ".join(OBJECTIVES)}, or metric:NAME)')
    raise ConfigError(msg)


def help_text() -> str:
    """The objectives for ``--help``."""
    return '; '.join(f'{o.name}: {o.description}' for o in OBJECTIVES.values())
