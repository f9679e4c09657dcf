"""``python -m double_integrator_ros sweep --aided``: the aided observer's frequency sweep.

Drives :class:`~double_integrator_ros.core.aiding.observer.AidedObserver` with a sine in the
acceleration, in the reference or in both (:func:`~double_integrator_ros.core.analysis.
aided.sweep_aided`), for every listed regime, path, alpha and amplitude, and compares the
fits with the linear closed form (docs/aiding_frequency.md)::

    python -m double_integrator_ros sweep --aided --aided-tc 2.5 --aided-tb 30 --out out/a

Writes to ``--out DIR``: ``sweep.csv`` (one row per regime, path, alpha, amplitude,
frequency and signal; columns :data:`~double_integrator_ros.core.analysis.aided.
AIDED_CSV_COLUMNS`), ``bode_aided.png`` (per path, closed form overlaid),
``bode_aided_complementary.png`` (per unit of the true motion: high-pass, low-pass, sum)
and, with an alpha below 1, ``describing_aided.png``.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..core.aiding import AidingConfig
from ..core.analysis.aided import (
    AIDED_CSV_COLUMNS,
    PATHS,
    REGIMES,
    AidedSweepOptions,
    aided_model,
    bias_rejection,
    sweep_aided,
)
from ..core.analysis.sweep import parse_freq_grid
from ..core.errors import ConfigError, IntegratorError
from ..core.params import IntegratorParams
from ..csvio import write_rows
from ..settings.integrator import NODE_DEFAULTS
from .sweep import _floats

DEFAULT_FREQS = '0.005,0.01,0.02,0.05,0.1,0.2,0.5,1,2'


def _names(values: Sequence[str], allowed: tuple[str, ...], what: str) -> list[str]:
    out = [p for v in values for p in v.replace(',', ' ').split()]
    bad = [p for p in out if p not in allowed]
    if bad:
        msg = f'{what} must be among {", ".join(allowed)}, got {bad[0]!r}'
        raise argparse.ArgumentTypeError(msg)
    return out


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``sweep --aided``."""
    cfg = AidingConfig()
    ap = argparse.ArgumentParser(
        prog='sweep --aided',
        description='Frequency sweep of the aided observer (core.aiding, linear alpha = 1 '
                    'and the nonlinear form): simulated gain/phase of x1, x2 against the '
                    'closed form; CSV and Bode plots.')
    o = ap.add_argument_group('observer')
    o.add_argument('--aided-tc', type=float, default=cfg.time_constant_h_s,
                   help='crossover time constant T in s (default %(default)s, the '
                        'horizontal default)')
    o.add_argument('--aided-tb', type=float, default=cfg.bias_time_constant_s,
                   help='bias time constant Tb in s (default %(default)s)')
    o.add_argument('--aided-regime', nargs='+', default=['pv'],
                   help='references per axis: pv (position and velocity), p, v; several '
                        'allowed (default pv)')
    o.add_argument('--alpha', nargs='+', default=['1'],
                   help='innovation exponents in (0, 1]; 1 = linear (default 1)')
    o.add_argument('--no-bias-state', action='store_true',
                   help='clamp the bias state to 0 (c0 = 0 in the closed form)')
    o.add_argument('--epsilon', type=float, default=NODE_DEFAULTS['epsilon'],
                   help='integrator epsilon: x3 lag eps^4/k3 (default %(default)s, the node)')
    o.add_argument('--k3', type=float, default=NODE_DEFAULTS['k3'],
                   help='integrator k3 (default %(default)s)')
    s = ap.add_argument_group('input and simulation')
    s.add_argument('--paths', nargs='+', default=list(PATHS),
                   help='where the sine enters: accel, reference, sum (default all)')
    s.add_argument('--amplitude', nargs='+', default=['1'],
                   help='input amplitudes (m/s^2 for accel, m otherwise; default 1)')
    s.add_argument('--freqs', default=DEFAULT_FREQS,
                   help=f"frequencies in Hz, 'start:step:stop' or a list (default "
                        f'{DEFAULT_FREQS})')
    s.add_argument('--dt', type=float, default=0.005, help='IMU step in s (default 0.005)')
    s.add_argument('--sigma', type=float, default=1.0,
                   help='reference sigma (the power-law scale for alpha < 1; default 1)')
    s.add_argument('--settle-decays', type=float, default=10.0,
                   help='discarded transient in slowest time constants (default 10)')
    s.add_argument('--settle', type=float, default=None,
                   help='discarded transient in s (overrides --settle-decays)')
    out = ap.add_argument_group('output')
    out.add_argument('--out', type=Path, default=None,
                     help='directory for sweep.csv and the PNGs (default: summary only)')
    out.add_argument('--no-plots', action='store_true', help='write the CSV only')
    return ap


def _summary(regimes: list[str], args: argparse.Namespace, params: IntegratorParams) -> None:
    for reg in regimes:
        m = aided_model(reg, args.aided_tc, args.aided_tb, params,
                        bias_state=not args.no_bias_state)
        c = m.crossover()
        b = bias_rejection(m)
        poles = ', '.join(f'{p.real:.4g}{p.imag:+.3g}j' if abs(p.imag) > 1e-12
                          else f'{p.real:.4g}' for p in m.poles())
        print(f'  {reg}: crossover {c.freq_hz:.4g} Hz (1/(2 pi T) = {c.nominal_freq_hz:.4g} '
              f'Hz, each path {c.path_gain_db:+.2f} dB); poles [{poles}] rad/s; constant '
              f'bias -> x1 {b.x1_with_bias_state_m_per_mps2:.3g} m per m/s^2 with the bias '
              f'state, {b.x1_without_bias_state_m_per_mps2:.3g} without')


def main(argv: Sequence[str] | None = None) -> int:
    """Run the aided sweep; returns the process exit code."""
    ap = build_parser()
    args = ap.parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        regimes = _names(args.aided_regime, REGIMES, '--aided-regime')
        paths = _names(args.paths, PATHS, '--paths')
        alphas = _floats(args.alpha)
        amps = _floats(args.amplitude)
        freqs = parse_freq_grid(args.freqs)
        params = IntegratorParams(epsilon=args.epsilon, k3=args.k3, alpha3=1.0)
        try:
            AidingConfig(time_constant_h_s=args.aided_tc, time_constant_v_s=args.aided_tc,
                         bias_time_constant_s=args.aided_tb)
        except ConfigError as err:
            msg = f'--aided-tc {args.aided_tc:g} / --aided-tb {args.aided_tb:g}: {err}'
            raise ConfigError(msg) from err
        opt = AidedSweepOptions(dt_s=args.dt, settle_decays=args.settle_decays,
                                settle_s=args.settle, sigma=args.sigma)
        t0 = time.perf_counter()
        results = []
        for reg, pth, al, amp in itertools.product(regimes, paths, alphas, amps):
            results.append(sweep_aided(reg, pth, freqs, amp, time_constant_s=args.aided_tc,
                                       bias_time_constant_s=args.aided_tb, alpha=al,
                                       params=params, bias_state=not args.no_bias_state,
                                       options=opt))
        print(f'sweep --aided: {len(results)} sweep(s) x {freqs.size} frequencies, '
              f'T={args.aided_tc:g} s, Tb={args.aided_tb:g} s, dt={args.dt:g} s: '
              f'{time.perf_counter() - t0:.1f} s')
        _summary(regimes, args, params)
        for r in results:
            line = f'  {r.regime} {r.path:9s} alpha={r.alpha:g} A={r.amplitude:g}: '
            if r.alpha == 1.0:
                line += (f'max |sim - closed form| {np.nanmax(np.abs(r.dev_gain_db)):.3g} dB, '
                         f'{np.nanmax(np.abs(r.dev_phase_deg)):.3g} deg')
            else:
                line += (f'no closed form; min R^2 {np.nanmin(r.r2):.3g}, max THD '
                         f'{np.nanmax(r.thd):.3g}')
            print(line)
        if args.out is not None:
            outd: Path = args.out
            outd.mkdir(parents=True, exist_ok=True)
            rows = [row for r in results for row in r.to_rows()]
            write_rows(outd / 'sweep.csv', AIDED_CSV_COLUMNS, rows)
            written = [outd / 'sweep.csv']
            if not args.no_plots:
                from ..plots.aided_bode import (
                    plot_aided_bode,
                    plot_aided_complementary,
                    plot_aided_describing,
                )
                written.append(plot_aided_bode(results, outd / 'bode_aided.png'))
                written.append(plot_aided_complementary(results,
                                                        outd / 'bode_aided_complementary.png'))
                if any(r.alpha != 1.0 for r in results):
                    written.append(plot_aided_describing(results,
                                                         outd / 'describing_aided.png'))
            for w in written:
                print(f'wrote {w}')
    except (IntegratorError, argparse.ArgumentTypeError, OSError) as err:
        print(f'sweep --aided: error: {err}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
