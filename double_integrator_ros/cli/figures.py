"""``python -m double_integrator_ros figures --out DIR``: the paper's figures, twice.

Every figure is drawn twice, side by side:

* **paper**: the paper's procedure - explicit Euler at h = 0.001 s (the recursion
  x[k+1] = x[k] + h f(x[k], a[k])), and for Figs. 1-2 the ``paper`` estimator (zero initial
  state, sine from t = 0, least-squares sin/cos fit over all 50,000 samples, eqs. 14-21);
* **converged**: the continuous-time answer - for Figs. 3-6 backward Euler (``implicit``)
  with a substep halved until halving it again moves nothing visible (the check is shown);
  for Figs. 1-2 the periodic steady state of eq. 1 itself (the ``orbit`` estimator:
  shooting on the implicit method's period map, the harmonic over one period, the step
  refined until the result moves by less than 0.001 dB / 0.01 deg).

Figures: Fig. 1 (alpha3 in {0.3, 0.5, 1} x R in {3, 4, 5}, k = (0.1, 0.1, 1), A_m = 1),
Fig. 2 (alpha3 = 0.3, R = 3, A_m in {5, 1, 0.5}), Figs. 3-6 (Section IV, 20 s and 2000 s,
alpha3 = 0.3 and 1).  ``summary.md`` (and ``summary.json``) give the numbers of the run
and where and why the two columns differ.  ``--quick`` runs a coarse grid (for tests).
``--doc PATH`` also runs the tuning example and the converged columns' refinement
cross-check, and writes the whole reproduction page
(``docs/paper_reproduction.md``), with the independent Radau table of ``bench/orbit.py``
when ``--radau-json`` names it.

The analysis is :mod:`double_integrator_ros.core.analysis.reproduction`; this module maps the
flags, calls it and the plots, and writes the files.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from ..core.analysis.reproduction import (
    CONVERGED_COLUMNS,
    FIG2_AMPS,
    TIME_FIGURES,
    TUNE_EXAMPLE,
    FigureComparison,
    FiguresRun,
    RadauRow,
    TimeComparison,
    compare_figure,
    compare_time,
    fig1_params,
    fig2_params,
    freq_plan,
    refined_sweeps,
    render_reproduction_doc,
    render_summary,
)
from ..core.analysis.tuning import TuneSpec, tune
from ..core.errors import ConfigError, IntegratorError
from ..csvio import write_rows, write_sweep_csv

#: Length (s) of the long Section IV runs (Figs. 4 and 6), full and quick.
LONG_S = 2000.0
QUICK_LONG_S = 100.0
_TITLES = {'fig1': 'Fig. 1: alpha3 in {0.3, 0.5, 1} x R in {3, 4, 5}, A_m = 1',
           'fig2': 'Fig. 2: alpha3 = 0.3, R = 3, A_m in {5, 1, 0.5}'}


def freq_figures(out: Path, *, quick: bool = False, log: bool = True
                 ) -> dict[str, FigureComparison]:
    """Figs. 1 and 2: compare, write the CSVs and PNGs into ``out``; returns the results."""
    from ..plots.figures import plot_figure_comparison

    plan = freq_plan(quick)
    results = {}
    for name, params, amps in (('fig1', fig1_params(), [1.0]),
                               ('fig2', fig2_params(), list(FIG2_AMPS))):
        fig = compare_figure(params, amps, plan)
        write_sweep_csv(fig.paper, out / f'{name}_paper.csv')
        write_rows(out / f'{name}_converged.csv', CONVERGED_COLUMNS, fig.converged.to_rows())
        plot_figure_comparison(fig, name, _TITLES[name], out)
        if log:
            print(f'figures: {name} paper {fig.seconds_paper:.1f} s, converged '
                  f'{fig.seconds_converged:.1f} s', flush=True)
        results[name] = fig
    return results


def time_figures(out: Path, *, long_s: float, short_s: float = 20.0,
                 log: bool = True) -> dict[str, TimeComparison]:
    """Figs. 3-6: paper (Euler, h = 1 ms) vs converged, PNGs in ``out``; returns the results."""
    from ..plots.time import plot_time_comparison

    results = {}
    for a3, (f_short, f_long) in TIME_FIGURES.items():
        t0 = time.perf_counter()
        r = compare_time(a3, long_s, short_s)
        plot_time_comparison(r, out)
        results[f'alpha3={a3:g}'] = r
        if log:
            print(f'figures: Figs. {f_short[3:]}/{f_long[3:]} done in '
                  f'{time.perf_counter() - t0:.1f} s', flush=True)
    return results


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``figures``."""
    ap = argparse.ArgumentParser(
        prog='figures', description=__doc__.split('\n\n')[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument('--out', type=Path, required=True, help='output directory')
    ap.add_argument('--quick', action='store_true',
                    help=f'coarse grid for tests: few frequencies, short records, '
                         f'{QUICK_LONG_S:g} s instead of {LONG_S:g} s (numbers then differ '
                         f'from the full run)')
    ap.add_argument('--only', choices=('freq', 'time'), default=None,
                    help='only the frequency (1-2) or the time (3-6) figures')
    ap.add_argument('--doc', type=Path, default=None,
                    help='also run the tuning example and write the reproduction page '
                         '(docs/paper_reproduction.md) to this path (needs all figures)')
    ap.add_argument('--radau-json', type=Path, default=None,
                    help="with --doc: bench/orbit.py's Radau table (its --cache file), for "
                         'the independent check of the converged column')
    return ap


def _command(args: argparse.Namespace) -> str:
    """The command line that regenerates the page."""
    parts = ['python -m double_integrator_ros figures', f'--out {args.out}']
    if args.quick:
        parts.append('--quick')
    parts.append(f'--doc {args.doc}')
    if args.radau_json is not None:
        parts.append(f'--radau-json {args.radau_json}')
    return ' '.join(parts)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status."""
    args = build_parser().parse_args(argv)
    out: Path = args.out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        print(f'figures: error: cannot create {out}: {err}', file=sys.stderr)
        return 2
    if args.doc is not None and args.only is not None:
        print('figures: error: --doc needs every figure (no --only)', file=sys.stderr)
        return 2
    try:
        radau = (None if args.radau_json is None else
                 RadauRow.from_json(json.loads(args.radau_json.read_text())))
    except (OSError, ValueError, KeyError, TypeError) as err:
        print(f'figures: error: cannot read {args.radau_json}: {err}', file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    c0 = time.process_time()
    tuned = None
    t_tune = None
    refined = None
    try:
        freq = freq_figures(out, quick=args.quick) if args.only in (None, 'freq') else {}
        tim = (time_figures(out, long_s=QUICK_LONG_S if args.quick else LONG_S)
               if args.only in (None, 'time') else {})
        if args.doc is not None:
            t1 = time.perf_counter()
            tuned = tune(TuneSpec(**TUNE_EXAMPLE))
            t_tune = time.perf_counter() - t1
            t_ref = time.perf_counter()
            refined = refined_sweeps(FiguresRun(quick=bool(args.quick), frequency=freq))
            t_ref = time.perf_counter() - t_ref
    except (IntegratorError, ConfigError) as err:
        print(f'figures: error: {err}', file=sys.stderr)
        return 2
    run = FiguresRun(quick=bool(args.quick), frequency=freq, time=tim,
                     seconds_total=time.perf_counter() - t0,
                     cpu_seconds=time.process_time() - c0, load_average=os.getloadavg()[0],
                     n_cpus=os.cpu_count(), tune_seconds=t_tune,
                     refine_seconds=None if refined is None else t_ref)
    (out / 'summary.json').write_text(json.dumps(run.to_json(), indent=2, default=float)
                                      + '\n')
    (out / 'summary.md').write_text(render_summary(run))
    print(f'figures: wrote {out}/summary.md in {run.seconds_total:.1f} s')
    if args.doc is not None:
        try:
            args.doc.parent.mkdir(parents=True, exist_ok=True)
            args.doc.write_text(render_reproduction_doc(run, command=_command(args),
                                                        tune=tuned, radau=radau,
                                                        refined=refined))
        except OSError as err:
            print(f'figures: error: cannot write {args.doc}: {err}', file=sys.stderr)
            return 2
        print(f'figures: wrote {args.doc}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
