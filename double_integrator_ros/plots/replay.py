"""Plots of a replay evaluation (matplotlib, Agg): trajectory, estimates vs truth, errors.

Takes the :class:`~double_integrator_ros.core.evaluation.compare.Evaluation` result and the truth;
writes PNG files and returns their paths.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..core.evaluation.compare import Evaluation, RowResult  # noqa: E402
from ..core.evaluation.metrics import TruthArrays  # noqa: E402

_AXES = ('x', 'y', 'z')


def _pick(rows: Sequence[RowResult], limit: int = 8) -> list[RowResult]:
    return list(rows)[:limit]


def plot_trajectory(ev: Evaluation, truth: TruthArrays, path: Path,
                    world_frame: str = 'enu') -> Path:
    """Top view (x-y) and height over time of every row against the truth."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5.5))
    ax1.plot(truth.position_m[:, 0], truth.position_m[:, 1], 'k-', lw=2.2, label='truth')
    ax2.plot(truth.t_s, truth.position_m[:, 2], 'k-', lw=2.2, label='truth')
    for r in _pick(ev.rows):
        ax1.plot(r.position_m[:, 0], r.position_m[:, 1], lw=1.0, label=r.estimator.name)
        ax2.plot(r.t_s, r.position_m[:, 2], lw=1.0, label=r.estimator.name)
    span = np.ptp(truth.position_m[:, :2], axis=0).max()
    c = truth.position_m[:, :2].mean(axis=0)
    lim = max(span, 1.0)
    ax1.set_xlim(c[0] - lim, c[0] + lim)
    ax1.set_ylim(c[1] - lim, c[1] + lim)
    ax1.set_aspect('equal', adjustable='box')
    ax1.set_xlabel(f'x [m] ({world_frame})')
    ax1.set_ylabel(f'y [m] ({world_frame})')
    ax1.set_title('trajectory, top view (view limited to 2x the true extent)')
    ax1.grid(True, alpha=0.3)
    ax2.set_xlabel('t [s]')
    ax2.set_ylabel(f'z [m] ({world_frame})')
    ax2.set_title('z over time')
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=7, loc='best')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_states(ev: Evaluation, truth: TruthArrays, path: Path, which: str) -> Path:
    """Position or velocity per world axis, every row vs the truth."""
    attr, unit = ('position_m', 'm') if which == 'position' else ('velocity_mps', 'm/s')
    ref = getattr(truth, attr)
    fig, axes = plt.subplots(3, 1, figsize=(11, 8), sharex=True)
    for i, ax in enumerate(axes):
        ax.plot(truth.t_s, ref[:, i], 'k-', lw=2.0, label='truth')
        lo, hi = ref[:, i].min(), ref[:, i].max()
        pad = max(0.5 * (hi - lo), 1.0)
        for r in _pick(ev.rows):
            ax.plot(r.t_s, getattr(r, attr)[:, i], lw=0.9, label=r.estimator.name)
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel(f'{which} {_AXES[i]} [{unit}]')
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2, loc='best')
    axes[0].set_title(f'{which} vs ground truth (view limited to 2x the true range)')
    axes[-1].set_xlabel('t [s]')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_errors(ev: Evaluation, truth: TruthArrays, path: Path) -> Path:
    """3-D position and velocity error norms over time (log scale), every row."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    for r in _pick(ev.rows):
        keep = (r.t_s >= truth.t_s[0]) & (r.t_s <= truth.t_s[-1])
        tp, tv = truth.at(r.t_s[keep])
        ep = np.linalg.norm(r.position_m[keep] - tp, axis=1)
        evv = np.linalg.norm(r.velocity_mps[keep] - tv, axis=1)
        ax1.semilogy(r.t_s[keep], np.maximum(ep, 1e-4), lw=1.0, label=r.estimator.name)
        ax2.semilogy(r.t_s[keep], np.maximum(evv, 1e-4), lw=1.0, label=r.estimator.name)
    ax1.set_ylabel('|position error| [m]')
    ax2.set_ylabel('|velocity error| [m/s]')
    ax2.set_xlabel('t [s]')
    ax1.set_title('error over the whole run (every row starts from the truth except node)')
    for ax in (ax1, ax2):
        ax.grid(True, which='both', alpha=0.3)
    ax1.legend(fontsize=7, ncol=2, loc='best')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_all(ev: Evaluation, truth: TruthArrays, out_dir: Path,
              world_frame: str = 'enu') -> list[Path]:
    """Write every plot into ``out_dir``; return the file paths."""
    out_dir = Path(out_dir)
    return [plot_trajectory(ev, truth, out_dir / 'trajectory.png', world_frame),
            plot_states(ev, truth, out_dir / 'position.png', 'position'),
            plot_states(ev, truth, out_dir / 'velocity.png', 'velocity'),
            plot_errors(ev, truth, out_dir / 'errors.png')]


def plot_estimate_only(t_s: np.ndarray, position_m: np.ndarray, velocity_mps: np.ndarray,
                       out_dir: Path) -> list[Path]:
    """Without ground truth: the node's position and velocity per axis."""
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    for i in range(3):
        axes[0].plot(t_s, position_m[:, i], lw=1.0, label=_AXES[i])
        axes[1].plot(t_s, velocity_mps[:, i], lw=1.0, label=_AXES[i])
    axes[0].set_ylabel('position [m]')
    axes[1].set_ylabel('velocity [m/s]')
    axes[1].set_xlabel('t [s]')
    axes[0].set_title('integrator estimates (no ground truth in the bag)')
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(out_dir) / 'estimates.png'
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]
