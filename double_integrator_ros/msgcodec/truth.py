"""Bulk decoders of the ground-truth-like messages a bag may carry next to the IMU.

``nav_msgs/msg/Odometry`` (with its pose and twist covariances),
``geometry_msgs/msg/PoseWithCovarianceStamped``, ``PoseStamped``, ``PointStamped`` (as
:class:`PoseBatch`) and ``Vector3Stamped`` (as :class:`Vector3Batch`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bulk import Messages, bulk_decode
from .cdr import (
    ODOM_DOUBLES,
    ODOMETRY_TYPE,
    POINT_STAMPED_TYPE,
    POSE_COV_DOUBLES,
    POSE_COV_STAMPED_TYPE,
    POSE_STAMPED_TYPE,
    VECTOR3_STAMPED_TYPE,
)


@dataclass(frozen=True, eq=False)
class PoseBatch:
    """Ground-truth-like samples: Odometry, PoseWithCovarianceStamped, PoseStamped, PointStamped.

    ``orientation_xyzw`` is None for PointStamped; the twist fields are None unless the
    messages are Odometry, where they are in ``child_frame_id`` (the body frame) as
    nav_msgs/Odometry defines.  ``pose_covariance`` (Odometry, PoseWithCovarianceStamped)
    and ``twist_covariance`` (Odometry) are the row-major 6x6 matrices as ``(N, 36)``, None
    for the types without them.
    """

    msgtype: str
    stamp_ns: np.ndarray                          # (N,) int64 ns
    position_m: np.ndarray                        # (N, 3) m, in frame_id
    orientation_xyzw: np.ndarray | None           # (N, 4) or None
    linear_velocity_mps: np.ndarray | None        # (N, 3) m/s in child_frame_id, or None
    angular_velocity_rad_s: np.ndarray | None     # (N, 3) rad/s in child_frame_id, or None
    frame_id: str
    child_frame_id: str                           # '' unless Odometry
    frame_ids: tuple[str, ...] = ()
    pose_covariance: np.ndarray | None = None     # (N, 36) (x y z rx ry rz), or None
    twist_covariance: np.ndarray | None = None    # (N, 36) (vx vy vz wx wy wz), or None

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])


@dataclass(frozen=True, eq=False)
class Vector3Batch:
    """Samples of ``geometry_msgs/msg/Vector3Stamped`` (units those of the topic)."""

    stamp_ns: np.ndarray         # (N,) int64 ns
    xyz: np.ndarray              # (N, 3)
    frame_id: str
    frame_ids: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])


def decode_odometry_many(bufs: Messages) -> PoseBatch:
    """Decode many CDR ``nav_msgs/msg/Odometry`` (pose in frame_id, twist in child frame)."""
    fields = {'p': (0, 3), 'q': (3, 4), 'pc': (7, 36), 'v': (43, 3), 'w': (46, 3),
              'tc': (49, 36)}
    b = bulk_decode(bufs, ODOMETRY_TYPE, ODOM_DOUBLES, fields, two_strings=True)
    v = b.values
    return PoseBatch(ODOMETRY_TYPE, b.stamp_ns, v['p'], v['q'], v['v'], v['w'], b.first_frame,
                     b.first_child, b.frame_ids, v['pc'], v['tc'])


def decode_pose_cov_stamped_many(bufs: Messages) -> PoseBatch:
    """Decode many CDR ``geometry_msgs/msg/PoseWithCovarianceStamped``."""
    b = bulk_decode(bufs, POSE_COV_STAMPED_TYPE, POSE_COV_DOUBLES,
                    {'p': (0, 3), 'q': (3, 4), 'pc': (7, 36)})
    return PoseBatch(POSE_COV_STAMPED_TYPE, b.stamp_ns, b.values['p'], b.values['q'], None,
                     None, b.first_frame, '', b.frame_ids, b.values['pc'])


def decode_pose_stamped_many(bufs: Messages) -> PoseBatch:
    """Decode many CDR ``geometry_msgs/msg/PoseStamped``."""
    b = bulk_decode(bufs, POSE_STAMPED_TYPE, 7, {'p': (0, 3), 'q': (3, 4)})
    return PoseBatch(POSE_STAMPED_TYPE, b.stamp_ns, b.values['p'], b.values['q'], None, None,
                     b.first_frame, '', b.frame_ids)


def decode_point_stamped_many(bufs: Messages) -> PoseBatch:
    """Decode many CDR ``geometry_msgs/msg/PointStamped``."""
    b = bulk_decode(bufs, POINT_STAMPED_TYPE, 3, {'p': (0, 3)})
    return PoseBatch(POINT_STAMPED_TYPE, b.stamp_ns, b.values['p'], None, None, None,
                     b.first_frame, '', b.frame_ids)


def decode_vector3_stamped_many(bufs: Messages) -> Vector3Batch:
    """Decode many CDR ``geometry_msgs/msg/Vector3Stamped``."""
    b = bulk_decode(bufs, VECTOR3_STAMPED_TYPE, 3, {'v': (0, 3)})
    return Vector3Batch(b.stamp_ns, b.values['v'], b.first_frame, b.frame_ids)
