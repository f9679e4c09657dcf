"""``replay BAG --out DIR``: run the live node's pipeline offline on a bag and evaluate it.

Reads a rosbag2 directory (MCAP or sqlite3), a bare ``.mcap`` file or a ROS 1 ``.bag``
(:mod:`double_integrator_ros.bag`), runs :class:`~double_integrator_ros.core.pipeline.
ImuPipeline` - the very code the node runs, with the node's parameters by the same names -
and writes into DIR:

* ``bag/``: rosbag2 MCAP with the node's output topics ``/integrator/odometry``,
  ``/integrator/velocity``, ``/integrator/position``, ``/integrator/acceleration``
  (the node's message encoding, stamped with the IMU stamps);
* ``estimates.csv``: per IMU sample status, position, velocity, tracked and input
  acceleration (world frame);
* ``metrics.json``: with ground truth, every metric of every baseline/integrator row and of
  the parameter grid (:func:`double_integrator_ros.core.evaluation.evaluate`);
* PNG plots (trajectory, position and velocity vs truth, errors over time).

DIR is built in a temporary sibling directory and renamed into place at the end, so it
appears complete or not at all; an existing DIR is refused unless ``--force``, and DIR may
never be (or be inside, or contain) the input.

``python -m double_integrator_ros replay bags/ansfl_quadrotor/horizontal_path11 --out out/demo``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..core.baselines import DEFAULT_HIGHPASS_HZ
from ..core.errors import BagError, ConfigError, InputError, IntegratorError
from ..core.evaluation import Estimator, Evaluation, default_tune_metric, evaluate
from ..core.metrics import (
    DEFAULT_BAND_HZ,
    DEFAULT_HORIZONS_S,
    DEFAULT_WINDOW_STEP_S,
    Band,
    TruthArrays,
)
from ..core.params import IntegratorParams
from ..msgcodec import IMU_TYPE

#: Output topics (the node's relative names resolved in the root namespace).
TOPIC_ODOMETRY = '/integrator/odometry'
TOPIC_VELOCITY = '/integrator/velocity'
TOPIC_POSITION = '/integrator/position'
TOPIC_ACCELERATION = '/integrator/acceleration'
DEFAULT_GT_TOPIC = '/ground_truth/odom'
#: Default grid of the tuned rows (epsilon x alpha3, k1..k3 from the node's parameters).
DEFAULT_GRID_EPSILON: tuple[float, ...] = (0.2, 0.3, 0.5)
DEFAULT_GRID_ALPHA3: tuple[float, ...] = (0.3, 0.5, 1.0)
CHUNK = 65536
#: Bags with fewer messages get no progress bar (they take about a second).
PROGRESS_MIN_MESSAGES = 200_000


# --------------------------------------------------------------------------- arguments

def _floats(text: str) -> list[float]:
    try:
        vals = [float(v) for v in text.replace(' ', '').split(',') if v]
    except ValueError as err:
        msg = f'expected comma-separated numbers, got {text!r}'
        raise argparse.ArgumentTypeError(msg) from err
    if not vals or not all(math.isfinite(v) for v in vals):
        msg = f'expected finite comma-separated numbers, got {text!r}'
        raise argparse.ArgumentTypeError(msg)
    return vals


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
    g.add_argument('--horizons', type=_floats, default=list(DEFAULT_HORIZONS_S),
                   help='dead-reckoning horizons in s (default 5,10,20)')
    g.add_argument('--window-step', type=float, default=DEFAULT_WINDOW_STEP_S,
                   help=f'spacing of dead-reckoning restarts in s (default '
                        f'{DEFAULT_WINDOW_STEP_S:g})')
    g.add_argument('--highpass-hz', type=_floats, default=[DEFAULT_HIGHPASS_HZ],
                   help=f'cut-off(s) of the high-pass baseline in Hz (default '
                        f'{DEFAULT_HIGHPASS_HZ:g})')
    g.add_argument('--grid-epsilon', type=_floats, default=list(DEFAULT_GRID_EPSILON),
                   help='epsilon values of the parameter grid (default 0.2,0.3,0.5)')
    g.add_argument('--grid-alpha3', type=_floats, default=list(DEFAULT_GRID_ALPHA3),
                   help='alpha3 values of the parameter grid (default 0.3,0.5,1)')
    g.add_argument('--grid-k1', type=_floats, default=None,
                   help="k1 values of the grid (default: the node's k1)")
    g.add_argument('--grid-k2', type=_floats, default=None,
                   help="k2 values of the grid (default: the node's k2)")
    g.add_argument('--tune-metric', default=None,
                   help=f'metric that picks the tuned rows from the grid (default '
                        f'{default_tune_metric()}, or the middle horizon\'s); any of the '
                        f'ranked metrics in metrics.json best_per_metric')
    o = p.add_argument_group('output')
    o.add_argument('--no-plots', action='store_true', help='skip the PNG plots')
    o.add_argument('--no-csv', action='store_true', help='skip estimates.csv')
    o.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def _parse_value(text: str) -> Any:
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def node_parameters(params_file: Path | None, assignments: Sequence[str]) -> dict[str, Any]:
    """Node parameters from the YAML file, then ``NAME=VALUE`` assignments (YAML values)."""
    from ..settings import load_params_yaml

    values: dict[str, Any] = {}
    if params_file is not None:
        values.update(load_params_yaml(params_file))
    for item in assignments:
        name, sep, text = item.partition('=')
        if not sep or not name.strip():
            msg = f'--param must be NAME=VALUE, got {item!r}'
            raise ConfigError(msg)
        values[name.strip()] = _parse_value(text)
    return values


# --------------------------------------------------------------------------- input

@dataclass(frozen=True)
class ReplayInput:
    """IMU samples and (optional) world-frame ground truth read from a bag."""

    imu_topic: str
    imu: Any                          # msgcodec.ImuBatch
    gt_topic: str | None
    gt: Any | None                    # bag.GroundTruth
    t0_ns: int


def read_input(bag: Path, imu_topic: str | None, gt_topic: str | None,
               progress: bool = False) -> ReplayInput:
    """Read the IMU and ground-truth topics with :mod:`double_integrator_ros.bag`.

    The ground truth defaults to :data:`DEFAULT_GT_TOPIC` only when the bag has it (never
    another Odometry topic, which could be an earlier replay's output); ``'none'`` skips it.
    """
    from .. import bag as bagio

    types = bagio.list_topics(bag)
    imu_name = imu_topic or next((t for t, ty in types.items() if ty == IMU_TYPE), None)
    if imu_name is None:
        avail = ', '.join(f'{t} ({m})' for t, m in sorted(types.items())) or 'none'
        msg = f'no {IMU_TYPE} topic in bag {str(bag)!r}; available topics: {avail}'
        raise BagError(msg)
    bar: Any = _NoBar()

    def tick(done: int, n: int) -> None:
        nonlocal bar
        if isinstance(bar, _NoBar) and bar.n == 0 and done < n:
            bar = _progress(n, 'read', progress)
        bar.update(done - bar.n)

    imu = bagio.read_imu(bag, imu_name, tick)
    bar.close()
    gt_name: str | None = None
    if gt_topic is None:
        gt_name = DEFAULT_GT_TOPIC if DEFAULT_GT_TOPIC in types else None
    elif gt_topic.lower() != 'none':
        gt_name = gt_topic
    gt = None
    if gt_name is not None:
        gt = bagio.read_ground_truth(bag, gt_name)
        if gt is None or len(gt) < 2:
            msg = f'ground-truth topic {gt_name!r} of {str(bag)!r} has fewer than 2 messages'
            raise BagError(msg)
    return ReplayInput(imu_name, imu, gt_name, gt, int(imu.stamp_ns[0]))


# --------------------------------------------------------------------------- pipeline

@dataclass(frozen=True)
class ReplayRun:
    """The pipeline's per-sample output over the whole bag."""

    output: Any          # core.pipeline.PipelineOutput (concatenated)
    counters: dict[str, int]
    config: Any          # settings.PipelineConfig


def run_pipeline(imu: Any, config: Any, progress: bool = False) -> ReplayRun:
    """Feed every IMU sample through :class:`ImuPipeline` (chunked; chunk-invariant)."""
    from ..core.pipeline import ImuPipeline, PipelineOutput

    pipe = ImuPipeline(config)
    n = len(imu)
    fok = None
    if config.imu_frame:
        if imu.mixed_frames:
            msg = (f'imu_frame={config.imu_frame!r} is set but the IMU messages mix frames '
                   f'{list(imu.frame_ids)!r}; the replay checks one frame per topic only')
            raise InputError(msg)
        fok = np.full(n, imu.frame_id == config.imu_frame)
    parts = []
    bar = _progress(n, 'integrate', progress)
    for s in range(0, n, CHUNK):
        e = min(n, s + CHUNK)
        parts.append(pipe.process(imu.stamp_ns[s:e], imu.linear_acceleration_mps2[s:e],
                                  imu.orientation_xyzw[s:e], imu.has_orientation[s:e],
                                  None if fok is None else fok[s:e]))
        bar.update(e - s)
    bar.close()
    if len(parts) == 1:
        out = parts[0]
    else:
        out = PipelineOutput(*(np.concatenate([getattr(p, f) for p in parts])
                               for f in ('stamp_ns', 'status', 'reset', 'accel_world_mps2',
                                         'velocity_body_mps', 'state')))
    return ReplayRun(out, pipe.counters(), config)


class _NoBar:
    n = 0

    def update(self, n: int) -> None:
        self.n += n

    def close(self) -> None:
        pass


def _progress(total: int, desc: str, enabled: bool) -> Any:
    if not enabled or total < PROGRESS_MIN_MESSAGES:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit='msg', unit_scale=True, file=sys.stderr)


# --------------------------------------------------------------------------- outputs

def encode_outputs(run: ReplayRun, imu: Any) -> list[tuple[str, str, npt.NDArray, Any]]:
    """The node's four output topics for every sample with an estimate.

    Returns :data:`double_integrator_ros.bag.TopicData` tuples
    ``(topic, msgtype, stamps_ns, messages)``, the messages of each topic as a
    :class:`~double_integrator_ros.bag.MessageRows` (N equal-size CDR messages, encoded a
    chunk at a time while the bag is written; ``.materialise()`` gives the ``(N, size)``
    array): the messages the node publishes for the
    same samples (``integrator_node._publish``: msgcodec template encoders, frames from
    ``odom_frame``/``base_frame``, the pipeline's normalised orientation, covariance
    diagonal -1, ``publish_odometry``/``publish_vectors`` honoured); the identity with the
    live node over DDS is tested in ``test/cli/test_replay_vs_node.py``.
    """
    from .. import msgcodec as mc
    from ..bag._mcap import MessageRows

    out = run.output
    cfg = run.config
    keep = np.flatnonzero(np.asarray(out.has_estimate))
    stamps = out.stamp_ns[keep]
    x = out.state[keep]
    q = np.zeros((keep.size, 4))
    q[:, 3] = 1.0
    if cfg.use_orientation:
        # the pipeline's normalised orientation, same formula and order of operations
        hq = np.asarray(imu.has_orientation)[keep]
        qi = np.asarray(imu.orientation_xyzw, dtype=np.float64)[keep][hq]
        qn = np.sqrt(qi[:, 0] * qi[:, 0] + qi[:, 1] * qi[:, 1] + qi[:, 2] * qi[:, 2]
                     + qi[:, 3] * qi[:, 3])
        q[hq] = qi / qn[:, None]
    # the node's covariance convention: -1 on the diagonal = unknown (never 0 = certain)
    unknown = np.where(np.arange(36) % 7 == 0, -1.0, 0.0)
    odom = mc.OdometryEncoder(cfg.odom_frame, cfg.base_frame, unknown, unknown)
    vec = mc.Vector3StampedEncoder(cfg.odom_frame)
    pnt = mc.PointStampedEncoder(cfg.odom_frame)
    vel_body = out.velocity_body_mps[keep]
    n = int(keep.size)

    def rows(size: int, enc: Callable[[int, int], np.ndarray]) -> MessageRows:
        return MessageRows(n, size, enc)

    topics: list[tuple[str, str, npt.NDArray, Any]] = []
    # encoded a chunk at a time while the bag is written: the messages of a long bag
    # (Odometry is 720 bytes) never sit in memory all at once
    if cfg['publish_odometry']:
        topics.append((TOPIC_ODOMETRY, mc.ODOMETRY_TYPE, stamps, rows(
            odom.size, lambda lo, hi: odom.encode_many(
                stamps[lo:hi], x[lo:hi, :, 0], q[lo:hi], linear=vel_body[lo:hi],
                as_array=True))))
    if cfg['publish_vectors']:
        topics += [
            (TOPIC_VELOCITY, mc.VECTOR3_STAMPED_TYPE, stamps, rows(
                vec.size, lambda lo, hi: vec.encode_many(stamps[lo:hi], x[lo:hi, :, 1],
                                                         as_array=True))),
            (TOPIC_POSITION, mc.POINT_STAMPED_TYPE, stamps, rows(
                pnt.size, lambda lo, hi: pnt.encode_many(stamps[lo:hi], x[lo:hi, :, 0],
                                                         as_array=True))),
            (TOPIC_ACCELERATION, mc.VECTOR3_STAMPED_TYPE, stamps, rows(
                vec.size, lambda lo, hi: vec.encode_many(stamps[lo:hi], x[lo:hi, :, 2],
                                                         as_array=True)))]
    return topics


def write_csv(path: Path, run: ReplayRun, t0_ns: int) -> None:
    """``estimates.csv``: one row per IMU sample (status by name; world frame)."""
    from ..core.pipeline import SampleStatus

    out = run.output
    names = np.array([s.name for s in SampleStatus], dtype=object)
    codes = np.array([s.value for s in SampleStatus])
    lut = np.empty(int(codes.max()) + 1, dtype=object)
    lut[codes] = names
    st = lut[out.status.astype(np.int64)]
    cols = [out.stamp_ns.astype(np.int64), (out.stamp_ns - t0_ns) * 1e-9, st,
            *out.position_m.T, *out.velocity_mps.T, *out.accel_tracked_mps2.T,
            *out.accel_world_mps2.T]
    header = ('stamp_ns,t_s,status,position_x_m,position_y_m,position_z_m,velocity_x_mps,'
              'velocity_y_mps,velocity_z_mps,accel_x_mps2,accel_y_mps2,accel_z_mps2,'
              'input_accel_x_mps2,input_accel_y_mps2,input_accel_z_mps2')
    with path.open('w', encoding='utf-8', newline='') as fh:
        fh.write(header + '\n')
        for s in range(0, out.stamp_ns.size, CHUNK):
            e = min(out.stamp_ns.size, s + CHUNK)
            block = [c[s:e] for c in cols]
            lines = [f'{r[0]},{r[1]:.9f},{r[2]},' + ','.join(f'{v:.9g}' for v in r[3:])
                     for r in zip(*block, strict=True)]
            fh.write('\n'.join(lines) + '\n')


# --------------------------------------------------------------------------- evaluation

def truth_arrays(gt: Any, t0_ns: int) -> TruthArrays:
    """World-frame truth from :class:`bag.GroundTruth` (velocity differentiated if absent)."""
    t = (np.asarray(gt.stamp_ns, dtype=np.int64) - t0_ns) * 1e-9
    p = np.asarray(gt.position_m, dtype=np.float64)
    v = getattr(gt, 'velocity_world_mps', None)
    if v is None:
        v = np.gradient(p, t, axis=0)
    order = np.argsort(t, kind='stable')
    t, p, v = t[order], p[order], np.asarray(v, dtype=np.float64)[order]
    keep = np.r_[True, np.diff(t) > 0]
    return TruthArrays(t[keep], p[keep], v[keep])


def build_grid(args: argparse.Namespace, base: IntegratorParams) -> tuple[list[IntegratorParams],
                                                                            list[str]]:
    """Cartesian product of the grid options; invalid combinations are skipped and listed."""
    k1s = args.grid_k1 or [base.k1]
    k2s = args.grid_k2 or [base.k2]
    grid: list[IntegratorParams] = []
    skipped: list[str] = []
    for eps in args.grid_epsilon:
        for a3 in args.grid_alpha3:
            for k1 in k1s:
                for k2 in k2s:
                    try:
                        p = IntegratorParams(epsilon=eps, k1=k1, k2=k2, k3=base.k3, alpha3=a3)
                    except ConfigError as err:
                        skipped.append(str(err))
                        continue
                    if p not in grid:
                        grid.append(p)
    return grid, skipped


def run_evaluation(run: ReplayRun, truth: TruthArrays, t0_ns: int,
                   args: argparse.Namespace) -> Evaluation:
    """Every baseline and integrator row on the pipeline's own world acceleration."""
    out = run.output
    cfg = run.config
    integ = np.asarray(out.has_estimate)
    t = (out.stamp_ns[integ] - t0_ns) * 1e-9
    a = out.accel_world_mps2[integ]
    if t.size < 2:
        msg = 'fewer than 2 IMU samples were integrated; nothing to evaluate'
        raise InputError(msg)
    base = cfg.params
    # the paper's Section IV parameters (R = 5, k = 0.1, 0.1, 1; alpha3 = 1 and 0.3)
    paper = [Estimator('linear (paper)', 'integrator', IntegratorParams(alpha3=1.0)),
             Estimator('nonlinear (paper)', 'integrator', IntegratorParams())]
    baselines = [Estimator('naive', 'naive')]
    baselines += [Estimator(f'high-pass {fc:g} Hz', 'highpass', cutoff_hz=fc)
                  for fc in args.highpass_hz]
    grid, _ = build_grid(args, base)
    band = None if args.band is None else Band(*args.band)
    return evaluate(t, a, truth, baselines=baselines, integrators=paper, grid=grid,
                    method=cfg.method, max_step=cfg.max_step_s,
                    node=(t, out.position_m[integ], out.velocity_mps[integ]),
                    node_params=base, band=band, horizons_s=args.horizons,
                    step_s=args.window_step, tune_metric=args.tune_metric)


def format_table(ev: Evaluation) -> str:
    """The metrics table printed at the end (one line per row)."""
    hs = [h for h in ev.settings['horizons_s']]  # type: ignore[union-attr]
    lo, hi = ev.settings['band_hz']  # type: ignore[misc]
    cols = [('band v', 'band_velocity_rms_mps', 'm/s'), ('band p', 'band_position_rms_m', 'm')]
    for h in hs:
        cols.append((f'DR{h:g}s p', f'dr{h:g}_position_median_m', 'm'))
    for h in hs:
        cols.append((f'DR{h:g}s v', f'dr{h:g}_velocity_median_mps', 'm/s'))
    cols += [('max|p|', 'max_position_m', 'm'), ('growth', 'position_growth', '')]
    width = max(len(r.estimator.name) for r in ev.rows) + 2
    head = f'{"estimator":<{width}}' + ''.join(f'{c[0]:>11}' for c in cols)
    units = f'{"":<{width}}' + ''.join(f'{"[" + c[2] + "]" if c[2] else "":>11}' for c in cols)
    lines = [f'band {lo:g}-{hi:g} Hz RMS error; DR = median error after restart from truth',
             head, units]
    for r in ev.rows:
        vals = ''.join(f'{_fmt(r.metrics.get(c[1], float("nan"))):>11}' for c in cols)
        lines.append(f'{r.estimator.name:<{width}}{vals}')
    return '\n'.join(lines)


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return '-'
    return f'{v:.3g}' if abs(v) < 1e4 else f'{v:.2e}'


# --------------------------------------------------------------------------- main

def _check_paths(bag: Path, out: Path, force: bool) -> None:
    src = bag.resolve()
    dst = out.resolve()
    if not bag.exists():
        msg = f'input bag {str(bag)!r} does not exist'
        raise BagError(msg)
    # the output may be neither the input, nor inside an input directory, nor contain it
    inside = src.is_dir() and src in dst.parents
    if dst == src or inside or dst in src.parents:
        msg = (f'output directory {str(out)!r} would overlap the input {str(bag)!r}; '
               f'choose a directory outside the bag')
        raise ConfigError(msg)
    if dst.exists() and not force:
        msg = f'output directory {str(out)!r} exists; use --force to replace it'
        raise ConfigError(msg)
    if dst.exists() and not dst.is_dir():
        msg = f'output path {str(out)!r} exists and is not a directory'
        raise ConfigError(msg)


def replay(args: argparse.Namespace) -> dict[str, Any]:
    """Do the whole replay into a temporary directory, then move it to ``args.out``."""
    from ..bag import write_bag
    from ..settings import validate

    t_start = time.perf_counter()
    _check_paths(args.bag, args.out, args.force)
    user = node_parameters(args.params_file, args.param)
    progress = not args.no_progress
    inp = read_input(args.bag, args.imu_topic, args.gt_topic, progress)
    notes: list[str] = []
    if 'world_frame' not in user and inp.gt is not None and 'ned' in str(
            getattr(inp.gt, 'frame_id', '')).lower():
        user['world_frame'] = 'ned'
        notes.append(f"world_frame=ned taken from the ground truth frame "
                     f"{inp.gt.frame_id!r} (set --param world_frame=... to override)")
    cfg = validate(user)
    run = run_pipeline(inp.imu, cfg, progress)
    n_est = int(np.count_nonzero(run.output.has_estimate))
    if n_est == 0:
        worst = max(((k, v) for k, v in run.counters.items()
                     if k.startswith('reject') and v), key=lambda kv: kv[1], default=None)
        why = f'; most rejected as {worst[0]} ({worst[1]})' if worst else ''
        hint = (" (the IMU has no orientation: use --param no_orientation=estimate with a "
                "still start)" if worst and worst[0] == 'reject_no_orientation' else '')
        msg = f'no IMU sample of {inp.imu_topic!r} gave an estimate{why}{hint}'
        raise InputError(msg)
    out_parent = args.out.resolve().parent
    out_parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f'.{args.out.name}.', suffix='.partial',
                                dir=out_parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it 0700; the result is an ordinary dir
    try:
        topics = encode_outputs(run, inp.imu)
        write_bag(tmp / 'bag', topics, storage='mcap')
        if not args.no_csv:
            write_csv(tmp / 'estimates.csv', run, inp.t0_ns)
        report: dict[str, Any] = {
            'input': {'bag': str(args.bag), 'imu_topic': inp.imu_topic,
                      'gt_topic': inp.gt_topic, 'imu_messages': len(inp.imu),
                      'imu_frame_id': inp.imu.frame_id, 't0_ns': inp.t0_ns},
            'node_parameters': {k: v for k, v in cfg.values.items()},
            'pipeline_counters': run.counters, 'notes': notes}
        ev = None
        if inp.gt is not None:
            truth = truth_arrays(inp.gt, inp.t0_ns)
            if not np.all(np.asarray(inp.imu.has_orientation)):
                notes.append('IMU without orientation: estimates are in the sensor frame; '
                             'the comparison with the ground-truth world frame is only '
                             'meaningful if both frames coincide')
            ev = run_evaluation(run, truth, inp.t0_ns, args)
            _, skipped = build_grid(args, cfg.params)
            report['evaluation'] = ev.to_json()
            report['evaluation']['grid_skipped'] = skipped
            report['ground_truth'] = {'frame_id': getattr(inp.gt, 'frame_id', ''),
                                      'messages': int(len(inp.gt.stamp_ns))}
        if not args.no_plots:
            from ..plots import replay as plots

            if ev is not None:
                plots.write_all(ev, truth, tmp, cfg.world_frame)
            else:
                o = run.output
                k = np.asarray(o.has_estimate)
                plots.plot_estimate_only((o.stamp_ns[k] - inp.t0_ns) * 1e-9, o.position_m[k],
                                         o.velocity_mps[k], tmp)
        report['elapsed_s'] = time.perf_counter() - t_start
        (tmp / 'metrics.json').write_text(json.dumps(report, indent=1, default=_json_default)
                                          + '\n', encoding='utf-8')
        _install(tmp, args.out.resolve(), args.force)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    report['_evaluation_obj'] = ev
    return report


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, (tuple, set)):
        return list(obj)
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return str(obj)


def _install(tmp: Path, dst: Path, force: bool) -> None:
    """Rename the finished temporary directory to ``dst`` (replacing it with ``force``)."""
    if dst.exists():
        if not force:
            msg = f'output directory {str(dst)!r} appeared meanwhile; not replaced'
            raise ConfigError(msg)
        trash = Path(tempfile.mkdtemp(prefix=f'.{dst.name}.', suffix='.old', dir=dst.parent))
        os.rename(dst, trash / 'old')
        os.rename(tmp, dst)
        shutil.rmtree(trash, ignore_errors=True)
    else:
        os.rename(tmp, dst)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``replay``; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(None if argv is None else list(argv))
    try:
        report = replay(args)
    except (IntegratorError, OSError) as err:
        kind = type(err).__name__
        print(f'replay: error: {kind}: {err}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('replay: interrupted; no output written', file=sys.stderr)
        return 130
    for note in report['notes']:
        print(f'note: {note}')
    c = report['pipeline_counters']
    print(f"replayed {report['input']['imu_messages']} IMU messages of "
          f"{report['input']['imu_topic']!r}: {c.get('accepted', 0)} accepted, "
          f"{c.get('rejected', 0)} rejected, {c.get('gap_restarts', 0)} gap restarts "
          f"({report['elapsed_s']:.1f} s)")
    ev = report['_evaluation_obj']
    if ev is not None:
        print(format_table(ev))
        best = ev.to_json()['best_per_metric']
        if best:
            print('grid: best setting per metric')
            for m, b in best.items():
                print(f"  {m:<28} {b['name']:<44} {_fmt(b['value'] or float('nan'))}")
    else:
        print('no ground truth: metrics.json has the pipeline counters only')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
