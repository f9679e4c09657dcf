"""integrator_node's ``imu/data`` input: CDR bytes -> one core call -> the outputs.

Both paths take the serialized message (a raw subscription): rclpy's typed take drops a
buffer it cannot deserialise inside rmw_take, without an error, a log line or a
message-lost event, so the plain path deserialises it itself and counts failures.

* fast path (``fast_path``, default): :func:`double_integrator_ros.msgcodec.decode_imu`;
* plain path: ``rclpy.serialization.deserialize_message`` and the message object.

Either way the sample goes to ``process_one`` (``ImuPipeline.process_one``, or
``AidedPipeline.process_one`` with aiding on: the same signature and status codes), and an
estimate is published by ``publish``.
"""

from __future__ import annotations

import traceback
from collections.abc import Callable

from rclpy.event_handler import QoSMessageLostInfo, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu

from .. import msgcodec
from ..core.errors import InputError
from ..core.estimation.pipeline import (
    ESTIMATE_STATUSES,
    REJECT_STATUSES,
    RESTART_STATUSES,
    ImuPipeline,
    SampleStatus,
)
from ..settings import IntegratorSettings
from .logs import ThrottledLog

_has_q = msgcodec.has_orientation   # one rule for both paths and the replay's batches
_frame_ok = msgcodec.frame_accepted  # the same for the frame id
_NS = 1_000_000_000

REASONS = {
    SampleStatus.REJECT_STAMP: 'zero or missing header stamp',
    SampleStatus.REJECT_NONFINITE: 'NaN or Inf in linear_acceleration or orientation',
    SampleStatus.REJECT_FRAME: (f'header.frame_id differs from imu_frame or is longer than '
                                f'{msgcodec.MAX_FRAME_ID_BYTES} bytes'),
    SampleStatus.REJECT_ABSURD: '|linear_acceleration| above max_accel',
    SampleStatus.REJECT_BAD_ORIENTATION: 'orientation quaternion not unit length',
    SampleStatus.REJECT_NO_ORIENTATION: (
        'no orientation (orientation_covariance[0] == -1 or a zero quaternion) and '
        'orientation_source=message: not integrating raw gravity; use '
        'orientation_source:=auto to estimate it'),
    SampleStatus.REJECT_DUPLICATE: 'duplicate stamp',
    SampleStatus.REJECT_OUT_OF_ORDER: 'stamp older than the last accepted one (out of order)',
    SampleStatus.REJECT_ORIENTATION_CHANGED: (
        'orientation appeared or disappeared since the last restart'),
}

#: ``process_one(stamp_ns, ax, ay, az, qx, qy, qz, qw, has_q, frame_ok, wx, wy, wz)``
ProcessOne = Callable[[int, float, float, float, float, float, float, float, bool, bool,
                       float, float, float], int]
#: ``publish(stamp_ns, orientation_covariance, has_q)``
Publish = Callable[[int, tuple[float, ...], bool], None]


def clip_text(text: str, n: int = 64) -> str:
    """``text`` for a log line: at most ``n`` characters, with the length when clipped."""
    return repr(text[:n]) + (f'... ({len(text)} characters)' if len(text) > n else '')


class ImuInput:
    """The IMU subscription's callbacks and their counts (the node's diagnostics)."""

    def __init__(self, cfg: IntegratorSettings, pipeline: ImuPipeline, process_one: ProcessOne,
                 publish: Publish, log: ThrottledLog) -> None:
        self._cfg = cfg
        self._pipeline = pipeline
        self._process_one = process_one
        self._publish = publish
        self._log = log
        self.imu_frame = cfg.pipeline.imu_frame
        # cheap integer updates in the hot path
        self.received = 0
        self.decode_errors = 0
        self.internal_errors = 0
        self.lost = 0
        self.period_received = 0
        self.period_max_gap_ns = 0
        self.last_rx_stamp = 0

    def subscribe(self, node: Node) -> object:
        """Create the ``imu/data`` subscription (raw; ``qos_profile_sensor_data``, the depth)."""
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self._cfg.imu_queue_depth,
                         reliability=qos_profile_sensor_data.reliability,
                         durability=qos_profile_sensor_data.durability)
        return node.create_subscription(
            Imu, 'imu/data', self.on_raw if self._cfg.fast_path else self.on_cdr, qos,
            raw=True, event_callbacks=SubscriptionEventCallbacks(
                message_lost=self.on_message_lost))

    def configure(self, cfg: IntegratorSettings) -> None:
        """A new parameter set (imu_frame, the restart texts)."""
        self._cfg = cfg
        self.imu_frame = cfg.pipeline.imu_frame

    def take_period(self) -> tuple[int, int]:
        """(messages received, largest stamp gap in ns) since the last call; both restart."""
        out = (self.period_received, self.period_max_gap_ns)
        self.period_received = 0
        self.period_max_gap_ns = 0
        return out

    # ------------------------------------------------------------------ callbacks
    def on_raw(self, buf: bytes) -> None:
        """Fast path: msgcodec's decoder."""
        try:
            m = msgcodec.decode_imu(buf)
        except InputError as err:
            self.decode_errors += 1
            self._log.log('decode', f'undecodable Imu message dropped: {err}')
            return
        q = m.orientation_xyzw
        a = m.linear_acceleration
        w = m.angular_velocity
        try:
            self.handle(m.stamp_ns, m.frame_id, a[0], a[1], a[2], q[0], q[1], q[2], q[3],
                        _has_q(m.orientation_covariance[0], *q), w[0], w[1], w[2],
                        m.orientation_covariance)
        except Exception:  # noqa: BLE001 - a live node must survive; counted and logged
            self.internal_error()

    def on_cdr(self, buf: bytes) -> None:
        """Plain path: rclpy's deserialiser, then :meth:`on_msg` (failures counted)."""
        try:
            msg = deserialize_message(buf, Imu)
        except Exception as err:  # noqa: BLE001 - rclpy raises RMWError (a RuntimeError)
            self.decode_errors += 1
            self._log.log('decode', f'undecodable Imu message dropped: {err}')
            return
        self.on_msg(msg)

    def on_msg(self, msg: Imu) -> None:
        """One deserialised Imu message."""
        st = msg.header.stamp
        q = msg.orientation
        a = msg.linear_acceleration
        w = msg.angular_velocity
        try:
            oc = msg.orientation_covariance
            self.handle(st.sec * _NS + st.nanosec, msg.header.frame_id, a.x, a.y, a.z,
                        q.x, q.y, q.z, q.w, _has_q(oc[0], q.x, q.y, q.z, q.w),
                        w.x, w.y, w.z, tuple(oc.tolist()))
        except Exception:  # noqa: BLE001 - a live node must survive; counted and logged
            self.internal_error()

    def on_message_lost(self, info: QoSMessageLostInfo) -> None:
        """Message-lost events of the subscription (the middleware's total)."""
        # rmw_fastrtps (Jazzy) hands on Fast DDS's int32 counts as size_t, and they jump by
        # +-2^31 at times (seen in bench/fuzz_node.py campaigns); modulo 2^31 they agree
        self.lost = int(info.total_count) % 2**31
        self._log.log('lost', f'Imu messages lost in the middleware: {self.lost} in total')

    def internal_error(self, what: str = 'an Imu message') -> None:
        """Count and log (throttled, with the traceback) an unexpected exception."""
        self.internal_errors += 1
        self._log.log('internal', f'internal error while handling {what} (please report):\n'
                      f'{traceback.format_exc()}', 'error')

    def handle(self, stamp_ns: int, frame_id: str | None, ax: float, ay: float, az: float,
               qx: float, qy: float, qz: float, qw: float, has_q: bool,
               wx: float = 0.0, wy: float = 0.0, wz: float = 0.0,
               orientation_cov: tuple[float, ...] = (0.0,) * 9) -> None:
        """One decoded sample: the core call, then the outputs or the rejection's log line."""
        self.received += 1
        self.period_received += 1
        if self.last_rx_stamp:
            gap = stamp_ns - self.last_rx_stamp
            if gap > self.period_max_gap_ns:
                self.period_max_gap_ns = gap
        self.last_rx_stamp = stamp_ns
        # the one frame rule of both paths and the replay (a frame id over
        # msgcodec.MAX_FRAME_ID_BYTES is refused even with imu_frame='')
        status = self._process_one(stamp_ns, ax, ay, az, qx, qy, qz, qw, has_q,
                                   _frame_ok(frame_id, self.imu_frame), wx, wy, wz)
        # set membership of the int code: SampleStatus.is_estimate etc. without building
        # an enum member per message
        if status in ESTIMATE_STATUSES:
            self._publish(stamp_ns, orientation_cov, has_q)
            if status in RESTART_STATUSES:
                self._log_restart(SampleStatus(status), stamp_ns)
        elif status in REJECT_STATUSES:
            self._log_rejected(SampleStatus(status), stamp_ns, frame_id)

    # ------------------------------------------------------------------ logging
    def _log_rejected(self, status: SampleStatus, stamp_ns: int, frame_id: str | None) -> None:
        extra = ''
        if status == SampleStatus.REJECT_FRAME and frame_id is None:
            # the fast path's decoder does not decode an absurd frame id at all
            extra = f', frame_id longer than {msgcodec.MAX_FRAME_ID_BYTES} bytes'
        elif status == SampleStatus.REJECT_FRAME:   # a hostile frame id may be megabytes long
            extra = f', frame_id {clip_text(frame_id)}'
        level = 'error' if status == SampleStatus.REJECT_NO_ORIENTATION else 'warn'
        self._log.log(status.name, f'Imu message rejected ({REASONS[status]}): '
                      f'stamp {stamp_ns} ns{extra}', level)

    def _log_restart(self, status: SampleStatus, stamp_ns: int) -> None:
        pc = self._cfg.pipeline
        gap = (f'stamp gap longer than max_gap={pc.max_gap_s} s'
               if self._pipeline.max_interval_s >= pc.max_gap_s else
               f'stamp gap longer than {self._pipeline.max_interval_s} s (MAX_SUBSTEPS '
               f'substeps of max_step={pc.max_step_s} s)')
        why = {SampleStatus.RESET_GAP: gap,
               SampleStatus.RESET_TIME_JUMP: 'time jumped backwards (bag loop or sim time)',
               SampleStatus.RESET_NONFINITE: 'the state became non-finite'}[status]
        self._log.log(status.name, f'estimate restarted at stamp {stamp_ns} ns: {why}')
