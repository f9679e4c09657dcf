"""``replay_bag``: the whole offline replay of a bag, typed (no argparse in here)."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..bag import write_bag
from ..core.errors import ConfigError
from ..settings import validate
from .aiding import aiding_json, outage_evaluation, read_references
from .evaluation import EvaluationOptions, ReplayEvaluation, run_evaluation, truth_arrays
from .inputs import read_input
from .output_dir import PartialDir, check_paths, install_output, remove_stale_partials
from .outputs import encode_outputs, write_csv
from .report import ReplayReport, dumps
from .run import require_estimates, run_pipeline


@dataclass(frozen=True)
class ReplayOptions:
    """What to read, what to write and how to evaluate (the flags of ``replay``)."""

    imu_topic: str | None = None          #: None: the first sensor_msgs/msg/Imu topic
    gt_topic: str | None = None           #: None: DEFAULT_GT_TOPIC when the bag has it
    use_ground_truth: bool = True         #: False: no evaluation (``--gt-topic none``)
    force: bool = False                   #: replace an existing output directory
    plots: bool = True
    csv: bool = True
    progress: bool = False
    evaluation: EvaluationOptions = field(default_factory=EvaluationOptions)
    #: ``DURATION:PERIOD[:START]``: drop every aiding row inside those windows and score
    #: the drift at their ends (``evaluation.outages``); None: no outages
    outages: str | None = None
    #: ``RATE:SIGMA_H:SIGMA_V:DELAY[:SEED]``: GNSS fixes derived from the ground truth
    #: (for bags with only an RTK / motion-capture truth; evaluation only)
    simulate_gnss: str | None = None


def replay_bag(bag: Path, out: Path, config: Mapping[str, Any] | None = None,
               options: ReplayOptions | None = None) -> ReplayReport:
    """Run the live node's pipeline on a bag, write its outputs into ``out``, evaluate.

    Parameters
    ----------
    bag
        rosbag2 directory (MCAP or sqlite3), bare ``.mcap`` or ROS 1 ``.bag``.
    out
        New output directory (see :mod:`.output_dir`): ``bag/`` (the node's four output
        topics), ``estimates.csv``, ``metrics.json`` and PNG plots; with ground truth also
        ``estimate.tum``, ``naive.tum`` and ``truth.tum`` (:mod:`.trajectory`).
    config
        Node parameters by the names of the node's table (validated with
        :func:`double_integrator_ros.settings.validate`); without ``world_frame``, a
        ground truth whose frame id names NED sets ``world_frame=ned`` (a note says so).
    options
        :class:`ReplayOptions`.

    Raises
    ------
    BagError, ConfigError, InputError
        Nothing is written then (and no partial output is left).
    """
    opt = ReplayOptions() if options is None else options
    t_start = time.perf_counter()
    check_paths(bag, out, opt.force)
    dst = out.resolve()
    removed = tuple(remove_stale_partials(dst.parent))
    user = dict(config or {})
    inp = read_input(bag, opt.imu_topic, opt.gt_topic, opt.use_ground_truth, opt.progress)
    notes: list[str] = []
    if 'world_frame' not in user and inp.gt is not None and 'ned' in str(
            getattr(inp.gt, 'frame_id', '')).lower():
        user['world_frame'] = 'ned'
        notes.append(f"world_frame=ned taken from the ground truth frame "
                     f"{inp.gt.frame_id!r} (set --param world_frame=... to override)")
    cfg = validate(user)
    refs = read_references(bag, cfg, inp.gt, opt.simulate_gnss)
    if opt.outages and refs is None:
        msg = (f'--outages {opt.outages!r} needs aiding: set gnss_topic (or another aiding '
               f'topic) with --param, or --simulate-gnss')
        raise ConfigError(msg)
    run = run_pipeline(inp.imu, cfg, opt.progress, refs, opt.outages)
    require_estimates(run, inp.imu_topic)
    if run.counters['bias_refused']:
        notes.append(f"{run.counters['bias_refused']} bias estimates refused (pipeline_counters "
                     f'bias_refused_*), the previous estimate stayed in use; the last: '
                     f'{run.bias_refusal}')
    dst.parent.mkdir(parents=True, exist_ok=True)
    partial = PartialDir(dst)
    tmp = partial.path
    try:
        write_bag(tmp / 'bag', encode_outputs(run, inp.imu), storage='mcap')
        if opt.csv:
            write_csv(tmp / 'estimates.csv', run, inp.t0_ns)
        rev: ReplayEvaluation | None = None
        outage_ev = None
        if inp.gt is not None:
            truth = truth_arrays(inp.gt, inp.t0_ns)
            if not np.all(np.asarray(inp.imu.has_orientation)):
                notes.append('IMU without orientation: the estimated attitude starts at heading '
                             '0, so the world frame is turned about the vertical against the '
                             "ground truth's; only an aligned comparison (yaw + translation) "
                             'is meaningful')
            rev = run_evaluation(run, truth, inp.t0_ns, opt.evaluation,
                                 str(getattr(inp.gt, 'frame_id', '')))
            if rev.trajectory is not None:
                rev.trajectory.write_tum_files(tmp, inp.t0_ns * 1e-9)
            if run.aided is not None:
                imu_only = run.aided.imu_only.position_m
                outage_ev = outage_evaluation(
                    run.aided, imu_only, lambda t: truth.at((t - inp.t0_ns) * 1e-9), cfg)
            sel = rev.samples
            if sel.not_evaluated:
                notes.append(f'the evaluation leaves out {sel.not_evaluated} of '
                             f'{sel.estimates} estimates: {sel.segments - sel.segments_evaluated}'
                             f' of {sel.segments} restart segments are out of time order '
                             f'(stamps jumped back)')
        if opt.plots:
            from ..plots import replay as plots

            if rev is not None:
                plots.write_all(rev.evaluation, rev.truth, tmp, cfg.pipeline.world_frame)
            else:
                o = run.output
                k = np.asarray(o.has_estimate)
                plots.plot_estimate_only((o.stamp_ns[k] - inp.t0_ns) * 1e-9, o.position_m[k],
                                         o.velocity_mps[k], tmp)
        report = ReplayReport(
            bag=bag, out=out, imu_topic=inp.imu_topic, gt_topic=inp.gt_topic,
            imu_messages=len(inp.imu), imu_frame_id=inp.imu.frame_id, t0_ns=inp.t0_ns,
            node_parameters=dict(cfg.values.items()), counters=run.counters,
            notes=tuple(notes), evaluation=rev,
            ground_truth_frame_id=getattr(inp.gt, 'frame_id', '') if inp.gt else '',
            ground_truth_messages=int(len(inp.gt.stamp_ns)) if inp.gt else 0,
            elapsed_s=time.perf_counter() - t_start, removed_partials=removed,
            aiding=None if run.aided is None else aiding_json(refs, run.aided, outage_ev),
            outages=outage_ev)
        (tmp / 'metrics.json').write_text(dumps(report.to_json()), encoding='utf-8')
        install_output(partial, dst, opt.force)
    except BaseException:
        partial.remove()
        raise
    return report
