"""Time-domain plots (matplotlib, Agg) of :class:`~core.analysis.signals.ScenarioRun`.

The four panels follow the paper's Figs. 3-6: (a) input with noise, (b) tracking of the
reference by x3, (c) onefold integral x2, (d) double integral x1, each against its truth.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

from ..core.analysis.reproduction import TimeComparison  # noqa: E402
from ..core.analysis.signals import ScenarioRun  # noqa: E402
from ._common import save_figure

_PANELS = (
    ('a', 'input a = a03 + noise', 'a [m/s$^2$]'),
    ('x3', '(b) tracking: x3 vs a03', 'x3 [m/s$^2$]'),
    ('x2', '(c) onefold integral: x2 vs a02', 'x2 [m/s]'),
    ('x1', '(d) double integral: x1 vs a01', 'x1 [m]'),
)
_MAX_POINTS = 20000


def _thin(n: int) -> slice:
    return slice(None, None, max(1, n // _MAX_POINTS))


def _draw(axes: Sequence[plt.Axes], run: ScenarioRun, label: str) -> None:
    s = _thin(run.t_s.size)
    t = run.t_s[s]
    axes[0].plot(t, run.a[s], lw=0.5, color='0.5', label='a (input)')
    axes[0].plot(t, run.true_x3[s], lw=1.0, color='k', label='a03 (reference)')
    for ax, key, truth in zip(axes[1:], ('x3', 'x2', 'x1'),
                              (run.true_x3, run.true_x2, run.true_x1), strict=True):
        ax.plot(t, truth[s], lw=1.0, color='k', label='truth')
        ax.plot(t, getattr(run, key)[s], lw=0.7, color='C3', label=f'{key} ({label})')
    for ax, (_, title, ylabel) in zip(axes, _PANELS, strict=True):
        ax.set_title(title, fontsize=9)
        ax.set_ylabel(ylabel)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc='upper right')
    axes[-1].set_xlabel('t [s]')


def _label(run: ScenarioRun) -> str:
    return f'{run.method}, h={run.max_step_s:g} s'


def plot_run(run: ScenarioRun, path: str | Path, title: str | None = None) -> Path:
    """Four-panel figure of one run, written as PNG to ``path``; returns the path."""
    fig, axes = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    _draw(axes, run, _label(run))
    p = run.scenario.params
    fig.suptitle(title or (f'alpha3={p.alpha3:g}, R={p.R:g}, k=({p.k1:g}, {p.k2:g}, '
                           f'{p.k3:g}), {_label(run)}'), fontsize=10)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_pair(left: ScenarioRun, right: ScenarioRun, path: str | Path, *, title: str,
              left_title: str, right_title: str) -> Path:
    """Two runs side by side (same y limits per row), PNG at ``path``; returns the path."""
    fig, axes = plt.subplots(4, 2, figsize=(13, 10), sharex=True, sharey='row')
    _draw(axes[:, 0], left, _label(left))
    _draw(axes[:, 1], right, _label(right))
    axes[0, 0].annotate(left_title, (0.5, 1.25), xycoords='axes fraction', ha='center',
                        fontsize=10, weight='bold')
    axes[0, 1].annotate(right_title, (0.5, 1.25), xycoords='axes fraction', ha='center',
                        fontsize=10, weight='bold')
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    out = Path(path)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def plot_errors(runs: Sequence[ScenarioRun], labels: Sequence[str], path: str | Path,
                title: str) -> Path:
    """Errors ``x_i - true_x_i`` of several runs overlaid (a step-halving check), PNG."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    for run, lab in zip(runs, labels, strict=True):
        s = _thin(run.t_s.size)
        err = run.errors()
        for ax, key in zip(axes, ('x3', 'x2', 'x1'), strict=True):
            ax.plot(run.t_s[s], err[key][s], lw=0.7, label=lab)
    for ax, key in zip(axes, ('x3', 'x2', 'x1'), strict=True):
        ax.set_ylabel(f'{key} - truth')
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7)
    axes[-1].set_xlabel('t [s]')
    return save_figure(fig, path, title, fontsize=10, dpi=100)


def plot_halving(runs: Sequence[ScenarioRun], path: str | Path, title: str) -> Path:
    """Step-halving check: ``x(h) - x(h_finest)`` of each run against the finest, PNG.

    ``runs`` are ordered from the coarsest to the finest step; the curves show how much the
    answer moves when the step is halved (invisible at the plots' scale once converged).
    """
    ref = runs[-1]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    s = _thin(ref.t_s.size)
    for run in runs[:-1]:
        for ax, key in zip(axes, ('x3', 'x2', 'x1'), strict=True):
            d = getattr(run, key) - getattr(ref, key)
            ax.plot(ref.t_s[s], d[s], lw=0.7,
                    label=f'h={run.max_step_s:g} minus h={ref.max_step_s:g}')
    for ax, key in zip(axes, ('x3', 'x2', 'x1'), strict=True):
        span = float(getattr(ref, key).max() - getattr(ref, key).min())
        ax.set_ylabel(f'{key} difference')
        ax.set_title(f'{key}: plotted range of the converged curve {span:.3g}', fontsize=8)
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7)
    axes[-1].set_xlabel('t [s]')
    return save_figure(fig, path, title, fontsize=10, dpi=100)


def plot_time_comparison(r: TimeComparison, out_dir: str | Path) -> list[Path]:
    """The short and long paper-vs-converged figures of ``r`` and its step-halving check."""
    out = Path(out_dir)
    paper, best = r.paper, r.converged
    a3, long_s = r.alpha3, r.long_s
    paths = []
    for name, dur in zip(r.figures, (r.short_s, long_s), strict=True):
        paths.append(plot_pair(
            paper.until(dur), best.until(dur), out / f'{name}.png',
            title=(f'Fig. {name[3:]}: Section IV, alpha3={a3:g}, R={paper.scenario.params.R:g}, '
                   f'x(0)=({",".join(f"{v:g}" for v in paper.scenario.x0)}), {dur:g} s'),
            left_title=f'paper: explicit Euler, h = {paper.max_step_s:g} s',
            right_title=f'converged: implicit, h = {best.max_step_s:g} s'))
    conv = r.halving
    paths.append(plot_halving(
        conv.runs[-2:], out / f'{r.figures[1]}_halving.png',
        title=(f'step-halving check, alpha3={a3:g}, {long_s:g} s: change '
               f'{max(conv.changes[-1].values()):.2g} of the plotted range')))
    return paths


__all__ = ['plot_errors', 'plot_halving', 'plot_pair', 'plot_run', 'plot_time_comparison']
