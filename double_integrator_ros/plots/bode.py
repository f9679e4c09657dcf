"""Bode plots (matplotlib, Agg) of a :class:`~core.analysis.sweep.SweepResult`.

One figure: gain (top row) and phase (bottom row) of x3 (tracking), x2 (onefold integral)
and x1 (double integral), one curve per (parameter set, amplitude).  Where the analytic
response exists (linear sets) it is overlaid: the discrete-time response of the
discretisation that was simulated (dashed) and the continuous-time eq. 12 (dotted).  The
ideal operators 1, 1/s, 1/s^2 are drawn in black (absolute mode), as the paper's Figs. 1(b),
1(c) compare with them.  Phases are unwrapped along frequency for display only.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..core.analysis.sweep import SIGNALS, SweepResult, wrap_deg  # noqa: E402

_TITLES = {'x3': 'x3: tracking of a', 'x2': 'x2: onefold integral', 'x1': 'x1: double integral'}
_ORDER = ('x3', 'x2', 'x1')


def _unwrap_deg(phase: np.ndarray) -> np.ndarray:
    """Unwrap along frequency, keeping the first point in (-180, 180]."""
    ok = np.isfinite(phase)
    out = np.array(phase, dtype=np.float64)
    if ok.sum() > 1:
        out[ok] = np.degrees(np.unwrap(np.radians(phase[ok])))
    return out


def _label(res: SweepResult, ip: int, ia: int) -> str:
    p = res.params[ip]
    text = f'a3={p.alpha3:g} R={p.R:g}'
    if res.amplitudes.size > 1:
        text += f' A={res.amplitudes[ia]:g}'
    return text


def plot_bode(res: SweepResult, path: str | os.PathLike[str], *, relative: bool = False,
              analytic: bool = True, title: str | None = None,
              log_freq: bool = True) -> Path:
    """Draw the sweep's Bode plots and save them as PNG.

    Parameters
    ----------
    res
        A sweep result.
    path
        Output PNG file (parent directories are created).
    relative
        Plot gain/phase relative to the ideal operators (x2 vs 1/s, x1 vs 1/s^2) instead of
        the absolute output/input gain and phase.
    analytic
        Overlay the analytic responses of linear sets.
    title
        Figure title (default: method, estimator, dt).
    log_freq
        Logarithmic frequency axis.

    Returns
    -------
    Path
        The written file.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, 3, figsize=(15, 8), sharex=True, constrained_layout=True)
    f = res.freq_hz
    ideal_g = res.ideal_gain_db
    gain = res.gain_rel_db if relative else res.gain_db
    phase = res.phase_rel_deg if relative else res.phase_deg
    n_curves = len(res.params) * res.amplitudes.size
    colours = plt.get_cmap('tab10' if n_curves <= 10 else 'viridis')
    for col, sig in enumerate(_ORDER):
        js = SIGNALS.index(sig)
        ax_g, ax_p = axes[0, col], axes[1, col]
        ic = 0
        for ip, p in enumerate(res.params):
            for ia in range(res.amplitudes.size):
                c = colours(ic % 10 if n_curves <= 10 else ic / max(n_curves - 1, 1))
                ic += 1
                lab = _label(res, ip, ia)
                ax_g.plot(f, gain[ip, ia, :, js], '-', lw=1.2, color=c, label=lab)
                ax_p.plot(f, _unwrap_deg(phase[ip, ia, :, js]), '-', lw=1.2, color=c)
                if analytic and p.is_linear:
                    for g_arr, p_arr, style in (
                            (res.analytic_gain_db, res.analytic_phase_deg, '--'),
                            (res.eq12_gain_db, res.eq12_phase_deg, ':')):
                        g_line = g_arr[ip, ia, :, js]
                        p_line = p_arr[ip, ia, :, js]
                        if relative:
                            g_line = g_line - ideal_g[:, js]
                            p_line = wrap_deg(p_line - (-90.0 * (2 - js)))
                        ax_g.plot(f, g_line, style, lw=1.0, color=c)
                        ax_p.plot(f, _unwrap_deg(p_line), style, lw=1.0, color=c)
        if not relative and sig != 'x3':
            ax_g.plot(f, ideal_g[:, js], 'k-', lw=0.8,
                      label='1/s' if sig == 'x2' else '1/s$^2$')
            ax_p.axhline(-90.0 * (2 - js), color='k', lw=0.8)
        ax_g.set_title(_TITLES[sig])
        ax_g.set_ylabel('gain rel. ideal [dB]' if relative else 'gain [dB]')
        ax_p.set_ylabel('phase rel. ideal [deg]' if relative else 'phase [deg]')
        ax_p.set_xlabel('frequency [Hz]')
        for ax in (ax_g, ax_p):
            ax.grid(True, which='both', alpha=0.3)
            if log_freq:
                ax.set_xscale('log')
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if any(p.is_linear for p in res.params) and analytic:
        handles += [plt.Line2D([], [], ls='--', color='0.3'), plt.Line2D([], [], ls=':',
                                                                          color='0.3')]
        labels += [f'discrete analytic ({res.method})', 'eq. 12 (continuous)']
    axes[0, 0].legend(handles, labels, fontsize=7, loc='lower left')
    for ax in axes[0, 1:]:
        ax.legend(fontsize=7, loc='lower left')
    fig.suptitle(title or (f'frequency sweep: method={res.method}, estimator={res.estimator}, '
                           f'dt={res.dt_s:g} s, max_step={res.max_step:g} s, '
                           f'{res.n_samples} samples'))
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_quality(res: SweepResult, path: str | os.PathLike[str]) -> Path:
    """THD, R^2 and residual transient of every fit against frequency, as a PNG."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(3, 3, figsize=(15, 9), sharex=True, constrained_layout=True)
    f = res.freq_hz
    for col, sig in enumerate(_ORDER):
        js = SIGNALS.index(sig)
        for ip in range(len(res.params)):
            for ia in range(res.amplitudes.size):
                lab = _label(res, ip, ia)
                axes[0, col].plot(f, res.thd[ip, ia, :, js], lw=1.0, label=lab)
                axes[1, col].plot(f, res.r2[ip, ia, :, js], lw=1.0)
                axes[2, col].plot(f, res.transient_db[ip, ia, :, js], lw=1.0)
        axes[0, col].set_title(_TITLES[sig])
        axes[0, col].set_ylabel('THD')
        axes[1, col].set_ylabel('R$^2$')
        axes[2, col].set_ylabel('transient [dB]')
        axes[2, col].set_xlabel('frequency [Hz]')
        for ax in axes[:, col]:
            ax.grid(True, which='both', alpha=0.3)
            ax.set_xscale('log')
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f'fit quality: method={res.method}, estimator={res.estimator}')
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def plot_describing_map(res: SweepResult, path: str | os.PathLike[str]) -> Path:
    """Relative gain/phase against ``f A^(1 - alpha3)``: the homogeneity law as a map.

    One colour per amplitude, one line style per parameter set.  For a nonlinear set the
    curves of all amplitudes fall onto one (the describing function of the integrator
    depends on ``f A^(1 - alpha3)`` only); where they do not, the fit or the
    discretisation limits the law: at a fixed step the backward-Euler phase error grows with
    the true frequency ``f h``, so at one value of ``f A^(1 - alpha3)`` the smaller amplitude
    (higher f) has more phase lead.  Sweep with a small ``max_step`` to see the law itself.
    """
    from ..core.analysis.sweep import homogeneous_frequency

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2, 3, figsize=(15, 8), sharex=True, constrained_layout=True)
    styles = ('-', '--', ':', '-.')
    for col, sig in enumerate(_ORDER):
        js = SIGNALS.index(sig)
        for ip, p in enumerate(res.params):
            for ia, amp in enumerate(res.amplitudes):
                x = homogeneous_frequency(res.freq_hz, amp, p.alpha3)
                lab = f'a3={p.alpha3:g} R={p.R:g} A={amp:g}'
                kw = {'ls': styles[ip % len(styles)], 'color': f'C{ia % 10}', 'lw': 1.1}
                axes[0, col].plot(x, res.gain_rel_db[ip, ia, :, js], label=lab, **kw)
                axes[1, col].plot(x, _unwrap_deg(res.phase_rel_deg[ip, ia, :, js]), **kw)
        axes[0, col].set_title(_TITLES[sig])
        axes[0, col].set_ylabel('gain rel. ideal [dB]')
        axes[1, col].set_ylabel('phase rel. ideal [deg]')
        axes[1, col].set_xlabel('f A$^{1-\\alpha_3}$ [Hz (input unit)$^{1-\\alpha_3}$]')
        for ax in axes[:, col]:
            ax.grid(True, which='both', alpha=0.3)
            ax.set_xscale('log')
    axes[0, 0].legend(fontsize=7, loc='lower left')
    fig.suptitle('describing-function map: response vs f A^(1 - alpha3) '
                 f'(method={res.method}, estimator={res.estimator})')
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
