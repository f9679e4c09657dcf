"""Encoders of the messages the package writes, each a template with its frame ids packed once.

``Vector3Stamped``, ``PointStamped``, ``Imu``, ``Odometry`` and ``PoseStamped``: ``encode``
packs one message (the live node's outputs), ``encode_many`` N messages at once (the replay
tool's output chunks, optionally as an ``(N, size)`` uint8 array); the function forms build
an encoder for one call.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from ..core.errors import InputError
from .cdr import (
    ENCAP_LE,
    IMU_DOUBLES,
    INT32_MAX,
    INT32_MIN,
    NS,
    ODOM_DOUBLES,
    as_floats,
    float_array,
    prefix,
    split_stamp,
    split_stamps,
)


class _TemplateEncoder:
    """Fixed frame ids: the string bytes are packed once; ``encode`` packs stamp + floats."""

    _n_doubles = 0

    def __init__(self, frame_id: str, child_frame_id: str | None = None) -> None:
        self.frame_id = frame_id
        self._mid, self._layout = prefix(frame_id, self._n_doubles, child_frame_id)
        self._struct = struct.Struct(f'<4siI{len(self._mid)}s{self._n_doubles}d')
        self._cache: dict[tuple, tuple[np.dtype, np.ndarray]] = {}

    @property
    def size(self) -> int:
        """Size in bytes of every message this encoder produces."""
        return self._layout.size

    def _pack(self, stamp_ns: int, values: Sequence[float]) -> bytes:
        sec, nsec = divmod(stamp_ns, NS)
        if not INT32_MIN <= sec <= INT32_MAX:
            split_stamp(stamp_ns)       # raises with the message
        try:
            return self._struct.pack(ENCAP_LE, sec, nsec, self._mid, *values)
        except struct.error as err:
            msg = f'cannot encode values {values!r}: {err}'
            raise InputError(msg) from err

    def _record_type(self, blocks: Sequence[tuple[np.ndarray, int]],
                     fixed: Sequence[tuple[np.ndarray, int]]) -> tuple[np.dtype, np.ndarray]:
        """Structured dtype of one message and the template row (strings, fixed blocks)."""
        size = self._layout.size
        off = self._layout.data_off
        spec = {'e': ('V4', 0), 'sec': ('<i4', 4), 'nsec': ('<u4', 8),
                'mid': (f'V{len(self._mid)}', 12)}
        spec.update({f'b{start}': (f'({arr.shape[1]},)<f8', off + 8 * start)
                     for arr, start in blocks})
        names = list(spec)
        dt = np.dtype({'names': names, 'formats': [spec[k][0] for k in names],
                       'offsets': [spec[k][1] for k in names], 'itemsize': size})
        # one template record (zero padding, encapsulation, strings, and the blocks that are
        # the same for every row, e.g. fixed covariances) copied to all rows, then the rest
        tmpl = np.zeros(1, dt)
        tmpl['e'] = np.void(ENCAP_LE)
        tmpl['mid'] = np.void(self._mid)
        for arr, start in fixed:
            tmpl[f'b{start}'] = arr
        return dt, tmpl

    def _many(self, stamp_ns: npt.ArrayLike, blocks: Sequence[tuple[np.ndarray, int]],
              as_array: bool = False) -> list[bytes] | np.ndarray:
        sec, nsec = split_stamps(stamp_ns)
        n = sec.shape[0]
        for arr, _ in blocks:
            if arr.shape[0] != n:
                msg = f'value arrays have {arr.shape[0]} rows but stamp_ns has {n}'
                raise InputError(msg)
        varying = [(arr, start) for arr, start in blocks
                   if not (arr.ndim == 2 and arr.strides[0] == 0)]
        fixed = [(arr[:1], start) for arr, start in blocks
                 if arr.ndim == 2 and arr.strides[0] == 0]
        # the record dtype and the template row depend only on the block layout and the
        # fixed blocks' values: built once per encoder and layout (encode_many is called
        # once per output chunk by the replay tool)
        key = tuple((start, arr.shape[1], arr.strides[0] == 0) for arr, start in blocks) + tuple(
            arr.tobytes() for arr, _ in fixed)
        cached = self._cache.get(key)
        if cached is None:
            cached = self._record_type(blocks, fixed)
            if len(self._cache) < 16:
                self._cache[key] = cached
        dt, tmpl = cached
        size = self._layout.size
        rec = np.empty(n, dt)
        rec.view(f'V{size}')[:] = tmpl.view(f'V{size}')[0]
        rec['sec'] = sec
        rec['nsec'] = nsec
        for arr, start in varying:
            rec[f'b{start}'] = arr
        if as_array:
            return rec.view(np.uint8).reshape(n, size)
        # a V<size> view turns into one bytes object per message in C (tolist)
        return rec.view(f'V{size}').tolist()


class Vector3StampedEncoder(_TemplateEncoder):
    """``geometry_msgs/msg/Vector3Stamped`` with a fixed ``frame_id``."""

    _n_doubles = 3

    def encode(self, stamp_ns: int, xyz: Sequence[float]) -> bytes:
        """Serialise one message (``stamp_ns`` in ns, ``xyz`` in the topic's unit)."""
        x, y, z = xyz
        return self._pack(stamp_ns, (x, y, z))

    def encode_many(self, stamp_ns: npt.ArrayLike, xyz: npt.ArrayLike, *,
                    as_array: bool = False) -> list[bytes] | np.ndarray:
        """Serialise N messages: ``stamp_ns`` (N,) int ns, ``xyz`` (N, 3).

        With ``as_array`` the result is one ``(N, size)`` uint8 array (no bytes objects),
        which :func:`double_integrator_ros.bag.write_bag` accepts as well.
        """
        n = np.shape(stamp_ns)[0] if np.ndim(stamp_ns) else 0
        return self._many(stamp_ns, [(float_array(xyz, (n, 3), 'xyz'), 0)], as_array)


class PointStampedEncoder(Vector3StampedEncoder):
    """``geometry_msgs/msg/PointStamped`` with a fixed ``frame_id`` (same wire layout)."""


class ImuEncoder(_TemplateEncoder):
    """``sensor_msgs/msg/Imu`` with a fixed ``frame_id``."""

    _n_doubles = IMU_DOUBLES

    def encode(self, stamp_ns: int, orientation_xyzw: Sequence[float],
               orientation_covariance: Sequence[float], angular_velocity: Sequence[float],
               angular_velocity_covariance: Sequence[float],
               linear_acceleration: Sequence[float],
               linear_acceleration_covariance: Sequence[float]) -> bytes:
        """Serialise one message (rad/s, m/s^2, quaternion x, y, z, w; 3x3 row-major)."""
        vals = (as_floats(orientation_xyzw, 4, 'orientation_xyzw')
                + as_floats(orientation_covariance, 9, 'orientation_covariance')
                + as_floats(angular_velocity, 3, 'angular_velocity')
                + as_floats(angular_velocity_covariance, 9, 'angular_velocity_covariance')
                + as_floats(linear_acceleration, 3, 'linear_acceleration')
                + as_floats(linear_acceleration_covariance, 9, 'linear_acceleration_covariance'))
        return self._pack(stamp_ns, vals)

    def encode_many(self, stamp_ns: npt.ArrayLike, orientation_xyzw: npt.ArrayLike,
                    orientation_covariance: npt.ArrayLike, angular_velocity: npt.ArrayLike,
                    angular_velocity_covariance: npt.ArrayLike,
                    linear_acceleration: npt.ArrayLike,
                    linear_acceleration_covariance: npt.ArrayLike, *,
                    as_array: bool = False) -> list[bytes] | np.ndarray:
        """Serialise N messages; each argument has N rows (covariances (N, 9) or (9,))."""
        n = np.shape(stamp_ns)[0] if np.ndim(stamp_ns) else 0

        def cov(v: npt.ArrayLike, name: str) -> np.ndarray:
            a = np.asarray(v, np.float64)
            if a.shape == (9,):
                return np.broadcast_to(a, (n, 9))
            return float_array(a, (n, 9), name)

        return self._many(stamp_ns, [
            (float_array(orientation_xyzw, (n, 4), 'orientation_xyzw'), 0),
            (cov(orientation_covariance, 'orientation_covariance'), 4),
            (float_array(angular_velocity, (n, 3), 'angular_velocity'), 13),
            (cov(angular_velocity_covariance, 'angular_velocity_covariance'), 16),
            (float_array(linear_acceleration, (n, 3), 'linear_acceleration'), 25),
            (cov(linear_acceleration_covariance, 'linear_acceleration_covariance'), 28)],
            as_array)


#: Indices of the diagonal in a row-major 6 x 6 covariance (x, y, z, rot x, rot y, rot z).
ODOMETRY_DIAGONAL: tuple[int, ...] = (0, 7, 14, 21, 28, 35)
#: Indices of the rotation block (rows and columns 3-5, row-major) in a 6 x 6 covariance.
ODOMETRY_ROTATION_BLOCK: tuple[int, ...] = (21, 22, 23, 27, 28, 29, 33, 34, 35)


class OdometryEncoder(_TemplateEncoder):
    """``nav_msgs/msg/Odometry`` with fixed frames and (by default) fixed covariances.

    Covariances given to the constructor are packed once; ``encode`` then packs only the
    stamp, pose and twist.  Passing a covariance to ``encode`` overrides it for that message.
    """

    _n_doubles = ODOM_DOUBLES

    def __init__(self, frame_id: str, child_frame_id: str,
                 pose_covariance36: npt.ArrayLike | None = None,
                 twist_covariance36: npt.ArrayLike | None = None) -> None:
        self.frame_id = frame_id
        self.child_frame_id = child_frame_id
        self._mid, self._layout = prefix(frame_id, ODOM_DOUBLES, child_frame_id)
        self._cache = {}
        self.pose_covariance36 = float_array(np.zeros(36) if pose_covariance36 is None
                                      else pose_covariance36, (36,), 'pose_covariance36')
        self.twist_covariance36 = float_array(np.zeros(36) if twist_covariance36 is None
                                       else twist_covariance36, (36,), 'twist_covariance36')
        self._pcov = self.pose_covariance36.astype('<f8').tobytes()
        self._tcov = self.twist_covariance36.astype('<f8').tobytes()
        self._struct = struct.Struct(f'<4siI{len(self._mid)}s7d288s6d288s')
        # the same message with a diagonal twist covariance (48 zero bytes between diagonal
        # entries) and a pose covariance of a diagonal position block and a full rotation
        # block
        diag = 'd' + '48xd' * 5
        blocks = 'd48xd48xd48x3d24x3d24x3d'
        self._block_struct = struct.Struct(f'<4siI{len(self._mid)}s7d{blocks}6d{diag}')

    def encode(self, stamp_ns: int, position: Sequence[float],
               orientation_xyzw: Sequence[float],
               pose_covariance36: npt.ArrayLike | None = None,
               linear: Sequence[float] = (0.0, 0.0, 0.0),
               angular: Sequence[float] = (0.0, 0.0, 0.0),
               twist_covariance36: npt.ArrayLike | None = None) -> bytes:
        """Serialise one message (m, quaternion x, y, z, w; twist in child frame, m/s, rad/s)."""
        sec, nsec = divmod(stamp_ns, NS)
        if not INT32_MIN <= sec <= INT32_MAX:
            split_stamp(stamp_ns)
        pc = self._pcov if pose_covariance36 is None else float_array(
            pose_covariance36, (36,), 'pose_covariance36').astype('<f8').tobytes()
        tc = self._tcov if twist_covariance36 is None else float_array(
            twist_covariance36, (36,), 'twist_covariance36').astype('<f8').tobytes()
        try:
            px, py, pz = position
            qx, qy, qz, qw = orientation_xyzw
            vx, vy, vz = linear
            wx, wy, wz = angular
            return self._struct.pack(ENCAP_LE, sec, nsec, self._mid, px, py, pz, qx, qy, qz,
                                     qw, pc, vx, vy, vz, wx, wy, wz, tc)
        except (struct.error, ValueError, TypeError) as err:
            msg = (f'cannot encode Odometry position={position!r} orientation={orientation_xyzw!r}'
                   f' linear={linear!r} angular={angular!r}: {err}')
            raise InputError(msg) from err

    def encode_blocks(self, stamp_ns: int, position: Sequence[float],
                      orientation_xyzw: Sequence[float], position_variance3: Sequence[float],
                      rotation_covariance9: Sequence[float], linear: Sequence[float],
                      angular: Sequence[float], twist_variance6: Sequence[float]) -> bytes:
        """One message: pose covariance = a position diagonal + a full rotation block.

        The same bytes as :meth:`encode` with the full matrices (``rotation_covariance9``
        row-major at :data:`ODOMETRY_ROTATION_BLOCK`; twist covariance diagonal), at the
        cost of a plain pack (the live node's per-message covariance).
        """
        sec, nsec = divmod(stamp_ns, NS)
        if not INT32_MIN <= sec <= INT32_MAX:
            split_stamp(stamp_ns)
        try:
            return self._block_struct.pack(ENCAP_LE, sec, nsec, self._mid, *position,
                                           *orientation_xyzw, *position_variance3,
                                           *rotation_covariance9, *linear, *angular,
                                           *twist_variance6)
        except (struct.error, ValueError, TypeError) as err:
            msg = (f'cannot encode Odometry position={position!r} orientation={orientation_xyzw!r}'
                   f' variances={position_variance3!r}, {rotation_covariance9!r}, '
                   f'{twist_variance6!r}: {err}')
            raise InputError(msg) from err

    def encode_many(self, stamp_ns: npt.ArrayLike, position: npt.ArrayLike,
                    orientation_xyzw: npt.ArrayLike,
                    pose_covariance36: npt.ArrayLike | None = None,
                    linear: npt.ArrayLike | None = None, angular: npt.ArrayLike | None = None,
                    twist_covariance36: npt.ArrayLike | None = None, *,
                    as_array: bool = False) -> list[bytes] | np.ndarray:
        """Serialise N messages; arrays with N rows; None = constructor covariance / zeros."""
        n = np.shape(stamp_ns)[0] if np.ndim(stamp_ns) else 0

        def cov(v: npt.ArrayLike | None, dflt: np.ndarray, name: str) -> np.ndarray:
            a = dflt if v is None else np.asarray(v, np.float64)
            if a.shape == (36,):
                return np.broadcast_to(a, (n, 36))
            return float_array(a, (n, 36), name)

        zeros = np.zeros((n, 3))
        return self._many(stamp_ns, [
            (float_array(position, (n, 3), 'position'), 0),
            (float_array(orientation_xyzw, (n, 4), 'orientation_xyzw'), 3),
            (cov(pose_covariance36, self.pose_covariance36, 'pose_covariance36'), 7),
            (zeros if linear is None else float_array(linear, (n, 3), 'linear'), 43),
            (zeros if angular is None else float_array(angular, (n, 3), 'angular'), 46),
            (cov(twist_covariance36, self.twist_covariance36, 'twist_covariance36'), 49)],
            as_array)


class PoseStampedEncoder(_TemplateEncoder):
    """``geometry_msgs/msg/PoseStamped`` with a fixed ``frame_id`` (used by tests/tools)."""

    _n_doubles = 7

    def encode(self, stamp_ns: int, position: Sequence[float],
               orientation_xyzw: Sequence[float]) -> bytes:
        """Serialise one message (m, quaternion x, y, z, w)."""
        return self._pack(stamp_ns, as_floats(position, 3, 'position')
                          + as_floats(orientation_xyzw, 4, 'orientation_xyzw'))

    def encode_many(self, stamp_ns: npt.ArrayLike, position: npt.ArrayLike,
                    orientation_xyzw: npt.ArrayLike, *, as_array: bool = False
                    ) -> list[bytes] | np.ndarray:
        """Serialise N messages: ``position`` (N, 3), ``orientation_xyzw`` (N, 4)."""
        n = np.shape(stamp_ns)[0] if np.ndim(stamp_ns) else 0
        return self._many(stamp_ns, [
            (float_array(position, (n, 3), 'position'), 0),
            (float_array(orientation_xyzw, (n, 4), 'orientation_xyzw'), 3)], as_array)


# Function forms (one message, or N with a fixed frame) -------------------------------------
def encode_imu(stamp_ns: int, frame_id: str, orientation_xyzw: Sequence[float],
               orientation_covariance: Sequence[float], angular_velocity: Sequence[float],
               angular_velocity_covariance: Sequence[float],
               linear_acceleration: Sequence[float],
               linear_acceleration_covariance: Sequence[float]) -> bytes:
    """Serialise one ``sensor_msgs/msg/Imu`` (see :class:`ImuEncoder` for units)."""
    return ImuEncoder(frame_id).encode(stamp_ns, orientation_xyzw, orientation_covariance,
                                       angular_velocity, angular_velocity_covariance,
                                       linear_acceleration, linear_acceleration_covariance)


def encode_imu_many(stamp_ns: npt.ArrayLike, frame_id: str, orientation_xyzw: npt.ArrayLike,
                    orientation_covariance: npt.ArrayLike, angular_velocity: npt.ArrayLike,
                    angular_velocity_covariance: npt.ArrayLike,
                    linear_acceleration: npt.ArrayLike,
                    linear_acceleration_covariance: npt.ArrayLike) -> list[bytes]:
    """Serialise N ``sensor_msgs/msg/Imu`` of one frame (covariances (N, 9) or (9,))."""
    return ImuEncoder(frame_id).encode_many(stamp_ns, orientation_xyzw, orientation_covariance,
                                            angular_velocity, angular_velocity_covariance,
                                            linear_acceleration, linear_acceleration_covariance)


def encode_vector3_stamped(stamp_ns: int, frame_id: str, xyz: Sequence[float]) -> bytes:
    """Serialise one ``geometry_msgs/msg/Vector3Stamped``."""
    return Vector3StampedEncoder(frame_id).encode(stamp_ns, xyz)


def encode_vector3_stamped_many(stamp_ns: npt.ArrayLike, frame_id: str, xyz: npt.ArrayLike
                                ) -> list[bytes]:
    """Serialise N ``geometry_msgs/msg/Vector3Stamped`` of one frame (``xyz`` (N, 3))."""
    return Vector3StampedEncoder(frame_id).encode_many(stamp_ns, xyz)


def encode_point_stamped(stamp_ns: int, frame_id: str, xyz: Sequence[float]) -> bytes:
    """Serialise one ``geometry_msgs/msg/PointStamped`` (m)."""
    return PointStampedEncoder(frame_id).encode(stamp_ns, xyz)


def encode_point_stamped_many(stamp_ns: npt.ArrayLike, frame_id: str, xyz: npt.ArrayLike
                              ) -> list[bytes]:
    """Serialise N ``geometry_msgs/msg/PointStamped`` of one frame (``xyz`` (N, 3), m)."""
    return PointStampedEncoder(frame_id).encode_many(stamp_ns, xyz)


def encode_pose_stamped_many(stamp_ns: npt.ArrayLike, frame_id: str, position: npt.ArrayLike,
                             orientation_xyzw: npt.ArrayLike) -> list[bytes]:
    """Serialise N ``geometry_msgs/msg/PoseStamped`` of one frame."""
    return PoseStampedEncoder(frame_id).encode_many(stamp_ns, position, orientation_xyzw)


def encode_odometry(stamp_ns: int, frame_id: str, child_frame_id: str,
                    position: Sequence[float], orientation_xyzw: Sequence[float],
                    pose_covariance36: npt.ArrayLike, linear: Sequence[float],
                    angular: Sequence[float], twist_covariance36: npt.ArrayLike) -> bytes:
    """Serialise one ``nav_msgs/msg/Odometry`` (see :class:`OdometryEncoder`)."""
    return OdometryEncoder(frame_id, child_frame_id).encode(
        stamp_ns, position, orientation_xyzw, pose_covariance36, linear, angular,
        twist_covariance36)


def encode_odometry_many(stamp_ns: npt.ArrayLike, frame_id: str, child_frame_id: str,
                         position: npt.ArrayLike, orientation_xyzw: npt.ArrayLike,
                         pose_covariance36: npt.ArrayLike | None = None,
                         linear: npt.ArrayLike | None = None,
                         angular: npt.ArrayLike | None = None,
                         twist_covariance36: npt.ArrayLike | None = None) -> list[bytes]:
    """Serialise N ``nav_msgs/msg/Odometry`` of fixed frames (None = zeros)."""
    return OdometryEncoder(frame_id, child_frame_id).encode_many(
        stamp_ns, position, orientation_xyzw, pose_covariance36, linear, angular,
        twist_covariance36)
