"""``python -m double_integrator_ros sweep``: frequency sweep -> CSV + Bode plots.

Every combination of the listed alpha3, epsilon (or R), k1, k2, k3 is one parameter set;
with the amplitudes and the frequency grid they form the lanes of one batched simulation
(:func:`double_integrator_ros.core.analysis.sweep.run_sweep`).  Lists take commas or spaces:
``--alpha3 0.3,0.5,1 --R 3 4 5 --freqs 0.1:0.5:100``.

Writes to ``--out DIR``: ``sweep.csv`` (one row per parameter set, amplitude, frequency
and signal; see :data:`~double_integrator_ros.core.analysis.sweep.CSV_COLUMNS`), ``bode.png``
(absolute gain/phase with the ideal operators), ``bode_relative.png`` (relative to
1, 1/s, 1/s^2), ``quality.png`` (THD, R^2, residual transient) and, with several
amplitudes, ``describing_map.png`` (relative response against ``f A^(1 - alpha3)``: the
homogeneity law of the nonlinear integrator).  With ``--estimator orbit`` the result is the
periodic steady state itself (:func:`~double_integrator_ros.core.analysis.sweep.orbit_sweep`:
shooting on the implicit method's period map, step refined to h -> 0) and ``orbit.csv``
adds each orbit's refinement check, samples per period and Floquet multiplier.

``sweep --aided`` sweeps the aided observer instead (:mod:`.sweep_aided`, its own options).

"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from ..core.analysis.sweep import (
    ESTIMATORS,
    ORBIT_COLUMNS,
    STARTS,
    OrbitOptions,
    SweepOptions,
    SweepResult,
    orbit_sweep,
    parse_freq_grid,
    run_sweep,
)
from ..core.errors import IntegratorError
from ..core.params import METHODS, IntegratorParams
from ..csvio import write_rows, write_sweep_csv

PROGRESS_WORK = 2e7   # lane-samples above which the progress bar is on by default


def _floats(values: Sequence[str]) -> list[float]:
    out: list[float] = []
    for v in values:
        for part in v.replace(',', ' ').split():
            try:
                out.append(float(part))
            except ValueError as err:
                msg = f'not a number: {part!r}'
                raise argparse.ArgumentTypeError(msg) from err
    return out


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the sweep command."""
    ap = argparse.ArgumentParser(
        prog='sweep',
        description='Frequency sweep of the double integrators (paper eqs. 14-21): gain, '
                    'phase, THD, R^2 per frequency; CSV and Bode plots.')
    g = ap.add_argument_group('parameter sets (every combination is swept)')
    g.add_argument('--alpha3', nargs='+', default=['0.3'],
                   help='alpha3 values in (0, 1]; 1 = linear eq. 5 (default 0.3)')
    eps = g.add_mutually_exclusive_group()
    eps.add_argument('--epsilon', nargs='+', help='epsilon values in (0, 1)')
    eps.add_argument('--R', nargs='+', help='R = 1/epsilon values > 1 (default 5)')
    g.add_argument('--k1', nargs='+', default=['0.1'], help='k1 values (default 0.1)')
    g.add_argument('--k2', nargs='+', default=['0.1'], help='k2 values (default 0.1)')
    g.add_argument('--k3', nargs='+', default=['1'], help='k3 values (default 1)')
    s = ap.add_argument_group('input and simulation')
    s.add_argument('--amplitude', nargs='+', default=['1'],
                   help='input amplitudes A_m (default 1)')
    s.add_argument('--freqs', default='0.1:0.5:100',
                   help="frequency grid in Hz: 'start:step:stop' (inclusive) or '1,2,5' "
                        '(default 0.1:0.5:100, the paper)')
    s.add_argument('--dt', type=float, default=1e-3, help='sample period in s (default 0.001)')
    s.add_argument('--samples', type=int, default=50000,
                   help='samples per frequency (default 50000)')
    s.add_argument('--method', choices=METHODS, default='implicit',
                   help='discretisation (default implicit)')
    s.add_argument('--max-step', type=float, default=1e-3,
                   help='longest substep in s (default 0.001)')
    e = ap.add_argument_group('estimator')
    e.add_argument('--estimator', choices=(*ESTIMATORS, 'orbit'), default='steady',
                   help="'steady' (default): periodic steady state, constant + harmonics; "
                        "'paper': eqs. 14-21 exactly (zero state, sin/cos, all samples); "
                        "'orbit': the periodic orbit of eq. 1 by shooting, the step refined "
                        'to h -> 0 (implicit method; ignores --dt, --samples, --method, '
                        '--max-step, --start, --settle-fraction, --trend)')
    e.add_argument('--orbit-tol', type=float, nargs=2, metavar=('DB', 'DEG'),
                   default=(OrbitOptions.tol_db, OrbitOptions.tol_deg),
                   help='orbit: refine the step until the result moves by less than DB dB '
                        'and DEG deg (default 0.001 0.01)')
    e.add_argument('--harmonics', type=int, default=5, help='harmonics fitted (default 5)')
    e.add_argument('--trend', action='store_true', help='add a linear trend regressor')
    e.add_argument('--start', choices=STARTS, default=None,
                   help='start state (default: zero for paper; periodic for linear, ideal '
                        'for nonlinear sets with steady)')
    e.add_argument('--settle-fraction', type=float, default=None,
                   help='fraction of the record discarded before a steady fit (default 0 '
                        'from a periodic start, else 0.5)')
    o = ap.add_argument_group('output')
    o.add_argument('--out', type=Path, default=None,
                   help='directory for sweep.csv and the PNGs (default: print a summary only)')
    ap.add_argument('--aided', action='store_true',
                    help='sweep the aided observer (core.aiding) instead; its options: '
                         'sweep --aided --help (cli/sweep_aided.py)')
    o.add_argument('--no-plots', action='store_true', help='write the CSV only')
    pg = o.add_mutually_exclusive_group()
    pg.add_argument('--progress', dest='progress', action='store_true', default=None,
                    help='show a progress bar (default: on long runs)')
    pg.add_argument('--no-progress', dest='progress', action='store_false')
    return ap


def _param_sets(args: argparse.Namespace) -> list[IntegratorParams]:
    alphas = _floats(args.alpha3)
    if args.epsilon is not None:
        epss = _floats(args.epsilon)
    else:
        rs = _floats(args.R) if args.R is not None else [5.0]
        bad = [r for r in rs if not r > 1.0]
        if bad:
            msg = f'R = 1/epsilon must be > 1, got R={bad[0]!r}'
            raise IntegratorError(msg)
        epss = [1.0 / r for r in rs]
    sets = []
    for a3, ep, k1, k2, k3 in itertools.product(alphas, epss, _floats(args.k1),
                                                _floats(args.k2), _floats(args.k3)):
        sets.append(IntegratorParams(epsilon=ep, k1=k1, k2=k2, k3=k3, alpha3=a3))
    return sets


def _run(plist: list[IntegratorParams], amps: list[float], freqs: Sequence[float],
         args: argparse.Namespace) -> SweepResult:
    """The simulated sweep (``paper``/``steady``), with a progress bar on long runs."""
    work = len(plist) * len(amps) * len(freqs) * args.samples
    progress = args.progress if args.progress is not None else work > PROGRESS_WORK
    options = SweepOptions(dt_s=args.dt, n_samples=args.samples, method=args.method,
                           max_step=args.max_step, estimator=args.estimator,
                           harmonics=args.harmonics, trend=args.trend, start=args.start,
                           settle_fraction=args.settle_fraction)
    if not progress:
        return run_sweep(plist, amps, freqs, options)
    from tqdm import tqdm
    desc = f'sweep {args.method}/{args.estimator}'
    with tqdm(total=len(plist) * len(amps) * len(freqs), unit='lane', desc=desc) as bar:
        return run_sweep(plist, amps, freqs, options, progress=bar.update)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the sweep command; returns the process exit code."""
    argl = list(sys.argv[1:] if argv is None else argv)
    if '--aided' in argl:
        from .sweep_aided import main as aided_main
        return aided_main([a for a in argl if a != '--aided'])
    ap = build_parser()
    args = ap.parse_args(argl)
    try:
        plist = _param_sets(args)
        amps = _floats(args.amplitude)
        freqs = parse_freq_grid(args.freqs)
        lanes = len(plist) * len(amps) * freqs.size
        t0 = time.perf_counter()
        orbit_rows = None
        if args.estimator == 'orbit':
            orb = orbit_sweep(plist, amps, freqs, OrbitOptions(
                harmonics=args.harmonics, tol_db=args.orbit_tol[0], tol_deg=args.orbit_tol[1]))
            res = orb.to_sweep_result()
            orbit_rows = orb.to_rows()
            js = orb.to_json()
            print(f'sweep: {len(plist)} parameter set(s) x {len(amps)} amplitude(s) x '
                  f'{freqs.size} frequencies = {lanes} periodic orbits, estimator=orbit: '
                  f'{time.perf_counter() - t0:.1f} s; {js["periods"]} period maps, up to '
                  f'{js["samples_per_period_max"]} samples per period; last refinement move '
                  f'at most {js["check_max_db"]:.2g} dB / {js["check_max_deg"]:.2g} deg '
                  f'({js["n_not_converged"]} above the tolerance), {js["n_unstable"]} '
                  f'unstable (Floquet multiplier > 1)')
        else:
            res = _run(plist, amps, freqs, args)
            print(f'sweep: {len(plist)} parameter set(s) x {len(amps)} amplitude(s) x '
                  f'{freqs.size} frequencies = {lanes} lanes of {args.samples} samples, '
                  f'method={args.method}, estimator={args.estimator}: '
                  f'{time.perf_counter() - t0:.1f} s')
        for ip, p in enumerate(res.params):
            for ia, amp in enumerate(res.amplitudes):
                g = res.gain_rel_db[ip, ia]
                line = (f'  alpha3={p.alpha3:g} R={p.R:g} k=({p.k1:g},{p.k2:g},{p.k3:g}) '
                        f'A={amp:g}: gain rel. ideal x3/x2/x1 at {freqs[0]:g} Hz '
                        f'{g[0, 2]:+.3f}/{g[0, 1]:+.3f}/{g[0, 0]:+.3f} dB, at {freqs[-1]:g} Hz '
                        f'{g[-1, 2]:+.3f}/{g[-1, 1]:+.3f}/{g[-1, 0]:+.3f} dB')
                if p.is_linear:
                    dev = abs(res.gain_db[ip, ia] - res.analytic_gain_db[ip, ia]).max()
                    what = 'orbit - eq. 12' if orbit_rows is not None else 'fit - discrete eq. 12'
                    line += f'; max |{what}| {dev:.2g} dB'
                print(line)
        if args.out is not None:
            out: Path = args.out
            out.mkdir(parents=True, exist_ok=True)
            write_sweep_csv(res, out / 'sweep.csv')
            written = [out / 'sweep.csv']
            if orbit_rows is not None:
                write_rows(out / 'orbit.csv', ORBIT_COLUMNS, orbit_rows)
                written.append(out / 'orbit.csv')
            if not args.no_plots:
                from ..plots.bode import plot_bode, plot_describing_map, plot_quality
                written.append(plot_bode(res, out / 'bode.png'))
                written.append(plot_bode(res, out / 'bode_relative.png', relative=True))
                written.append(plot_quality(res, out / 'quality.png'))
                if res.amplitudes.size > 1:
                    written.append(plot_describing_map(res, out / 'describing_map.png'))
            for w in written:
                print(f'wrote {w}')
    except (IntegratorError, argparse.ArgumentTypeError, OSError) as err:
        print(f'sweep: error: {err}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
