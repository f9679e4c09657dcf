"""Trajectory metrics of the replay: alignment to the truth frame, ATE, RPE, TUM export.

The existing metrics compare the estimate with a truth in the estimate's own world frame.
When the truth is in another frame (a motion-capture lab: z up, not north-referenced),
each estimated trajectory is first aligned to it with
:func:`double_integrator_ros.core.evaluation.trajectory.align`:

* ``'yaw'``: rotation about z + 3-D translation (gravity fixes roll and pitch);
* ``'se3'``: Umeyama rotation + translation, as ``evo_ape --align``;
* ``'none'``: no alignment (the truth is in the estimate's world frame).

The default (:func:`default_align`) is ``'none'`` when the truth frame is the estimate's
world frame (a frame id naming ENU or NED, a REP-105 world frame ``world``/``map``/
``odom``, or the node's ``odom_frame``), ``'yaw'`` otherwise.  The fit uses the samples
of a stated span (default the whole run) and is applied to the whole run; the metrics use
every evaluated sample inside the truth's time range, with the truth interpolated
linearly at the estimate's stamps.  Rows: the node's estimate and naive integration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..core.errors import ConfigError, InputError
from ..core.evaluation.metrics import TruthArrays
from ..core.evaluation.timeseries import interp3
from ..core.evaluation.trajectory import (
    AbsoluteError,
    Alignment,
    RelativeError,
    absolute_error,
    align,
    relative_error,
    write_tum,
)

FloatArray = npt.NDArray[np.float64]
#: ``--align`` choices and the :func:`core.trajectory.align` method of each.
ALIGN_METHODS: dict[str, str | None] = {'yaw': 'yaw_translation', 'se3': 'se3', 'none': None}
#: RPE deltas (value, unit): metres travelled along the truth, or seconds.
DEFAULT_RPE_DELTAS: tuple[tuple[float, str], ...] = ((1.0, 'm'), (10.0, 'm'), (1.0, 's'),
                                                     (10.0, 's'))
#: Rows evaluated (names of the evaluation's rows) and the TUM file of each.
TUM_FILES: dict[str, str] = {'node (as configured)': 'estimate.tum', 'naive': 'naive.tum'}
TRUTH_TUM = 'truth.tum'
#: Frame ids that are world frames of the estimate (REP 105) besides ENU/NED names.
WORLD_FRAME_IDS: tuple[str, ...] = ('world', 'map', 'odom')


@dataclass(frozen=True)
class TrajectoryOptions:
    """``--align`` (None: :func:`default_align`) and ``--align-span`` (None: whole run)."""

    align: str | None = None
    span_s: tuple[float, float] | None = None
    rpe_deltas: tuple[tuple[float, str], ...] = DEFAULT_RPE_DELTAS

    def __post_init__(self) -> None:
        if self.align is not None and self.align not in ALIGN_METHODS:
            msg = f'align must be one of {", ".join(ALIGN_METHODS)}, got {self.align!r}'
            raise ConfigError(msg)
        if self.span_s is not None:
            lo, hi = (float(v) for v in self.span_s)
            if math.isnan(lo) or math.isnan(hi) or not lo < hi:
                msg = f'align span must be START:END s with START < END, got {self.span_s!r}'
                raise ConfigError(msg)


def parse_span(text: str) -> tuple[float, float]:
    """``'START:END'`` seconds (either side empty: the run's start / end) -> (start, end)."""
    lo, sep, hi = text.partition(':')
    try:
        if not sep:
            raise ValueError(text)
        span = (float(lo) if lo.strip() else -math.inf, float(hi) if hi.strip() else math.inf)
    except ValueError as err:
        msg = f'align span must be START:END in seconds, got {text!r}'
        raise ConfigError(msg) from err
    if math.isnan(span[0]) or math.isnan(span[1]) or not span[0] < span[1]:
        msg = f'align span must be START:END with START < END, got {text!r}'
        raise ConfigError(msg)
    return span


def truth_in_world_frame(frame_id: str, odom_frame: str = '') -> bool:
    """True when the truth's frame id is the estimate's world frame (see the module doc)."""
    fid = frame_id.strip().lower()
    tokens = set(fid.replace('-', '_').replace('/', '_').split('_'))
    return bool(tokens & {'enu', 'ned'}) or fid in WORLD_FRAME_IDS or (
        bool(odom_frame) and fid == odom_frame.strip().lower())


def default_align(frame_id: str, odom_frame: str = '') -> tuple[str, str]:
    """``(align, why)``: ``'none'`` in the estimate's world frame, else ``'yaw'``."""
    if truth_in_world_frame(frame_id, odom_frame):
        return 'none', f'default: truth frame {frame_id!r} is the estimate world frame'
    return 'yaw', (f'default: truth frame {frame_id!r} is not the estimate world frame '
                   f'(ENU/NED, {"/".join(WORLD_FRAME_IDS)} or odom_frame)')


def path_length(t_s: FloatArray, truth: TruthArrays) -> tuple[float, float]:
    """Distance travelled by the truth between t_s[0] and t_s[-1]: (3-D, horizontal), m.

    Along the truth's own samples, with the end points interpolated.
    """
    inside = (truth.t_s > t_s[0]) & (truth.t_s < t_s[-1])
    ends = interp3(np.array([t_s[0], t_s[-1]]), truth.t_s, truth.position_m)
    p = np.concatenate([ends[:1], truth.position_m[inside], ends[1:]])
    d = np.diff(p, axis=0)
    return (float(np.sum(np.sqrt(np.sum(d * d, axis=1)))),
            float(np.sum(np.sqrt(np.sum(d[:, :2] * d[:, :2], axis=1)))))


@dataclass(frozen=True)
class TrajectoryRow:
    """One estimate's alignment, ATE and RPE; ``error`` says why there are none."""

    name: str
    alignment: Alignment | None
    absolute: AbsoluteError | None
    relative: tuple[RelativeError | None, ...]
    error: str = ''

    def to_json(self, distance_m: float, distance_horizontal_m: float,
                deltas: tuple[tuple[float, str], ...]) -> dict[str, Any]:
        """The row of metrics.json's ``evaluation.trajectory.rows``."""
        out: dict[str, Any] = {'name': self.name}
        if self.error:
            out['error'] = self.error
        a = self.alignment
        out['alignment'] = None if a is None else {
            'method': a.method, 'yaw_deg': math.degrees(a.yaw_rad),
            'rotation': a.rotation.tolist(), 'translation_m': a.translation_m.tolist(),
            'span_s': list(a.span_s), 'samples': a.samples}
        m: dict[str, float | None] = {}
        e = self.absolute
        if e is not None:
            m = {'ate_rms_m': e.rms_m, 'ate_rms_horizontal_m': e.rms_horizontal_m,
                 'ate_max_m': e.max_m, 'end_point_m': e.end_point_m,
                 'end_point_horizontal_m': e.end_point_horizontal_m,
                 'ate_rms_pct': _pct(e.rms_m, distance_m),
                 'ate_rms_horizontal_pct': _pct(e.rms_horizontal_m, distance_horizontal_m),
                 'end_point_pct': _pct(e.end_point_m, distance_m),
                 'end_point_horizontal_pct': _pct(e.end_point_horizontal_m,
                                                  distance_horizontal_m)}
        out['metrics'] = m
        out['rpe'] = {delta_key(d): (None if r is None else {
            'pairs': r.pairs, 'rms_m': r.rms_m, 'mean_m': r.mean_m, 'median_m': r.median_m,
            'max_m': r.max_m}) for d, r in zip(deltas, self.relative, strict=True)} \
            if self.relative else {}
        return out


@dataclass(frozen=True)
class TrajectoryEvaluation:
    """The trajectory metrics of one replay, and what the TUM files hold."""

    align: str
    align_reason: str
    span_s: tuple[float, float] | None
    t_s: FloatArray                      #: evaluated stamps inside the truth's time range
    truth_m: FloatArray                  #: the truth interpolated at ``t_s``
    estimates_m: dict[str, FloatArray]   #: row name -> positions at ``t_s`` (unaligned)
    rows: tuple[TrajectoryRow, ...]
    distance_m: float
    distance_horizontal_m: float
    rpe_deltas: tuple[tuple[float, str], ...] = field(default=DEFAULT_RPE_DELTAS)

    def to_json(self) -> dict[str, Any]:
        """metrics.json's ``evaluation.trajectory``."""
        return {
            'align': self.align, 'align_reason': self.align_reason,
            'align_span_s': None if self.span_s is None else [_finite(v) for v in self.span_s],
            'samples': int(self.t_s.size), 'span_s': [float(self.t_s[0]), float(self.t_s[-1])],
            'truth_distance_m': self.distance_m,
            'truth_distance_horizontal_m': self.distance_horizontal_m,
            'rpe_deltas': [{'key': delta_key(d), 'delta': d[0], 'unit': d[1]}
                           for d in self.rpe_deltas],
            'tum_files': {**{TUM_FILES[n]: n for n in self.estimates_m}, TRUTH_TUM: 'truth'},
            'rows': [r.to_json(self.distance_m, self.distance_horizontal_m, self.rpe_deltas)
                     for r in self.rows]}

    def write_tum_files(self, directory: Path, t0_s: float = 0.0) -> list[Path]:
        """``estimate.tum``, ``naive.tum``, ``truth.tum`` (stamps ``t0_s + t_s``).

        Identity orientations (the metrics are of positions; ``evo_rpe``'s translation
        part then compares world-frame displacements, as :func:`relative_error`), the
        truth at the estimate's stamps (``evo`` associates them one to one).
        """
        q = np.zeros((self.t_s.size, 4))
        q[:, 3] = 1.0
        stamps = t0_s + self.t_s
        paths = []
        for name, pos in self.estimates_m.items():
            paths.append(directory / TUM_FILES[name])
            write_tum(paths[-1], stamps, pos, q)
        paths.append(directory / TRUTH_TUM)
        write_tum(paths[-1], stamps, self.truth_m, q)
        return paths


def _pct(v: float, d: float) -> float:
    return 100.0 * v / d if d > 0.0 else math.nan


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def delta_key(d: tuple[float, str]) -> str:
    """The key of an RPE delta in metrics.json: ``(10.0, 'm')`` -> ``'10m'``."""
    return f'{d[0]:g}{d[1]}'


def trajectory_row(name: str, t: FloatArray, est: FloatArray, ref: FloatArray,
                   align_method: str | None, span_s: tuple[float, float] | None,
                   deltas: tuple[tuple[float, str], ...] = DEFAULT_RPE_DELTAS
                   ) -> TrajectoryRow:
    """Align ``est`` to ``ref`` (core.trajectory method or None) and compute ATE and RPE."""
    try:
        al = None
        moved = est
        if align_method is not None:
            al = align(t, est, ref, align_method, span_s)
            moved = al.apply(est)
        ate = absolute_error(moved, ref)
    except InputError as err:
        return TrajectoryRow(name, None, None, (), str(err))
    rel: list[RelativeError | None] = []
    for d, unit in deltas:
        try:
            rel.append(relative_error(t, moved, ref, d, unit))
        except InputError:
            rel.append(None)
    return TrajectoryRow(name, al, ate, tuple(rel))


def evaluate_trajectories(rows: dict[str, tuple[FloatArray, FloatArray]], truth: TruthArrays,
                          truth_frame_id: str, odom_frame: str,
                          options: TrajectoryOptions) -> TrajectoryEvaluation | None:
    """Trajectory metrics of ``rows`` (name -> (t_s, positions)); None without overlap.

    Every row must share the same stamps (the evaluation's rows do).
    """
    if options.align is None:
        align_name, why = default_align(truth_frame_id, odom_frame)
    else:
        align_name, why = options.align, '--align'
    first = next(iter(rows.values()))[0]
    inside = (first >= truth.t_s[0]) & (first <= truth.t_s[-1])
    if np.count_nonzero(inside) < 2:
        return None
    t = first[inside]
    ref = interp3(t, truth.t_s, truth.position_m)
    dist, dist_h = path_length(t, truth)
    span = options.span_s
    out_rows = []
    est: dict[str, FloatArray] = {}
    for name, (tr, pos) in rows.items():
        p = np.asarray(pos, dtype=np.float64)[inside]
        if tr.shape != first.shape or not np.array_equal(tr, first):
            msg = f'trajectory row {name!r} has other stamps than the first row'
            raise InputError(msg)
        out_rows.append(trajectory_row(name, t, p, ref, ALIGN_METHODS[align_name], span,
                                       options.rpe_deltas))
        if np.all(np.isfinite(p)):
            est[name] = p
    return TrajectoryEvaluation(align_name, why, span, t, ref, est, tuple(out_rows), dist,
                                dist_h, options.rpe_deltas)
