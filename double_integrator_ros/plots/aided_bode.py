"""Bode plots (matplotlib, Agg) of simulated sweeps of the aided observer.

:func:`plot_aided_bode` draws one column per path (acceleration, reference, their sum),
gain above phase, x1 and x2 of every linear sweep as markers and the closed form
(:mod:`~double_integrator_ros.core.analysis.aided.closed_form`) as lines, in the style of
:mod:`.bode`. :func:`plot_aided_complementary` draws the paths per unit of the true motion
on one axes per signal (the IMU's high-pass, the reference's low-pass and their sum,
~1). :func:`plot_aided_describing` draws the nonlinear sweeps (alpha < 1) against the linear
closed form, hollow where the fit is no describing function (R^2 < 0.99).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..core.analysis.aided import (  # noqa: E402
    OUTPUTS,
    PATHS,
    AidedSweepResult,
    closed_sine_response,
    ideal_response,
)
from .bode import _unwrap_deg  # noqa: E402

_PATH_TITLES = {'accel': 'acceleration path (a = A sin, refs 0)',
                'reference': 'reference path (p = A sin, v = p\', a = 0)',
                'sum': 'sum: consistent reference (a = p\'\')'}
_REL_TITLES = {'accel': 'IMU high-pass s$^2$H$_a$', 'reference': 'reference low-pass',
               'sum': 'sum (1 - tau s$^n$/D)'}
_MARKERS = {'x1': 'o', 'x2': 's'}
_STYLES = {'pv': '-', 'p': '--', 'v': ':'}


def _dense(res: Sequence[AidedSweepResult]) -> np.ndarray:
    lo = min(float(r.freq_hz.min()) for r in res)
    hi = max(float(r.freq_hz.max()) for r in res)
    return np.geomspace(lo / 1.5, hi * 1.5, 200)


def _closed(r: AidedSweepResult, f: np.ndarray, relative: bool) -> tuple[np.ndarray,
                                                                          np.ndarray]:
    g, p = closed_sine_response(r.model(), r.path, f)
    if relative:
        ig, ip = ideal_response(r.path, f)
        g, p = g - ig, p - ip
    return g, p


def _branch(f_pts: np.ndarray, phase_pts: np.ndarray, f: np.ndarray,
            phase_line: np.ndarray) -> np.ndarray:
    """Shift the points' phases by whole turns onto the branch of the (unwrapped) line."""
    ref = np.interp(np.log(f_pts), np.log(f), phase_line)
    return phase_pts + 360.0 * np.round((ref - phase_pts) / 360.0)


def _label(r: AidedSweepResult, sig: str) -> str:
    text = f'{sig} {r.regime}'
    if r.alpha != 1.0:
        text += f' a={r.alpha:g} A={r.amplitude:g}'
    return text


def _finish(fig: plt.Figure, axes: np.ndarray, title: str, out: Path, dpi: int = 110) -> Path:
    for ax in axes.ravel():
        ax.grid(True, which='both', alpha=0.3)
        ax.set_xscale('log')
    for ax in axes[-1]:
        ax.set_xlabel('frequency [Hz]')
    fig.suptitle(title)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def _title(res: Sequence[AidedSweepResult]) -> str:
    r = res[0]
    return (f'aided observer: T={r.time_constant_s:g} s, Tb={r.bias_time_constant_s:g} s, '
            f'tau3={r.tau3_s:.3g} s, dt={r.dt_s:g} s; markers simulated, lines closed form')


def plot_aided_bode(results: Sequence[AidedSweepResult], path: str | os.PathLike[str]
                    ) -> Path:
    """Absolute gain/phase per unit of each path's input, one column per path; PNG."""
    res = [r for r in results if r.alpha == 1.0]
    res = res or list(results)
    fig, axes = plt.subplots(2, 3, figsize=(16, 8), sharex=True, constrained_layout=True)
    f = _dense(res)
    for col, pth in enumerate(PATHS):
        ax_g, ax_p = axes[0, col], axes[1, col]
        for ic, r in enumerate(x for x in res if x.path == pth):
            g, p = _closed(r, f, relative=False)
            for j, sig in enumerate(OUTPUTS):
                c = f'C{(2 * ic + j) % 10}'
                ls = _STYLES[r.regime]
                ax_g.plot(r.freq_hz, r.gain_db[:, j], _MARKERS[sig], color=c, ms=4,
                          label=_label(r, sig))
                line = _unwrap_deg(p[:, j])
                ax_p.plot(r.freq_hz, _branch(r.freq_hz, r.phase_deg[:, j], f, line),
                          _MARKERS[sig], color=c, ms=4)
                ax_g.plot(f, g[:, j], ls, color=c, lw=1.0)
                ax_p.plot(f, line, ls, color=c, lw=1.0)
        unit = 'm/s$^2$' if pth == 'accel' else 'm'
        ax_g.set_title(_PATH_TITLES[pth])
        ax_g.set_ylabel(f'gain per {unit} [dB]')
        ax_p.set_ylabel('phase [deg]')
        if ax_g.lines:
            ax_g.legend(fontsize=7, loc='best')
    return _finish(fig, axes, _title(res), Path(path))


def plot_aided_complementary(results: Sequence[AidedSweepResult],
                             path: str | os.PathLike[str]) -> Path:
    """Per unit of the true motion: high-pass + low-pass = sum on one axes per signal; PNG."""
    res = [r for r in results if r.alpha == 1.0] or list(results)
    fig, axes = plt.subplots(2, 2, figsize=(13, 8), sharex=True, constrained_layout=True)
    f = _dense(res)
    colours = {'accel': 'C0', 'reference': 'C1', 'sum': 'C2'}
    for r in res:
        g, p = _closed(r, f, relative=True)
        c = colours[r.path]
        for j in range(len(OUTPUTS)):
            lab = f'{_REL_TITLES[r.path]} ({r.regime})'
            axes[0, j].plot(r.freq_hz, r.gain_rel_db[:, j], 'o', color=c, ms=4)
            line = _unwrap_deg(p[:, j])
            axes[1, j].plot(r.freq_hz, _branch(r.freq_hz, r.phase_rel_deg[:, j], f, line), 'o',
                            color=c, ms=4)
            axes[0, j].plot(f, g[:, j], _STYLES[r.regime], color=c, lw=1.0, label=lab)
            axes[1, j].plot(f, line, _STYLES[r.regime], color=c, lw=1.0)
    for j, sig in enumerate(OUTPUTS):
        what = 'true position' if sig == 'x1' else 'true velocity'
        axes[0, j].set_title(f'{sig} per unit of the {what}')
        axes[0, j].set_ylabel('gain [dB]')
        axes[1, j].set_ylabel('phase [deg]')
        axes[0, j].set_ylim(-40.0, 10.0)
        axes[0, j].legend(fontsize=7, loc='lower left')
    return _finish(fig, axes, _title(res), Path(path))


def plot_aided_describing(results: Sequence[AidedSweepResult],
                          path: str | os.PathLike[str]) -> Path:
    """Nonlinear sweeps (alpha < 1) per unit of the true motion vs the linear closed form.

    One column per path, x1 only; a hollow marker where R^2 < 0.99 (the response is not
    periodic at the input frequency: no describing function there).
    """
    res = [r for r in results if r.alpha != 1.0]
    fig, axes = plt.subplots(2, 3, figsize=(16, 8), sharex=True, constrained_layout=True,
                             squeeze=False)
    f = _dense(res or list(results))
    for col, pth in enumerate(PATHS):
        ax_g, ax_p = axes[0, col], axes[1, col]
        lin_done: set[str] = set()
        for ic, r in enumerate(x for x in res if x.path == pth):
            c = f'C{ic % 10}'
            ok = r.r2[:, 0] >= 0.99
            g, p = _closed(r, f, relative=True)
            line = _unwrap_deg(p[:, 0])
            ph = _branch(r.freq_hz, r.phase_rel_deg[:, 0], f, line)
            for sel, face in ((ok, c), (~ok, 'none')):
                ax_g.plot(r.freq_hz[sel], r.gain_rel_db[sel, 0], 'o-' if face == c else 'o',
                          color=c, mfc=face, ms=5, lw=0.8,
                          label=_label(r, 'x1') if face == c else None)
                ax_p.plot(r.freq_hz[sel], ph[sel], 'o-' if face == c else 'o', color=c,
                          mfc=face, ms=5, lw=0.8)
            if r.regime not in lin_done:
                lin_done.add(r.regime)
                ax_g.plot(f, g[:, 0], 'k' + _STYLES[r.regime], lw=1.0,
                          label=f'linear closed form ({r.regime})')
                ax_p.plot(f, line, 'k' + _STYLES[r.regime], lw=1.0)
        if not ax_g.lines:
            ax_g.text(0.5, 0.5, 'not swept', transform=ax_g.transAxes, ha='center')
        ax_g.set_title(f'x1, {_REL_TITLES[pth]}')
        ax_g.set_ylabel('gain per unit of the true motion [dB]')
        ax_p.set_ylabel('phase [deg]')
        if ax_g.lines:
            ax_g.legend(fontsize=7, loc='best')
    sig = res[0].sigma if res else 1.0
    return _finish(fig, axes, 'aided observer, nonlinear form: describing function '
                   f'(reference sigma {sig:g}; hollow: R$^2$ < 0.99)', Path(path))
