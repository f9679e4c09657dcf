"""``tune-bags BAG_OR_DIR... --out DIR``: cross-validated tuning of integrator_node over bags.

Maps the flags onto :func:`double_integrator_ros.fleet.tune_bags` (see that package for the
method); prints the held-out summary and the chosen setting.

``python -m double_integrator_ros tune-bags /data/bags --out out/tune --grid epsilon=0.1,0.2
--grid alpha3=0.3,1``
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from ..core.errors import ConfigError, IntegratorError

EPILOG = """objective (smaller is better; --objective):
  worst (default): each bag against issue 12's per-bag goals, 1 = the goal just met: a
    moving bag scores max(DR5 / naive's DR5, DR10 / naive's DR10) / 1.05 (DRh: the median
    dead-reckoning position error after h s), a bag at rest (truth p = v = 0, or no truth
    and a still IMU) max(velocity RMS / 0.05 m/s, final position drift / 0.1 m);
    J = the largest bag score (the goal is per bag: a mean hides one failing bag), equal
    J ordered by combined.
  combined: a moving bag scores (DR5 / naive's + DR10 / naive's) / 2 (1 = naive), a bag
    at rest (velocity RMS / 0.05 m/s + final position drift / 0.1 m) / 2;
    J = (mean over moving bags + mean over bags at rest) / 2, or the one regime's mean.
  moving, dr5, dr10: moving bags only (means of the ratios); rest: bags at rest only;
  metric:NAME: the mean of any metric in tuning.json's results (e.g.
    metric:band_velocity_rms_mps).
  outage (needs --outages): the aided observer over GNSS outages; a bag scores
    (aided / naive-from-aided median horizontal drift at the end of an outage) / 0.5
    (naive-from-aided: naive integration restarted from the observer's state at each
    outage start; 1 = the goal "at most half of it" just met); J = the largest bag score,
    equal J ordered by outage_mean (the mean of the ratios over bags). Bags without a
    complete outage window are left out (listed).
  report.md's column goal gives every held-out bag's worst score against issue 12's goals
    whatever the objective (for outage and outage_mean: against the outage goal).

aided navigation: --outages and --simulate-gnss mean what they mean for replay; the
aiding topics and the GNSS delay the observer assumes are node parameters (--param
gnss_topic=/gnss/fix, --param gnss_delay=0.1) and the observer's time constants can be
searched like any parameter (--grid aiding_time_constant_h=1,2.5,5). Every task then runs
the node's aided pipeline and adds outage.<row>.<metric> (rows aided, naive, kalman,
imu_only, gnss_held, gnss_interpolated) and outage.windows to its metrics.

outputs in DIR: params.yaml (integrator_node ROS 2 parameter file of the setting chosen on
all bags), tuning.json, report.md (held-out table), tasks.jsonl (one line per finished
task: rerunning into DIR resumes), score_per_bag.png, objective_vs_<param>.png."""


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface of ``tune-bags``."""
    from ..fleet.objective import DEFAULT_OBJECTIVE, OBJECTIVES
    from ..fleet.validation import GROUP_BY, SCHEMES
    from .replay import float_list

    p = argparse.ArgumentParser(
        prog='tune-bags', epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Choose integrator_node parameters over many bags with cross-validation: '
                    'every bag x grid point is an independent task (local processes or a '
                    'Dask cluster); the report gives each bag\'s held-out score against '
                    'naive, high-pass and the paper\'s parameters.')
    p.add_argument('inputs', nargs='+', type=Path, metavar='BAG_OR_DIR',
                   help='bags (rosbag2 folders, .mcap, .db3, ROS 1 .bag) or folders searched '
                        'recursively for them')
    p.add_argument('--out', type=Path, required=True,
                   help='output directory (an existing one is resumed: finished tasks are '
                        'not redone)')
    s = p.add_argument_group('search')
    s.add_argument('--grid', action='append', default=[], metavar='NAME=V1,V2,...',
                   help='values of any integrator_node parameter (repeatable; the grid is '
                        'their Cartesian product; invalid combinations are skipped)')
    s.add_argument('--random', type=int, default=0, metavar='N',
                   help='N random points instead of the full grid: --range parameters '
                        'uniform (or log-uniform), --grid parameters drawn from their values')
    s.add_argument('--range', action='append', default=[], metavar='NAME=LO:HI[:log]',
                   help='range of a parameter for --random (repeatable)')
    s.add_argument('--seed', type=int, default=0, help='seed of --random (default 0)')
    s.add_argument('--halving', type=int, default=0, metavar='ETA',
                   help='successive halving per fold: keep the best 1/ETA of the points on a '
                        'growing share of the training bags (default off: every pair)')
    s.add_argument('--params-file', type=Path, default=None,
                   help="base parameters: the node's ROS 2 parameter YAML")
    s.add_argument('--param', action='append', default=[], metavar='NAME=VALUE',
                   help='base parameter by name (repeatable; wins over --params-file)')
    v = p.add_argument_group('validation and objective')
    v.add_argument('--validation', choices=SCHEMES, default='loo',
                   help='loo: leave one bag out (default); kfold: --folds folds by bag; '
                        'group: one fold per --group-by group')
    v.add_argument('--folds', type=int, default=5, help='k of kfold (default 5)')
    v.add_argument('--group-by', choices=GROUP_BY, default='parent',
                   help="group of a bag for --validation group: its folder (default) or "
                        "its folder's folder (e.g. a platform)")
    v.add_argument('--objective', default=DEFAULT_OBJECTIVE,
                   help=f'{", ".join(OBJECTIVES)} or metric:NAME (default {DEFAULT_OBJECTIVE}; '
                        'below)')
    v.add_argument('--horizons', type=float_list, default=None, metavar='H1,H2,...',
                   help='dead-reckoning horizons in s (default 5,10: those of the objectives, '
                        'plus H of --objective metric:drH_...; replay\'s 5,10,20 makes the '
                        'run ~1.5x slower: 20 s windows are twice as long)')
    v.add_argument('--imu-topic', default=None,
                   help='IMU topic (default: the first sensor_msgs/msg/Imu topic of each bag)')
    v.add_argument('--gt-topic', default=None,
                   help="ground-truth topic (default /ground_truth/odom when present; 'none': "
                        'no truth, bags scored at rest)')
    a = p.add_argument_group('aided navigation (the aiding topics are node parameters: '
                             '--param gnss_topic=/gnss/fix ...)')
    a.add_argument('--outages', default=None, metavar='DURATION:PERIOD[:START]',
                   help="as replay's: drop every aiding row inside outages of DURATION s "
                        'starting at START (default PERIOD) then every PERIOD s, and score '
                        'the drift at their ends (outage.* metrics; --objective outage)')
    a.add_argument('--simulate-gnss', default=None, metavar='RATE:SIGMA_H:SIGMA_V:DELAY[:SEED]',
                   help="as replay's: GNSS fixes derived from the ground truth (Hz, m, m, s), "
                        'stamped DELAY late (gnss_delay is the delay the observer assumes)')
    r = p.add_argument_group('execution')
    r.add_argument('--workers', type=int, default=None,
                   help='local worker processes (default: all cores; 0 = in this process)')
    r.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                   help='run the tasks on this Dask distributed scheduler instead')
    r.add_argument('--scheduler-timeout', type=float, default=10.0, metavar='S',
                   help='give up connecting to --scheduler after S seconds (default 10)')
    r.add_argument('--chunk', type=int, default=0, metavar='N',
                   help='points per task, scored in one batched run (default 0: about two '
                        'tasks per worker; results are the same whatever the chunking)')
    r.add_argument('--fresh', action='store_true',
                   help='ignore the finished tasks of an earlier run in DIR')
    r.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    r.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def options_from_args(args: argparse.Namespace, argv: Sequence[str]) -> object:
    """The typed :class:`~double_integrator_ros.fleet.TuneOptions` of the parsed flags."""
    from ..fleet import TuneOptions
    from ..fleet.space import parse_grid_axis, parse_range
    from .replay import node_parameters

    grid: dict[str, tuple[object, ...]] = {}
    for item in args.grid:
        name, vals = parse_grid_axis(item)
        grid[name] = grid.get(name, ()) + vals
    ranges = {}
    for item in args.range:
        name, lo, hi, log = parse_range(item)
        ranges[name] = (lo, hi, log)
    if args.random < 0:
        msg = f'--random must be >= 0, got {args.random!r}'
        raise ConfigError(msg)
    return TuneOptions(
        grid=grid, ranges=ranges, random=args.random, seed=args.seed, halving=args.halving,
        base=node_parameters(args.params_file, args.param), validation=args.validation,
        folds=args.folds, group_by=args.group_by, objective=args.objective,
        horizons_s=args.horizons, outages=args.outages, simulate_gnss=args.simulate_gnss,
        imu_topic=args.imu_topic, gt_topic=args.gt_topic, workers=args.workers,
        chunk=max(0, args.chunk),
        scheduler=args.scheduler, scheduler_timeout_s=args.scheduler_timeout,
        progress=not args.no_progress, plots=not args.no_plots, resume=not args.fresh,
        command=shlex.join(['tune-bags', *argv]))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``tune-bags``; returns the process exit code."""
    from ..fleet import tune_bags

    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    try:
        report = tune_bags(args.inputs, args.out, options_from_args(args, argv))
    except (IntegratorError, OSError) as err:
        print(f'tune-bags: error: {type(err).__name__}: {err}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'tune-bags: interrupted; rerun into {args.out} to resume', file=sys.stderr)
        return 130
    for b, why in report.failed_bags.items():
        print(f'skipped bag {b}: {why}')
    for item in report.problems:
        print(f'skipped input {item}')
    print(f'{len(report.bags)} bags x {len(report.points)} points '
          f'({len(report.skipped_points)} invalid points skipped), {report.tasks_computed} of '
          f'{report.tasks_total} tasks computed ({report.executor}, {report.elapsed_s:.1f} s)')
    for t in report.failed_tasks:
        print(f"failed task {t['bag']} x {t['point']}: {t['error']}")
    for b, why in report.no_outage_bags.items():
        print(f'left out of the outage scores: {b}: {why}')
    from ..fleet.objective import get_objective

    bases = get_objective(report.objective).baselines
    print(f'held-out ({report.objective} score; goal: <= 1 met; paper; '
          f"{'; '.join(t for _, t in bases)}):")
    for r in report.held_out:
        vals = '  '.join(f'{r[k]:8.3g}' for k in ('score', 'goal', 'paper',
                                                   *(k for k, _ in bases)))
        print(f'  {Path(r["bag"]).name:<28} {vals}')
    if report.chosen is None:
        print('no setting could be chosen (no finite objective)')
    else:
        print(f'chosen on all bags: {report.chosen.label}; wrote {args.out / "params.yaml"}')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
