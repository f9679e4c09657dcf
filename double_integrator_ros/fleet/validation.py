"""Cross-validation of ``tune-bags``: folds over bags, choice on training, held-out scores.

Schemes: ``loo`` (leave one bag out: one fold per bag), ``kfold`` (bags dealt round-robin
into k folds in their sorted order) and ``group`` (one fold per group, e.g. ``--group-by
parent``: the bag's folder, a platform).  The chosen setting of a fold minimises the
objective over the fold's training bags (ties: the objective's tie-break objective, e.g.
``combined`` for ``worst``, then the first point in grid order); its score is reported on
the fold's test bags only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..core.errors import ConfigError
from .objective import Objective

SCHEMES = ('loo', 'kfold', 'group')
GROUP_BY = ('parent', 'grandparent')
Results = Mapping[tuple[str, str], Mapping[str, float]]


@dataclass(frozen=True)
class Fold:
    """One split: bags the setting is chosen on, bags it is scored on."""

    name: str
    train: tuple[str, ...]
    test: tuple[str, ...]

    def to_json(self) -> dict[str, Any]:
        """JSON-able form."""
        return {'name': self.name, 'train': list(self.train), 'test': list(self.test)}


def group_of(bag: str, group_by: str) -> str:
    """The group of a bag: its folder (``parent``) or its folder's folder."""
    p = Path(bag)
    return str(p.parent if group_by == 'parent' else p.parent.parent)


def make_folds(bags: Sequence[str], scheme: str = 'loo', k: int = 5,
               group_by: str = 'parent') -> list[Fold]:
    """The folds of ``scheme`` over ``bags`` (at least 2 bags, at least 2 folds)."""
    bags = list(bags)
    if scheme not in SCHEMES:
        msg = f'validation must be one of {", ".join(SCHEMES)}, got {scheme!r}'
        raise ConfigError(msg)
    if len(bags) < 2:
        msg = f'cross-validation needs at least 2 usable bags, got {len(bags)}'
        raise ConfigError(msg)
    if scheme == 'loo':
        parts = [[b] for b in bags]
        names = [Path(b).name for b in bags]
    elif scheme == 'kfold':
        if k < 2:
            msg = f'--folds must be >= 2, got {k!r}'
            raise ConfigError(msg)
        k = min(k, len(bags))
        parts = [bags[i::k] for i in range(k)]
        names = [f'fold{i + 1}' for i in range(k)]
    else:
        if group_by not in GROUP_BY:
            msg = f'--group-by must be one of {", ".join(GROUP_BY)}, got {group_by!r}'
            raise ConfigError(msg)
        groups: dict[str, list[str]] = {}
        for b in bags:
            groups.setdefault(group_of(b, group_by), []).append(b)
        if len(groups) < 2:
            msg = f'--group-by {group_by} puts every bag in one group {next(iter(groups))!r}'
            raise ConfigError(msg)
        parts = list(groups.values())
        names = [Path(g).name or g for g in groups]
    return [Fold(n, tuple(b for b in bags if b not in part), tuple(part))
            for n, part in zip(names, parts, strict=True)]


def objective_on(objective: Objective, results: Results, pid: str, bags: Sequence[str],
                 rest: Mapping[str, bool]) -> float:
    """The objective of point ``pid`` over ``bags`` (NaN if no bag counts)."""
    scores = [(objective.score_bag(results[(b, pid)], rest[b]), rest[b]) for b in bags
              if (b, pid) in results]
    return objective.aggregate(scores)


def choose(objective: Objective, results: Results, pids: Sequence[str], bags: Sequence[str],
           rest: Mapping[str, bool]) -> tuple[str | None, dict[str, float]]:
    """The point minimising the objective over ``bags``, and every point's value.

    Points of equal value are ordered by the objective's tie-break objective when it has
    one, then by their order in ``pids``.
    """
    values = {pid: objective_on(objective, results, pid, bags, rest) for pid in pids}
    finite = [pid for pid in pids if math.isfinite(values[pid])]
    if not finite:
        return None, values
    low = min(values[pid] for pid in finite)
    tied = [pid for pid in finite if values[pid] == low]
    tie = objective.tie_breaker()
    if tie is not None and len(tied) > 1:
        second = {pid: objective_on(tie, results, pid, bags, rest) for pid in tied}
        ranked = [pid for pid in tied if math.isfinite(second[pid])]
        if ranked:
            return min(ranked, key=lambda pid: second[pid]), values
    return tied[0], values


def held_out_rows(objective: Objective, results: Results, folds: Sequence[Fold],
                  chosen: Mapping[str, str | None], reference: str,
                  rest: Mapping[str, bool]) -> list[dict[str, Any]]:
    """Per test bag: the fold's chosen setting, its score and the references' scores.

    ``goal`` is the chosen setting's score against the objective's per-bag goal
    (:meth:`.objective.Objective.goal_bag`: issue 12's, :func:`.objective.goal_score`, for
    all but the outage objectives; <= 1: met).  The baselines (``naive`` and
    ``highpass``, or the objective's :attr:`~.objective.Objective.baselines`) are read from
    the reference point's task (the same pipeline input).
    """
    rows = []
    for fold in folds:
        pid = chosen[fold.name]
        for b in fold.test:
            ref = results.get((b, reference), {})
            mine = results.get((b, pid), {}) if pid is not None else {}
            row = {'bag': b, 'fold': fold.name, 'at_rest': rest[b], 'chosen': pid,
                   'score': objective.score_bag(mine, rest[b]) if mine else math.nan,
                   'paper': objective.score_bag(ref, rest[b]) if ref else math.nan,
                   'goal': objective.goal_bag(mine, rest[b]) if mine else math.nan}
            for base, _ in objective.baselines:
                row[base] = (objective.score_bag(ref, rest[b], base + '.') if ref
                             else math.nan)
            rows.append(row)
    return rows
