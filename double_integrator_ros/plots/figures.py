"""Side-by-side Bode figures of the paper's Figs. 1-2 (matplotlib, Agg).

Rows: gain and phase of x3 (signal tracking, Fig. (a)), x2 (onefold integral, (b), with the
ideal 1/s dashed) and x1 (double integral, (c), with 1/s^2 dashed); columns: the paper's
procedure and the converged answer.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402

from ..core.analysis.reproduction import FigureComparison  # noqa: E402
from ._common import save_figure

FloatArray = npt.NDArray[np.float64]

_ROWS = (('x3', '(a) tracking x3/a', 0.0, 0.0),
         ('x2', '(b) onefold integral x2/a vs 1/s', 1.0, -90.0),
         ('x1', '(c) double integral x1/a vs 1/s$^2$', 2.0, -180.0))


@dataclass(frozen=True)
class BodeSet:
    """Curves of one column: labels and ``(n_curves, F, 3)`` gain (dB) / phase (deg)."""

    title: str
    freq_hz: FloatArray
    labels: tuple[str, ...]
    gain_db: FloatArray
    phase_deg: FloatArray
    overlay_gain_db: FloatArray | None = None   # e.g. eq. 12 for linear curves (NaN = none)
    overlay_phase_deg: FloatArray | None = None


def _unwrap_deg(p: FloatArray) -> FloatArray:
    out = np.array(p, dtype=np.float64)
    ok = np.isfinite(out)
    if np.count_nonzero(ok) > 1:
        out[ok] = np.degrees(np.unwrap(np.radians(out[ok])))
    return out


def plot_bode_pair(left: BodeSet, right: BodeSet, path: str | Path, title: str) -> Path:
    """The paper's three Bode pairs for two columns of curves, PNG at ``path``."""
    fig, axes = plt.subplots(6, 2, figsize=(13, 16), sharex=True)
    for col, bset in enumerate((left, right)):
        f = bset.freq_hz
        w = 2.0 * np.pi * f
        for r, (sig, name, order, ideal_ph) in enumerate(_ROWS):
            js = ('x1', 'x2', 'x3').index(sig)
            ag, ap = axes[2 * r, col], axes[2 * r + 1, col]
            for i, lab in enumerate(bset.labels):
                line, = ag.semilogx(f, bset.gain_db[i, :, js], lw=0.9, label=lab)
                ph = _unwrap_deg(bset.phase_deg[i, :, js])
                # keep the branch nearest the ideal phase at the lowest frequency
                ok = np.isfinite(ph)
                if np.any(ok):
                    ph = ph - 360.0 * np.round((ph[ok][0] - ideal_ph) / 360.0)
                ap.semilogx(f, ph, lw=0.9, color=line.get_color())
                if bset.overlay_gain_db is not None and np.any(
                        np.isfinite(bset.overlay_gain_db[i, :, js])):
                    ag.semilogx(f, bset.overlay_gain_db[i, :, js], ':', lw=1.4,
                                color=line.get_color())
                    assert bset.overlay_phase_deg is not None
                    op = _unwrap_deg(bset.overlay_phase_deg[i, :, js])
                    op = op - 360.0 * np.round((op[0] - ideal_ph) / 360.0)
                    ap.semilogx(f, op, ':', lw=1.4, color=line.get_color())
            if order > 0:
                ag.semilogx(f, -20.0 * order * np.log10(w), 'k--', lw=0.8,
                            label='ideal 1/s' if order == 1 else 'ideal 1/s$^2$')
                ap.axhline(ideal_ph, color='k', ls='--', lw=0.8)
            ag.set_ylabel('gain [dB]')
            ap.set_ylabel('phase [deg]')
            ag.set_title(f'{name} - {bset.title}', fontsize=8)
            for ax in (ag, ap):
                ax.grid(True, which='both', lw=0.3)
        axes[0, col].legend(fontsize=6, ncol=2, loc='lower left')
        axes[-1, col].set_xlabel('f [Hz]')
    fig.suptitle(title + '  (dotted: eq. 12 analytic, linear sets)', fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    out = Path(path)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def plot_refinement_check(freq_hz: FloatArray, labels: Sequence[str], d_gain_db: FloatArray,
                          d_phase_deg: FloatArray, path: str | Path, title: str, *,
                          tol: tuple[float, float] | None = None,
                          floquet: FloatArray | None = None) -> Path:
    """Convergence evidence: per curve, the change of gain/phase on the last refinement.

    ``tol`` (dB, deg) is drawn dashed; ``floquet`` (curves x F) adds a panel with the
    orbits' largest Floquet multiplier modulus (above 1: unstable).
    """
    rows = 3 if floquet is not None else 2
    fig, axes = plt.subplots(rows, 1, figsize=(8, 3 * rows), sharex=True)
    for i, lab in enumerate(labels):
        line, = axes[0].semilogx(freq_hz, np.nanmax(np.abs(d_gain_db[i]), axis=-1), lw=0.9,
                                 label=lab)
        axes[1].semilogx(freq_hz, np.nanmax(np.abs(d_phase_deg[i]), axis=-1), lw=0.9)
        if floquet is not None:
            axes[2].semilogx(freq_hz, floquet[i], lw=0.9, color=line.get_color())
    axes[0].set_ylabel('|change| gain [dB]')
    axes[1].set_ylabel('|change| phase [deg]')
    if tol is not None:
        axes[0].axhline(tol[0], color='k', ls='--', lw=0.8)
        axes[1].axhline(tol[1], color='k', ls='--', lw=0.8)
    for ax in axes[:2]:
        ax.set_yscale('log')
    if floquet is not None:
        axes[2].axhline(1.0, color='k', ls='--', lw=0.8)
        axes[2].set_ylabel('max |Floquet multiplier|')
    axes[-1].set_xlabel('f [Hz]')
    for ax in axes:
        ax.grid(True, which='both', lw=0.3)
    axes[0].legend(fontsize=6, ncol=2)
    return save_figure(fig, path, title, fontsize=9, dpi=100)


def plot_tune_bode(freq_hz: FloatArray, curves: Sequence[tuple[str, FloatArray, FloatArray]],
                   band_hz: tuple[float, float], noise_hz: float, tol: tuple[float, float],
                   path: str | Path, title: str) -> Path:
    """Relative Bode plot of tuning candidates: x2 vs 1/s and x1 vs 1/s^2, PNG at ``path``.

    ``curves``: (label, gain_rel_db (F, 3), phase_rel_deg (F, 3)); the band is shaded, the
    noise frequency marked, the tolerances drawn.
    """
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    for lab, g, ph in curves:
        for col, js in ((0, 1), (1, 0)):
            axes[0, col].semilogx(freq_hz, g[:, js], lw=1.0, label=lab)
            axes[1, col].semilogx(freq_hz, ph[:, js], lw=1.0, label=lab)
    for col, name in ((0, 'x2 relative to 1/s'), (1, 'x1 relative to 1/s$^2$')):
        for row, (unit, t) in enumerate((('gain [dB]', tol[0]), ('phase [deg]', tol[1]))):
            ax = axes[row, col]
            ax.axvspan(band_hz[0], band_hz[1], color='C2', alpha=0.12, label='band')
            ax.axvline(noise_hz, color='C3', ls='--', lw=0.9, label='noise')
            ax.axhline(t, color='k', ls=':', lw=0.8)
            ax.axhline(-t, color='k', ls=':', lw=0.8)
            ax.set_ylabel(unit)
            ax.grid(True, which='both', lw=0.3)
        axes[0, col].set_title(name, fontsize=9)
        axes[1, col].set_xlabel('f [Hz]')
    axes[0, 0].legend(fontsize=7)
    return save_figure(fig, path, title, fontsize=10, dpi=100)


def _flat(x: FloatArray) -> FloatArray:
    return x.reshape((-1,) + x.shape[2:])


def plot_figure_comparison(fig: FigureComparison, name: str, title: str,
                           out_dir: str | Path) -> tuple[Path, Path]:
    """``<name>.png`` (paper vs converged Bode pairs) and ``<name>_convergence.png``."""
    out = Path(out_dir)
    paper, cs = fig.paper, fig.converged
    labels = tuple(f'a3={p.alpha3:g} R={p.R:g} A={a:g}' for p in cs.params
                   for a in cs.amplitudes)
    left = BodeSet('paper: Euler h=1 ms, paper fit', paper.freq_hz, labels,
                   _flat(paper.gain_db), _flat(paper.phase_deg))
    right = BodeSet('converged: periodic orbit of eq. 1 (implicit, h->0)', cs.freq_hz,
                    labels, _flat(cs.gain_db), _flat(cs.phase_deg), _flat(cs.eq12_gain_db),
                    _flat(cs.eq12_phase_deg))
    bode = plot_bode_pair(left, right, out / f'{name}.png', title)
    tol = (cs.options.tol_db, cs.options.tol_deg)
    check = plot_refinement_check(
        cs.freq_hz, labels, _flat(cs.check_db), _flat(cs.check_deg),
        out / f'{name}_convergence.png',
        f'{name}: move of the orbit estimate on its last step refinement (tolerance '
        f'{tol[0]:g} dB / {tol[1]:g} deg) and the orbits\' stability', tol=tol,
        floquet=cs.floquet_max.reshape(-1, cs.freq_hz.size))
    return bode, check
