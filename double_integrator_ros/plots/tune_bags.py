"""Plots of a ``tune-bags`` run (matplotlib, Agg), drawn from the body of ``tuning.json``.

* ``score_per_bag.png``: per bag, the held-out score of the fold's chosen setting against
  the paper's parameters and the objective's baselines (naive and high-pass; for the outage
  objectives naive from the aided state and the Kalman filter) (log scale; 1 = naive on
  moving bags, the at-rest goal on still ones, the outage goal);
* ``objective_vs_<name>.png``: for each searched parameter, the objective over all bags
  of every point against that parameter's value (the best point per value joined).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ._common import save_figure  # noqa: E402


def _num(v: Any) -> float:
    return float(v) if isinstance(v, (int, float)) and v is not None else math.nan


def plot_score_per_bag(data: dict[str, Any], path: Path) -> Path:
    """Grouped bars: held-out score, paper and the baselines (naive, high-pass) per bag."""
    rows = data['held_out']
    names = [Path(r['bag']).name for r in rows]
    bases = data['objective'].get('baselines') or [['naive', 'naive'], ['highpass', 'high-pass']]
    cols = [('score', 'held-out choice'), ('paper', 'paper'), *((k, t) for k, t in bases)]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(rows) + 2.0), 4.5))
    x = np.arange(len(rows))
    w = 0.8 / len(cols)
    for i, (key, label) in enumerate(cols):
        vals = [_num(r.get(key)) for r in rows]
        ax.bar(x + (i - (len(cols) - 1) / 2) * w,
               [v if math.isfinite(v) else 0.0 for v in vals], w, label=label)
    ax.axhline(1.0, color='k', lw=0.8, ls='--')
    ax.set_yscale('log')
    ax.set_xticks(x, names, rotation=35, ha='right', fontsize=8)
    ax.set_ylabel(f"score ({data['objective']['name']}; smaller is better)")
    ax.legend(fontsize=8)
    ax.grid(True, axis='y', alpha=0.3)
    return save_figure(fig, path, 'tune-bags: held-out score per bag')


def plot_objective_vs_parameter(data: dict[str, Any], name: str, path: Path) -> Path:
    """Objective on all bags of every point against the value of ``name``."""
    xs, ys = [], []
    for p in data['points']:
        v = p['searched'].get(name)
        y = data['overall_objective'].get(p['id'])
        if isinstance(v, (int, float)) and y is not None:
            xs.append(float(v))
            ys.append(float(y))
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.scatter(xs, ys, s=18, alpha=0.6, label='every point')
    best: dict[float, float] = {}
    for x, y in zip(xs, ys, strict=True):
        best[x] = min(best.get(x, math.inf), y)
    if best:
        bx = sorted(best)
        ax.plot(bx, [best[b] for b in bx], 'r.-', label='best per value')
    if xs and min(xs) > 0 and max(xs) / min(xs) > 20:
        ax.set_xscale('log')
    if ys and min(ys) > 0:
        ax.set_yscale('log')
    ax.set_xlabel(name)
    ax.set_ylabel(f"objective on all bags ({data['objective']['name']})")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path, f'tune-bags: objective vs {name}')


def write_all(data: dict[str, Any], out: Path) -> dict[str, Path]:
    """Every plot of the run into ``out``; paths by name."""
    paths = {'score_per_bag': plot_score_per_bag(data, out / 'score_per_bag.png')}
    names: list[str] = []
    for p in data['points']:
        names += [k for k, v in p['searched'].items()
                  if k not in names and isinstance(v, (int, float))]
    for name in names:
        vals = {p['searched'].get(name) for p in data['points']}
        if len(vals) > 1:
            paths[f'objective_vs_{name}'] = plot_objective_vs_parameter(
                data, name, out / f'objective_vs_{name}.png')
    return paths
