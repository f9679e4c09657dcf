"""integrator_node's estimate outputs: the four publishers, their encoders, one estimate each.

``integrator/odometry`` (``nav_msgs/Odometry``), ``integrator/velocity``,
``integrator/position``, ``integrator/acceleration``: reliable, depth 10, stamped with the
IMU message's stamp, frame ``odom_frame``. A topic nobody subscribes to is neither encoded
nor published (each raw publish costs ~7 us of CPU in rmw_fastrtps even without readers);
the matched counts come from the publishers' matched events, refreshed by a timer.

Fast path: the msgcodec template encoders and ``publish(bytes)``; plain path: message
objects. Both publish the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from geometry_msgs.msg import PointStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock
from rclpy.event_handler import PublisherEventCallbacks, QoSPublisherMatchedInfo
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from .. import msgcodec
from ..core.aiding.observer import OUT
from ..core.aiding.pipeline import AidedPipeline
from ..core.estimation.noise_model import orientation_covariance
from ..core.estimation.pipeline import ImuPipeline
from ..settings import IntegratorSettings

#: Odometry covariance convention: the position / velocity variances of the covariance
#: model on the x, y, z diagonal; the orientation block from
#: core.noise_model.orientation_covariance (the IMU's, or the estimated attitude's); the
#: angular-rate entries -1 ("unknown", as REP-145 marks a missing orientation); other
#: off-diagonal entries 0.
UNKNOWN = -1.0
#: Distinct (orientation covariance, source) pairs whose rotation block is kept (a driver
#: publishes one covariance, or a few; the cache is emptied when it would grow beyond this).
_ROT_CACHE_SIZE = 64
_NS = 1_000_000_000

OUTPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.RELIABLE)
TOPICS = ((Odometry, 'integrator/odometry'), (Vector3Stamped, 'integrator/velocity'),
          (PointStamped, 'integrator/position'), (Vector3Stamped, 'integrator/acceleration'))


_P, _V, _A = OUT.P, OUT.V, OUT.A3
_PVAR, _VVAR = OUT.PVAR, OUT.VVAR


def attitude_in_use(qx: float, qy: float, qz: float, qw: float, psi_rad: float | None
                    ) -> tuple[tuple[float, ...], tuple[float, float, float, float]]:
    """Body -> world rotation (row-major 9) and quaternion of the aided estimate.

    The pipeline's orientation (x, y, z, w; the rotation of ``core.frames.rotation_matrix``)
    turned about the world z axis by the heading offset ``psi_rad`` (None: an absolute
    attitude, not turned): ``Rz(psi) R(q)``, the rotation ``AidedPipeline`` fuses body
    velocities with, and the quaternion ``qz(psi) * q``.
    """
    r = (1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qz * qw), 2.0 * (qx * qz + qy * qw),
         2.0 * (qx * qy + qz * qw), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qx * qw),
         2.0 * (qx * qz - qy * qw), 2.0 * (qy * qz + qx * qw), 1.0 - 2.0 * (qx * qx + qy * qy))
    if psi_rad is None:
        return r, (qx, qy, qz, qw)
    c, s = math.cos(psi_rad), math.sin(psi_rad)
    r = (c * r[0] - s * r[3], c * r[1] - s * r[4], c * r[2] - s * r[5],
         s * r[0] + c * r[3], s * r[1] + c * r[4], s * r[2] + c * r[5], r[6], r[7], r[8])
    ch, sh = math.cos(0.5 * psi_rad), math.sin(0.5 * psi_rad)
    return r, (ch * qx - sh * qy, ch * qy + sh * qx, ch * qz + sh * qw, ch * qw - sh * qz)


def body_velocity(qx: float, qy: float, qz: float, qw: float, psi_rad: float,
                  v: Sequence[float]) -> tuple[float, float, float]:
    """The world velocity ``v`` in the body frame of the attitude in use: ``(Rz(psi) R(q))^T v``.

    The same operations, in the same order, as the replay's aided stage (``v`` turned by
    ``-psi`` about z, then ``core.frames.rotate(q, ., inverse=True)`` with ``q`` normalised
    first), so that the node's twist has the replay's bits.
    """
    c, s = math.cos(-psi_rad), math.sin(-psi_rad)
    v0, v1, fz = v
    fx, fy = c * v0 - s * v1, s * v0 + c * v1
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    qx, qy, qz, qw = -(qx / n), -(qy / n), -(qz / n), qw / n
    tx = 2.0 * (qy * fz - qz * fy)
    ty = 2.0 * (qz * fx - qx * fz)
    tz = 2.0 * (qx * fy - qy * fx)
    return (fx + qw * tx + (qy * tz - qz * ty), fy + qw * ty + (qz * tx - qx * tz),
            fz + qw * tz + (qx * ty - qy * tx))


def body_variances(r: Sequence[float], var: Sequence[float]) -> tuple[float, float, float]:
    """The diagonal of ``R^T diag(var) R``: world per-axis variances in the body frame.

    ``r`` row-major body -> world; the off-diagonal terms are not published (the node's
    twist covariance carries the linear diagonal only).
    """
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = r
    s0, s1, s2 = var
    return (r0 * r0 * s0 + r3 * r3 * s1 + r6 * r6 * s2,
            r1 * r1 * s0 + r4 * r4 * s1 + r7 * r7 * s2,
            r2 * r2 * s0 + r5 * r5 * s1 + r8 * r8 * s2)


def covariance36(variance3: Sequence[float],
                 rotation9: Sequence[float] | None = None) -> list[float]:
    """A 6 x 6 covariance: ``variance3`` on the x, y, z diagonal, then the rotation block.

    ``rotation9`` row-major (None: -1, unknown, on its diagonal); 0 elsewhere.
    """
    c = [0.0] * 36
    for i, j in enumerate(msgcodec.ODOMETRY_DIAGONAL):
        c[j] = variance3[i] if i < 3 else UNKNOWN
    if rotation9 is not None:
        for j, v in zip(msgcodec.ODOMETRY_ROTATION_BLOCK, rotation9, strict=True):
            c[j] = v
    return c


class Outputs:
    """The estimate publishers of one node and the publishing of one IMU-only estimate."""

    def __init__(self, node: Node, cfg: IntegratorSettings, pipeline: ImuPipeline,
                 steady: Clock, aided: AidedPipeline | None = None) -> None:
        self._node = node
        self._cfg = cfg
        self._pipeline = pipeline
        self._aided = aided
        self.fast_path = cfg.fast_path
        self.published = 0
        self._matched = [0, 0, 0, 0]
        self._pubs = [node.create_publisher(t, name, OUTPUT_QOS,
                                            event_callbacks=PublisherEventCallbacks(
                                                matched=self._matched_callback(i)))
                      for i, (t, name) in enumerate(TOPICS)]
        self._pub_odom, self._pub_vel, self._pub_pos, self._pub_acc = self._pubs
        #: (odometry, velocity, position, acceleration): encode and publish this topic
        self.want = (False, False, False, False)
        # the pose covariance's rotation block per (message covariance, used the message)
        self._rot_cache: dict[tuple[tuple[float, ...], bool], list[float]] = {}
        self._rot9: list[float] = [UNKNOWN, 0.0, 0.0, 0.0, UNKNOWN, 0.0, 0.0, 0.0, UNKNOWN]
        self.refresh_matched()
        self._timer = node.create_timer(0.25, self.refresh_matched, clock=steady)
        self._build_encoders()

    # ------------------------------------------------------------------ configuration
    def configure(self, cfg: IntegratorSettings) -> None:
        """A new parameter set: encoders (frames), wanted topics, rotation blocks."""
        old, self._cfg = self._cfg, cfg
        self._rot_cache.clear()     # orientation_source / tilt_sigma may have changed
        if (old.odom_frame, old.base_frame) != (cfg.odom_frame, cfg.base_frame):
            self._build_encoders()
        self._update_want()

    def _matched_callback(self, index: int) -> Any:
        def on_matched(info: QoSPublisherMatchedInfo) -> None:
            self._matched[index] = info.current_count
            self._update_want()
        return on_matched

    def refresh_matched(self) -> None:
        """Matched subscriptions of every output (the timer's and the events' refresh)."""
        self._matched = [p.get_subscription_count() for p in self._pubs]
        self._update_want()

    def _update_want(self) -> None:
        odom = self._cfg.publish_odometry
        vec = self._cfg.publish_vectors
        m = self._matched
        self.want = (odom and m[0] > 0, vec and m[1] > 0, vec and m[2] > 0, vec and m[3] > 0)

    def _build_encoders(self) -> None:
        odom, base = self._cfg.odom_frame, self._cfg.base_frame
        self._enc_odom = msgcodec.OdometryEncoder(odom, base)
        self._enc_vec = msgcodec.Vector3StampedEncoder(odom)
        self._enc_point = msgcodec.PointStampedEncoder(odom)

    def rotation_block(self, cov: tuple[float, ...], has_q: bool) -> list[float]:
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

    # ------------------------------------------------------------------ publishing
    def publish(self, stamp_ns: int, orientation_cov: tuple[float, ...], has_q: bool) -> None:
        """Publish the IMU pipeline's estimate after the sample stamped ``stamp_ns``."""
        if self.want[0]:
            self._rot9 = self.rotation_block(orientation_cov, has_q)
        p = self._pipeline
        o = p.outputs.tolist()   # state (3 x 3), orientation, body velocity, variances
        pos = (o[0], o[3], o[6])
        w_odom, w_vel, w_pos, w_acc = self.want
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
            if w_odom:
                pv, vv = p.position_variance, p.velocity_variance
                self._publish_odometry_msg(stamp_ns, pos, p.orientation.tolist(),
                                           (pv, pv, pv), p.velocity_body.tolist(),
                                           (vv, vv, vv))
            self._publish_vector_msgs(stamp_ns, (o[1], o[4], o[7]), pos, (o[2], o[5], o[8]))
        self.published += 1

    def publish_aided(self, stamp_ns: int, orientation_cov: tuple[float, ...],
                      has_q: bool) -> None:
        """Publish the aided observer's estimate after the sample stamped ``stamp_ns``.

        Position, velocity and x3 are the observer's (world frame); the odometry's
        orientation and the body frame of its twist are the attitude in use
        (:func:`attitude_in_use`), its covariances the observer's per-axis variances.
        """
        aided = self._aided
        o = aided.observer.outputs.tolist()  # type: ignore[union-attr]
        pos, vel, acc = o[_P:_P + 3], o[_V:_V + 3], o[_A:_A + 3]
        w_odom = self.want[0]
        if w_odom:
            self._rot9 = self.rotation_block(orientation_cov, has_q)
            p = self._pipeline
            turned = p.mode == 'estimated'      # AidedPipeline's rule: no absolute yaw
            psi = aided.heading.psi if turned else 0.0  # type: ignore[union-attr]
            q0 = p.orientation.tolist()
            r, q = attitude_in_use(*q0, psi if turned else None)
            pvar = o[_PVAR:_PVAR + 3]
            vb = body_velocity(*q0, psi, vel)
            vvb = body_variances(r, o[_VVAR:_VVAR + 3])
            if self.fast_path:
                self._pub_odom.publish(self._enc_odom.encode_blocks(
                    stamp_ns, pos, q, pvar, self._rot9, vb, (0.0, 0.0, 0.0),
                    (*vvb, UNKNOWN, UNKNOWN, UNKNOWN)))
            else:
                self._publish_odometry_msg(stamp_ns, pos, q, pvar, vb, vvb)
        if self.fast_path:
            _, w_vel, w_pos, w_acc = self.want
            if w_vel:
                self._pub_vel.publish(self._enc_vec.encode(stamp_ns, vel))
            if w_pos:
                self._pub_pos.publish(self._enc_point.encode(stamp_ns, pos))
            if w_acc:
                self._pub_acc.publish(self._enc_vec.encode(stamp_ns, acc))
        else:
            self._publish_vector_msgs(stamp_ns, vel, pos, acc)
        self.published += 1

    def _publish_odometry_msg(self, stamp_ns: int, pos: Sequence[float],
                              q: Sequence[float], pvar: Sequence[float],
                              v_body: Sequence[float], vvar: Sequence[float]) -> None:
        cfg = self._cfg
        m = Odometry()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, _NS)
        m.header.frame_id = cfg.odom_frame
        m.child_frame_id = cfg.base_frame
        pp = m.pose.pose.position
        pp.x, pp.y, pp.z = pos
        qq = m.pose.pose.orientation
        qq.x, qq.y, qq.z, qq.w = q
        m.pose.covariance = covariance36(pvar, self._rot9)
        tl = m.twist.twist.linear
        tl.x, tl.y, tl.z = v_body
        m.twist.covariance = covariance36(vvar)
        self._pub_odom.publish(m)

    def _publish_vector_msgs(self, stamp_ns: int, vel: Sequence[float], pos: Sequence[float],
                             acc: Sequence[float]) -> None:
        _, w_vel, w_pos, w_acc = self.want
        sec, nsec = divmod(stamp_ns, _NS)
        frame = self._cfg.odom_frame
        for want, pub, cls, xyz in ((w_vel, self._pub_vel, Vector3Stamped, vel),
                                    (w_pos, self._pub_pos, PointStamped, pos),
                                    (w_acc, self._pub_acc, Vector3Stamped, acc)):
            if not want:
                continue
            m = cls()
            m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
            m.header.frame_id = frame
            v = m.vector if cls is Vector3Stamped else m.point
            v.x, v.y, v.z = xyz
            pub.publish(m)
