"""``integrator_node``: IMU in, velocity and position out (rclpy; the maths is in the core).

Interfaces (relative names, remappable)

* subscribes ``imu/data`` (``sensor_msgs/Imu``, ``qos_profile_sensor_data`` with the depth
  ``imu_queue_depth``);
* publishes, stamped with the IMU message's stamp, frame ``odom_frame`` (reliable, depth 10):
  ``integrator/odometry`` (``nav_msgs/Odometry``), ``integrator/velocity``
  (``geometry_msgs/Vector3Stamped``, x2), ``integrator/position``
  (``geometry_msgs/PointStamped``, x1), ``integrator/acceleration``
  (``geometry_msgs/Vector3Stamped``, x3, gravity removed);
* publishes ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``) every
  ``diagnostics_period``;
* serves ``integrator/reset`` (``std_srvs/Trigger``; queues of depth ``reset_queue_depth``)
  and the parameter services (queues of depth ``parameter_queue_depth``).

Each callback does message -> :class:`~double_integrator_ros.core.pipeline.ImuPipeline`
call -> messages; the replay tool calls the same pipeline with the same parameter table,
so both give the same numbers for the same messages.

Fast path (``fast_path``, default true): raw subscription decoded by
:func:`double_integrator_ros.msgcodec.decode_imu`, outputs encoded by the msgcodec
template encoders and published as serialized bytes, ``EventsExecutor``. With
``fast_path:=false``: the same raw subscription deserialised by rclpy
(``rclpy.serialization.deserialize_message``), message objects and the default
single-threaded executor. Both paths count an undecodable message the same way.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import (
    PublisherEventCallbacks,
    QoSMessageLostInfo,
    QoSPublisherMatchedInfo,
    SubscriptionEventCallbacks,
)
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
    qos_profile_services_default,
)
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import Imu
from std_srvs.srv import Trigger

from .. import jit_cache, msgcodec
from ..core.errors import ConfigError, InputError
from ..core.noise_model import orientation_covariance
from ..core.pipeline import (
    ESTIMATE_STATUSES,
    REJECT_STATUSES,
    RESTART_STATUSES,
    ImuPipeline,
    SampleStatus,
)
from ..settings import INTEGRATOR_PARAMS, NODE_NAME, IntegratorSettings, validate
from .diagnostics import Window, level_and_text
from .parameters import current_values, declare_table, start_parameter_services
from .signals import StopRequested, StopSignals
from .spin import spin

_has_q = msgcodec.has_orientation   # one rule for both paths and the replay's batches
_frame_ok = msgcodec.frame_accepted  # the same for the frame id

#: Odometry covariance convention: the position / velocity variances of the pipeline's
#: covariance model on the x, y, z diagonal; the orientation block from
#: core.noise_model.orientation_covariance (the IMU's, or the estimated attitude's); the
#: angular-rate entries -1 ("unknown", as REP-145 marks a missing orientation); other
#: off-diagonal entries 0.
UNKNOWN = -1.0
#: Distinct (orientation covariance, source) pairs whose rotation block is kept (a driver
#: publishes one covariance, or a few; the cache is emptied when it would grow beyond this).
_ROT_CACHE_SIZE = 64

OUTPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.RELIABLE)

_NS = 1_000_000_000
_REASONS = {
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


def _covariance36(variance: float, rotation9: Sequence[float] | None = None) -> list[float]:
    """A 6 x 6 covariance: ``variance`` on the x, y, z diagonal, then the rotation block.

    ``rotation9`` row-major (None: -1, unknown, on its diagonal); 0 elsewhere.
    """
    c = [0.0] * 36
    for i, j in enumerate(msgcodec.ODOMETRY_DIAGONAL):
        c[j] = variance if i < 3 else UNKNOWN
    if rotation9 is not None:
        for j, v in zip(msgcodec.ODOMETRY_ROTATION_BLOCK, rotation9, strict=True):
            c[j] = v
    return c


class IntegratorNode(Node):
    """The live node: one :class:`ImuPipeline`, thin message adapters around it."""

    def __init__(self, **kwargs: Any) -> None:
        # parameter services with queues of parameter_queue_depth (rclpy's are 1000 deep)
        super().__init__(NODE_NAME, start_parameter_services=False, **kwargs)
        if not jit_cache.is_warm('node'):       # say what a silent 20 s would be, first
            self.get_logger().info(jit_cache.cold_start_note())
        values = declare_table(self, INTEGRATOR_PARAMS)
        self._cfg: IntegratorSettings = validate(values)  # ConfigError: bad --ros-args values
        start_parameter_services(self, self._cfg.parameter_queue_depth)
        self._pipeline = ImuPipeline(self._cfg.pipeline)
        # compile (or load from numba's cache) the per-sample kernel now, so that the first
        # IMU message is not held up by the JIT
        jit_cache.warm_node(self._cfg.pipeline)
        self._pending: IntegratorSettings | None = None
        # the pose covariance's rotation block per (message covariance, used the message)
        self._rot_cache: dict[tuple[tuple[float, ...], bool], list[float]] = {}
        self._rot9: list[float] = [UNKNOWN, 0.0, 0.0, 0.0, UNKNOWN, 0.0, 0.0, 0.0, UNKNOWN]
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._post_set_parameters)
        self.fast_path: bool = self._cfg.fast_path

        # Outputs are volatile: a topic nobody subscribes to is not encoded or published
        # (each raw publish costs ~7 us of CPU in rmw_fastrtps even without readers). The
        # matched counts come from the publishers' matched events, refreshed by a timer.
        self._matched = [0, 0, 0, 0]
        self._pub_odom, self._pub_vel, self._pub_pos, self._pub_acc = (
            self.create_publisher(t, name, OUTPUT_QOS, event_callbacks=PublisherEventCallbacks(
                matched=self._matched_callback(i)))
            for i, (t, name) in enumerate(((Odometry, 'integrator/odometry'),
                                           (Vector3Stamped, 'integrator/velocity'),
                                           (PointStamped, 'integrator/position'),
                                           (Vector3Stamped, 'integrator/acceleration'))))
        self._want = (False, False, False, False)
        self._refresh_matched()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)   # runs with use_sim_time too
        self._matched_timer = self.create_timer(0.25, self._refresh_matched, clock=self._steady)
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', OUTPUT_QOS)
        self._build_encoders()
        in_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST,
                            depth=self._cfg.imu_queue_depth,
                            reliability=qos_profile_sensor_data.reliability,
                            durability=qos_profile_sensor_data.durability)
        # Both paths take the serialized message: rclpy's typed take drops a buffer it
        # cannot deserialise inside rmw_take, without an error, a log line or a message-lost
        # event, so the plain path deserialises it itself (_on_imu_cdr) and counts failures.
        self._sub = self.create_subscription(
            Imu, 'imu/data', self._on_imu_raw if self.fast_path else self._on_imu_cdr, in_qos,
            raw=True, event_callbacks=SubscriptionEventCallbacks(
                message_lost=self._on_message_lost))
        # Requests beyond the depth of the service's queues are dropped by the middleware
        # (KEEP_LAST): a burst of more than reset_queue_depth calls loses the excess.
        reset_qos = QoSProfile(history=qos_profile_services_default.history,
                               depth=self._cfg.reset_queue_depth,
                               reliability=qos_profile_services_default.reliability,
                               durability=qos_profile_services_default.durability)
        self._srv = self.create_service(Trigger, 'integrator/reset', self._on_reset,
                                        qos_profile=reset_qos)

        # diagnostics bookkeeping (cheap integer updates in the hot path)
        self._received = 0
        self._published = 0
        self._decode_errors = 0
        self._internal_errors = 0
        self._lost = 0
        self._totals_at_period = (0, 0, 0)    # decode errors, internal errors, lost
        self._period_received = 0
        self._period_max_gap_ns = 0
        self._last_rx_stamp = 0
        self._period_start = time.monotonic()
        self._counts_at_period = self._pipeline.counters()
        self._log_last: dict[str, float] = {}
        self._log_suppressed: dict[str, int] = {}
        self._diag_timer = self.create_timer(self._cfg.diagnostics_period_s, self._on_diag,
                                             clock=self._steady)
        pc = self._cfg.pipeline
        self.get_logger().info(
            f'integrating imu/data ({"raw + msgcodec" if self.fast_path else "deserialised"}),'
            f' world_frame={pc.world_frame}, epsilon={pc.params.epsilon}, '
            f'alpha3={pc.params.alpha3}, method={pc.method}')

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params: Sequence[Parameter]) -> SetParametersResult:
        """Validate a change of table parameters as a whole (combinations included)."""
        changes = {p.name: (list(p.value) if isinstance(p.value, (list, tuple)) or
                            type(p.value).__name__ == 'array' else p.value)
                   for p in params if p.name in INTEGRATOR_PARAMS}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            cfg = validate(changes, base=current_values(self, INTEGRATOR_PARAMS))
        except ConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
        self._pending = cfg
        return SetParametersResult(successful=True)

    def _post_set_parameters(self, params: Sequence[Parameter]) -> None:
        cfg, self._pending = self._pending, None
        if cfg is None:
            return
        restarted = self._pipeline.configure(cfg.pipeline)
        old, self._cfg = self._cfg, cfg
        self._rot_cache.clear()     # orientation_source / tilt_sigma may have changed
        if (old.odom_frame, old.base_frame) != (cfg.odom_frame, cfg.base_frame):
            self._build_encoders()
        self._update_want()
        if old.diagnostics_period_s != cfg.diagnostics_period_s:
            self._diag_timer.cancel()
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(cfg.diagnostics_period_s, self._on_diag,
                                             clock=self._steady)
        names = ', '.join(f'{p.name}={p.value!r}' for p in params)
        self.get_logger().info(f'parameters set: {names}'
                               + ('; estimate restarted' if restarted else '; state kept'))

    def _matched_callback(self, index: int) -> Any:
        def on_matched(info: QoSPublisherMatchedInfo) -> None:
            self._matched[index] = info.current_count
            self._update_want()
        return on_matched

    def _refresh_matched(self) -> None:
        pubs = (self._pub_odom, self._pub_vel, self._pub_pos, self._pub_acc)
        self._matched = [p.get_subscription_count() for p in pubs]
        self._update_want()

    def _update_want(self) -> None:
        odom = self._cfg.publish_odometry
        vec = self._cfg.publish_vectors
        m = self._matched
        self._want = (odom and m[0] > 0, vec and m[1] > 0, vec and m[2] > 0, vec and m[3] > 0)

    def _build_encoders(self) -> None:
        odom, base = self._cfg.odom_frame, self._cfg.base_frame
        self._enc_odom = msgcodec.OdometryEncoder(odom, base)
        self._enc_vec = msgcodec.Vector3StampedEncoder(odom)
        self._enc_point = msgcodec.PointStampedEncoder(odom)

    # ------------------------------------------------------------------ input
    def _on_imu_raw(self, buf: bytes) -> None:
        try:
            m = msgcodec.decode_imu(buf)
        except InputError as err:
            self._decode_errors += 1
            self._log_throttled('decode', f'undecodable Imu message dropped: {err}')
            return
        q = m.orientation_xyzw
        a = m.linear_acceleration
        w = m.angular_velocity
        try:
            self._handle(m.stamp_ns, m.frame_id, a[0], a[1], a[2], q[0], q[1], q[2], q[3],
                         _has_q(m.orientation_covariance[0], *q), w[0], w[1], w[2],
                         m.orientation_covariance)
        except Exception:  # noqa: BLE001 - a live node must survive; counted and logged
            self._internal_error()

    def _on_imu_cdr(self, buf: bytes) -> None:
        """Plain path: rclpy's deserialiser, then :meth:`_on_imu` (failures counted)."""
        try:
            msg = deserialize_message(buf, Imu)
        except Exception as err:  # noqa: BLE001 - rclpy raises RMWError (a RuntimeError)
            self._decode_errors += 1
            self._log_throttled('decode', f'undecodable Imu message dropped: {err}')
            return
        self._on_imu(msg)

    def _on_message_lost(self, info: QoSMessageLostInfo) -> None:
        # rmw_fastrtps (Jazzy) hands on Fast DDS's int32 counts as size_t, and they jump by
        # +-2^31 at times (seen in bench/fuzz_node.py campaigns); modulo 2^31 they agree
        self._lost = int(info.total_count) % 2**31
        self._log_throttled('lost', f'Imu messages lost in the middleware: {self._lost} in '
                            'total')

    def _on_imu(self, msg: Imu) -> None:
        st = msg.header.stamp
        q = msg.orientation
        a = msg.linear_acceleration
        w = msg.angular_velocity
        try:
            oc = msg.orientation_covariance
            self._handle(st.sec * _NS + st.nanosec, msg.header.frame_id, a.x, a.y, a.z,
                         q.x, q.y, q.z, q.w, _has_q(oc[0], q.x, q.y, q.z, q.w),
                         w.x, w.y, w.z, tuple(oc.tolist()))
        except Exception:  # noqa: BLE001 - a live node must survive; counted and logged
            self._internal_error()

    def _internal_error(self) -> None:
        import traceback

        self._internal_errors += 1
        self._log_throttled('internal', 'internal error while handling an Imu message '
                            f'(please report):\n{traceback.format_exc()}', 'error')

    def _handle(self, stamp_ns: int, frame_id: str, ax: float, ay: float, az: float,
                qx: float, qy: float, qz: float, qw: float, has_q: bool,
                wx: float = 0.0, wy: float = 0.0, wz: float = 0.0,
                orientation_cov: tuple[float, ...] = (0.0,) * 9) -> None:
        self._received += 1
        self._period_received += 1
        if self._last_rx_stamp:
            gap = stamp_ns - self._last_rx_stamp
            if gap > self._period_max_gap_ns:
                self._period_max_gap_ns = gap
        self._last_rx_stamp = stamp_ns
        # the one frame rule of both paths and the replay (a frame id over
        # msgcodec.MAX_FRAME_ID_BYTES is refused even with imu_frame='')
        status = self._pipeline.process_one(
            stamp_ns, ax, ay, az, qx, qy, qz, qw, has_q,
            _frame_ok(frame_id, self._cfg.pipeline.imu_frame), wx, wy, wz)
        # set membership of the int code: SampleStatus.is_estimate etc. without building
        # an enum member per message
        if status in ESTIMATE_STATUSES:
            if self._want[0]:
                self._rot9 = self._rotation_block(orientation_cov, has_q)
            self._publish(stamp_ns)
            if status in RESTART_STATUSES:
                self._log_restart(SampleStatus(status), stamp_ns)
        elif status in REJECT_STATUSES:
            self._log_rejected(SampleStatus(status), stamp_ns, frame_id)

    # ------------------------------------------------------------------ output
    def _rotation_block(self, cov: tuple[float, ...], has_q: bool) -> list[float]:
        """The pose covariance's rotation block (core.noise_model.orientation_covariance).

        The message's orientation is used when it has one and orientation_source is not
        'estimate' (the pipeline's rule); cached per distinct (covariance, used) pair.
        """
        pc = self._cfg.pipeline
        key = (cov, bool(pc.uses_message_orientation(has_q)))
        rot = self._rot_cache.get(key)
        if rot is None:
            if len(self._rot_cache) >= _ROT_CACHE_SIZE:
                self._rot_cache.clear()
            rot = orientation_covariance(cov, key[1], pc.noise.tilt_sigma_rad)[0].tolist()
            self._rot_cache[key] = rot
        return rot

    def _publish(self, stamp_ns: int) -> None:
        p = self._pipeline
        o = p.outputs.tolist()   # state (3 x 3), orientation, body velocity, variances
        pos = (o[0], o[3], o[6])
        w_odom, w_vel, w_pos, w_acc = self._want
        if self.fast_path:
            if w_odom:
                pv, vv = o[16], o[17]
                self._pub_odom.publish(self._enc_odom.encode_blocks(
                    stamp_ns, pos, o[9:13], (pv, pv, pv), self._rot9, o[13:16],
                    (0.0, 0.0, 0.0), (vv, vv, vv, UNKNOWN, UNKNOWN, UNKNOWN)))
            if w_vel:
                self._pub_vel.publish(self._enc_vec.encode(stamp_ns, (o[1], o[4], o[7])))
            if w_pos:
                self._pub_pos.publish(self._enc_point.encode(stamp_ns, pos))
            if w_acc:
                self._pub_acc.publish(self._enc_vec.encode(stamp_ns, (o[2], o[5], o[8])))
        else:
            cfg = self._cfg
            sec, nsec = divmod(stamp_ns, _NS)
            if w_odom:
                m = Odometry()
                m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
                m.header.frame_id = cfg.odom_frame
                m.child_frame_id = cfg.base_frame
                pp = m.pose.pose.position
                pp.x, pp.y, pp.z = pos
                qq = m.pose.pose.orientation
                qq.x, qq.y, qq.z, qq.w = p.orientation.tolist()
                m.pose.covariance = _covariance36(p.position_variance, self._rot9)
                tl = m.twist.twist.linear
                tl.x, tl.y, tl.z = p.velocity_body.tolist()
                m.twist.covariance = _covariance36(p.velocity_variance)
                self._pub_odom.publish(m)
            for want, pub, cls, col in ((w_vel, self._pub_vel, Vector3Stamped, 1),
                                        (w_pos, self._pub_pos, PointStamped, 0),
                                        (w_acc, self._pub_acc, Vector3Stamped, 2)):
                if not want:
                    continue
                m = cls()
                m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
                m.header.frame_id = cfg.odom_frame
                v = m.vector if cls is Vector3Stamped else m.point
                v.x, v.y, v.z = o[col], o[3 + col], o[6 + col]
                pub.publish(m)
        self._published += 1

    # ------------------------------------------------------------------ reset service
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self._pipeline.reset()
        self._last_rx_stamp = 0
        self._log_throttled('reset', 'reset requested (integrator/reset): estimate restarted',
                            'info')
        response.success = True
        response.message = ('estimate restarted: the next accepted sample starts from the '
                            'initial state')
        return response

    # ------------------------------------------------------------------ logging
    def _log_throttled(self, key: str, text: str, level: str = 'warn') -> None:
        now = time.monotonic()
        last = self._log_last.get(key)
        if last is not None and now - last < self._cfg.log_throttle_s:
            self._log_suppressed[key] = self._log_suppressed.get(key, 0) + 1
            return
        more = self._log_suppressed.pop(key, 0)
        self._log_last[key] = now
        if more:
            text += f' ({more} more since the last report)'
        # rclpy binds one severity to each call site: one call per level
        if level == 'error':
            self.get_logger().error(text)
        elif level == 'info':
            self.get_logger().info(text)
        else:
            self.get_logger().warning(text)

    def _log_rejected(self, status: SampleStatus, stamp_ns: int, frame_id: str | None) -> None:
        extra = ''
        if status == SampleStatus.REJECT_FRAME and frame_id is None:
            # the fast path's decoder does not decode an absurd frame id at all
            extra = f', frame_id longer than {msgcodec.MAX_FRAME_ID_BYTES} bytes'
        elif status == SampleStatus.REJECT_FRAME:   # a hostile frame id may be megabytes long
            extra = f', frame_id {frame_id[:64]!r}' + (
                f'... ({len(frame_id)} characters)' if len(frame_id) > 64 else '')
        level = 'error' if status == SampleStatus.REJECT_NO_ORIENTATION else 'warn'
        self._log_throttled(status.name, f'Imu message rejected ({_REASONS[status]}): '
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
        self._log_throttled(status.name, f'estimate restarted at stamp {stamp_ns} ns: {why}')

    # ------------------------------------------------------------------ diagnostics
    def diagnostic_status(self) -> DiagnosticStatus:
        """The node's ``DiagnosticStatus``; level and text follow the period since the last call.

        Rejections, undecodable and lost messages, internal errors and restarts count in the
        window since the previous status (one ``diagnostics_period``); the values keep the
        totals since start.
        """
        now = time.monotonic()
        elapsed = max(now - self._period_start, 1e-9)
        counts = self._pipeline.counters()
        delta = {k: v - self._counts_at_period.get(k, 0) for k, v in counts.items()}
        totals = (self._decode_errors, self._internal_errors, self._lost)
        undecodable, internal, lost = (
            max(a - b, 0) for a, b in zip(totals, self._totals_at_period, strict=True))
        window = Window(elapsed, self._period_received, delta, undecodable, internal, lost,
                        self._pipeline.last_bias_refusal)
        level, text = level_and_text(window)
        rate = self._period_received / elapsed
        cfg = self._cfg.pipeline
        values: list[tuple[str, str]] = [
            ('input rate [Hz]', f'{rate:.3f}'),
            ('messages received', str(self._received)),
            ('messages published', str(self._published)),
            ('undecodable messages', str(self._decode_errors)),
            ('messages lost (middleware)', str(self._lost)),
            ('rejected in period', str(window.rejected)),
            ('internal errors', str(self._internal_errors)),
            ('max stamp gap in period [s]', f'{self._period_max_gap_ns * 1e-9:.6f}'),
            ('mode', self._pipeline.mode),
            ('integrating', str(self._pipeline.integrating)),
            ('world_frame', cfg.world_frame),
        ]
        values += [(f'rejected: {s.name.lower()[7:]}', str(counts[s.name.lower()]))
                   for s in SampleStatus if s.is_reject]
        values += [(k.replace('_', ' '), str(counts[k])) for k in (
            'gap_restarts', 'time_jump_restarts', 'nonfinite_restarts', 'external_resets',
            'zero_velocity_updates', 'bias_accepted', 'bias_refused', 'bias_refused_large',
            'bias_refused_noisy')]
        x = self._pipeline.state
        for i, axis in enumerate('xyz'):
            values.append((f'position {axis} [m]', f'{x[i, 0]:.6g}'))
            values.append((f'velocity {axis} [m/s]', f'{x[i, 1]:.6g}'))
        pipe = self._pipeline
        b = pipe.bias_estimate
        values += [('stillness', ('still' if pipe.still else 'moving') if cfg.stillness
                    else 'off'),
                   ('bias estimate (sensor frame) [m/s^2]',
                    'none' if b is None else ', '.join(f'{v:.5g}' for v in b)),
                   ('bias status', pipe.bias_status),
                   ('last bias refusal', pipe.last_bias_refusal or 'none'),
                   ('position sigma [m]', f'{pipe.position_variance ** 0.5:.4g}'),
                   ('velocity sigma [m/s]', f'{pipe.velocity_variance ** 0.5:.4g}')]
        self._period_start = now
        self._period_received = 0
        self._period_max_gap_ns = 0
        self._counts_at_period = counts
        self._totals_at_period = totals
        return DiagnosticStatus(level=level, name=f'{self.get_name()}: IMU integrator',
                                message=text, hardware_id=cfg.imu_frame or 'imu',
                                values=[KeyValue(key=k, value=v) for k, v in values])

    def _on_diag(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.diagnostic_status()]
        self._pub_diag.publish(msg)


def usage() -> str:
    """Help text: interfaces and every parameter with unit, range and default."""
    return INTEGRATOR_PARAMS.usage([
        'usage: integrator_node [-h] [--ros-args -p NAME:=VALUE ... '
        '--params-file FILE -r imu/data:=TOPIC]', '',
        'IMU in (imu/data, sensor_msgs/Imu), velocity and position out:',
        '  integrator/odometry (nav_msgs/Odometry), integrator/velocity, '
        'integrator/acceleration', '  (geometry_msgs/Vector3Stamped), integrator/position '
        '(geometry_msgs/PointStamped),', '  /diagnostics; service integrator/reset '
        '(std_srvs/Trigger).', '', 'parameters:'])


def main(args: list[str] | None = None, stop: StopSignals | None = None) -> int:
    """Run the node (Jazzy idiom); SIGINT or SIGTERM at any moment ends it with status 0.

    ``stop``: the handler the console entry point (:mod:`.entry`) installed before the
    imports; without one it is installed here, first.  rclpy installs none of its own.
    """
    stop = StopSignals.install() if stop is None else stop
    node: IntegratorNode | None = None
    code = 0
    try:
        try:
            argv = sys.argv if args is None else args
            user = argv[1:argv.index('--ros-args')] if '--ros-args' in argv else argv[1:]
            if '-h' in user or '--help' in user:
                print(usage())
                return 0
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
            node = IntegratorNode()
            spin(node, events=node.fast_path, stop=stop)
        finally:
            stop.disarm()       # the cleanup is not interrupted: a signal is remembered
    except (StopRequested, KeyboardInterrupt, ExternalShutdownException):
        pass
    except ConfigError as err:
        print(f'integrator_node: invalid parameters: {err}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
