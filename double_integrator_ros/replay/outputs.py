"""The replay's outputs: the node's four topics (encoded as it publishes them) and the CSV."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import msgcodec as mc
from ..bag import MessageRows, TopicData
from ..core.estimation.noise_model import orientation_covariance
from ..core.estimation.pipeline import SampleStatus
from ..msgcodec import ImuBatch
from .run import ReplayRun

#: Output topics (the node's relative names resolved in the root namespace).
TOPIC_ODOMETRY = '/integrator/odometry'
TOPIC_VELOCITY = '/integrator/velocity'
TOPIC_POSITION = '/integrator/position'
TOPIC_ACCELERATION = '/integrator/acceleration'
_CSV_ROWS = 65536  # rows formatted per write


def log_times(stamps_ns: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    """Bag log times of the published messages: the stamps, kept strictly increasing.

    The node publishes in arrival order, whatever the stamps; a recorder logs receive
    times, which only grow.  So a message whose stamp is not after the previous message's
    log time (a stamp that jumped back: the pipeline restarted there) is logged 1 ns after
    it: the output bag keeps the node's order.  Increasing stamps are their own log times.
    ``log[k] = max(stamp[k], log[k-1] + 1)``, i.e. a running maximum of ``stamp[k] - k``.
    """
    k = np.arange(stamps_ns.size, dtype=np.int64)
    return np.maximum.accumulate(stamps_ns - k) + k if stamps_ns.size else stamps_ns


def odometry_covariances(pos_var: np.ndarray, vel_var: np.ndarray,
                         rot9: np.ndarray | None = None) -> tuple[
        Callable[[int, int], np.ndarray], Callable[[int, int], np.ndarray]]:
    """Row-range builders of the (n, 36) pose and twist covariances the node publishes.

    Pose: the position variance on the x, y, z diagonal and the (n, 9) rotation block
    ``rot9`` (:func:`core.noise_model.orientation_covariance`; None: -1, unknown, on its
    diagonal); twist: the velocity variance on the linear diagonal, -1 on the angular one
    (:data:`double_integrator_ros.msgcodec.ODOMETRY_DIAGONAL`).
    """
    def build(var: np.ndarray, block: np.ndarray | None) -> Callable[[int, int], np.ndarray]:
        def rows(lo: int, hi: int) -> np.ndarray:
            c = np.zeros((hi - lo, 36))
            v = var[lo:hi]     # (n,) the same on every axis, or (n, 3) per axis (aided)
            c[:, mc.ODOMETRY_DIAGONAL[:3]] = v[:, None] if v.ndim == 1 else v
            c[:, mc.ODOMETRY_DIAGONAL[3:]] = -1.0
            if block is not None:
                c[:, mc.ODOMETRY_ROTATION_BLOCK] = block[lo:hi]
            return c
        return rows
    return build(pos_var, rot9), build(vel_var, None)


def encode_outputs(run: ReplayRun, imu: ImuBatch) -> list[TopicData]:
    """The node's four output topics for every sample with an estimate.

    Returns :data:`double_integrator_ros.bag.TopicData` tuples
    ``(topic, msgtype, log_times_ns, messages)`` (log times from :func:`log_times`), the
    messages of each topic as a :class:`~double_integrator_ros.bag.MessageRows` (N
    equal-size CDR messages, encoded a chunk at a time while the bag is written;
    ``.materialise()`` gives the ``(N, size)`` array): the messages the node publishes
    for the same samples (``integrator_node._publish``: msgcodec template encoders,
    header stamps = the IMU stamps, frames from ``odom_frame``/``base_frame``, the
    pipeline's normalised orientation, the covariances of :func:`odometry_covariances`
    (the rotation block from each message's orientation covariance), ``publish_odometry``/
    ``publish_vectors`` honoured); the identity with the live node over DDS is tested in
    ``test/cli/test_replay_vs_node.py``.
    """
    out = run.output
    cfg = run.config
    keep = np.flatnonzero(np.asarray(out.has_estimate))
    stamps = out.stamp_ns[keep]
    logged = log_times(stamps)
    x = out.state[keep]
    q = out.orientation_xyzw[keep]    # the pipeline's (normalised message or estimated)
    pc = cfg.pipeline
    rot9 = orientation_covariance(
        imu.orientation_covariance9()[keep],
        pc.uses_message_orientation(imu.has_orientation[keep]),
        pc.noise.tilt_sigma_rad)
    pose_cov, twist_cov = odometry_covariances(out.position_variance_m2[keep],
                                               out.velocity_variance_m2ps2[keep], rot9)
    odom = mc.OdometryEncoder(cfg.odom_frame, cfg.base_frame)
    vec = mc.Vector3StampedEncoder(cfg.odom_frame)
    pnt = mc.PointStampedEncoder(cfg.odom_frame)
    vel_body = out.velocity_body_mps[keep]
    n = int(keep.size)

    def rows(size: int, enc: Callable[[int, int], np.ndarray]) -> MessageRows:
        return MessageRows(n, size, enc)

    topics: list[TopicData] = []
    # encoded a chunk at a time while the bag is written: the messages of a long bag
    # (Odometry is 720 bytes) never sit in memory all at once
    if cfg.publish_odometry:
        topics.append((TOPIC_ODOMETRY, mc.ODOMETRY_TYPE, logged, rows(
            odom.size, lambda lo, hi: odom.encode_many(
                stamps[lo:hi], x[lo:hi, :, 0], q[lo:hi], pose_cov(lo, hi),
                linear=vel_body[lo:hi], twist_covariance36=twist_cov(lo, hi), as_array=True))))
    if cfg.publish_vectors:
        topics += [
            (TOPIC_VELOCITY, mc.VECTOR3_STAMPED_TYPE, logged, rows(
                vec.size, lambda lo, hi: vec.encode_many(stamps[lo:hi], x[lo:hi, :, 1],
                                                         as_array=True))),
            (TOPIC_POSITION, mc.POINT_STAMPED_TYPE, logged, rows(
                pnt.size, lambda lo, hi: pnt.encode_many(stamps[lo:hi], x[lo:hi, :, 0],
                                                         as_array=True))),
            (TOPIC_ACCELERATION, mc.VECTOR3_STAMPED_TYPE, logged, rows(
                vec.size, lambda lo, hi: vec.encode_many(stamps[lo:hi], x[lo:hi, :, 2],
                                                         as_array=True)))]
    return topics


def write_csv(path: Path, run: ReplayRun, t0_ns: int) -> None:
    """``estimates.csv``: one row per IMU sample (status by name; world frame)."""
    out = run.output
    names = np.array([s.name for s in SampleStatus], dtype=object)
    codes = np.array([s.value for s in SampleStatus])
    lut = np.empty(int(codes.max()) + 1, dtype=object)
    lut[codes] = names
    st = lut[out.status.astype(np.int64)]
    cols: list[Any] = [out.stamp_ns.astype(np.int64), (out.stamp_ns - t0_ns) * 1e-9, st,
                       *out.position_m.T, *out.velocity_mps.T, *out.accel_tracked_mps2.T,
                       *out.accel_world_mps2.T, out.still.astype(np.int64),
                       *out.bias_mps2.T]
    header = ('stamp_ns,t_s,status,position_x_m,position_y_m,position_z_m,velocity_x_mps,'
              'velocity_y_mps,velocity_z_mps,accel_x_mps2,accel_y_mps2,accel_z_mps2,'
              'input_accel_x_mps2,input_accel_y_mps2,input_accel_z_mps2,still,'
              'bias_x_mps2,bias_y_mps2,bias_z_mps2')
    pv, vv = out.position_variance_m2, out.velocity_variance_m2ps2
    if pv.ndim == 1:
        cols += [pv, vv]
        header += ',position_var_m2,velocity_var_m2ps2'
    else:   # aided: per axis, and the observer's world-frame bias
        cols += [*pv.T, *vv.T]
        header += (',position_var_x_m2,position_var_y_m2,position_var_z_m2,velocity_var_x_m2ps2,'
                   'velocity_var_y_m2ps2,velocity_var_z_m2ps2')
        if run.aided is not None:
            a = run.aided.aided
            cols += [*a.bias_mps2.T, a.valid.astype(np.int64), a.aligned.astype(np.int64)]
            header += (',aided_bias_x_mps2,aided_bias_y_mps2,aided_bias_z_mps2,aided_valid,'
                       'aided_aligned')
    with path.open('w', encoding='utf-8', newline='') as fh:
        fh.write(header + '\n')
        for s in range(0, out.stamp_ns.size, _CSV_ROWS):
            e = min(out.stamp_ns.size, s + _CSV_ROWS)
            block = [c[s:e] for c in cols]
            lines = [f'{r[0]},{r[1]:.9f},{r[2]},' + ','.join(f'{v:.9g}' for v in r[3:])
                     for r in zip(*block, strict=True)]
            fh.write('\n'.join(lines) + '\n')
