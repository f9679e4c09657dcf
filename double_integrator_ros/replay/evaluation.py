"""The replay's evaluation: the pipeline's output against the bag's ground truth.

Every baseline and integrator row runs on the pipeline's own world acceleration
(:func:`double_integrator_ros.core.evaluation.compare.evaluate`).  The metrics need one time
series with increasing times; the pipeline's estimates are that between restarts.  A stamp
that jumps back (the pipeline restarts there, as the live node does) makes restart
segments out of time order: the evaluation then takes the largest set of whole segments
that is in time order (:func:`ordered_segments`), and says how many samples it left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..bag import GroundTruth
from ..core.errors import ConfigError, InputError
from ..core.estimation.pipeline import SampleStatus
from ..core.evaluation.baselines import DEFAULT_HIGHPASS_HZ
from ..core.evaluation.compare import NODE_ROW, Estimator, Evaluation, evaluate
from ..core.evaluation.consistency import NORMAL_INSIDE_2SIGMA, Consistency, covariance_consistency
from ..core.evaluation.metrics import DEFAULT_HORIZONS_S, DEFAULT_WINDOW_STEP_S, Band, TruthArrays
from ..core.params import IntegratorParams
from .run import ReplayRun
from .trajectory import (
    TrajectoryEvaluation,
    TrajectoryOptions,
    delta_key,
    evaluate_trajectories,
)

#: Default grid of the tuned rows (epsilon x alpha3, k1..k3 from the node's parameters).
DEFAULT_GRID_EPSILON: tuple[float, ...] = (0.2, 0.3, 0.5)
DEFAULT_GRID_ALPHA3: tuple[float, ...] = (0.3, 0.5, 1.0)


@dataclass(frozen=True)
class GridSpec:
    """Parameter grid of the tuned rows: the Cartesian product of these values.

    ``k1`` / ``k2`` empty: the node's own value; ``k3`` is always the node's.
    """

    epsilon: tuple[float, ...] = DEFAULT_GRID_EPSILON
    alpha3: tuple[float, ...] = DEFAULT_GRID_ALPHA3
    k1: tuple[float, ...] = ()
    k2: tuple[float, ...] = ()


@dataclass(frozen=True)
class EvaluationOptions:
    """How the replay evaluates against ground truth (see ``replay --help``)."""

    band_hz: tuple[float, float] | None = None   #: None: default band below 0.8 x Nyquist
    horizons_s: tuple[float, ...] = DEFAULT_HORIZONS_S
    window_step_s: float = DEFAULT_WINDOW_STEP_S
    highpass_hz: tuple[float, ...] = (DEFAULT_HIGHPASS_HZ,)
    grid: GridSpec = field(default_factory=GridSpec)
    tune_metric: str | None = None               #: None: default_tune_metric(horizons_s)
    trajectory: TrajectoryOptions = field(default_factory=TrajectoryOptions)


@dataclass(frozen=True)
class SampleSelection:
    """Which estimate samples the evaluation used.

    ``index`` are positions in the pipeline output; the counts describe the run.
    """

    index: npt.NDArray[np.int64]
    estimates: int             #: samples with an estimate
    segments: int              #: restart segments among them
    segments_evaluated: int
    rejected: int              #: samples the pipeline rejected
    restarts: int              #: gap, time-jump and non-finite restarts

    @property
    def not_evaluated(self) -> int:
        """Estimates left out (segments out of time order)."""
        return self.estimates - int(self.index.size)

    def to_json(self) -> dict[str, int]:
        """The ``samples`` entry of metrics.json's evaluation."""
        return {'rejected': self.rejected, 'restarts': self.restarts,
                'estimates': self.estimates, 'segments': self.segments,
                'segments_evaluated': self.segments_evaluated,
                'evaluated': int(self.index.size), 'not_evaluated': self.not_evaluated}


@dataclass(frozen=True)
class ReplayEvaluation:
    """The evaluation of one replay: metrics, the truth, skipped grid points, samples used."""

    evaluation: Evaluation
    truth: TruthArrays
    grid_skipped: tuple[str, ...]
    samples: SampleSelection
    #: ATE / RPE after alignment (:mod:`.trajectory`); None if no estimate is in the truth span
    trajectory: TrajectoryEvaluation | None = None
    #: the published covariance against the node's errors (:mod:`core.consistency`)
    consistency: Consistency | None = None


def truth_arrays(gt: GroundTruth, t0_ns: int) -> TruthArrays:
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


def build_grid(grid: GridSpec, base: IntegratorParams) -> tuple[list[IntegratorParams],
                                                                list[str]]:
    """Cartesian product of the grid options; invalid combinations are skipped and listed."""
    k1s = grid.k1 or (base.k1,)
    k2s = grid.k2 or (base.k2,)
    sets: list[IntegratorParams] = []
    skipped: list[str] = []
    for eps in grid.epsilon:
        for a3 in grid.alpha3:
            for k1 in k1s:
                for k2 in k2s:
                    try:
                        p = IntegratorParams(epsilon=eps, k1=k1, k2=k2, k3=base.k3, alpha3=a3)
                    except ConfigError as err:
                        skipped.append(str(err))
                        continue
                    if p not in sets:
                        sets.append(p)
    return sets, skipped


def ordered_segments(stamp_ns: npt.NDArray[np.int64],
                     starts: npt.NDArray[np.bool_]) -> tuple[npt.NDArray[np.int64], int, int]:
    """The largest set of whole segments in time order: ``(index, segments, chosen)``.

    ``starts[k]`` marks where a segment begins (a restart; sample 0 always begins one);
    stamps increase within a segment.  A chain of segments, in their order, where each
    begins after the previous one ends, with the most samples, is found by dynamic
    programming over the segments (a Fenwick tree of the best chain by end stamp, so
    O(S log S) for S segments).  Stamps that only increase: every sample, one pass.
    """
    n = int(stamp_ns.size)
    b = np.flatnonzero(np.asarray(starts, dtype=np.bool_))
    if n == 0 or b.size == 0 or b[0] != 0:
        b = np.r_[0, b].astype(np.int64)
    if n < 2 or bool(np.all(np.diff(stamp_ns) > 0)):
        return np.arange(n, dtype=np.int64), int(b.size), int(b.size)
    e = np.r_[b[1:], n]
    first = stamp_ns[b]
    last = stamp_ns[e - 1]
    w = (e - b).tolist()
    ends = np.unique(last)
    rank = np.searchsorted(ends, last).tolist()
    before = np.searchsorted(ends, first, side='left').tolist()  # ends < first
    m = ends.size
    tree_v = [0] * (m + 1)       # Fenwick tree: best chain weight ending at rank <= i
    tree_i = [-1] * (m + 1)      # ... and its last segment
    best = [0] * b.size
    prev = [-1] * b.size
    for s in range(b.size):
        i, v, arg = before[s], 0, -1
        while i > 0:
            if tree_v[i] > v:
                v, arg = tree_v[i], tree_i[i]
            i -= i & -i
        best[s], prev[s] = v + w[s], arg
        i = rank[s] + 1
        while i <= m:
            if best[s] > tree_v[i]:
                tree_v[i], tree_i[i] = best[s], s
            i += i & -i
    s = int(np.argmax(best))
    chain = []
    while s >= 0:
        chain.append(s)
        s = prev[s]
    chain.reverse()
    index = np.concatenate([np.arange(b[c], e[c], dtype=np.int64) for c in chain])
    return index, int(b.size), len(chain)


def select_samples(run: ReplayRun) -> SampleSelection:
    """The estimate samples to evaluate (all of them unless stamps jumped back)."""
    out = run.output
    est = np.flatnonzero(np.asarray(out.has_estimate))
    # every estimate that is not a plain step begins a segment (start or restart)
    starts = out.status[est] != SampleStatus.OK
    sub, segments, chosen = ordered_segments(out.stamp_ns[est], starts)
    c = run.counters
    restarts = c['gap_restarts'] + c['time_jump_restarts'] + c['nonfinite_restarts']
    return SampleSelection(est[sub], int(est.size), segments, chosen, c['rejected'], restarts)


def run_evaluation(run: ReplayRun, truth: TruthArrays, t0_ns: int,
                   options: EvaluationOptions, truth_frame_id: str = '') -> ReplayEvaluation:
    """Every baseline and integrator row on the pipeline's own world acceleration.

    Then the trajectory metrics (:func:`.trajectory.evaluate_trajectories`) of the node's
    estimate and of naive integration (``truth_frame_id`` picks the default alignment), and
    the consistency of the published covariance with the node's errors
    (:func:`core.consistency.covariance_consistency`; in a lab-frame truth the node row's
    alignment rotation turns the estimate into it).
    """
    out = run.output
    cfg = run.config.pipeline
    sel = select_samples(run)
    integ = sel.index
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
                  for fc in options.highpass_hz]
    grid, skipped = build_grid(options.grid, base)
    band = None if options.band_hz is None else Band(*options.band_hz)
    ev = evaluate(t, a, truth, baselines=baselines, integrators=paper, grid=grid,
                  method=cfg.method, max_step=cfg.max_step_s,
                  node=(t, out.position_m[integ], out.velocity_mps[integ]),
                  node_params=base, band=band, horizons_s=list(options.horizons_s),
                  step_s=options.window_step_s, tune_metric=options.tune_metric)
    rows = {r.estimator.name: (r.t_s, r.position_m) for r in ev.rows
            if r.estimator.kind in ('node', 'naive')}
    traj = evaluate_trajectories(rows, truth, truth_frame_id, run.config.odom_frame,
                                 options.trajectory)
    rot = node_rotation(traj)
    con = None if rot is False else node_consistency(run, sel, truth, t, rot)
    return ReplayEvaluation(ev, truth, tuple(skipped), sel, traj, con)


def node_rotation(traj: TrajectoryEvaluation | None) -> npt.NDArray[np.float64] | None | bool:
    """The rotation of the node row's trajectory alignment into the truth's frame.

    None: the truth is in the estimate's world frame (no alignment); False: an alignment
    was asked for but the node row has none (nothing to compare in the truth's frame).
    """
    if traj is None or traj.align == 'none':
        return None
    row = next((r for r in traj.rows if r.name == NODE_ROW), None)
    if row is None or row.alignment is None:
        return False
    return row.alignment.rotation


def node_consistency(run: ReplayRun, sel: SampleSelection, truth: TruthArrays,
                     t_s: npt.NDArray[np.float64],
                     rotation: npt.NDArray[np.float64] | None = None) -> Consistency | None:
    """The published covariance against the node's errors (None: no overlap with truth).

    ``t_s`` are the times of the selected samples (truth time base); segments begin at
    every estimate that is not a plain step (start or restart); ``rotation`` turns the
    estimate's world frame into the truth's (:func:`node_rotation`).
    """
    out = run.output
    k = sel.index
    try:
        return covariance_consistency(
            t_s, out.position_m[k], out.velocity_mps[k], out.position_variance_m2[k],
            out.velocity_variance_m2ps2[k], truth, segment_start=out.status[k] != SampleStatus.OK,
            rotation=rotation)
    except InputError:
        return None


def format_table(ev: Evaluation) -> str:
    """The metrics table printed at the end (one line per row)."""
    hs = [h for h in ev.settings['horizons_s']]  # type: ignore[attr-defined]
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
        vals = ''.join(f'{fmt(r.metrics.get(c[1], float("nan"))):>11}' for c in cols)
        lines.append(f'{r.estimator.name:<{width}}{vals}')
    return '\n'.join(lines)


def fmt(v: float) -> str:
    """A metric value for the printed table ('-' when not finite)."""
    if not math.isfinite(v):
        return '-'
    return f'{v:.3g}' if abs(v) < 1e4 else f'{v:.2e}'


def format_trajectory_table(te: TrajectoryEvaluation) -> str:
    """The trajectory table printed after the metrics table."""
    how = {'yaw': 'yaw + translation', 'se3': 'SE(3) (Umeyama)', 'none': 'no'}[te.align]
    span = ('whole run' if te.span_s is None
            else f'{te.span_s[0]:g}:{te.span_s[1]:g} s')
    keys = [delta_key(d) for d in te.rpe_deltas]
    cols = ['ATE 3D', 'ATE xy', 'max', 'end', 'ATE xy%', 'end xy%'] + [f'RPE {k}' for k in keys]
    width = max(len(r.name) for r in te.rows) + 2
    fitted = '' if te.align == 'none' else f' fitted over {span}'
    lines = [f'trajectory: {how} alignment ({te.align_reason}){fitted}; '
             f'truth travelled {te.distance_m:.3g} m ({te.distance_horizontal_m:.3g} m '
             f'horizontal); RPE = RMS displacement error over the delta [m]',
             f'{"estimator":<{width}}' + ''.join(f'{c:>10}' for c in cols)]
    for r in te.rows:
        js = r.to_json(te.distance_m, te.distance_horizontal_m, te.rpe_deltas)
        m = js['metrics']
        vals = [m.get(k) for k in ('ate_rms_m', 'ate_rms_horizontal_m', 'ate_max_m',
                                   'end_point_m', 'ate_rms_horizontal_pct',
                                   'end_point_horizontal_pct')]
        vals += [None if js['rpe'].get(k) is None else js['rpe'][k]['rms_m'] for k in keys]
        cells = ''.join(f'{fmt(math.nan if v is None else v):>10}' for v in vals)
        lines.append(f'{r.name:<{width}}{cells}' + (f'  ({r.error})' if r.error else ''))
    return '\n'.join(lines)


def format_consistency(c: Consistency) -> str:
    """The covariance-consistency lines printed after the trajectory table."""
    lines = [f'covariance consistency ({c.samples} samples): fraction inside 2 sigma x, y, z '
             f'(a consistent covariance: {NORMAL_INSIDE_2SIGMA:.3f}) and mean NEES per dof '
             '(consistent: 1)']
    for name, a in (('velocity', c.velocity), ('position', c.position)):
        frac = ' '.join(fmt(v) for v in a.inside_2sigma)
        lines.append(f'  {name:<9} {frac:<18} NEES/dof {fmt(a.nees_mean_per_dof)}')
    return '\n'.join(lines)
