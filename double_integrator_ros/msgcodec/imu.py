"""``sensor_msgs/msg/Imu`` decoding: one message (the live node's hot path) and many at once.

A ``header.frame_id`` longer than :data:`~.cdr.MAX_FRAME_ID_BYTES` is not decoded by
:func:`decode_imu`: the message comes back with ``frame_id=None`` and the caller refuses it
as a wrong frame (issue 14: an absurd frame id must neither grow memory nor be accepted).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..core.errors import InputError
from .bulk import Messages, bulk_decode
from .cdr import IMU_DOUBLES, IMU_TYPE, MAX_FRAME_ID_BYTES, NS, decode_text

_HEAD = struct.Struct('<iII')        # sec, nanosec, frame_id length (at offset 4)
_HEAD_BE = struct.Struct('>iII')
_IMU_BODY = struct.Struct(f'<{IMU_DOUBLES}d')
_IMU_BODY_BE = struct.Struct(f'>{IMU_DOUBLES}d')


class ImuMsg(NamedTuple):
    """One ``sensor_msgs/msg/Imu`` (SI units: rad/s, m/s^2; quaternion x, y, z, w).

    ``frame_id`` is None when the message's frame id is longer than
    :data:`~.cdr.MAX_FRAME_ID_BYTES` (not decoded: refuse the message as a wrong frame).
    """

    stamp_ns: int
    frame_id: str | None
    orientation_xyzw: tuple[float, float, float, float]
    orientation_covariance: tuple[float, ...]
    angular_velocity: tuple[float, float, float]
    angular_velocity_covariance: tuple[float, ...]
    linear_acceleration: tuple[float, float, float]
    linear_acceleration_covariance: tuple[float, ...]


def decode_imu(buf: bytes | bytearray | memoryview) -> ImuMsg:
    """Decode one CDR-serialised ``sensor_msgs/msg/Imu`` (the live node's hot path).

    Parameters
    ----------
    buf : bytes-like
        The serialised message, starting with the 4-byte encapsulation header.

    Returns
    -------
    ImuMsg
        With ``frame_id=None`` if the frame id exceeds :data:`~.cdr.MAX_FRAME_ID_BYTES`.

    Raises
    ------
    InputError
        Unknown encapsulation, or a buffer too short for the message it announces.
    """
    n = len(buf)
    if n < 16:
        msg = f'Imu CDR buffer too short: {n} bytes (need at least 16)'
        raise InputError(msg)
    kind = buf[1]
    if buf[0] != 0 or kind > 1:
        msg = f'unsupported CDR encapsulation {bytes(buf[:4]).hex()!r} (want 0001 or 0000)'
        raise InputError(msg)
    head, body = (_HEAD, _IMU_BODY) if kind == 1 else (_HEAD_BE, _IMU_BODY_BE)
    sec, nsec, slen = head.unpack_from(buf, 4)
    end = 16 + slen
    off = 4 + ((end + 3) & ~7)       # align(end, 8), inlined for speed
    if off + 296 > n:
        msg = f'Imu CDR buffer truncated: {n} bytes, frame_id length {slen} needs {off + 296}'
        raise InputError(msg)
    if slen > MAX_FRAME_ID_BYTES + 1:
        frame = None
    else:
        frame = decode_text(buf[16:end - 1] if slen else b'', 'frame_id')
    v = body.unpack_from(buf, off)
    return ImuMsg(sec * NS + nsec, frame, v[0:4], v[4:13], v[13:16], v[16:25], v[25:28],
                  v[28:37])


def frame_accepted(frame_id: str | None, imu_frame: str) -> bool:
    """The frame rule of one IMU message: the live node's fast and plain paths and the replay.

    A ``header.frame_id`` longer than :data:`~.cdr.MAX_FRAME_ID_BYTES` UTF-8 bytes (None:
    :func:`decode_imu` did not decode it) is refused whatever ``imu_frame`` is; otherwise
    an empty ``imu_frame`` accepts every frame and a set one only itself.  (TF frame names
    are short; the limit keeps absurd ones out of caches and logs on every path alike.)
    """
    if frame_id is None or len(frame_id) > MAX_FRAME_ID_BYTES or (
            not frame_id.isascii()
            and len(frame_id.encode('utf-8', 'surrogatepass')) > MAX_FRAME_ID_BYTES):
        return False
    return not imu_frame or frame_id == imu_frame


def has_orientation(cov0: float, qx: float, qy: float, qz: float, qw: float) -> bool:
    """One message carries an orientation (the rule of :attr:`ImuBatch.has_orientation`).

    REP-145: ``orientation_covariance[0] != -1``; and not the all-zero quaternion of
    drivers that leave it unset.
    """
    return cov0 != -1.0 and (qx != 0.0 or qy != 0.0 or qz != 0.0 or qw != 0.0)


@dataclass(frozen=True, eq=False)
class ImuBatch:
    """Many IMU samples as arrays (index = message order), SI units.

    ``frame_id`` is the first message's frame; ``frame_ids`` lists every distinct frame in
    order of first appearance (more than one entry means the input mixes frames) and
    ``frame_index`` (the decoder fills it) each message's as an index into ``frame_ids``.
    """

    stamp_ns: np.ndarray                  # (N,) int64, ns
    frame_id: str
    orientation_xyzw: np.ndarray          # (N, 4) quaternion x, y, z, w
    orientation_cov0: np.ndarray          # (N,) orientation_covariance[0]; -1 = no orientation
    angular_velocity_rad_s: np.ndarray    # (N, 3) rad/s
    linear_acceleration_mps2: np.ndarray  # (N, 3) m/s^2, specific force (gravity included)
    frame_ids: tuple[str, ...] = field(default=())
    #: (N, 9) the whole row-major orientation_covariance (the decoder fills it; None: only
    #: ``orientation_cov0`` is known, the rest counts as 0)
    orientation_covariance: np.ndarray | None = None
    #: (N,) int: each message's frame as an index into ``frame_ids`` (None: every message
    #: has ``frame_id``; allowed only with at most one distinct frame)
    frame_index: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])

    @property
    def has_orientation(self) -> np.ndarray:
        """(N,) bool: the message carries an orientation.

        REP-145: ``orientation_covariance[0] != -1``; and not the all-zero quaternion of
        drivers that leave it unset.
        """
        return (self.orientation_cov0 != -1.0) & np.any(self.orientation_xyzw != 0.0, axis=1)

    def orientation_covariance9(self) -> np.ndarray:
        """(N, 9) orientation_covariance: the stored one, or ``orientation_cov0`` then zeros."""
        if self.orientation_covariance is not None:
            return np.asarray(self.orientation_covariance, dtype=np.float64)
        c = np.zeros((len(self), 9))
        c[:, 0] = self.orientation_cov0
        return c

    def frame_ok(self, imu_frame: str) -> np.ndarray:
        """(N,) bool: :func:`frame_accepted` of each message's frame (the node's rule)."""
        frames = self.frame_ids or (self.frame_id,)
        ok = np.array([frame_accepted(f, imu_frame) for f in frames], dtype=np.bool_)
        if self.frame_index is not None:
            return ok[self.frame_index]
        if len(frames) > 1:
            msg = (f'ImuBatch of {len(frames)} distinct frames without frame_index: the frame '
                   'of each message is unknown')
            raise InputError(msg)
        return np.full(len(self), ok[0])

    @property
    def mixed_frames(self) -> bool:
        """True when the messages do not all have the same ``header.frame_id``."""
        return len(self.frame_ids) > 1


def decode_imu_many(bufs: Messages) -> ImuBatch:
    """Decode many CDR ``sensor_msgs/msg/Imu`` messages at once (vectorised; ~1e6 msgs/s).

    Parameters
    ----------
    bufs : sequence of bytes-like, or 2-D uint8 array
        Serialised messages in the order wanted for the output rows; an ``(N, size)``
        uint8 array holds N messages of one size (as the bag reader's MCAP fast path
        returns them).

    Raises
    ------
    InputError
        A buffer is too short, has an unknown encapsulation or a bad string.
    """
    fields = {'q': (0, 4), 'oc': (4, 9), 'w': (13, 3), 'a': (25, 3)}
    b = bulk_decode(bufs, IMU_TYPE, IMU_DOUBLES, fields)
    oc = b.values['oc'].reshape(-1, 9)
    return ImuBatch(b.stamp_ns, b.first_frame, b.values['q'], np.ascontiguousarray(oc[:, 0]),
                    b.values['w'], b.values['a'], b.frame_ids, oc, b.frame_index)
