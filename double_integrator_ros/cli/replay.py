"""``replay BAG --out DIR``: run the live node's pipeline offline on a bag and evaluate it.

Reads a rosbag2 directory (MCAP or sqlite3), a bare ``.mcap`` file or a ROS 1 ``.bag``
(:mod:`double_integrator_ros.bag`), runs :class:`~double_integrator_ros.core.estimation.pipeline.
ImuPipeline` - the very code the node runs, with the node's parameters by the same names -
and writes into DIR:

* ``bag/``: rosbag2 MCAP with the node's output topics ``/integrator/odometry``,
  ``/integrator/velocity``, ``/integrator/position``, ``/integrator/acceleration``
  (the node's message encoding, stamped with the IMU stamps);
* ``estimates.csv``: per IMU sample status, position, velocity, tracked and input
  acceleration (world frame);
* ``metrics.json``: with ground truth, every metric of every baseline/integrator row and of
  the parameter grid (:func:`double_integrator_ros.core.evaluation.compare.evaluate`);
* PNG plots (trajectory, position and velocity vs truth, errors over time);
* with ground truth, ``estimate.tum``, ``naive.tum`` and ``truth.tum`` (TUM trajectories,
  the truth at the estimate's stamps) for ``evo_ape tum truth.tum estimate.tum --align``;
  metrics.json's ``evaluation.trajectory`` has the ATE / RPE after ``--align``.

DIR is built in a hidden sibling directory ``.DIR.<random>.partial`` and renamed into
place at the end, so it appears complete or not at all; partial directories of replays
that were killed are removed by the next run.  An existing DIR is refused unless
``--force``, and DIR may never be (or be inside, or contain) the input.

This module only maps the flags onto :func:`double_integrator_ros.replay.replay_bag`.

``python -m double_integrator_ros replay bags/ansfl_quadrotor/horizontal_path11 --out out/demo``
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..bag import DEFAULT_GT_TOPIC
from ..core.errors import ConfigError, IntegratorError
from ..core.evaluation.baselines import DEFAULT_HIGHPASS_HZ
from ..core.evaluation.compare import default_tune_metric
from ..core.evaluation.metrics import DEFAULT_BAND_HZ, DEFAULT_HORIZONS_S, DEFAULT_WINDOW_STEP_S
from ..replay import (
    DEFAULT_GRID_ALPHA3,
    DEFAULT_GRID_EPSILON,
    EvaluationOptions,
    GridSpec,
    ReplayOptions,
    ReplayReport,
    TrajectoryOptions,
    replay_bag,
)
from ..replay.evaluation import (
    fmt,
    format_consistency,
    format_table,
    format_trajectory_table,
)
from ..replay.trajectory import ALIGN_METHODS, parse_span

# --------------------------------------------------------------------------- arguments

def float_list(text: str) -> list[float]:
    """Finite comma-separated numbers (the argparse type of ``--horizons 5,10,20`` etc.)."""
    try:
        vals = [float(v) for v in text.replace(' ', '').split(',') if v]
    except ValueError as err:
        msg = f'expected comma-separated numbers, got {text!r}'
        raise argparse.ArgumentTypeError(msg) from err
    if not vals or not all(math.isfinite(v) for v in vals):
        msg = f'expected finite comma-separated numbers, got {text!r}'
        raise argparse.ArgumentTypeError(msg)
    return vals


def _span(text: str) -> tuple[float, float]:
    try:
        return parse_span(text)
    except ConfigError as err:
        raise argparse.ArgumentTypeError(str(err)) from err


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface of ``replay``."""
    p = argparse.ArgumentParser(
        prog='replay',
        description='Replay a bag through the integrator node pipeline (offline, no ROS '
                    'needed), write the output topics, estimates and plots, and evaluate '
                    'against ground truth with baselines.')
    p.add_argument('bag', type=Path,
                   help='rosbag2 directory (mcap/sqlite3), .mcap file or ROS 1 .bag file')
    p.add_argument('--out', type=Path, required=True,
                   help='output directory (must not exist unless --force)')
    p.add_argument('--force', action='store_true', help='replace an existing output directory')
    p.add_argument('--imu-topic', default=None,
                   help='IMU topic (default: the first sensor_msgs/msg/Imu topic)')
    p.add_argument('--gt-topic', default=None,
                   help=f'ground-truth topic (nav_msgs/Odometry, geometry_msgs/PoseStamped '
                        f'or PointStamped; default {DEFAULT_GT_TOPIC} when present; '
                        f"'none' disables the evaluation)")
    p.add_argument('--params-file', type=Path, default=None,
                   help="the node's ROS 2 parameter YAML (integrator_node section)")
    p.add_argument('--param', action='append', default=[], metavar='NAME=VALUE',
                   help='node parameter by name, e.g. --param epsilon=0.3 (repeatable; '
                        'wins over --params-file)')
    g = p.add_argument_group('evaluation')
    g.add_argument('--band', type=float, nargs=2, metavar=('LO_HZ', 'HI_HZ'), default=None,
                   help=f'evaluation band in Hz (default {DEFAULT_BAND_HZ[0]:g} '
                        f'{DEFAULT_BAND_HZ[1]:g}, capped at 0.8x the truth Nyquist)')
    g.add_argument('--horizons', type=float_list, default=list(DEFAULT_HORIZONS_S),
                   help='dead-reckoning horizons in s (default 5,10,20)')
    g.add_argument('--window-step', type=float, default=DEFAULT_WINDOW_STEP_S,
                   help=f'spacing of dead-reckoning restarts in s (default '
                        f'{DEFAULT_WINDOW_STEP_S:g})')
    g.add_argument('--highpass-hz', type=float_list, default=[DEFAULT_HIGHPASS_HZ],
                   help=f'cut-off(s) of the high-pass baseline in Hz (default '
                        f'{DEFAULT_HIGHPASS_HZ:g})')
    g.add_argument('--grid-epsilon', type=float_list, default=list(DEFAULT_GRID_EPSILON),
                   help='epsilon values of the parameter grid (default 0.2,0.3,0.5)')
    g.add_argument('--grid-alpha3', type=float_list, default=list(DEFAULT_GRID_ALPHA3),
                   help='alpha3 values of the parameter grid (default 0.3,0.5,1)')
    g.add_argument('--grid-k1', type=float_list, default=None,
                   help="k1 values of the grid (default: the node's k1)")
    g.add_argument('--grid-k2', type=float_list, default=None,
                   help="k2 values of the grid (default: the node's k2)")
    g.add_argument('--tune-metric', default=None,
                   help=f'metric that picks the tuned rows from the grid (default '
                        f'{default_tune_metric()}, or the middle horizon\'s); any of the '
                        f'ranked metrics in metrics.json best_per_metric')
    g.add_argument('--align', choices=tuple(ALIGN_METHODS), default=None,
                   help="trajectory alignment before ATE/RPE: 'yaw' (rotation about z + "
                        "translation), 'se3' (Umeyama, as evo_ape --align) or 'none' "
                        "(default: none when the truth frame is the estimate's world frame - "
                        "an ENU/NED name, world, map, odom or odom_frame - else yaw)")
    g.add_argument('--align-span', type=_span, default=None, metavar='START:END',
                   help='time span in s (from the first IMU stamp) the alignment is fitted '
                        'over, applied to the whole run (default the whole run; either '
                        'side may be empty)')
    a = p.add_argument_group('aided navigation (the aiding topics are node parameters: '
                             '--param gnss_topic:=/gnss/fix ...)')
    a.add_argument('--outages', default=None, metavar='DURATION:PERIOD[:START]',
                   help='drop every aiding row inside outages of DURATION s starting at START '
                        '(default PERIOD) then every PERIOD s; score the drift at their ends '
                        "against naive integration, GNSS alone and a Kalman filter "
                        "(metrics.json evaluation.outages); e.g. 10:20:15")
    a.add_argument('--simulate-gnss', default=None, metavar='RATE:SIGMA_H:SIGMA_V:DELAY[:SEED]',
                   help='GNSS fixes derived from the ground truth (Hz, m, m, s: white noise '
                        'plus a slow random walk, stamped DELAY late; gnss_delay is the delay '
                        'the observer assumes), for bags with only an RTK or motion-capture '
                        'truth; evaluation only')
    o = p.add_argument_group('output')
    o.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    o.add_argument('--no-csv', action='store_true', help='skip estimates.csv')
    o.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def node_parameters(params_file: Path | None, assignments: Sequence[str]) -> dict[str, Any]:
    """Node parameters from the YAML file, then ``NAME=VALUE`` assignments (YAML 1.2)."""
    from ..settings import load_params_yaml, parse_value

    values: dict[str, Any] = {}
    if params_file is not None:
        values.update(load_params_yaml(params_file))
    for item in assignments:
        name, sep, text = item.partition('=')
        if not sep or not name.strip():
            msg = f'--param must be NAME=VALUE, got {item!r}'
            raise ConfigError(msg)
        values[name.strip()] = parse_value(text)
    return values


# --------------------------------------------------------------------------- main

def options_from_args(args: argparse.Namespace) -> ReplayOptions:
    """The typed options of :func:`replay_bag` from the parsed flags."""
    grid = GridSpec(epsilon=tuple(args.grid_epsilon), alpha3=tuple(args.grid_alpha3),
                    k1=tuple(args.grid_k1 or ()), k2=tuple(args.grid_k2 or ()))
    ev = EvaluationOptions(band_hz=None if args.band is None else tuple(args.band),
                           horizons_s=tuple(args.horizons), window_step_s=args.window_step,
                           highpass_hz=tuple(args.highpass_hz), grid=grid,
                           tune_metric=args.tune_metric,
                           trajectory=TrajectoryOptions(args.align, args.align_span))
    no_gt = args.gt_topic is not None and args.gt_topic.lower() == 'none'
    return ReplayOptions(imu_topic=args.imu_topic, gt_topic=None if no_gt else args.gt_topic,
                         use_ground_truth=not no_gt, force=args.force, plots=not args.no_plots,
                         csv=not args.no_csv, progress=not args.no_progress, evaluation=ev,
                         outages=args.outages, simulate_gnss=args.simulate_gnss)


def print_summary(report: ReplayReport) -> None:
    """The lines printed after a replay: notes, counts, the metrics table, the grid's best."""
    for path in report.removed_partials:
        print(f'note: removed {path}, the partial output of a replay that was killed')
    for note in report.notes:
        print(f'note: {note}')
    c = report.counters
    print(f"replayed {report.imu_messages} IMU messages of "
          f"{report.imu_topic!r}: {c.get('accepted', 0)} accepted, "
          f"{c.get('rejected', 0)} rejected, {c.get('gap_restarts', 0)} gap restarts "
          f"({report.elapsed_s:.1f} s)")
    if report.evaluation is not None:
        ev = report.evaluation.evaluation
        print(format_table(ev))
        if report.evaluation.trajectory is not None:
            print(format_trajectory_table(report.evaluation.trajectory))
        if report.evaluation.consistency is not None:
            print(format_consistency(report.evaluation.consistency))
        best = ev.to_json()['best_per_metric']
        if best:
            print('grid: best setting per metric')
            for m, b in best.items():  # type: ignore[union-attr]
                print(f"  {m:<28} {b['name']:<44} {fmt(b['value'] or float('nan'))}")
    else:
        print('no ground truth: metrics.json has the pipeline counters only')
    if report.aiding is not None:
        a = report.aiding
        print(f"aided: rows {a['rows']}, aligned {a['aligned_fraction']:.0%}, valid "
              f"{a['valid_fraction']:.0%} of the samples, bias "
              f"{', '.join(f'{b:+.3f}' for b in a['bias_world_mps2'])} m/s^2, "
              f"{a['still_vetoed']} still samples vetoed by a moving reference")
    if report.outages is not None:
        o = report.outages
        print(f'outages {o.spec}: {o.complete_windows} scored of {o.windows}, '
              f'{o.dropped_rows} rows dropped')
        print(f"  {'estimator':<46} {'drift h median':>14} {'p95':>7} {'v median':>9} "
              f"{'aided pos h RMS':>16}")
        for name, sc in o.rows:
            print(f'  {name:<46} {fmt(sc.end_drift_h_median_m):>14} '
                  f'{fmt(sc.end_drift_h_p95_m):>7} {fmt(sc.end_drift_v_median_m):>9} '
                  f'{fmt(sc.aided_position_h_rms_m):>16}')
    print(f'wrote {report.out}')


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``replay``; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(None if argv is None else list(argv))
    try:
        report = replay_bag(args.bag, args.out, node_parameters(args.params_file, args.param),
                            options_from_args(args))
    except (IntegratorError, OSError) as err:
        kind = type(err).__name__
        print(f'replay: error: {kind}: {err}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('replay: interrupted; no output written', file=sys.stderr)
        return 130
    print_summary(report)
    return 0


if __name__ == '__main__':
    sys.exit(main())
