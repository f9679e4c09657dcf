"""The attack cases of ``bench/fuzz_node.py``: hostile messages and parameter values.

``cases(rng, n, ...)`` yields ``(category, payload)`` in a seeded order (see the campaign's
docstring for the categories); the parameter tables say what the node must refuse, accept,
or what is only reported (``EXTREME``).
"""

from __future__ import annotations

import math
import random
import struct
from collections.abc import Iterator
from typing import Any

T0 = 1_700_000_000_000_000_000
DT_NS = 5_000_000
_NS = 1_000_000_000
_COV = [0.0] * 9
_Q1 = (0.0, 0.0, 0.0, 1.0)
_G = (0.0, 0.0, 9.80665)
_BAD_FLOATS = (math.nan, -math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, 1e200, 0.0)

#: Parameter values that every version of the node must refuse.
REFUSE: tuple[tuple[str, Any], ...] = (
    ('epsilon', 5.0), ('epsilon', -1.0), ('epsilon', math.nan), ('epsilon', math.inf),
    ('epsilon', 0.0), ('epsilon', 'x'), ('epsilon', [0.1, 0.2]), ('epsilon', True),
    ('k1', 0.0), ('k1', -math.inf), ('k2', math.nan), ('k3', -1.0), ('alpha3', 1.5),
    ('alpha3', 0.0), ('method', 'rk4'), ('method', 'x' * 1_000_000), ('method', 3),
    ('max_step', 0.0), ('max_step', -1.0), ('max_step', 2.0), ('max_step', math.nan),
    ('gravity', 1e9), ('gravity', -9.8), ('gravity', math.inf), ('max_gap', -1.0),
    ('max_gap', 1e9), ('max_accel', 0.0), ('max_accel', math.nan),
    ('initial_position', [1.0, 2.0]), ('initial_position', [0.0] * 100_000),
    ('initial_velocity', [math.nan, 0.0, 0.0]), ('initial_acceleration', 'abc'),
    ('diagnostics_period', 0.0), ('diagnostics_period', -1.0), ('log_throttle', -1.0),
    ('publish_odometry', 'yes'), ('world_frame', 'ned'), ('world_frame', 'x' * 1_000_000),
    ('fast_path', False), ('imu_queue_depth', 1), ('reset_queue_depth', 1000),
    ('no_orientation', 'estimate'), ('use_orientation', False), ('still_period', 2.0),
    ('parameter_queue_depth', 1),
)
#: Valid changes sent between the attacks (the final checks restore the start values).
ACCEPT: tuple[tuple[str, Any], ...] = (
    ('epsilon', 0.1), ('epsilon', 0.2), ('method', 'implicit'), ('max_gap', 1.0),
    ('imu_frame', 'imu_link'), ('imu_frame', ''), ('log_throttle', 0.5),
    ('initial_velocity', [0.1, 0.0, 0.0]),
)
#: In-range values that stalled or bloated the node before issue 14 items 2 and 8 were
#: fixed; sent only with ``extreme=True`` (``--extreme``) and reported, not judged.
EXTREME: tuple[tuple[str, Any], ...] = (
    ('max_step', 1e-10), ('max_step', 1e-300), ('odom_frame', 'o' * 1_000_000),
    ('odom_frame', ''), ('base_frame', ''), ('imu_frame', 'i' * 1_000_000),
)


#: The attack categories (``good``: clean messages in between).
KINDS = frozenset({'good', 'typed', 'stamp', 'raw', 'param'})


def _imu_bytes(stamp_ns: int, frame: str = 'imu_link', q: Any = _Q1, f: Any = _G,
               cov0: float = 0.0) -> bytes:
    from double_integrator_ros import msgcodec

    return msgcodec.encode_imu(stamp_ns, frame, q, [cov0] + _COV[1:], (0.0, 0.0, 0.0), _COV,
                               f, _COV)


def _with_stamp(buf: bytes, sec: int, nsec: int) -> bytes:
    b = bytearray(buf)
    struct.pack_into('<iI', b, 4, sec, nsec)
    return bytes(b)


def _typed(rng: random.Random, stamp_ns: int, huge: int) -> Any:
    from sensor_msgs.msg import Imu

    m = Imu()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, _NS)
    m.header.frame_id = 'imu_link'
    m.orientation.w = 1.0
    m.linear_acceleration.z = 9.80665
    kind = rng.randrange(7)
    a, q = m.linear_acceleration, m.orientation
    if kind == 0:        # huge (and distinct) frame ids
        m.header.frame_id = f'{rng.random()}' + 'f' * rng.randrange(huge)
    elif kind == 1:      # non-finite / extreme specific force
        setattr(a, 'xyz'[rng.randrange(3)], rng.choice(_BAD_FLOATS))
    elif kind == 2:      # absurd but finite acceleration
        a.x, a.y, a.z = (rng.uniform(-1e6, 1e6) for _ in range(3))
    elif kind == 3:      # bad quaternions
        q.x, q.y, q.z, q.w = rng.choice(((0.0, 0.0, 0.0, 0.0), (1e-200, 0, 0, 0),
                                         (1e200, 1e200, 0, 0), (0.5, 0.5, 0.5, 0.9),
                                         (math.nan, 0, 0, 1), (0, 0, 0, -math.inf)))
    elif kind == 4:      # orientation appears / disappears
        m.orientation_covariance[0] = rng.choice((-1.0, 0.0, math.nan))
    elif kind == 5:      # hostile covariances and angular velocity (ignored by the node)
        m.angular_velocity.x = rng.choice(_BAD_FLOATS)
        m.linear_acceleration_covariance[rng.randrange(9)] = rng.choice(_BAD_FLOATS)
    else:                # non-UTF-8-like and control characters in frame ids
        m.header.frame_id = rng.choice(('\x00imu', 'imu\ufffd', '\u202eknil_umi', ' ' * 300,
                                        '\n', 'imu_link\x00tail'))
    return m


def _stamp(rng: random.Random, good_ns: int) -> bytes:
    buf = _imu_bytes(good_ns)
    sec, nsec = divmod(good_ns, _NS)
    choice = rng.randrange(8)
    if choice == 0:
        return _with_stamp(buf, 0, 0)
    if choice == 1:
        return _with_stamp(buf, -rng.randrange(1, 2**31), rng.randrange(2**32))
    if choice == 2:
        return _with_stamp(buf, sec, rng.randrange(_NS, 2**32))       # nanosec >= 1e9
    if choice == 3:
        return buf                                                   # duplicate
    if choice == 4:
        return _imu_bytes(good_ns - rng.randrange(1, 400_000_000))   # out of order
    if choice == 5:
        return _with_stamp(buf, 2**31 - 1, 999_999_999)              # far future
    if choice == 6:
        return _imu_bytes(good_ns - rng.randrange(1, 10**6) * _NS)   # jump back
    return _imu_bytes(good_ns + rng.randrange(1, 10**4) * _NS)       # jump forward


def _raw(rng: random.Random, good_ns: int) -> bytes:
    whole = _imu_bytes(good_ns)
    b = bytearray(whole)
    choice = rng.randrange(9)
    if choice == 0:                                    # truncated anywhere
        return whole[:rng.randrange(len(whole))]
    if choice == 1:                                    # huge / off-by-one string lengths
        n = rng.choice((0x7FFF_FFFF, 0xFFFF_FFFF, 2**24, len(whole) - 15, len(whole), 0))
        struct.pack_into('<I', b, 12, n)
        return bytes(b)
    if choice == 2:                                    # random bytes
        return rng.randbytes(rng.randrange(1, 1024))
    if choice == 3:                                    # flipped bytes
        for _ in range(rng.randrange(1, 8)):
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
        return bytes(b)
    if choice == 4:                                    # unknown encapsulation
        b[0:2] = rng.choice((b'\x00\x02', b'\x00\x07', b'\x01\x01', b'\xff\xff'))
        return bytes(b)
    if choice == 5:                                    # trailing data
        return whole + rng.randbytes(rng.randrange(1, 4096))
    if choice == 6:                                    # invalid UTF-8 in frame_id
        b[16:18] = b'\xff\xfe'
        return bytes(b)
    if choice == 7:                                    # no NUL terminator
        b[16 + len('imu_link')] = ord('x')
        return bytes(b)
    return whole[:16] + rng.randbytes(len(whole) - 16)  # valid head, random body


def cases(rng: random.Random, n: int, huge: int = 4096, extreme: bool = False,
          param_every: int = 20, kinds: frozenset[str] = KINDS
          ) -> Iterator[tuple[str, Any]]:
    """``n`` attack cases ``(category, payload)``; good messages are interleaved (``good``).

    A payload is an Imu object or bytes to publish, or ``(name, value, refuse)`` for
    ``param`` (every ``param_every``-th case, cycling through the attack list; ``refuse``
    says what the node must do, None: not judged). Huge frame ids are up to ``huge``
    characters long. Categories not in ``kinds`` are replaced by good messages.
    """
    params = [(k, v, True) for k, v in REFUSE] + [(k, v, False) for k, v in ACCEPT]
    if extreme:
        params += [(k, v, None) for k, v in EXTREME]
    stamp = T0
    for i in range(n):
        stamp += DT_NS
        r = rng.random()
        kind = ('param' if i % param_every == param_every - 1 else 'good' if r < 0.25
                else 'typed' if r < 0.45 else 'stamp' if r < 0.6 else 'raw')
        if kind not in kinds:
            kind = 'good'
        if kind == 'param':
            yield kind, params[(i // param_every) % len(params)]
        elif kind == 'good':
            yield kind, _imu_bytes(stamp)
        elif kind == 'typed':
            yield kind, _typed(rng, stamp, huge)
        elif kind == 'stamp':
            yield kind, _stamp(rng, stamp)
        else:
            yield kind, _raw(rng, stamp)
