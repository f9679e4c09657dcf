"""One aiding message at a time (the live node's raw fast path), with :mod:`struct`.

The same shapes as the bulk decoders (:mod:`.aiding`, :mod:`.truth`), and the same field
names as their batches, so :mod:`double_integrator_ros.core.aiding.sources` converts a
message and a batch with the same call.  A ``header.frame_id`` longer than
:data:`~.cdr.MAX_FRAME_ID_BYTES` comes back as ``frame_id=None`` (refuse the message), as in
:func:`~.imu.decode_imu`.
"""

from __future__ import annotations

import struct
from functools import lru_cache
from typing import NamedTuple

from ..core.errors import InputError
from .cdr import (
    FLUID_PRESSURE_DOUBLES,
    FLUID_PRESSURE_TYPE,
    MAX_FRAME_ID_BYTES,
    NAVSATFIX_DOUBLES,
    NAVSATFIX_HEAD,
    NAVSATFIX_TAIL,
    NAVSATFIX_TYPE,
    NS,
    ODOM_DOUBLES,
    ODOMETRY_TYPE,
    POSE_COV_DOUBLES,
    POSE_COV_STAMPED_TYPE,
    TWIST_COV_DOUBLES,
    TWIST_COV_STAMPED_TYPE,
    Layout,
    decode_text,
    layout,
)

_STRUCT_CODES = {'i1': 'b', 'u1': 'B', 'u2': 'H'}
_SIZES = {'i1': 1, 'u1': 1, 'u2': 2}


class NavSatFixMsg(NamedTuple):
    """One ``sensor_msgs/msg/NavSatFix`` (degrees, m above the WGS-84 ellipsoid, m^2 ENU)."""

    stamp_ns: int
    frame_id: str | None
    status: int                              # status.status: -1 no fix, 0 fix, 1 SBAS, 2 GBAS
    service: int                             # status.service bits (GPS 1, GLONASS 2, ...)
    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    position_covariance: tuple[float, ...]   # 9, row-major, ENU
    position_covariance_type: int            # 0 unknown, 1 approximated, 2 diagonal, 3 known


class TwistCovMsg(NamedTuple):
    """One ``geometry_msgs/msg/TwistWithCovarianceStamped`` (m/s, rad/s)."""

    stamp_ns: int
    frame_id: str | None
    linear_velocity_mps: tuple[float, float, float]
    angular_velocity_rad_s: tuple[float, float, float]
    twist_covariance: tuple[float, ...]      # 36, row-major (vx vy vz wx wy wz)


class FluidPressureMsg(NamedTuple):
    """One ``sensor_msgs/msg/FluidPressure`` (Pa, Pa^2; variance 0 = unknown)."""

    stamp_ns: int
    frame_id: str | None
    fluid_pressure_pa: float
    variance_pa2: float


class PoseCovMsg(NamedTuple):
    """One ``geometry_msgs/msg/PoseWithCovarianceStamped`` (m, quaternion x, y, z, w)."""

    stamp_ns: int
    frame_id: str | None
    position_m: tuple[float, float, float]
    orientation_xyzw: tuple[float, float, float, float]
    pose_covariance: tuple[float, ...]       # 36, row-major (x y z rx ry rz)


class OdometryMsg(NamedTuple):
    """One ``nav_msgs/msg/Odometry``: pose in ``frame_id``, twist in ``child_frame_id``."""

    stamp_ns: int
    frame_id: str | None
    child_frame_id: str | None
    position_m: tuple[float, float, float]
    orientation_xyzw: tuple[float, float, float, float]
    pose_covariance: tuple[float, ...]       # 36
    linear_velocity_mps: tuple[float, float, float]
    angular_velocity_rad_s: tuple[float, float, float]
    twist_covariance: tuple[float, ...]      # 36


class _One(NamedTuple):
    stamp_ns: int
    frame_id: str | None
    child_frame_id: str | None
    head: tuple[int, ...]
    doubles: tuple[float, ...]
    tail: tuple[int, ...]


@lru_cache(maxsize=64)
def _structs(n_doubles: int, end: str) -> tuple[struct.Struct, struct.Struct, struct.Struct]:
    """(stamp + frame length, a uint32, the doubles) in one byte order."""
    return (struct.Struct(end + 'iII'), struct.Struct(end + 'I'),
            struct.Struct(f'{end}{n_doubles}d'))


@lru_cache(maxsize=256)
def _plan(slen: int, n_doubles: int, clen: int, head: tuple[str, ...], tail: tuple[str, ...],
          end: str) -> tuple[Layout, tuple[tuple[struct.Struct, int], ...],
                             tuple[tuple[struct.Struct, int], ...]]:
    """The layout of one message shape and the (struct, offset) of its small fields."""
    lay = layout(slen, n_doubles, clen, tuple(_SIZES[c] for c in head),
                 tuple(_SIZES[c] for c in tail))
    return (lay, tuple((struct.Struct(end + _STRUCT_CODES[c]), off)
                       for c, off in zip(head, lay.head_off, strict=True)),
            tuple((struct.Struct(end + _STRUCT_CODES[c]), off)
                  for c, off in zip(tail, lay.tail_off, strict=True)))


def _text(buf: bytes | bytearray | memoryview, start: int, slen: int, name: str) -> str | None:
    if slen > MAX_FRAME_ID_BYTES + 1:
        return None
    return decode_text(buf[start:start + slen - 1] if slen else b'', name)


def unpack_one(buf: bytes | bytearray | memoryview, type_name: str, n_doubles: int,
               head: tuple[str, ...] = (), tail: tuple[str, ...] = (),
               two_strings: bool = False) -> _One:
    """Decode one "Header, [string], [head], float64 * n, [tail]" message.

    ``head`` and ``tail`` are numpy codes of the small scalar fields (``'i1'``, ``'u2'``,
    ``'u1'``), as for :func:`~.bulk.bulk_decode`.

    Raises
    ------
    InputError
        Unknown encapsulation, or a buffer too short for the message it announces; the
        message names the type and the sizes.
    """
    n = len(buf)
    if n < 16:
        msg = f'{type_name} CDR buffer too short: {n} bytes (need at least 16)'
        raise InputError(msg)
    if buf[0] != 0 or buf[1] > 1:
        msg = (f'{type_name}: unsupported CDR encapsulation {bytes(buf[:4]).hex()!r} '
               '(want 0001 or 0000)')
        raise InputError(msg)
    end = '<' if buf[1] else '>'
    s_head, s_u32, s_body = _structs(n_doubles, end)
    sec, nsec, slen = s_head.unpack_from(buf, 4)
    clen = -1
    child: str | None = ''
    if two_strings:
        coff = layout(slen, n_doubles, 0).child_len_off
        if coff + 4 > n:
            msg = f'{type_name} CDR buffer truncated: {n} bytes, frame_id length {slen}'
            raise InputError(msg)
        (clen,) = s_u32.unpack_from(buf, coff)
    lay, s_small, s_after = _plan(slen, n_doubles, clen, head, tail, end)
    if lay.size > n:
        lens = f'{slen}' if clen < 0 else f'{slen} and {clen}'
        msg = f'{type_name} CDR buffer truncated: {n} bytes, string lengths {lens} need {lay.size}'
        raise InputError(msg)
    frame = _text(buf, 16, slen, 'frame_id')
    if two_strings:
        child = _text(buf, lay.child_len_off + 4, clen, 'child_frame_id')
    small = tuple(st.unpack_from(buf, off)[0] for st, off in s_small)
    after = tuple(st.unpack_from(buf, off)[0] for st, off in s_after)
    return _One(sec * NS + nsec, frame, child, small, s_body.unpack_from(buf, lay.data_off),
                after)


def decode_navsatfix(buf: bytes | bytearray | memoryview) -> NavSatFixMsg:
    """Decode one CDR ``sensor_msgs/msg/NavSatFix`` (InputError if malformed)."""
    o = unpack_one(buf, NAVSATFIX_TYPE, NAVSATFIX_DOUBLES, tuple(NAVSATFIX_HEAD.values()),
                   tuple(NAVSATFIX_TAIL.values()))
    v = o.doubles
    return NavSatFixMsg(o.stamp_ns, o.frame_id, o.head[0], o.head[1], v[0], v[1], v[2], v[3:12],
                        o.tail[0])


def decode_twist_cov_stamped(buf: bytes | bytearray | memoryview) -> TwistCovMsg:
    """Decode one CDR ``geometry_msgs/msg/TwistWithCovarianceStamped``."""
    o = unpack_one(buf, TWIST_COV_STAMPED_TYPE, TWIST_COV_DOUBLES)
    v = o.doubles
    return TwistCovMsg(o.stamp_ns, o.frame_id, v[0:3], v[3:6], v[6:42])


def decode_fluid_pressure(buf: bytes | bytearray | memoryview) -> FluidPressureMsg:
    """Decode one CDR ``sensor_msgs/msg/FluidPressure``."""
    o = unpack_one(buf, FLUID_PRESSURE_TYPE, FLUID_PRESSURE_DOUBLES)
    return FluidPressureMsg(o.stamp_ns, o.frame_id, o.doubles[0], o.doubles[1])


def decode_pose_cov_stamped(buf: bytes | bytearray | memoryview) -> PoseCovMsg:
    """Decode one CDR ``geometry_msgs/msg/PoseWithCovarianceStamped``."""
    o = unpack_one(buf, POSE_COV_STAMPED_TYPE, POSE_COV_DOUBLES)
    v = o.doubles
    return PoseCovMsg(o.stamp_ns, o.frame_id, v[0:3], v[3:7], v[7:43])


def decode_odometry(buf: bytes | bytearray | memoryview) -> OdometryMsg:
    """Decode one CDR ``nav_msgs/msg/Odometry`` with its pose and twist covariances."""
    o = unpack_one(buf, ODOMETRY_TYPE, ODOM_DOUBLES, two_strings=True)
    v = o.doubles
    return OdometryMsg(o.stamp_ns, o.frame_id, o.child_frame_id, v[0:3], v[3:7], v[7:43],
                       v[43:46], v[46:49], v[49:85])
