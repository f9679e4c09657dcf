"""ROS-free CDR codec for the few message types the package reads and writes.

The wire format is the one rmw_fastrtps / rclpy use for ROS 2 (XCDR1, "plain CDR"):

* a 4-byte encapsulation header ``00 01 00 00`` (little-endian CDR; ``00 00`` is big-endian),
* then the fields in declaration order, each aligned to its own size *relative to the end of
  the encapsulation header* (offset 4 of the buffer): ``int32``/``uint32`` to 4, ``float64``
  to 8; fixed arrays (``float64[9]``) have no length prefix,
* strings as ``uint32`` length *including* the terminating NUL, the bytes, then the NUL.

``builtin_interfaces/Time`` is ``int32 sec`` + ``uint32 nanosec``; everywhere in this package
a stamp is one ``int`` of nanoseconds, ``stamp_ns = sec * 1_000_000_000 + nanosec``.  The
ROS 2 convention keeps ``nanosec`` in ``[0, 1e9)`` also for negative times, so a stamp of
-0.25 s is ``sec = -1, nanosec = 750_000_000``; the encoders split with floor division,
which gives exactly that, and the decoders invert it.  Stamps outside the ``int32`` second
range (years 1901..2038) raise :class:`~double_integrator_ros.core.errors.InputError`.

Byte identity with ``rclpy.serialization.serialize_message``: every field byte is identical.
The alignment padding bytes are not defined by CDR and Fast-CDR leaves them uninitialised
(they change from call to call); the encoders here write zeros there, so their output is
deterministic and deserialises to the same message.

Only numpy and :mod:`struct` are used; the module never imports rclpy or message packages,
so the replay tool runs on machines without ROS.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from .core.errors import InputError

__all__ = [
    'IMU_TYPE', 'ODOMETRY_TYPE', 'POINT_STAMPED_TYPE', 'POSE_STAMPED_TYPE',
    'VECTOR3_STAMPED_TYPE', 'ImuBatch', 'ImuEncoder', 'ImuMsg', 'OdometryEncoder',
    'PointStampedEncoder', 'PoseBatch', 'Vector3Batch', 'Vector3StampedEncoder',
    'decode_imu', 'decode_imu_many', 'decode_odometry_many', 'decode_point_stamped_many',
    'decode_pose_stamped_many', 'decode_vector3_stamped_many', 'encode_imu', 'encode_imu_many',
    'encode_odometry', 'encode_odometry_many', 'encode_point_stamped',
    'encode_point_stamped_many', 'encode_vector3_stamped', 'encode_vector3_stamped_many',
    'split_stamp',
]

#: ROS 2 type names of the messages handled here.
IMU_TYPE = 'sensor_msgs/msg/Imu'
ODOMETRY_TYPE = 'nav_msgs/msg/Odometry'
POSE_STAMPED_TYPE = 'geometry_msgs/msg/PoseStamped'
POINT_STAMPED_TYPE = 'geometry_msgs/msg/PointStamped'
VECTOR3_STAMPED_TYPE = 'geometry_msgs/msg/Vector3Stamped'

_NS = 1_000_000_000
_ENCAP_LE = b'\x00\x01\x00\x00'
_INT32_MIN = -(2 ** 31)
_INT32_MAX = 2 ** 31 - 1
#: float64 values after the header: Imu 4+9+3+9+3+9, Odometry 3+4+36+3+3+36.
_IMU_DOUBLES = 37
_ODOM_DOUBLES = 85
_HEAD = struct.Struct('<iII')        # sec, nanosec, frame_id length (at offset 4)
_HEAD_BE = struct.Struct('>iII')
_U32 = struct.Struct('<I')
_U32_BE = struct.Struct('>I')
_IMU_BODY = struct.Struct(f'<{_IMU_DOUBLES}d')
_IMU_BODY_BE = struct.Struct(f'>{_IMU_DOUBLES}d')


# --------------------------------------------------------------------------- stamps + layout
def split_stamp(stamp_ns: int) -> tuple[int, int]:
    """Split a stamp in nanoseconds into ``(sec, nanosec)`` of ``builtin_interfaces/Time``.

    Parameters
    ----------
    stamp_ns : int
        Time in ns (may be negative; ``nanosec`` stays in ``[0, 1e9)`` as ROS 2 defines).

    Raises
    ------
    InputError
        If the seconds do not fit ``int32``.
    """
    sec, nsec = divmod(int(stamp_ns), _NS)
    if not _INT32_MIN <= sec <= _INT32_MAX:
        msg = (f'stamp_ns {stamp_ns!r} is outside the int32 seconds range of '
               'builtin_interfaces/Time')
        raise InputError(msg)
    return sec, nsec


def _split_stamps(stamp_ns: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    st = np.asarray(stamp_ns)
    if st.ndim != 1 or not (np.issubdtype(st.dtype, np.integer) or st.size == 0):
        msg = f'stamp_ns must be a 1-D integer array of ns, got dtype {st.dtype} shape {st.shape}'
        raise InputError(msg)
    st = st.astype(np.int64, copy=False)
    sec, nsec = np.divmod(st, _NS)
    if st.size and (sec.min() < _INT32_MIN or sec.max() > _INT32_MAX):
        bad = st[(sec < _INT32_MIN) | (sec > _INT32_MAX)][0]
        msg = (f'stamp_ns {int(bad)!r} is outside the int32 seconds range of '
               'builtin_interfaces/Time')
        raise InputError(msg)
    return sec.astype('<i4'), nsec.astype('<u4')


def _align(pos: int, size: int) -> int:
    """Align an absolute buffer offset to ``size`` relative to the encapsulation header."""
    return 4 + ((pos - 4 + size - 1) // size) * size


def _cdr_string(text: str, name: str) -> bytes:
    if not isinstance(text, str):
        msg = f'{name} must be a str, got {text!r}'
        raise InputError(msg)
    raw = text.encode('utf-8')
    if b'\x00' in raw:
        msg = f'{name} must not contain NUL characters, got {text!r}'
        raise InputError(msg)
    return _U32.pack(len(raw) + 1) + raw + b'\x00'


class _Layout(NamedTuple):
    """Offsets of one message shape: header string length(s) fix everything else."""

    frame_len: int            # CDR length field of header.frame_id (incl. NUL)
    child_len_off: int        # offset of the second string's length field, or -1
    child_len: int            # its CDR length field, or -1
    data_off: int             # offset of the first float64 after the strings
    size: int                 # total message size in bytes


def _layout(frame_len: int, n_doubles: int, child_len: int = -1) -> _Layout:
    pos = 16 + frame_len
    child_off = -1
    if child_len >= 0:
        child_off = _align(pos, 4)
        pos = child_off + 4 + child_len
    data_off = _align(pos, 8)
    return _Layout(frame_len, child_off, child_len, data_off, data_off + 8 * n_doubles)


def _prefix(frame_id: str, n_doubles: int, child_frame_id: str | None = None
            ) -> tuple[bytes, _Layout]:
    """Bytes between the stamp and the first float64 (strings + zero padding) and the layout."""
    head = _cdr_string(frame_id, 'frame_id')
    child = b'' if child_frame_id is None else _cdr_string(child_frame_id, 'child_frame_id')
    lay = _layout(len(head) - 4, n_doubles, len(child) - 4 if child else -1)
    mid = bytearray(head)
    if child:
        mid += bytes(lay.child_len_off - 12 - len(mid)) + child
    mid += bytes(lay.data_off - 12 - len(mid))
    return bytes(mid), lay


def _vec(values: object, n: int, name: str) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)  # type: ignore[attr-defined]
    except (TypeError, ValueError) as err:
        msg = f'{name} must be {n} real numbers, got {values!r}'
        raise InputError(msg) from err
    if len(out) != n:
        msg = f'{name} must have {n} values, got {len(out)}: {values!r}'
        raise InputError(msg)
    return out


def _arr(values: npt.ArrayLike, shape: tuple[int, ...], name: str) -> np.ndarray:
    try:
        out = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as err:
        msg = f'{name} must be a real array of shape {shape}, got {values!r}'
        raise InputError(msg) from err
    if out.shape != shape:
        msg = f'{name} must have shape {shape}, got {out.shape}'
        raise InputError(msg)
    return out


# --------------------------------------------------------------------------- Imu decoding
class ImuMsg(NamedTuple):
    """One ``sensor_msgs/msg/Imu`` (SI units: rad/s, m/s^2; quaternion x, y, z, w)."""

    stamp_ns: int
    frame_id: str
    orientation_xyzw: tuple[float, float, float, float]
    orientation_covariance: tuple[float, ...]
    angular_velocity: tuple[float, float, float]
    angular_velocity_covariance: tuple[float, ...]
    linear_acceleration: tuple[float, float, float]
    linear_acceleration_covariance: tuple[float, ...]


_frame_cache: dict[bytes, str] = {}


def _decode_text(raw: bytes | memoryview, name: str) -> str:
    key = bytes(raw)
    text = _frame_cache.get(key)
    if text is None:
        try:
            text = key.decode('utf-8')
        except UnicodeDecodeError as err:
            msg = f'{name} is not valid UTF-8: {key!r}'
            raise InputError(msg) from err
        if len(_frame_cache) < 256:
            _frame_cache[key] = text
    return text


def decode_imu(buf: bytes | bytearray | memoryview) -> ImuMsg:
    """Decode one CDR-serialised ``sensor_msgs/msg/Imu`` (the live node's hot path).

    Parameters
    ----------
    buf : bytes-like
        The serialised message, starting with the 4-byte encapsulation header.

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
    off = 4 + ((end + 3) & ~7)       # _align(end, 8), inlined for speed
    if off + 296 > n:
        msg = f'Imu CDR buffer truncated: {n} bytes, frame_id length {slen} needs {off + 296}'
        raise InputError(msg)
    frame = _decode_text(buf[16:end - 1] if slen else b'', 'frame_id')
    v = body.unpack_from(buf, off)
    return ImuMsg(sec * _NS + nsec, frame, v[0:4], v[4:13], v[13:16], v[16:25], v[25:28],
                  v[28:37])


@dataclass(frozen=True, eq=False)
class ImuBatch:
    """Many IMU samples as arrays (index = message order), SI units.

    ``frame_id`` is the first message's frame; ``frame_ids`` lists every distinct frame in
    order of first appearance (more than one entry means the input mixes frames).
    """

    stamp_ns: np.ndarray                  # (N,) int64, ns
    frame_id: str
    orientation_xyzw: np.ndarray          # (N, 4) quaternion x, y, z, w
    orientation_cov0: np.ndarray          # (N,) orientation_covariance[0]; -1 = no orientation
    angular_velocity_rad_s: np.ndarray    # (N, 3) rad/s
    linear_acceleration_mps2: np.ndarray  # (N, 3) m/s^2, specific force (gravity included)
    frame_ids: tuple[str, ...] = field(default=())

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])

    @property
    def has_orientation(self) -> np.ndarray:
        """(N,) bool: the message carries an orientation (REP-145: covariance[0] != -1)."""
        return self.orientation_cov0 != -1.0

    @property
    def mixed_frames(self) -> bool:
        """True when the messages do not all have the same ``header.frame_id``."""
        return len(self.frame_ids) > 1


#: Messages for the bulk decoders: bytes-likes, or an (N, size) uint8 array of N messages.
_Messages = Sequence[bytes | bytearray | memoryview] | np.ndarray


class _Bulk(NamedTuple):
    stamp_ns: np.ndarray
    values: dict[str, np.ndarray]
    frame_ids: tuple[str, ...]
    child_frame_ids: tuple[str, ...]
    first_frame: str
    first_child: str


def _take(col: np.ndarray, loc: np.ndarray | None) -> np.ndarray:
    """Copy of a strided field view, all rows (``loc`` None) or the rows ``loc``."""
    return np.array(col) if loc is None else col[loc]


def _rec(joined: bytes | memoryview, size: int, spec: dict[str, tuple[str, int]]) -> np.ndarray:
    """Zero-copy structured view of ``joined`` (messages of ``size`` bytes) at fixed offsets."""
    names = list(spec)
    dt = np.dtype({'names': names, 'formats': [spec[k][0] for k in names],
                   'offsets': [spec[k][1] for k in names], 'itemsize': size})
    return np.frombuffer(joined, dt)


def _strings(rec: np.ndarray, loc: np.ndarray | None, dst: np.ndarray, length: int,
             name: str, key: str) -> dict[int, str]:
    """Distinct strings (CDR length ``length``) -> {first output index: text}."""
    if length <= 1:
        return {int(dst[0]): ''}
    if _take(rec[key + '_nul'], loc).any():
        msg = f'{name} string is not NUL-terminated (CDR length {length})'
        raise InputError(msg)
    col = _take(rec[key], loc)
    if (col == col[0]).all():
        return {int(dst[0]): _decode_text(col[0], name)}
    uniq, first = np.unique(col, return_index=True)
    return {int(dst[f]): _decode_text(u, name) for u, f in zip(uniq, first, strict=True)}


def _bulk_decode(bufs: _Messages, type_name: str,
                 n_doubles: int, fields: dict[str, tuple[int, int]], two_strings: bool = False
                 ) -> _Bulk:
    """Vectorised decoder of "Header, [string], float64 * n" messages.

    Messages are grouped by total size and then by their string lengths (which fix every
    offset); each size group is one ``b''.join`` viewed through structured dtypes at the
    group's offsets, so the bytes are copied once into the output arrays.
    """
    n = len(bufs)
    stamp = np.empty(n, np.int64)
    values = {k: np.empty((n, c) if c > 1 else n, np.float64) for k, (_, c) in fields.items()}
    frames: dict[int, str] = {}
    childs: dict[int, str] = {}
    if n == 0:
        return _Bulk(stamp, values, (), (), '', '')
    if isinstance(bufs, np.ndarray):
        if bufs.ndim != 2 or bufs.dtype != np.uint8:
            msg = (f'{type_name}: an array of messages must be 2-D uint8 (N, size), got '
                   f'dtype {bufs.dtype} shape {bufs.shape}')
            raise InputError(msg)
        if bufs.shape[1] < 16:
            msg = f'{type_name} CDR buffer too short: {bufs.shape[1]} bytes (message 0)'
            raise InputError(msg)
        flat = memoryview(np.ascontiguousarray(bufs)).cast('B')
        _bulk_group(flat, bufs.shape[1], np.arange(n), type_name, n_doubles, fields,
                    two_strings, stamp, values, frames, childs)
        return _finish(stamp, values, frames, childs)
    sizes = np.fromiter(map(len, bufs), dtype=np.int64, count=n)
    if sizes.min() == sizes.max():
        groups: list[tuple[int, np.ndarray]] = [(int(sizes[0]), np.arange(n))]
    else:
        order = np.argsort(sizes, kind='stable')
        bounds = np.flatnonzero(np.diff(sizes[order])) + 1
        groups = [(int(sizes[g[0]]), g) for g in np.split(order, bounds)]
    for size, grp in groups:
        if size < 16:
            msg = f'{type_name} CDR buffer too short: {size} bytes (message {int(grp[0])})'
            raise InputError(msg)
        joined = b''.join(bufs) if len(grp) == n else b''.join([bufs[i] for i in grp])
        _bulk_group(joined, size, grp, type_name, n_doubles, fields, two_strings, stamp,
                    values, frames, childs)
    return _finish(stamp, values, frames, childs)


def _finish(stamp: np.ndarray, values: dict[str, np.ndarray], frames: dict[int, str],
            childs: dict[int, str]) -> _Bulk:
    f_sorted = tuple(frames[i] for i in sorted(frames))
    c_sorted = tuple(childs[i] for i in sorted(childs))
    return _Bulk(stamp, values, tuple(dict.fromkeys(f_sorted)), tuple(dict.fromkeys(c_sorted)),
                 frames[min(frames)], childs[min(childs)] if childs else '')


def _bulk_group(joined: bytes | memoryview, size: int, grp: np.ndarray, type_name: str,
                n_doubles: int, fields: dict[str, tuple[int, int]], two_strings: bool,
                stamp: np.ndarray, values: dict[str, np.ndarray], frames: dict[int, str],
                childs: dict[int, str]) -> None:
    """Decode one group of equal-size messages; ``grp`` are their output indices."""
    enc = _rec(joined, size, {'e0': ('u1', 0), 'e1': ('u1', 1)})
    e0, e1 = enc['e0'], enc['e1']
    le = (e0 == 0) & (e1 == 1)
    be = (e0 == 0) & (e1 == 0)
    if not (le | be).all():
        bad = int(np.flatnonzero(~(le | be))[0])
        msg = (f'{type_name}: unsupported CDR encapsulation '
               f'{bytes(joined[bad * size:bad * size + 4]).hex()!r} '
               f'in message {int(grp[bad])} (want 0001 or 0000)')
        raise InputError(msg)
    for end, sel in (('<', le), ('>', be)):
        if not sel.any():
            continue
        rows = None if sel.all() else np.flatnonzero(sel)
        dst_rows = grp if rows is None else grp[rows]
        head = _rec(joined, size, {'sec': (end + 'i4', 4), 'nsec': (end + 'u4', 8),
                                   'slen': (end + 'u4', 12)})
        stamp[dst_rows] = (_take(head['sec'], rows).astype(np.int64) * _NS
                           + _take(head['nsec'], rows).astype(np.int64))
        key = _take(head['slen'], rows).astype(np.int64)
        if two_strings:
            clen = np.empty_like(key)
            for fl in np.unique(key):
                coff = _layout(int(fl), n_doubles, 0).child_len_off
                hit = key == fl
                if coff + 4 > size:
                    msg = (f'{type_name} CDR buffer truncated: {size} bytes, frame_id length '
                           f'{int(fl)} (message {int(dst_rows[np.flatnonzero(hit)[0]])})')
                    raise InputError(msg)
                cl = _take(_rec(joined, size, {'c': (end + 'u4', coff)})['c'], rows)
                clen[hit] = cl[hit]
            key = key * (1 << 32) + clen
        one = key.min() == key.max()
        for kv in ([int(key[0])] if one else np.unique(key).tolist()):
            sub = None if one else np.flatnonzero(key == kv)
            loc = rows if sub is None else (sub if rows is None else rows[sub])
            dst = dst_rows if sub is None else dst_rows[sub]
            fl, cl = (kv >> 32, kv & 0xFFFFFFFF) if two_strings else (kv, -1)
            lay = _layout(fl, n_doubles, cl)
            if lay.size > size:
                lens = f'{fl}' if cl < 0 else f'{fl} and {cl}'
                msg = (f'{type_name} CDR buffer truncated: {size} bytes, string lengths {lens} '
                       f'need {lay.size} (message {int(dst[0])})')
                raise InputError(msg)
            spec: dict[str, tuple[str, int]] = {
                name: (f'{end}f8' if c == 1 else f'({c},){end}f8', lay.data_off + 8 * s)
                for name, (s, c) in fields.items()}
            if fl > 1:
                spec['f'] = (f'S{fl - 1}', 16)
                spec['f_nul'] = ('u1', 16 + fl - 1)
            if cl > 1:
                spec['c'] = (f'S{cl - 1}', lay.child_len_off + 4)
                spec['c_nul'] = ('u1', lay.child_len_off + 4 + cl - 1)
            rec = _rec(joined, size, spec)
            frames.update(_strings(rec, loc, dst, fl, 'frame_id', 'f'))
            if two_strings:
                childs.update(_strings(rec, loc, dst, cl, 'child_frame_id', 'c'))
            for name in fields:
                values[name][dst] = _take(rec[name], loc)


def decode_imu_many(bufs: _Messages) -> ImuBatch:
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
    fields = {'q': (0, 4), 'c0': (4, 1), 'w': (13, 3), 'a': (25, 3)}
    b = _bulk_decode(bufs, IMU_TYPE, _IMU_DOUBLES, fields)
    return ImuBatch(b.stamp_ns, b.first_frame, b.values['q'], b.values['c0'], b.values['w'],
                    b.values['a'], b.frame_ids)


# --------------------------------------------------------------------------- other decoders
@dataclass(frozen=True, eq=False)
class PoseBatch:
    """Ground-truth-like samples decoded from Odometry, PoseStamped or PointStamped.

    ``orientation_xyzw`` is None for PointStamped; the twist fields are None unless the
    messages are Odometry, where they are in ``child_frame_id`` (the body frame) as
    nav_msgs/Odometry defines.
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


def decode_odometry_many(bufs: _Messages) -> PoseBatch:
    """Decode many CDR ``nav_msgs/msg/Odometry`` (pose in frame_id, twist in child frame)."""
    fields = {'p': (0, 3), 'q': (3, 4), 'v': (43, 3), 'w': (46, 3)}
    b = _bulk_decode(bufs, ODOMETRY_TYPE, _ODOM_DOUBLES, fields, two_strings=True)
    return PoseBatch(ODOMETRY_TYPE, b.stamp_ns, b.values['p'], b.values['q'], b.values['v'],
                     b.values['w'], b.first_frame, b.first_child, b.frame_ids)


def decode_pose_stamped_many(bufs: _Messages) -> PoseBatch:
    """Decode many CDR ``geometry_msgs/msg/PoseStamped``."""
    b = _bulk_decode(bufs, POSE_STAMPED_TYPE, 7, {'p': (0, 3), 'q': (3, 4)})
    return PoseBatch(POSE_STAMPED_TYPE, b.stamp_ns, b.values['p'], b.values['q'], None, None,
                     b.first_frame, '', b.frame_ids)


def decode_point_stamped_many(bufs: _Messages) -> PoseBatch:
    """Decode many CDR ``geometry_msgs/msg/PointStamped``."""
    b = _bulk_decode(bufs, POINT_STAMPED_TYPE, 3, {'p': (0, 3)})
    return PoseBatch(POINT_STAMPED_TYPE, b.stamp_ns, b.values['p'], None, None, None,
                     b.first_frame, '', b.frame_ids)


def decode_vector3_stamped_many(bufs: _Messages
                                ) -> Vector3Batch:
    """Decode many CDR ``geometry_msgs/msg/Vector3Stamped``."""
    b = _bulk_decode(bufs, VECTOR3_STAMPED_TYPE, 3, {'v': (0, 3)})
    return Vector3Batch(b.stamp_ns, b.values['v'], b.first_frame, b.frame_ids)


# --------------------------------------------------------------------------- encoders
class _TemplateEncoder:
    """Fixed frame ids: the string bytes are packed once; ``encode`` packs stamp + floats."""

    _n_doubles = 0

    def __init__(self, frame_id: str, child_frame_id: str | None = None) -> None:
        self.frame_id = frame_id
        self._mid, self._layout = _prefix(frame_id, self._n_doubles, child_frame_id)
        self._struct = struct.Struct(f'<4siI{len(self._mid)}s{self._n_doubles}d')
        self._cache: dict[tuple, tuple[np.dtype, np.ndarray]] = {}

    @property
    def size(self) -> int:
        """Size in bytes of every message this encoder produces."""
        return self._layout.size

    def _pack(self, stamp_ns: int, values: Sequence[float]) -> bytes:
        sec, nsec = divmod(stamp_ns, _NS)
        if not _INT32_MIN <= sec <= _INT32_MAX:
            split_stamp(stamp_ns)       # raises with the message
        try:
            return self._struct.pack(_ENCAP_LE, sec, nsec, self._mid, *values)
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
        tmpl['e'] = np.void(_ENCAP_LE)
        tmpl['mid'] = np.void(self._mid)
        for arr, start in fixed:
            tmpl[f'b{start}'] = arr
        return dt, tmpl

    def _many(self, stamp_ns: npt.ArrayLike, blocks: Sequence[tuple[np.ndarray, int]],
              as_array: bool = False) -> list[bytes] | np.ndarray:
        sec, nsec = _split_stamps(stamp_ns)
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
        return self._many(stamp_ns, [(_arr(xyz, (n, 3), 'xyz'), 0)], as_array)


class PointStampedEncoder(Vector3StampedEncoder):
    """``geometry_msgs/msg/PointStamped`` with a fixed ``frame_id`` (same wire layout)."""


class ImuEncoder(_TemplateEncoder):
    """``sensor_msgs/msg/Imu`` with a fixed ``frame_id``."""

    _n_doubles = _IMU_DOUBLES

    def encode(self, stamp_ns: int, orientation_xyzw: Sequence[float],
               orientation_covariance: Sequence[float], angular_velocity: Sequence[float],
               angular_velocity_covariance: Sequence[float],
               linear_acceleration: Sequence[float],
               linear_acceleration_covariance: Sequence[float]) -> bytes:
        """Serialise one message (rad/s, m/s^2, quaternion x, y, z, w; 3x3 row-major)."""
        vals = (_vec(orientation_xyzw, 4, 'orientation_xyzw')
                + _vec(orientation_covariance, 9, 'orientation_covariance')
                + _vec(angular_velocity, 3, 'angular_velocity')
                + _vec(angular_velocity_covariance, 9, 'angular_velocity_covariance')
                + _vec(linear_acceleration, 3, 'linear_acceleration')
                + _vec(linear_acceleration_covariance, 9, 'linear_acceleration_covariance'))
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
            return np.broadcast_to(a, (n, 9)) if a.shape == (9,) else _arr(a, (n, 9), name)

        return self._many(stamp_ns, [
            (_arr(orientation_xyzw, (n, 4), 'orientation_xyzw'), 0),
            (cov(orientation_covariance, 'orientation_covariance'), 4),
            (_arr(angular_velocity, (n, 3), 'angular_velocity'), 13),
            (cov(angular_velocity_covariance, 'angular_velocity_covariance'), 16),
            (_arr(linear_acceleration, (n, 3), 'linear_acceleration'), 25),
            (cov(linear_acceleration_covariance, 'linear_acceleration_covariance'), 28)],
            as_array)


class OdometryEncoder(_TemplateEncoder):
    """``nav_msgs/msg/Odometry`` with fixed frames and (by default) fixed covariances.

    Covariances given to the constructor are packed once; ``encode`` then packs only the
    stamp, pose and twist.  Passing a covariance to ``encode`` overrides it for that message.
    """

    _n_doubles = _ODOM_DOUBLES

    def __init__(self, frame_id: str, child_frame_id: str,
                 pose_covariance36: npt.ArrayLike | None = None,
                 twist_covariance36: npt.ArrayLike | None = None) -> None:
        self.frame_id = frame_id
        self.child_frame_id = child_frame_id
        self._mid, self._layout = _prefix(frame_id, _ODOM_DOUBLES, child_frame_id)
        self._cache = {}
        self.pose_covariance36 = _arr(np.zeros(36) if pose_covariance36 is None
                                      else pose_covariance36, (36,), 'pose_covariance36')
        self.twist_covariance36 = _arr(np.zeros(36) if twist_covariance36 is None
                                       else twist_covariance36, (36,), 'twist_covariance36')
        self._pcov = self.pose_covariance36.astype('<f8').tobytes()
        self._tcov = self.twist_covariance36.astype('<f8').tobytes()
        self._struct = struct.Struct(f'<4siI{len(self._mid)}s7d288s6d288s')

    def encode(self, stamp_ns: int, position: Sequence[float],
               orientation_xyzw: Sequence[float],
               pose_covariance36: npt.ArrayLike | None = None,
               linear: Sequence[float] = (0.0, 0.0, 0.0),
               angular: Sequence[float] = (0.0, 0.0, 0.0),
               twist_covariance36: npt.ArrayLike | None = None) -> bytes:
        """Serialise one message (m, quaternion x, y, z, w; twist in child frame, m/s, rad/s)."""
        sec, nsec = divmod(stamp_ns, _NS)
        if not _INT32_MIN <= sec <= _INT32_MAX:
            split_stamp(stamp_ns)
        pc = self._pcov if pose_covariance36 is None else _arr(
            pose_covariance36, (36,), 'pose_covariance36').astype('<f8').tobytes()
        tc = self._tcov if twist_covariance36 is None else _arr(
            twist_covariance36, (36,), 'twist_covariance36').astype('<f8').tobytes()
        try:
            px, py, pz = position
            qx, qy, qz, qw = orientation_xyzw
            vx, vy, vz = linear
            wx, wy, wz = angular
            return self._struct.pack(_ENCAP_LE, sec, nsec, self._mid, px, py, pz, qx, qy, qz,
                                     qw, pc, vx, vy, vz, wx, wy, wz, tc)
        except (struct.error, ValueError, TypeError) as err:
            msg = (f'cannot encode Odometry position={position!r} orientation={orientation_xyzw!r}'
                   f' linear={linear!r} angular={angular!r}: {err}')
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
            return np.broadcast_to(a, (n, 36)) if a.shape == (36,) else _arr(a, (n, 36), name)

        zeros = np.zeros((n, 3))
        return self._many(stamp_ns, [
            (_arr(position, (n, 3), 'position'), 0),
            (_arr(orientation_xyzw, (n, 4), 'orientation_xyzw'), 3),
            (cov(pose_covariance36, self.pose_covariance36, 'pose_covariance36'), 7),
            (zeros if linear is None else _arr(linear, (n, 3), 'linear'), 43),
            (zeros if angular is None else _arr(angular, (n, 3), 'angular'), 46),
            (cov(twist_covariance36, self.twist_covariance36, 'twist_covariance36'), 49)],
            as_array)


class PoseStampedEncoder(_TemplateEncoder):
    """``geometry_msgs/msg/PoseStamped`` with a fixed ``frame_id`` (used by tests/tools)."""

    _n_doubles = 7

    def encode(self, stamp_ns: int, position: Sequence[float],
               orientation_xyzw: Sequence[float]) -> bytes:
        """Serialise one message (m, quaternion x, y, z, w)."""
        return self._pack(stamp_ns, _vec(position, 3, 'position')
                          + _vec(orientation_xyzw, 4, 'orientation_xyzw'))

    def encode_many(self, stamp_ns: npt.ArrayLike, position: npt.ArrayLike,
                    orientation_xyzw: npt.ArrayLike, *, as_array: bool = False
                    ) -> list[bytes] | np.ndarray:
        """Serialise N messages: ``position`` (N, 3), ``orientation_xyzw`` (N, 4)."""
        n = np.shape(stamp_ns)[0] if np.ndim(stamp_ns) else 0
        return self._many(stamp_ns, [(_arr(position, (n, 3), 'position'), 0),
                                     (_arr(orientation_xyzw, (n, 4), 'orientation_xyzw'), 3)],
                          as_array)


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
