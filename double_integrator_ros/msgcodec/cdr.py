"""CDR primitives shared by the decoders and encoders: stamps, alignment, strings, layouts.

See the package docstring (:mod:`double_integrator_ros.msgcodec`) for the wire format.
Strings read from the wire go through :func:`decode_text`, whose cache of decoded frame ids
is bounded in entries and in the size of each entry (issue 14: distinct 1 MB frame ids
must not grow the node's memory).
"""

from __future__ import annotations

import struct
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ..core.errors import InputError

#: ROS 2 type names of the messages handled here.
IMU_TYPE = 'sensor_msgs/msg/Imu'
ODOMETRY_TYPE = 'nav_msgs/msg/Odometry'
POSE_STAMPED_TYPE = 'geometry_msgs/msg/PoseStamped'
POINT_STAMPED_TYPE = 'geometry_msgs/msg/PointStamped'
VECTOR3_STAMPED_TYPE = 'geometry_msgs/msg/Vector3Stamped'
NAVSATFIX_TYPE = 'sensor_msgs/msg/NavSatFix'
TWIST_COV_STAMPED_TYPE = 'geometry_msgs/msg/TwistWithCovarianceStamped'
FLUID_PRESSURE_TYPE = 'sensor_msgs/msg/FluidPressure'
POSE_COV_STAMPED_TYPE = 'geometry_msgs/msg/PoseWithCovarianceStamped'

NS = 1_000_000_000
ENCAP_LE = b'\x00\x01\x00\x00'
INT32_MIN = -(2 ** 31)
INT32_MAX = 2 ** 31 - 1
#: float64 values after the header: Imu 4+9+3+9+3+9, Odometry 3+4+36+3+3+36,
#: NavSatFix 3+9 (between its status and its covariance type), TwistWithCovarianceStamped
#: 3+3+36, FluidPressure 1+1, PoseWithCovarianceStamped 3+4+36.
IMU_DOUBLES = 37
ODOM_DOUBLES = 85
NAVSATFIX_DOUBLES = 12
TWIST_COV_DOUBLES = 42
FLUID_PRESSURE_DOUBLES = 2
POSE_COV_DOUBLES = 43
#: NavSatFix's small fields: ``status.status`` int8 and ``status.service`` uint16 before the
#: doubles, ``position_covariance_type`` uint8 after them (numpy codes, each aligned to its
#: own size).
NAVSATFIX_HEAD = {'status': 'i1', 'service': 'u2'}
NAVSATFIX_TAIL = {'position_covariance_type': 'u1'}
#: Longest ``header.frame_id`` (UTF-8 bytes, without the NUL) that :func:`decode_imu`
#: decodes; a longer one is reported as ``frame_id=None`` (the node refuses the message as
#: a wrong frame).  TF frame names are short; 256 bytes leaves room for any real one.
MAX_FRAME_ID_BYTES = 256
#: The text cache keeps at most this many strings, each of at most MAX_FRAME_ID_BYTES.
TEXT_CACHE_ENTRIES = 256

U32 = struct.Struct('<I')


# --------------------------------------------------------------------------- stamps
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
    sec, nsec = divmod(int(stamp_ns), NS)
    if not INT32_MIN <= sec <= INT32_MAX:
        msg = (f'stamp_ns {stamp_ns!r} is outside the int32 seconds range of '
               'builtin_interfaces/Time')
        raise InputError(msg)
    return sec, nsec


def split_stamps(stamp_ns: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """:func:`split_stamp` of a 1-D integer array: ``(sec '<i4', nanosec '<u4')`` arrays."""
    st = np.asarray(stamp_ns)
    if st.ndim != 1 or not (np.issubdtype(st.dtype, np.integer) or st.size == 0):
        msg = f'stamp_ns must be a 1-D integer array of ns, got dtype {st.dtype} shape {st.shape}'
        raise InputError(msg)
    st = st.astype(np.int64, copy=False)
    sec, nsec = np.divmod(st, NS)
    if st.size and (sec.min() < INT32_MIN or sec.max() > INT32_MAX):
        bad = st[(sec < INT32_MIN) | (sec > INT32_MAX)][0]
        msg = (f'stamp_ns {int(bad)!r} is outside the int32 seconds range of '
               'builtin_interfaces/Time')
        raise InputError(msg)
    return sec.astype('<i4'), nsec.astype('<u4')


# --------------------------------------------------------------------------- layout
def align(pos: int, size: int) -> int:
    """Align an absolute buffer offset to ``size`` relative to the encapsulation header."""
    return 4 + ((pos - 4 + size - 1) // size) * size


def cdr_string(text: str, name: str) -> bytes:
    """A CDR string: ``uint32`` length including the NUL, the UTF-8 bytes, the NUL."""
    if not isinstance(text, str):
        msg = f'{name} must be a str, got {text!r}'
        raise InputError(msg)
    raw = text.encode('utf-8')
    if b'\x00' in raw:
        msg = f'{name} must not contain NUL characters, got {text!r}'
        raise InputError(msg)
    return U32.pack(len(raw) + 1) + raw + b'\x00'


class Layout(NamedTuple):
    """Offsets of one message shape: header string length(s) fix everything else."""

    frame_len: int            # CDR length field of header.frame_id (incl. NUL)
    child_len_off: int        # offset of the second string's length field, or -1
    child_len: int            # its CDR length field, or -1
    data_off: int             # offset of the first float64 after the strings
    size: int                 # total message size in bytes
    head_off: tuple[int, ...] = ()   # offsets of the small fields before the doubles
    tail_off: tuple[int, ...] = ()   # offsets of the small fields after the doubles


def layout(frame_len: int, n_doubles: int, child_len: int = -1, head: tuple[int, ...] = (),
           tail: tuple[int, ...] = ()) -> Layout:
    """Layout of "Header, [string], [head], float64 * n_doubles, [tail]".

    ``head`` and ``tail`` are the byte sizes of small scalar fields (NavSatFix's status,
    service and covariance type), each aligned to its own size.
    """
    pos = 16 + frame_len
    child_off = -1
    if child_len >= 0:
        child_off = align(pos, 4)
        pos = child_off + 4 + child_len
    head_off = []
    for size in head:
        pos = align(pos, size)
        head_off.append(pos)
        pos += size
    data_off = align(pos, 8)
    pos = data_off + 8 * n_doubles
    tail_off = []
    for size in tail:
        pos = align(pos, size)
        tail_off.append(pos)
        pos += size
    return Layout(frame_len, child_off, child_len, data_off, pos, tuple(head_off),
                  tuple(tail_off))


def prefix(frame_id: str, n_doubles: int, child_frame_id: str | None = None
           ) -> tuple[bytes, Layout]:
    """Bytes between the stamp and the first float64 (strings + zero padding) and the layout."""
    head = cdr_string(frame_id, 'frame_id')
    child = b'' if child_frame_id is None else cdr_string(child_frame_id, 'child_frame_id')
    lay = layout(len(head) - 4, n_doubles, len(child) - 4 if child else -1)
    mid = bytearray(head)
    if child:
        mid += bytes(lay.child_len_off - 12 - len(mid)) + child
    mid += bytes(lay.data_off - 12 - len(mid))
    return bytes(mid), lay


# --------------------------------------------------------------------------- strings
_text_cache: dict[bytes, str] = {}


def decode_text(raw: bytes | memoryview, name: str) -> str:
    """The UTF-8 text of a string's bytes (without the NUL); short strings are cached.

    The cache (a message stream repeats one frame id) holds at most
    :data:`TEXT_CACHE_ENTRIES` strings of at most :data:`MAX_FRAME_ID_BYTES` bytes each and
    starts afresh when full, so its size is bounded whatever the input; longer strings are
    decoded every time.

    Raises
    ------
    InputError
        The bytes are not valid UTF-8.
    """
    key = bytes(raw)
    text = _text_cache.get(key)
    if text is None:
        try:
            text = key.decode('utf-8')
        except UnicodeDecodeError as err:
            msg = f'{name} is not valid UTF-8: {key[:64]!r}{"..." if len(key) > 64 else ""}'
            raise InputError(msg) from err
        if len(key) <= MAX_FRAME_ID_BYTES:
            if len(_text_cache) >= TEXT_CACHE_ENTRIES:
                _text_cache.clear()
            _text_cache[key] = text
    return text


def text_cache_size() -> tuple[int, int]:
    """``(entries, bytes)`` held by the text cache: UTF-8 bytes of its keys and values."""
    return len(_text_cache), sum(len(k) + len(v.encode('utf-8'))
                                 for k, v in _text_cache.items())


# --------------------------------------------------------------------------- arguments
def as_floats(values: object, n: int, name: str) -> tuple[float, ...]:
    """``n`` floats from a sequence (one message's field), or an InputError naming it."""
    try:
        out = tuple(float(v) for v in values)  # type: ignore[attr-defined]
    except (TypeError, ValueError) as err:
        msg = f'{name} must be {n} real numbers, got {values!r}'
        raise InputError(msg) from err
    if len(out) != n:
        msg = f'{name} must have {n} values, got {len(out)}: {values!r}'
        raise InputError(msg)
    return out


def float_array(values: npt.ArrayLike, shape: tuple[int, ...], name: str) -> np.ndarray:
    """A float64 array of exactly ``shape`` (N messages' field), or an InputError naming it."""
    try:
        out = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as err:
        msg = f'{name} must be a real array of shape {shape}, got {values!r}'
        raise InputError(msg) from err
    if out.shape != shape:
        msg = f'{name} must have shape {shape}, got {out.shape}'
        raise InputError(msg)
    return out
