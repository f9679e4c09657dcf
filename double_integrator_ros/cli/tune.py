"""``python -m double_integrator_ros tune``: choose epsilon and alpha3 for a band.

Example: track 0.5-5 Hz, reject 50 Hz noise, IMU at 200 Hz, accelerations 0.5-2 m/s^2::

    python -m double_integrator_ros tune --band 0.5 5 --noise 50 --sample-rate 200
        --amplitude 0.5 2 --out tune_out

Prints the choice and its predicted in-band errors of x2 (vs 1/s) and x1 (vs 1/s^2) and
the noise rejection; writes ``tune.json``, ``tune_candidates.csv`` and ``tune_bode.png``
(relative Bode plot of the choice and, when it is nonlinear, of the best feasible linear
candidate).  Exit status 1 when no candidate meets the tolerances (the least infeasible
one is reported).  See :mod:`double_integrator_ros.core.analysis.tuning` for the method.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..core.analysis.tuning import (
    DEFAULT_ALPHA3_GRID,
    DEFAULT_R_GRID,
    TuneResult,
    TuneSpec,
    relative_curves,
    tune,
)
from ..core.errors import ConfigError, IntegratorError
from ..core.params import METHODS, IntegratorParams


def _floats(text: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(',') if v.strip())
    except ValueError as err:
        msg = f'expected a comma list of numbers, got {text!r}'
        raise argparse.ArgumentTypeError(msg) from err
    if not vals:
        msg = f'expected at least one number, got {text!r}'
        raise argparse.ArgumentTypeError(msg)
    return vals


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``tune``."""
    ap = argparse.ArgumentParser(
        prog='tune', description=__doc__.split('\n\n')[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('--band', type=float, nargs=2, default=None, metavar=('F_LO', 'F_HI'),
                    help='band to track [Hz] (required unless --aided)')
    ap.add_argument('--noise', type=float, default=None, metavar='F_NOISE',
                    help='noise frequency to reject [Hz] (required unless --aided)')
    ap.add_argument('--aided', type=float, nargs=3, default=None, metavar=('T_H', 'T_V', 'TB'),
                    help="the aided observer's gains instead: crossover time constants of the "
                         'horizontal and vertical channels and of the bias state [s], at the '
                         "integrator's epsilon (--epsilon) and k3 (third of --k)")
    ap.add_argument('--epsilon', type=float, default=0.1,
                    help="the integrator's epsilon for --aided (the node's default)")
    ap.add_argument('--sample-rate', type=float, default=1000.0, help='sample rate [Hz]')
    ap.add_argument('--amplitude', type=float, nargs=2, default=(1.0, 1.0),
                    metavar=('A_MIN', 'A_MAX'), help='input amplitude range (input unit)')
    ap.add_argument('--noise-amplitude', type=float, default=None,
                    help='noise amplitude for nonlinear candidates (default A_MIN)')
    ap.add_argument('--gain-tol', type=float, default=1.0, help='in-band gain tolerance [dB]')
    ap.add_argument('--phase-tol', type=float, default=10.0,
                    help='in-band phase tolerance [deg]')
    ap.add_argument('--k', type=float, nargs=3, default=(0.1, 0.1, 1.0),
                    metavar=('K1', 'K2', 'K3'), help='fixed gains k1 k2 k3')
    ap.add_argument('--R-grid', type=_floats, default=DEFAULT_R_GRID,
                    help='candidate R = 1/epsilon values (comma list)')
    ap.add_argument('--alpha3-grid', type=_floats, default=DEFAULT_ALPHA3_GRID,
                    help='candidate alpha3 values (comma list)')
    ap.add_argument('--method', choices=METHODS, default='implicit', help='discretisation')
    ap.add_argument('--max-step', type=float, default=1e-3,
                    help='integrator substep bound [s] (as on the node)')
    ap.add_argument('--n-band', type=int, default=6, help='evaluation frequencies in the band')
    ap.add_argument('--out', type=Path, default=None, help='output directory (JSON, CSV, PNG)')
    ap.add_argument('--no-plot', action='store_true', help='skip the Bode PNG')
    return ap


def spec_from_args(args: argparse.Namespace) -> TuneSpec:
    """The :class:`TuneSpec` of an argument namespace."""
    return TuneSpec(f_lo_hz=args.band[0], f_hi_hz=args.band[1], f_noise_hz=args.noise,
                    sample_rate_hz=args.sample_rate, amp_min=args.amplitude[0],
                    amp_max=args.amplitude[1], noise_amplitude=args.noise_amplitude,
                    gain_tol_db=args.gain_tol, phase_tol_deg=args.phase_tol, k=tuple(args.k),
                    method=args.method, max_step_s=args.max_step, r_grid=tuple(args.R_grid),
                    alpha3_grid=tuple(args.alpha3_grid), n_band=args.n_band)


def report(res: TuneResult) -> dict[str, object]:
    """JSON-ready report of a tuning result."""
    s = res.spec
    c = res.chosen
    p = res.params
    return {
        'spec': {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(s).items()},
        'feasible': res.feasible,
        'chosen': {'alpha3': p.alpha3, 'R': p.R, 'epsilon': p.epsilon, 'k1': p.k1,
                   'k2': p.k2, 'k3': p.k3},
        'predicted': {
            'inband_max_gain_error_db': c.gain_err_db,
            'inband_max_phase_error_deg': c.phase_err_deg,
            'worst_at_hz': c.worst_at_hz,
            'noise_rejection_x2_vs_1_over_s_db': c.noise_rejection_db,
            'noise_rejection_x1_vs_1_over_s2_db': c.x1_noise_rejection_db,
            'x2_gain_at_noise_db': c.x2_noise_gain_db,
        },
        'lowest_tracked_hz': res.lowest_tracked_hz,
        'slow_mode_hz': res.slow_mode_hz,
        'notes': list(res.notes),
    }


def _write_candidates(res: TuneResult, path: Path) -> None:
    cols = ('alpha3', 'R', 'valid', 'feasible', 'gain_err_db', 'phase_err_deg', 'worst_at_hz',
            'noise_rejection_db', 'x1_noise_rejection_db', 'x2_noise_gain_db', 'reason')
    with open(path, 'w', newline='', encoding='utf-8') as fh:
        wr = csv.writer(fh)
        wr.writerow(cols)
        for c in res.candidates:
            wr.writerow([c.alpha3, c.R, c.valid, c.feasible(res.spec), c.gain_err_db,
                         c.phase_err_deg, c.worst_at_hz, c.noise_rejection_db,
                         c.x1_noise_rejection_db, c.x2_noise_gain_db, c.reason])


def _plot(res: TuneResult, path: Path) -> None:
    from ..plots.figures import plot_tune_bode

    s = res.spec
    f_top = min(0.45 * s.sample_rate_hz, 3.0 * s.f_noise_hz)
    f = np.geomspace(s.f_lo_hz / 4.0, f_top, 24)
    curves = []
    g, ph = relative_curves(s, res.params, f)
    curves.append((f'chosen a3={res.params.alpha3:g} R={res.params.R:g}', g, ph))
    lin = [c for c in res.candidates if c.valid and c.alpha3 == 1.0 and c.feasible(s)]
    if lin and not res.params.is_linear:
        b = max(lin, key=lambda c: c.noise_rejection_db)
        p = IntegratorParams.from_R(b.R, k1=s.k[0], k2=s.k[1], k3=s.k[2], alpha3=1.0)
        g, ph = relative_curves(s, p, f)
        curves.append((f'best linear R={b.R:g}', g, ph))
    plot_tune_bode(f, curves, (s.f_lo_hz, s.f_hi_hz), s.f_noise_hz,
                   (s.gain_tol_db, s.phase_tol_deg), path,
                   f'tune: band {s.f_lo_hz:g}-{s.f_hi_hz:g} Hz, noise {s.f_noise_hz:g} Hz, '
                   f'fs {s.sample_rate_hz:g} Hz, {s.method}')


def aided_gains(args: argparse.Namespace) -> int:
    """Print (and with --out write) the aided observer's gains for the time constants."""
    from ..core.aiding.gains import channel_gains, paper_k

    t_h, t_v, tb = args.aided
    try:
        p = IntegratorParams(epsilon=args.epsilon, k1=1e-6, k2=1e-3, k3=args.k[2], alpha3=1.0)
        rows = []
        for name, t in (('horizontal', t_h), ('vertical', t_v)):
            g = channel_gains(t, tb)
            k1, k2 = paper_k(g, p)
            rows.append({'channel': name, 'time_constant_s': t, 'bias_time_constant_s': tb,
                         'l1': g.l1, 'c1': g.c1, 'c2': g.c2, 'c0': g.c0, 'c2v': g.c2v,
                         'c0v': g.c0v, 'k1': k1, 'k2': k2,
                         'crossover_hz': 1.0 / (2.0 * np.pi * t),
                         'x3_pole_rad_s': p.k3 / p.epsilon ** 4})
    except (IntegratorError, ConfigError) as err:
        print(f'tune: error: {err}', file=sys.stderr)
        return 2
    print(f'aided observer: error poles (s + 1/T)^2 (s + 1/Tb), epsilon = {p.epsilon:g}, '
          f'k3 = {p.k3:g} (docs/aiding.md)')
    print(f"  {'channel':<11}{'T s':>6}{'Tb s':>7}{'l1':>9}{'c1':>9}{'c2':>9}{'c0':>10}"
          f"{'k1':>10}{'k2':>10}{'f_c Hz':>9}")
    for r in rows:
        print(f"  {r['channel']:<11}{r['time_constant_s']:>6g}{r['bias_time_constant_s']:>7g}"
              f"{r['l1']:>9.4g}{r['c1']:>9.4g}{r['c2']:>9.4g}{r['c0']:>10.4g}{r['k1']:>10.4g}"
              f"{r['k2']:>10.4g}{r['crossover_hz']:>9.4g}")
    print('  l1: x1 injection (position-only axes); c1 = k1 eps / k3, c2 = k2 eps^2 / k3; '
          'c0: bias from the position error (c2v, c0v: velocity-only axes)')
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / 'aided_gains.json').write_text(json.dumps(rows, indent=2) + '\n')
        print(f'wrote {args.out / "aided_gains.json"}')
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status (1 when no candidate is feasible)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.aided is not None:
        return aided_gains(args)
    if args.band is None or args.noise is None:
        parser.error('--band and --noise are required (or --aided T_H T_V TB)')
    try:
        spec = spec_from_args(args)
        res = tune(spec)
    except (IntegratorError, ConfigError) as err:
        print(f'tune: error: {err}', file=sys.stderr)
        return 2
    rep = report(res)
    print('\n'.join(res.summary_lines()))
    if args.out is not None:
        try:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / 'tune.json').write_text(
                json.dumps(rep, indent=2, default=lambda v: None if v is None else float(v))
                + '\n')
            _write_candidates(res, args.out / 'tune_candidates.csv')
            if not args.no_plot:
                _plot(res, args.out / 'tune_bode.png')
        except OSError as err:
            print(f'tune: error: cannot write to {args.out}: {err}', file=sys.stderr)
            return 2
    return 0 if res.feasible else 1


if __name__ == '__main__':
    sys.exit(main())


__all__ = ['build_parser', 'main', 'report', 'spec_from_args']
