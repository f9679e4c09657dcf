"""The replay's aided stage: reference rows from the bag (or simulated), outages, the run.

* :func:`read_references`: the configured aiding topics (``gnss_topic``, ...) through the
  node's own converters (``AidingSettings.converters``), about the bag's datum
  (``custom_data`` ``gnss_datum_*``) when it has one and ``gnss_datum`` is not set, so that
  estimate and ground truth share an origin; or GNSS simulated from the ground truth
  (``--simulate-gnss``, evaluation only), stamped late by its DELAY with the configured
  ``gnss_delay`` as the delay the observer assumes;
* :func:`run_aided`: the live node's :class:`~..core.aiding.pipeline.AidedPipeline` over
  every IMU sample and row, turned into the :class:`PipelineOutput` the outputs, the CSV
  and the evaluation already take (the published state is the observer's);
* :func:`outage_evaluation`: the aided run against its baselines over ``--outages``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from .. import bag as bagio
from ..core.aiding import Measurements, SourceId
from ..core.aiding.pipeline import AidedOutput, AidedPipeline
from ..core.errors import InputError
from ..core.estimation.pipeline import ImuPipeline, PipelineOutput
from ..core.evaluation.aided import AidedEvaluation, evaluate_aided
from ..core.evaluation.outages import OutageSpec, OutageWindows, drop_in_windows
from ..core.evaluation.simulated_gnss import GnssSimSpec, simulate_gnss
from ..core.frames import rotate
from ..msgcodec import ImuBatch

if TYPE_CHECKING:
    from ..bag import GroundTruth
    from ..settings import IntegratorSettings

__all__ = ['AidedRun', 'References', 'outage_evaluation', 'read_references', 'run_aided']


@dataclass(frozen=True)
class References:
    """The reference rows of a replay and where they came from."""

    rows: Measurements                 #: every row (time order), outages not yet dropped
    counts: dict[str, int]             #: rows per source
    dropped: dict[str, int]            #: messages not used per source (bad status, NaN)
    datum: tuple[float, float, float] | None
    simulated: str | None = None       #: the --simulate-gnss spec, or None


def read_references(bag: Path, cfg: IntegratorSettings, gt: GroundTruth | None,
                    simulate: str | None) -> References | None:
    """The rows of the configured aiding topics (and/or simulated GNSS); None: no aiding."""
    aid = cfg.aiding
    if not aid.enabled and not simulate:
        return None
    topics = aid.topics.as_dict()
    if simulate:
        topics = {**topics, 'gnss': ''}    # the simulated fixes replace the bag's
    parts: list[Measurements] = []
    dropped: dict[str, int] = {}
    datum = None
    if any(topics.values()):
        batches = bagio.read_aiding(bag, **topics)
        datum = aid.gnss.datum or batches.datum
        rows, drop = aid.converters(datum=datum).convert(batches)
        parts.append(rows)
        dropped = {SourceId(k).name.lower(): int(v) for k, v in drop.items()}
    if simulate:
        if gt is None:
            msg = '--simulate-gnss needs the ground truth (it derives the fixes from it)'
            raise InputError(msg)
        spec = GnssSimSpec.parse(simulate)
        sim = simulate_gnss(gt.stamp_ns, gt.position_m, spec)
        delay = int(round(aid.gnss.delay_s * 1e9))
        parts.append(dataclasses.replace(sim, delay_ns=np.full(len(sim), delay, np.int64)))
    rows = Measurements.concatenate(parts).sorted()
    counts = {s.name.lower(): int(np.count_nonzero(rows.source == s)) for s in SourceId
              if np.any(rows.source == s)}
    return References(rows, counts, dropped, datum, simulate or None)


@dataclass(frozen=True)
class AidedRun:
    """What the aided stage adds to a replay run."""

    output: PipelineOutput        #: the published state: the observer's
    aided: AidedOutput
    imu_only: PipelineOutput      #: the IMU pipeline's own output (the IMU-only node)
    counters: dict[str, int]      #: AidedPipeline.counters()
    pipeline_counters: dict[str, int]
    rows_used: Measurements       #: the rows given to the observer (outages dropped)
    windows: OutageWindows | None
    outages: str | None
    dropped_in_outages: int


def run_aided(imu: ImuBatch, cfg: IntegratorSettings, refs: References,
              fok: npt.NDArray[np.bool_] | None, outages: str | None) -> AidedRun:
    """Every IMU sample and row through the node's AidedPipeline (outages dropped first)."""
    rows = refs.rows
    windows = None
    n_drop = 0
    if outages:
        spec = OutageSpec.parse(outages)
        windows = spec.windows(int(imu.stamp_ns[0]), int(imu.stamp_ns[-1]))
        rows, n_drop = drop_in_windows(rows, windows)
    ap = AidedPipeline(ImuPipeline(cfg.pipeline), cfg.aiding.config)
    args = (imu.stamp_ns, imu.linear_acceleration_mps2, imu.orientation_xyzw,
            imu.has_orientation, fok, imu.angular_velocity_rad_s)
    po, ao = ap.process(*args, rows)
    # the published state: the observer's position, velocity, x3; velocity into the body
    # frame through the attitude turned by the heading offset (the node's twist)
    psi = ao.heading_offset_rad
    c, s = np.cos(-psi), np.sin(-psi)
    v = ao.velocity_mps
    v_frame = np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]])
    vb = rotate(po.orientation_xyzw, v_frame, inverse=True)
    q, r = _attitude_in_use(po, ao)
    # the twist's covariance: the diagonal of R^T diag(var) R (the body frame), as the node
    vv = ao.velocity_variance_m2ps2
    vvb = np.einsum('nji,nj->ni', r * r, vv)
    out = dataclasses.replace(
        po, state=np.stack([ao.position_m, ao.velocity_mps, ao.accel_mps2], axis=2),
        velocity_body_mps=vb, orientation_xyzw=q, position_variance_m2=ao.position_variance_m2,
        velocity_variance_m2ps2=vvb)
    return AidedRun(out, ao, po, ap.counters(), ap.pipeline.counters(), rows, windows,
                    outages, int(n_drop))


def _attitude_in_use(po: PipelineOutput, ao: AidedOutput
                     ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Per sample the published quaternion and body -> world rotation of the aided state.

    The pipeline's orientation, turned about the world z axis by the heading offset where
    the attitude is estimated (no absolute yaw): ``qz(psi) * q`` and ``Rz(psi) R(q)``, the
    node's ``ros.outputs.attitude_in_use``.
    """
    q = np.array(po.orientation_xyzw, dtype=np.float64)
    x, y, z, w = q.T
    r = np.empty((len(q), 3, 3))
    r[:, 0] = np.column_stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)])
    r[:, 1] = np.column_stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)])
    r[:, 2] = np.column_stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)])
    psi = ao.heading_offset_rad    # 0 with an absolute attitude (never aligned then)
    c, s = np.cos(psi), np.sin(psi)
    r0, r1 = r[:, 0].copy(), r[:, 1].copy()
    r[:, 0] = c[:, None] * r0 - s[:, None] * r1
    r[:, 1] = s[:, None] * r0 + c[:, None] * r1
    ch, sh = np.cos(0.5 * psi), np.sin(0.5 * psi)
    qt = np.column_stack([ch * x - sh * y, ch * y + sh * x, ch * z + sh * w, ch * w - sh * z])
    return qt, r


def outage_evaluation(run: AidedRun, imu_only_position: npt.NDArray[np.float64] | None,
                      truth_at: Any, cfg: IntegratorSettings) -> AidedEvaluation | None:
    """The outage rows (None without ``--outages`` or without a complete window)."""
    if run.windows is None or not np.any(run.windows.complete):
        return None
    t = run.output.stamp_ns
    tp, tv = truth_at(t)
    return evaluate_aided(t, run.imu_only.accel_world_mps2, run.aided.position_m,
                          run.aided.velocity_mps, run.aided.position_variance_m2,
                          imu_only_position, run.rows_used, run.windows, str(run.outages),
                          run.dropped_in_outages, tp, tv, cfg.aiding.config,
                          run.aided.heading_offset_rad)


def aiding_json(refs: References, run: AidedRun, ev: AidedEvaluation | None) -> dict[str, Any]:
    """``metrics.json`` -> ``aiding`` (and the outage rows into ``evaluation.outages``)."""
    a = run.aided
    bias = a.bias_mps2[-1] if len(a.bias_mps2) else np.full(3, np.nan)
    bsig = np.sqrt(a.bias_variance[-1]) if len(a.bias_mps2) else np.full(3, np.nan)
    out: dict[str, Any] = {
        'rows': refs.counts, 'unused_messages': refs.dropped,
        'datum': list(refs.datum) if refs.datum else None, 'simulated_gnss': refs.simulated,
        'counters': {k: v for k, v in run.counters.items() if v},
        'still_vetoed': run.pipeline_counters.get('still_vetoed', 0),
        'zero_velocity_updates': run.pipeline_counters.get('zero_velocity_updates', 0),
        'bias_world_mps2': [float(b) for b in bias],
        'bias_sigma_mps2': [float(b) for b in bsig],
        'heading_offset_deg': float(np.degrees(a.heading_offset_rad[-1])) if len(a.valid)
        else None,
        'aligned_fraction': float(np.mean(a.aligned)) if len(a.valid) else 0.0,
        'valid_fraction': float(np.mean(a.valid)) if len(a.valid) else 0.0}
    if run.outages:
        out['outages'] = {'spec': run.outages, 'dropped_rows': run.dropped_in_outages}
    return out
