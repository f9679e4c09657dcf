"""``python -m double_integrator_ros simulate``: run a time-domain scenario.

Default: the paper's Section IV scenario (Fig. 3: alpha3 = 0.3, R = 5, k = (0.1, 0.1, 1),
x(0) = (0, 1, 0), input ``-0.1*3.14^2 sin(3.14 t)`` plus the paper's noise, 20 s at
h = 0.001 s) with the converged ``implicit`` discretisation.  Writes

* ``<prefix>.csv``: ``t, a, x1, x2, x3, true_x1, true_x2, true_x3`` (SI units; the truths are
  the zero-mean integrals of the noise-free reference, see
  :mod:`double_integrator_ros.core.analysis.signals`);
* ``<prefix>.png``: the four panels of the paper's Figs. 3-6;
* ``<prefix>_rms.json``: RMS errors of x1, x2, x3 over the chosen windows (also printed).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..core.analysis.signals import (
    PAPER_X0,
    Scenario,
    ScenarioRun,
    Sine,
    SineSum,
    paper_noise,
    paper_reference,
    run_scenario,
)
from ..core.errors import ConfigError, IntegratorError
from ..core.params import METHODS, IntegratorParams

CSV_COLUMNS = ('t', 'a', 'x1', 'x2', 'x3', 'true_x1', 'true_x2', 'true_x3')


def _sine(text: str) -> Sine:
    parts = text.split(',')
    if len(parts) not in (2, 3):
        msg = f'a sine is AMP,OMEGA_RAD_S[,PHASE_RAD], got {text!r}'
        raise argparse.ArgumentTypeError(msg)
    try:
        vals = [float(v) for v in parts]
        return Sine(*vals)
    except (ValueError, ConfigError) as err:
        msg = f'bad sine {text!r}: {err}'
        raise argparse.ArgumentTypeError(msg) from err


def _window(text: str) -> tuple[float, float]:
    parts = text.split(':')
    try:
        lo, hi = (float(v) for v in parts)
    except ValueError as err:
        msg = f'a window is START:STOP in seconds, got {text!r}'
        raise argparse.ArgumentTypeError(msg) from err
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        msg = f'a window needs finite START < STOP, got {text!r}'
        raise argparse.ArgumentTypeError(msg)
    return lo, hi


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``simulate``."""
    ap = argparse.ArgumentParser(
        prog='simulate', description=__doc__.split('\n\n')[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('--out', type=Path, default=Path('.'), help='output directory')
    ap.add_argument('--prefix', default='simulate', help='output file name prefix')
    ap.add_argument('--duration', type=float, default=20.0, help='duration [s]')
    ap.add_argument('--dt', type=float, default=1e-3, help='sample period [s]')
    ap.add_argument('--method', choices=METHODS, default='implicit', help='discretisation')
    ap.add_argument('--max-step', type=float, default=None,
                    help='longest substep [s] (default: --dt; euler at --dt is the paper)')
    ap.add_argument('--alpha3', type=float, default=0.3, help='alpha3 (1 = linear eq. 5)')
    g = ap.add_mutually_exclusive_group()
    g.add_argument('--R', type=float, default=None, help='R = 1/epsilon (default 5)')
    g.add_argument('--epsilon', type=float, default=None, help='epsilon (default 0.2)')
    ap.add_argument('--k', type=float, nargs=3, default=(0.1, 0.1, 1.0),
                    metavar=('K1', 'K2', 'K3'), help='gains k1 k2 k3')
    ap.add_argument('--x0', type=float, nargs=3, default=PAPER_X0,
                    metavar=('X1', 'X2', 'X3'), help='initial state')
    ap.add_argument('--no-noise', action='store_true', help="drop the paper's noise delta(t)")
    ap.add_argument('--sine', type=_sine, action='append', default=None,
                    metavar='AMP,OMEGA[,PHASE]',
                    help='custom reference component AMP*sin(OMEGA t + PHASE) (rad/s, rad); '
                         'repeatable; replaces the paper reference')
    ap.add_argument('--noise-sine', type=_sine, action='append', default=None,
                    metavar='AMP,OMEGA[,PHASE]',
                    help='custom noise component (repeatable); replaces the paper noise')
    ap.add_argument('--window', type=_window, action='append', default=None,
                    metavar='START:STOP',
                    help='RMS window [s] (repeatable; default: whole run and its 2nd half)')
    ap.add_argument('--csv-every', type=int, default=1,
                    help='write every N-th sample to the CSV (the RMS uses all samples)')
    ap.add_argument('--no-plot', action='store_true', help='skip the PNG')
    return ap


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """Build the :class:`Scenario` an argument namespace describes."""
    k1, k2, k3 = args.k
    if args.epsilon is not None:
        p = IntegratorParams(epsilon=args.epsilon, k1=k1, k2=k2, k3=k3, alpha3=args.alpha3)
    else:
        p = IntegratorParams.from_R(5.0 if args.R is None else args.R, k1=k1, k2=k2, k3=k3,
                                    alpha3=args.alpha3)
    ref = SineSum(tuple(args.sine)) if args.sine else paper_reference()
    if args.no_noise:
        noise = SineSum()
    elif args.noise_sine:
        noise = SineSum(tuple(args.noise_sine))
    else:
        noise = paper_noise()
    return Scenario(params=p, reference=ref, noise=noise, x0=tuple(args.x0),
                    duration_s=args.duration, dt_s=args.dt)


def write_csv(run: ScenarioRun, path: Path, every: int = 1) -> Path:
    """Write the run's ``CSV_COLUMNS`` (every ``every``-th sample) to ``path``."""
    if every < 1:
        msg = f'csv_every must be >= 1, got {every!r}'
        raise ConfigError(msg)
    cols = [run.t_s, run.a, run.x1, run.x2, run.x3, run.true_x1, run.true_x2, run.true_x3]
    data = np.column_stack([c[::every] for c in cols])
    np.savetxt(path, data, delimiter=',', header=','.join(CSV_COLUMNS), comments='',
               fmt='%.10g')
    return path


def rms_report(run: ScenarioRun, windows: Sequence[tuple[float, float]]) -> dict[str, object]:
    """The RMS errors over ``windows`` with the run's settings, as a JSON-ready dict."""
    p = run.scenario.params
    rms = run.rms(windows)
    return {
        'params': {'epsilon': p.epsilon, 'R': p.R, 'k1': p.k1, 'k2': p.k2, 'k3': p.k3,
                   'alpha3': p.alpha3},
        'method': run.method, 'max_step_s': run.max_step_s, 'dt_s': run.scenario.dt_s,
        'duration_s': run.scenario.duration_s, 'x0': list(run.scenario.x0),
        'truth': 'zero-mean integrals of the noise-free reference',
        'windows': [{'start_s': lo, 'stop_s': hi,
                     'rms_x1_m': rms['x1'][i], 'rms_x2_m_s': rms['x2'][i],
                     'rms_x3_m_s2': rms['x3'][i]} for i, (lo, hi) in enumerate(windows)],
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        sc = scenario_from_args(args)
        windows = args.window or [(0.0, sc.duration_s), (0.5 * sc.duration_s, sc.duration_s)]
        run = run_scenario(sc, method=args.method, max_step=args.max_step)
        args.out.mkdir(parents=True, exist_ok=True)
        rep = rms_report(run, windows)
        write_csv(run, args.out / f'{args.prefix}.csv', args.csv_every)
    except IntegratorError as err:
        print(f'simulate: error: {err}', file=sys.stderr)
        return 2
    (args.out / f'{args.prefix}_rms.json').write_text(json.dumps(rep, indent=2) + '\n')
    if not args.no_plot:
        from ..plots.time import plot_run

        plot_run(run, args.out / f'{args.prefix}.png')
    print(f'{"window [s]":>20} {"rms x1 [m]":>12} {"rms x2 [m/s]":>13} {"rms x3 [m/s2]":>14}')
    for w in rep['windows']:  # type: ignore[union-attr]
        span = f'{w["start_s"]:g}..{w["stop_s"]:g}'
        print(f'{span:>20} {w["rms_x1_m"]:12.5g} {w["rms_x2_m_s"]:13.5g} '
              f'{w["rms_x3_m_s2"]:14.5g}')
    print(f'wrote {args.out / args.prefix}.csv, _rms.json' + ('' if args.no_plot else ', .png'))
    return 0


if __name__ == '__main__':
    sys.exit(main())
