"""The search space of ``tune-bags``: grid and random points over integrator_node parameters.

A point is a mapping of ``integrator_node`` parameter values by table name (any name of
:data:`~double_integrator_ros.settings.INTEGRATOR_PARAMS`), over the base values of the run
(``--params-file``/``--param``).  Every point is validated by the table
(:func:`double_integrator_ros.settings.validate`): an invalid combination (eq. 4 violated,
``exact`` with alpha3 != 1, ...) is listed with the reason and skipped.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..core.errors import ConfigError
from ..core.params import IntegratorParams
from ..settings import INTEGRATOR_PARAMS, parse_value, validate

#: The integrator's gains (eq. 1): the paper's reference point sets them to core.params'.
GAIN_NAMES = ('epsilon', 'k1', 'k2', 'k3', 'alpha3')
PAPER_ID = 'paper'


def _check_name(name: str, flag: str) -> str:
    name = name.strip()
    if name not in INTEGRATOR_PARAMS:
        msg = (f'unknown parameter {name!r} in {flag} (integrator_node has: '
               f'{", ".join(INTEGRATOR_PARAMS.names)})')
        raise ConfigError(msg)
    return name


def parse_grid_axis(text: str) -> tuple[str, tuple[Any, ...]]:
    """``NAME=v1,v2,...`` (values as YAML 1.2 scalars) -> ``(name, values)``."""
    name, sep, rest = text.partition('=')
    if not sep:
        msg = f'--grid must be NAME=v1,v2,..., got {text!r}'
        raise ConfigError(msg)
    name = _check_name(name, '--grid')
    vals = tuple(parse_value(v.strip()) for v in rest.split(',') if v.strip())
    if not vals:
        msg = f'--grid {name} has no values, got {text!r}'
        raise ConfigError(msg)
    return name, vals


def parse_range(text: str) -> tuple[str, float, float, bool]:
    """``NAME=LO:HI`` or ``NAME=LO:HI:log`` -> ``(name, lo, hi, log)`` for random search."""
    name, sep, rest = text.partition('=')
    parts = rest.split(':')
    if not sep or len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] != 'log'):
        msg = f'--range must be NAME=LO:HI or NAME=LO:HI:log, got {text!r}'
        raise ConfigError(msg)
    name = _check_name(name, '--range')
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError as err:
        msg = f'--range {name}: LO and HI must be numbers, got {text!r}'
        raise ConfigError(msg) from err
    log = len(parts) == 3
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi) or (log and lo <= 0.0):
        msg = f'--range {name}: need finite LO < HI (LO > 0 for log), got {text!r}'
        raise ConfigError(msg)
    return name, lo, hi, log


def point_id(values: Mapping[str, Any]) -> str:
    """Stable id of a point (hash of its canonical JSON)."""
    text = json.dumps(dict(values), sort_keys=True, separators=(',', ':'))
    return hashlib.sha1(text.encode('utf-8')).hexdigest()[:12]


@dataclass(frozen=True)
class Point:
    """One candidate setting: ``values`` (base + searched), its id and a short label."""

    pid: str
    values: Mapping[str, Any]
    label: str
    searched: Mapping[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """JSON-able form."""
        return {'id': self.pid, 'label': self.label, 'values': dict(self.values),
                'searched': dict(self.searched)}


@dataclass(frozen=True)
class SearchSpace:
    """Grid axes, random ranges and base values (all names checked against the table)."""

    grid: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)
    ranges: Mapping[str, tuple[float, float, bool]] = field(default_factory=dict)
    base: Mapping[str, Any] = field(default_factory=dict)
    random: int = 0
    seed: int = 0

    def raw_points(self) -> list[dict[str, Any]]:
        """The searched values of every point, before validation."""
        names = list(self.grid)
        if self.random <= 0:
            if not names:
                msg = 'empty grid: give at least one --grid NAME=v1,v2,... (or --random N)'
                raise ConfigError(msg)
            return [dict(zip(names, combo, strict=True))
                    for combo in itertools.product(*(self.grid[n] for n in names))]
        if not names and not self.ranges:
            msg = '--random needs at least one --range NAME=LO:HI or --grid axis'
            raise ConfigError(msg)
        rng = np.random.default_rng(self.seed)
        out = []
        for _ in range(self.random):
            p: dict[str, Any] = {}
            for n in names:
                p[n] = self.grid[n][int(rng.integers(len(self.grid[n])))]
            for n, (lo, hi, log) in self.ranges.items():
                u = float(rng.random())
                p[n] = float(math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
                             if log else lo + u * (hi - lo))
                p[n] = float(f'{p[n]:.6g}')
            out.append(p)
        return out


def _label(searched: Mapping[str, Any]) -> str:
    return ' '.join(f'{k}={v:g}' if isinstance(v, float) else f'{k}={v}'
                    for k, v in searched.items()) or 'base'


def build_points(space: SearchSpace) -> tuple[list[Point], list[dict[str, Any]]]:
    """Validated, deduplicated points and the skipped ones ``{'values', 'reason'}``."""
    base = dict(space.base)
    try:
        validate(base)
    except ConfigError as err:
        msg = f'the base parameters are invalid: {err}'
        raise ConfigError(msg) from err
    points: list[Point] = []
    skipped: list[dict[str, Any]] = []
    seen: set[str] = set()
    for searched in space.raw_points():
        values = {**base, **searched}
        try:
            canon = validate(values).values
        except ConfigError as err:
            skipped.append({'values': searched, 'reason': str(err)})
            continue
        # canonical types (1 -> 1.0) so equal settings get one id
        values = {k: canon[k] for k in values}
        pid = point_id(values)
        if pid not in seen:
            seen.add(pid)
            points.append(Point(pid, values, _label(searched),
                                {k: values[k] for k in searched}))
    if not points:
        why = skipped[0]['reason'] if skipped else 'no points'
        msg = f'no valid grid point ({len(skipped)} skipped; first: {why})'
        raise ConfigError(msg)
    return points, skipped


def paper_point(base: Mapping[str, Any] | None = None) -> Point:
    """The paper's reference setting: the base values with core.params' gains."""
    p = IntegratorParams()
    gains = {'epsilon': p.epsilon, 'k1': p.k1, 'k2': p.k2, 'k3': p.k3, 'alpha3': p.alpha3}
    values = {**dict(base or {}), **gains}
    return Point(PAPER_ID, values, 'paper (core.params)', gains)


def axes(points: Sequence[Point]) -> dict[str, list[Any]]:
    """Searched parameter -> its distinct values (sorted), for the metric-vs-parameter plots."""
    out: dict[str, set[Any]] = {}
    for p in points:
        for k, v in p.searched.items():
            out.setdefault(k, set()).add(v)
    return {k: sorted(v, key=lambda x: (str(type(x)), x)) for k, v in out.items()}
