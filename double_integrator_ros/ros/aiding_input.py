"""integrator_node's reference inputs (aided navigation): messages -> rows -> the pipeline.

One raw subscription per configured source (``gnss_topic``, ``gnss_velocity_topic``,
``baro_topic``, ``odometry_topic``, ``pose_topic``; ``qos_profile_sensor_data``). Each
message is decoded (fast path: :mod:`double_integrator_ros.msgcodec.single`; plain path:
rclpy's deserialiser, the message object adapted to the same named tuple), checked,
converted by the run's converters (``AidingSettings.converters()``: one stateful set per
run, rebuilt by the reset service) and queued for
:meth:`~double_integrator_ros.core.aiding.pipeline.AidedPipeline.add`.

Refused (counted per source and class, logged with throttling, nothing queued):

* ``undecodable``: the CDR buffer does not decode;
* ``stamp``: a zero or negative header stamp (the IMU's rule);
* ``frame``: a ``frame_id`` (or odometry ``child_frame_id``) longer than
  :data:`~double_integrator_ros.msgcodec.MAX_FRAME_ID_BYTES` bytes (the IMU's rule,
  :func:`~double_integrator_ros.msgcodec.frame_accepted`), and for the position of an
  odometry (``odometry_use`` position / both) or a pose a ``header.frame_id`` other than
  ``odom_frame``: a position reference must be in the frame the estimate is published in;
* ``status``: a GNSS fix with ``status.status < 0`` (no fix);
* ``nonfinite``: the converter gave no row and the measured values are NaN/Inf or out of
  range (latitude, longitude, a pressure <= 0);
* ``unmeasured``: the converter gave no row for another reason (no axis measured: negative,
  NaN or huge variances, or the ``*_axes`` parameter);
* ``future``: stamped more than ``aiding_history`` after the newest IMU stamp
  (``AidedPipeline.add``);
* ``stale``: more than :data:`MAX_QUEUED` messages waited for an IMU message (the IMU has
  stopped): the oldest is dropped.

A message whose values are NaN on some axes only gives rows on the others (the
converters' rule, the same in the replay).

Order: the queued messages are added just before the next IMU sample is processed, sorted
by (stamp, source, kind), the order in which the replay's batch conversion
(``SourceConverters.convert``, a stable sort by stamp) fuses rows of equal stamps, so a GNSS
fix and a GNSS velocity of one receiver epoch are fused in the same order whichever
arrived first.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.event_handler import QoSMessageLostInfo, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import FluidPressure, NavSatFix

from .. import msgcodec
from ..core.aiding.measurements import Measurements, SourceId
from ..core.aiding.pipeline import AidedPipeline
from ..core.errors import InputError
from ..settings import IntegratorSettings
from .imu_input import clip_text
from .logs import ThrottledLog

__all__ = ['MAX_QUEUED', 'REFUSALS', 'SOURCES', 'AidingInput', 'SourceCounts']

_NS = 1_000_000_000
#: Messages waiting for the next IMU sample at most (beyond: the oldest is dropped, stale).
MAX_QUEUED = 256
#: Refusal classes of an aiding message: (key, label in the diagnostics text, log reason).
REFUSALS: tuple[tuple[str, str, str], ...] = (
    ('undecodable', 'undecodable', 'undecodable CDR'),
    ('stamp', 'bad stamp', 'zero or negative header stamp'),
    ('frame', 'wrong frame', f'frame id longer than {msgcodec.MAX_FRAME_ID_BYTES} bytes, or a '
     'position reference not in odom_frame'),
    ('status', 'no fix', 'status.status < 0 (no fix)'),
    ('nonfinite', 'non-finite', 'NaN, Inf or out-of-range values'),
    ('unmeasured', 'nothing measured', 'no axis measured (variances, *_axes)'),
    ('future', 'stamp ahead', 'stamped more than aiding_history after the newest IMU stamp'),
    ('stale', 'stale', f'more than {MAX_QUEUED} messages waited for an IMU message'),
)
_REASON = {k: why for k, _, why in REFUSALS}


def _stamp(header: Any) -> int:
    return header.stamp.sec * _NS + header.stamp.nanosec


def _navsatfix(m: NavSatFix) -> msgcodec.NavSatFixMsg:
    return msgcodec.NavSatFixMsg(_stamp(m.header), m.header.frame_id, m.status.status,
                                 m.status.service, m.latitude, m.longitude, m.altitude,
                                 tuple(m.position_covariance.tolist()),
                                 m.position_covariance_type)


def _twist(m: TwistWithCovarianceStamped) -> msgcodec.TwistCovMsg:
    t = m.twist.twist
    return msgcodec.TwistCovMsg(_stamp(m.header), m.header.frame_id,
                                (t.linear.x, t.linear.y, t.linear.z),
                                (t.angular.x, t.angular.y, t.angular.z),
                                tuple(m.twist.covariance.tolist()))


def _pressure(m: FluidPressure) -> msgcodec.FluidPressureMsg:
    return msgcodec.FluidPressureMsg(_stamp(m.header), m.header.frame_id, m.fluid_pressure,
                                     m.variance)


def _pose(m: PoseWithCovarianceStamped) -> msgcodec.PoseCovMsg:
    p = m.pose.pose
    return msgcodec.PoseCovMsg(_stamp(m.header), m.header.frame_id,
                               (p.position.x, p.position.y, p.position.z),
                               (p.orientation.x, p.orientation.y, p.orientation.z,
                                p.orientation.w), tuple(m.pose.covariance.tolist()))


def _odometry(m: Odometry) -> msgcodec.OdometryMsg:
    p = m.pose.pose
    t = m.twist.twist
    return msgcodec.OdometryMsg(_stamp(m.header), m.header.frame_id, m.child_frame_id,
                                (p.position.x, p.position.y, p.position.z),
                                (p.orientation.x, p.orientation.y, p.orientation.z,
                                 p.orientation.w), tuple(m.pose.covariance.tolist()),
                                (t.linear.x, t.linear.y, t.linear.z),
                                (t.angular.x, t.angular.y, t.angular.z),
                                tuple(m.twist.covariance.tolist()))


class Source(NamedTuple):
    """One aiding source: its message type, both decoders and its rows' source id."""

    name: str                                   #: the settings' name (``gnss``, ...)
    msg_type: Any                               #: the rclpy message class
    decode: Callable[[bytes], Any]              #: fast path: msgcodec.single
    adapt: Callable[[Any], Any]                 #: plain path: rclpy message -> named tuple
    source_id: SourceId


#: Every source in the order of ``core.aiding.sources.SOURCE_NAMES``.
SOURCES: dict[str, Source] = {s.name: s for s in (
    Source('gnss', NavSatFix, msgcodec.decode_navsatfix, _navsatfix, SourceId.GNSS),
    Source('gnss_velocity', TwistWithCovarianceStamped, msgcodec.decode_twist_cov_stamped,
           _twist, SourceId.GNSS_VELOCITY),
    Source('baro', FluidPressure, msgcodec.decode_fluid_pressure, _pressure, SourceId.BARO),
    Source('odometry', Odometry, msgcodec.decode_odometry, _odometry, SourceId.ODOMETRY),
    Source('pose', PoseWithCovarianceStamped, msgcodec.decode_pose_cov_stamped, _pose,
           SourceId.POSE))}


@dataclass
class SourceCounts:
    """What one source's subscription saw since start (the diagnostics' totals)."""

    received: int = 0           #: messages decoded
    queued: int = 0             #: messages whose rows went to the pipeline
    lost: int = 0               #: message-lost events of the middleware (total)
    refused: dict[str, int] = field(default_factory=lambda: {k: 0 for k, _, _ in REFUSALS})


def _finite(values: tuple[float, ...]) -> bool:
    return all(math.isfinite(v) for v in values)


class AidingInput:
    """The reference subscriptions of one node and the queue in front of the pipeline."""

    def __init__(self, cfg: IntegratorSettings, aided: AidedPipeline, log: ThrottledLog,
                 internal_error: Callable[[str], None]) -> None:
        self._cfg = cfg
        self._aided = aided
        self._log = log
        self._internal_error = internal_error
        self.enabled: tuple[str, ...] = cfg.aiding.topics.enabled
        self.counts = {name: SourceCounts() for name in self.enabled}
        self._converters = cfg.aiding.converters()
        #: stamp of the first IMU sample since start or reset (the diagnostics' origin)
        self.start_ns: int | None = None
        self._queue: list[tuple[int, int, int, int, str, Measurements]] = []
        self._seq = 0
        self._add = aided.add
        self._process_one = aided.process_one
        self._subs: list[Any] = []
        self._position_frame: dict[str, bool] = {
            'odometry': cfg.aiding.odometry.use in ('position', 'both'), 'pose': True}

    def subscribe(self, node: Node) -> None:
        """One raw subscription per configured source (``qos_profile_sensor_data``)."""
        topics = self._cfg.aiding.topics.as_dict()
        for name in self.enabled:
            src = SOURCES[name]
            cb = self._callback(src, self._cfg.fast_path)
            self._subs.append(node.create_subscription(
                src.msg_type, topics[name], cb, qos_profile_sensor_data, raw=True,
                event_callbacks=SubscriptionEventCallbacks(
                    message_lost=self._lost_callback(name))))

    def configure(self, cfg: IntegratorSettings) -> None:
        """A new parameter set (``odom_frame`` of the position frame check)."""
        self._cfg = cfg

    def reset(self) -> None:
        """The reset service: fresh converters (datum, barometer reference), queue emptied."""
        self._converters = self._cfg.aiding.converters()
        self._queue.clear()
        self.start_ns = None

    # ------------------------------------------------------------------ the IMU side
    def process_one(self, stamp_ns: int, ax: float, ay: float, az: float, qx: float,
                    qy: float, qz: float, qw: float, has_orientation: bool, frame_ok: bool,
                    wx: float, wy: float, wz: float) -> int:
        """The IMU callback's core call: queued rows to the pipeline, then the sample."""
        if self._queue:
            self._flush()
        if self.start_ns is None:
            self.start_ns = stamp_ns
        return self._process_one(stamp_ns, ax, ay, az, qx, qy, qz, qw, has_orientation,
                                 frame_ok, wx, wy, wz)

    def _flush(self) -> None:
        queue = sorted(self._queue)     # (stamp, source, kind, arrival): seq is unique
        self._queue.clear()
        for _, _, _, _, name, rows in queue:
            if self._add(rows):
                self._refuse(name, 'future', int(rows.stamp_ns[0]))
            else:
                self.counts[name].queued += 1

    # ------------------------------------------------------------------ callbacks
    def _callback(self, src: Source, fast: bool) -> Callable[[bytes], None]:
        name, decode, adapt, msg_type = src.name, src.decode, src.adapt, src.msg_type

        def on_raw(buf: bytes) -> None:
            try:
                m = decode(buf)
            except InputError as err:
                self._undecodable(name, err)
                return
            self._take(name, m)

        def on_cdr(buf: bytes) -> None:
            try:
                msg = deserialize_message(buf, msg_type)
            except Exception as err:  # noqa: BLE001 - rclpy raises RMWError (a RuntimeError)
                self._undecodable(name, err)
                return
            try:
                m = adapt(msg)
            except Exception:  # noqa: BLE001 - a live node must survive; counted and logged
                self._internal_error(f'a {name} message')
                return
            self._take(name, m)

        return on_raw if fast else on_cdr

    def _lost_callback(self, name: str) -> Callable[[QoSMessageLostInfo], None]:
        def on_lost(info: QoSMessageLostInfo) -> None:
            self.counts[name].lost = int(info.total_count) % 2**31    # see ImuInput
            self._log.log(f'{name}:lost', f'{name} messages lost in the middleware: '
                          f'{self.counts[name].lost} in total')
        return on_lost

    def _undecodable(self, name: str, err: Exception) -> None:
        self.counts[name].refused['undecodable'] += 1
        self._log.log(f'{name}:undecodable', f'undecodable {name} message dropped: {err}')

    def _refuse(self, name: str, why: str, stamp_ns: int, extra: str = '') -> None:
        self.counts[name].refused[why] += 1
        self._log.log(f'{name}:{why}', f'{name} message refused ({_REASON[why]}): stamp '
                      f'{stamp_ns} ns{extra}')

    def _take(self, name: str, m: Any) -> None:
        """One decoded message: checks, conversion, queue (failures counted)."""
        try:
            self._take_checked(name, m)
        except Exception:  # noqa: BLE001 - a live node must survive; counted and logged
            self._internal_error(f'a {name} message')

    def _take_checked(self, name: str, m: Any) -> None:
        c = self.counts[name]
        c.received += 1
        stamp = m.stamp_ns
        if stamp <= 0:
            self._refuse(name, 'stamp', stamp)
            return
        frame = m.frame_id
        want = self._cfg.odom_frame if self._position_frame.get(name) else ''
        if not msgcodec.frame_accepted(frame, want):
            extra = (f', frame_id longer than {msgcodec.MAX_FRAME_ID_BYTES} bytes'
                     if frame is None else f', frame_id {clip_text(frame)}')
            self._refuse(name, 'frame', stamp, extra + (f', odom_frame {want!r}' if want
                                                        else ''))
            return
        if name == 'odometry' and not msgcodec.frame_accepted(m.child_frame_id, ''):
            self._refuse(name, 'frame', stamp, ', child_frame_id longer than '
                         f'{msgcodec.MAX_FRAME_ID_BYTES} bytes')
            return
        out = getattr(self._converters, name).convert(m)
        if not out.used[0]:
            self._refuse(name, self._why_no_row(name, m), stamp)
            return
        rows = out.rows
        if len(self._queue) >= MAX_QUEUED:
            old = self._queue.pop(0)
            self._refuse(old[4], 'stale', old[0])
        self._queue.append((stamp, int(rows.source[0]), int(rows.kind[0]), self._seq, name,
                            rows))
        self._seq += 1

    def _why_no_row(self, name: str, m: Any) -> str:
        """The refusal class of a message the converter gave no row for."""
        if name == 'gnss':
            if m.status < 0:
                return 'status'
            ok = (_finite((m.latitude_deg, m.longitude_deg, m.altitude_m))
                  and abs(m.latitude_deg) <= 90.0 and abs(m.longitude_deg) <= 180.0)
        elif name == 'baro':
            ok = math.isfinite(m.fluid_pressure_pa) and m.fluid_pressure_pa > 0.0
        elif name == 'gnss_velocity':
            ok = _finite(m.linear_velocity_mps)
        elif name == 'odometry':
            use = self._cfg.aiding.odometry.use
            ok = ((use == 'velocity' or _finite(m.position_m))
                  and (use == 'position' or _finite(m.linear_velocity_mps)))
        else:
            ok = _finite(m.position_m)
        return 'unmeasured' if ok else 'nonfinite'
