"""The ROS-free CDR codec against rclpy's own serialisation (Fast-CDR)."""

from __future__ import annotations

import struct
import subprocess
import sys

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, PoseStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu

from double_integrator_ros import msgcodec as mc
from double_integrator_ros.core.errors import InputError
from double_integrator_ros.msgcodec import cdr

FRAMES = ['', 'a', 'ab', 'abc', 'imu4', 'imu_5', 'base_l', 'odom_12', 'xsens_do', 'xsens_dot',
          'w\u00fcrld']        # last one: 2-byte UTF-8 character
STAMPS = [0, 1, 999_999_999, 1_000_000_000, 1_685_620_800_123_456_789, -1, -250_000_000,
          -1_000_000_001, 2 ** 31 * 10 ** 9 - 1, -(2 ** 31) * 10 ** 9]


def _set_stamp(header: object, stamp_ns: int) -> None:
    sec, nsec = divmod(stamp_ns, 10 ** 9)
    header.stamp.sec = sec
    header.stamp.nanosec = nsec


def _padding_mask(data: bytes, strings: int) -> np.ndarray:
    """True at the alignment padding bytes (Fast-CDR leaves them uninitialised)."""
    mask = np.zeros(len(data), bool)
    pos = 12
    for k in range(strings):
        if k:
            start = pos
            pos = cdr.align(pos, 4)
            mask[start:pos] = True
        (slen,) = struct.unpack_from('<I', data, pos)
        pos += 4 + slen
    start = pos
    mask[start:cdr.align(pos, 8)] = True
    return mask


def assert_same_cdr(ours: bytes, theirs: bytes, strings: int = 1) -> None:
    """Every field byte identical; our padding bytes are zero."""
    assert len(ours) == len(theirs)
    a = np.frombuffer(ours, np.uint8)
    b = np.frombuffer(theirs, np.uint8)
    pad = _padding_mask(ours, strings)
    assert np.array_equal(a[~pad], b[~pad])
    assert not a[pad].any()


def _imu_msg(rng: np.random.Generator, stamp_ns: int, frame: str) -> tuple[Imu, np.ndarray]:
    v = rng.normal(size=37) * 10.0 ** rng.integers(-3, 4, 37)
    m = Imu()
    _set_stamp(m.header, stamp_ns)
    m.header.frame_id = frame
    m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = v[0:4]
    m.orientation_covariance = v[4:13]
    m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = v[13:16]
    m.angular_velocity_covariance = v[16:25]
    m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = v[25:28]
    m.linear_acceleration_covariance = v[28:37]
    return m, v


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('stamp', STAMPS)
def test_encode_imu_matches_rclpy(frame: str, stamp: int) -> None:
    rng = np.random.default_rng(abs(stamp) % 1000 + len(frame))
    m, v = _imu_msg(rng, stamp, frame)
    ours = mc.encode_imu(stamp, frame, v[0:4], v[4:13], v[13:16], v[16:25], v[25:28], v[28:37])
    assert_same_cdr(ours, serialize_message(m))
    back = deserialize_message(ours, Imu)
    assert back == m


@pytest.mark.parametrize('frame', FRAMES)
def test_decode_imu_of_rclpy_bytes(frame: str) -> None:
    rng = np.random.default_rng(len(frame))
    for stamp in STAMPS:
        m, v = _imu_msg(rng, stamp, frame)
        d = mc.decode_imu(serialize_message(m))
        assert d.stamp_ns == stamp
        assert d.frame_id == frame
        assert d.orientation_xyzw == tuple(v[0:4])
        assert d.orientation_covariance == tuple(v[4:13])
        assert d.angular_velocity == tuple(v[13:16])
        assert d.angular_velocity_covariance == tuple(v[16:25])
        assert d.linear_acceleration == tuple(v[25:28])
        assert d.linear_acceleration_covariance == tuple(v[28:37])
        assert mc.decode_imu(memoryview(serialize_message(m))) == d


def test_decode_imu_many_mixed_lengths_equals_single() -> None:
    rng = np.random.default_rng(7)
    bufs, msgs = [], []
    for _ in range(400):
        frame = FRAMES[int(rng.integers(len(FRAMES)))]
        stamp = int(rng.integers(-10 ** 12, 10 ** 18))
        m, _ = _imu_msg(rng, stamp, frame)
        bufs.append(serialize_message(m))
        msgs.append(mc.decode_imu(bufs[-1]))
    b = mc.decode_imu_many(bufs)
    assert len(b) == 400
    assert b.stamp_ns.dtype == np.int64
    assert np.array_equal(b.stamp_ns, [d.stamp_ns for d in msgs])
    assert np.array_equal(b.orientation_xyzw, [d.orientation_xyzw for d in msgs])
    assert np.array_equal(b.orientation_cov0, [d.orientation_covariance[0] for d in msgs])
    assert np.array_equal(b.orientation_covariance, [d.orientation_covariance for d in msgs])
    assert np.array_equal(b.orientation_covariance9(), b.orientation_covariance)
    assert np.array_equal(b.angular_velocity_rad_s, [d.angular_velocity for d in msgs])
    assert np.array_equal(b.linear_acceleration_mps2, [d.linear_acceleration for d in msgs])
    assert b.frame_id == msgs[0].frame_id
    assert b.frame_ids == tuple(dict.fromkeys(d.frame_id for d in msgs))
    assert b.mixed_frames


def test_imu_batch_has_orientation_rep145() -> None:
    enc = mc.ImuEncoder('imu')
    cov_abs = np.zeros(9)
    cov_abs[0] = -1.0
    bufs = [enc.encode(i, (0, 0, 0, 1), cov_abs if i % 2 else np.zeros(9), (0, 0, 0),
                       np.zeros(9), (0, 0, 9.8), np.zeros(9)) for i in range(6)]
    b = mc.decode_imu_many(bufs)
    assert b.has_orientation.tolist() == [True, False] * 3
    assert not b.mixed_frames and b.frame_ids == ('imu',)


def test_decode_imu_many_empty() -> None:
    b = mc.decode_imu_many([])
    assert len(b) == 0
    assert b.orientation_xyzw.shape == (0, 4)
    assert b.linear_acceleration_mps2.shape == (0, 3)
    assert b.frame_id == ''


@pytest.mark.parametrize('frame', FRAMES)
def test_imu_encode_many_equals_encode(frame: str) -> None:
    rng = np.random.default_rng(3)
    n = 17
    st = rng.integers(-10 ** 15, 10 ** 18, n)
    q, w, a = rng.normal(size=(n, 4)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    cq, cw, ca = rng.normal(size=(n, 9)), rng.normal(size=9), rng.normal(size=(n, 9))
    many = mc.encode_imu_many(st, frame, q, cq, w, cw, a, ca)
    enc = mc.ImuEncoder(frame)
    one = [enc.encode(int(st[i]), q[i], cq[i], w[i], cw, a[i], ca[i]) for i in range(n)]
    assert many == one
    assert all(type(b) is bytes for b in many)
    b = mc.decode_imu_many(many)
    assert np.array_equal(b.stamp_ns, st)
    assert np.array_equal(b.orientation_xyzw, q)
    assert np.array_equal(b.orientation_cov0, cq[:, 0])
    assert np.array_equal(b.linear_acceleration_mps2, a)


@pytest.mark.parametrize('cls,msgtype,enc_one,enc_many', [
    ('v', Vector3Stamped, mc.encode_vector3_stamped, mc.encode_vector3_stamped_many),
    ('p', PointStamped, mc.encode_point_stamped, mc.encode_point_stamped_many)])
@pytest.mark.parametrize('frame', FRAMES)
def test_vector3_point_stamped_match_rclpy(cls, msgtype, enc_one, enc_many, frame) -> None:
    rng = np.random.default_rng(len(frame))
    st = np.array(STAMPS, np.int64)
    xyz = rng.normal(size=(len(st), 3))
    many = enc_many(st, frame, xyz)
    for i, stamp in enumerate(STAMPS):
        m = msgtype()
        _set_stamp(m.header, stamp)
        m.header.frame_id = frame
        inner = m.vector if cls == 'v' else m.point
        inner.x, inner.y, inner.z = xyz[i]
        ours = enc_one(stamp, frame, xyz[i])
        assert_same_cdr(ours, serialize_message(m))
        assert ours == many[i]
        assert deserialize_message(ours, msgtype) == m
    dec = (mc.decode_vector3_stamped_many(many) if cls == 'v'
           else mc.decode_point_stamped_many(many))
    pos = dec.xyz if cls == 'v' else dec.position_m
    assert np.array_equal(dec.stamp_ns, st) and np.array_equal(pos, xyz)
    assert dec.frame_id == frame


def _odom(rng: np.random.Generator, stamp: int, frame: str, child: str):
    v = rng.normal(size=85)
    m = Odometry()
    _set_stamp(m.header, stamp)
    m.header.frame_id = frame
    m.child_frame_id = child
    p, q = m.pose.pose.position, m.pose.pose.orientation
    p.x, p.y, p.z = v[0:3]
    q.x, q.y, q.z, q.w = v[3:7]
    m.pose.covariance = v[7:43]
    t = m.twist.twist
    t.linear.x, t.linear.y, t.linear.z = v[43:46]
    t.angular.x, t.angular.y, t.angular.z = v[46:49]
    m.twist.covariance = v[49:85]
    return m, v


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('child', ['', 'b', 'base', 'base_lin', 'dji_body_frd'])
def test_odometry_matches_rclpy(frame: str, child: str) -> None:
    rng = np.random.default_rng(len(frame) * 13 + len(child))
    for stamp in STAMPS[:5] + STAMPS[-3:]:
        m, v = _odom(rng, stamp, frame, child)
        ours = mc.encode_odometry(stamp, frame, child, v[0:3], v[3:7], v[7:43], v[43:46],
                                  v[46:49], v[49:85])
        assert_same_cdr(ours, serialize_message(m), strings=2)
        assert deserialize_message(ours, Odometry) == m
        enc = mc.OdometryEncoder(frame, child, v[7:43], v[49:85])
        assert enc.encode(stamp, v[0:3], v[3:7], None, v[43:46], v[46:49]) == ours
        assert enc.size == len(ours)


def test_odometry_blocks_equal_full_matrices() -> None:
    """encode_blocks (the node's fast path): the bytes of encode with the 6 x 6 matrices."""
    enc = mc.OdometryEncoder('odom', 'base_link')
    rot = [4e-4, 1e-5, -2e-5, 1e-5, 5e-4, 3e-5, -2e-5, 3e-5, 9e-3]
    pose = np.zeros((6, 6))
    pose[:3, :3] = np.diag([0.1, 0.2, 0.3])
    pose[3:, 3:] = np.reshape(rot, (3, 3))
    twist = np.diag([0.4, 0.5, 0.6, -1.0, -1.0, -1.0])
    ours = enc.encode_blocks(STAMPS[3], (1.0, 2.0, 3.0), (0.0, 0.0, 0.6, 0.8), (0.1, 0.2, 0.3),
                             rot, (4.0, 5.0, 6.0), (7.0, 8.0, 9.0), np.diag(twist).tolist())
    assert ours == enc.encode(STAMPS[3], (1.0, 2.0, 3.0), (0.0, 0.0, 0.6, 0.8),
                              pose.reshape(36), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0),
                              twist.reshape(36))
    m = deserialize_message(ours, Odometry)
    assert np.reshape(m.pose.covariance, (6, 6))[3:, 3:].reshape(9).tolist() == rot
    with pytest.raises(InputError, match='cannot encode Odometry'):
        enc.encode_blocks(STAMPS[3], (1.0, 2.0), (0.0, 0.0, 0.6, 0.8), (0.1, 0.2, 0.3), rot,
                          (4.0, 5.0, 6.0), (7.0, 8.0, 9.0), np.diag(twist).tolist())


def test_odometry_many_and_decode() -> None:
    rng = np.random.default_rng(11)
    msgs = [_odom(rng, int(rng.integers(0, 10 ** 18)), FRAMES[i % len(FRAMES)],
                  ['base', 'dji_body_frd', ''][i % 3]) for i in range(200)]
    bufs = [serialize_message(m) for m, _ in msgs]
    b = mc.decode_odometry_many(bufs)
    vals = np.array([v for _, v in msgs])
    assert b.msgtype == 'nav_msgs/msg/Odometry'
    assert np.array_equal(b.position_m, vals[:, 0:3])
    assert np.array_equal(b.orientation_xyzw, vals[:, 3:7])
    assert np.array_equal(b.linear_velocity_mps, vals[:, 43:46])
    assert np.array_equal(b.angular_velocity_rad_s, vals[:, 46:49])
    assert b.frame_id == msgs[0][0].header.frame_id and b.child_frame_id == 'base'
    assert set(b.frame_ids) == {m.header.frame_id for m, _ in msgs}
    st = b.stamp_ns
    many = mc.encode_odometry_many(st, 'odom', 'base_link', vals[:, 0:3], vals[:, 3:7],
                                   vals[:, 7:43], vals[:, 43:46], vals[:, 46:49], vals[:, 49:85])
    for i in (0, 57, 199):
        m = msgs[i][0]
        m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
        assert deserialize_message(many[i], Odometry) == m


def test_pose_stamped_decode() -> None:
    rng = np.random.default_rng(5)
    bufs, vals = [], []
    for i in range(50):
        m = PoseStamped()
        _set_stamp(m.header, i * 10 ** 7)
        m.header.frame_id = 'map' if i < 25 else 'world'
        v = rng.normal(size=7)
        p, q = m.pose.position, m.pose.orientation
        p.x, p.y, p.z, q.x, q.y, q.z, q.w = v
        bufs.append(serialize_message(m))
        vals.append(v)
    b = mc.decode_pose_stamped_many(bufs)
    vals = np.array(vals)
    assert np.array_equal(b.position_m, vals[:, :3])
    assert np.array_equal(b.orientation_xyzw, vals[:, 3:])
    assert b.linear_velocity_mps is None and b.frame_ids == ('map', 'world')
    ours = mc.encode_pose_stamped_many(b.stamp_ns, 'map', vals[:, :3], vals[:, 3:])
    assert ours[:25] == [bytes(x) for x in ours[:25]]
    for i in range(25):
        assert_same_cdr(ours[i], bufs[i])


def _to_big_endian_imu(le: bytes) -> bytes:
    sec, nsec, slen = struct.unpack_from('<iII', le, 4)
    off = cdr.align(16 + slen, 8)
    vals = struct.unpack_from('<37d', le, off)
    return (b'\x00\x00\x00\x00' + struct.pack('>iII', sec, nsec, slen) + le[16:off]
            + struct.pack('>37d', *vals))


def test_big_endian_cdr_decodes() -> None:
    rng = np.random.default_rng(2)
    le = [serialize_message(_imu_msg(rng, s, f)[0]) for s, f in zip(STAMPS, FRAMES, strict=False)]
    be = [_to_big_endian_imu(b) for b in le]
    for a, b in zip(le, be, strict=True):
        assert mc.decode_imu(a) == mc.decode_imu(b)
    mixed = mc.decode_imu_many(le[:5] + be[5:])
    ref = mc.decode_imu_many(le)
    assert np.array_equal(mixed.stamp_ns, ref.stamp_ns)
    assert np.array_equal(mixed.linear_acceleration_mps2, ref.linear_acceleration_mps2)


def test_split_stamp_negative() -> None:
    assert mc.split_stamp(-250_000_000) == (-1, 750_000_000)
    assert mc.split_stamp(1_500_000_000) == (1, 500_000_000)
    with pytest.raises(InputError, match='stamp_ns 2147483648000000000 is outside'):
        mc.split_stamp(2 ** 31 * 10 ** 9)
    with pytest.raises(InputError, match='is outside the int32 seconds'):
        mc.encode_vector3_stamped_many(np.array([0, -(2 ** 31) * 10 ** 9 - 1]), 'x',
                                       np.zeros((2, 3)))
    with pytest.raises(InputError, match='is outside the int32 seconds'):
        mc.Vector3StampedEncoder('x').encode(2 ** 62, (0, 0, 0))


def test_decode_errors() -> None:
    good = mc.encode_imu(5, 'imu_link', (0, 0, 0, 1), np.zeros(9), (0, 0, 0), np.zeros(9),
                         (0, 0, 9.8), np.zeros(9))
    with pytest.raises(InputError, match='too short: 10 bytes'):
        mc.decode_imu(good[:10])
    with pytest.raises(InputError, match=r'truncated: 300 bytes, frame_id length 9 needs 324'):
        mc.decode_imu(good[:300])
    with pytest.raises(InputError, match="unsupported CDR encapsulation '00020000'"):
        mc.decode_imu(b'\x00\x02' + good[2:])
    with pytest.raises(InputError, match='truncated: 300 bytes, string lengths 9 need 324'):
        mc.decode_imu_many([good, good[:300]])
    with pytest.raises(InputError, match='too short: 3 bytes'):
        mc.decode_imu_many([good, b'abc'])
    with pytest.raises(InputError, match="encapsulation '00020000' in message 1"):
        mc.decode_imu_many([good, b'\x00\x02' + good[2:]])
    bad_nul = bytearray(good)
    bad_nul[16 + 8] = ord('x')
    with pytest.raises(InputError, match='frame_id string is not NUL-terminated'):
        mc.decode_imu_many([bytes(bad_nul)])
    bad_utf = bytearray(good)
    bad_utf[16] = 0xFF
    with pytest.raises(InputError, match='frame_id is not valid UTF-8'):
        mc.decode_imu(bytes(bad_utf))
    odom = mc.encode_odometry(0, 'odom', 'base', (0, 0, 0), (0, 0, 0, 1), np.zeros(36),
                              (0, 0, 0), (0, 0, 0), np.zeros(36))
    with pytest.raises(InputError, match='Odometry CDR buffer truncated'):
        mc.decode_odometry_many([odom[:200]])


def test_encode_errors() -> None:
    with pytest.raises(InputError, match='frame_id must be a str, got 5'):
        mc.Vector3StampedEncoder(5)  # type: ignore[arg-type]
    with pytest.raises(InputError, match='must not contain NUL'):
        mc.encode_point_stamped(0, 'a\x00b', (1, 2, 3))
    with pytest.raises(InputError, match='orientation_xyzw must have 4 values, got 3'):
        mc.encode_imu(0, 'i', (0, 0, 1), np.zeros(9), (0, 0, 0), np.zeros(9), (0, 0, 0),
                      np.zeros(9))
    with pytest.raises(InputError, match=r'xyz must have shape \(2, 3\), got \(3, 2\)'):
        mc.encode_vector3_stamped_many(np.array([1, 2]), 'x', np.zeros((3, 2)))
    with pytest.raises(InputError, match='stamp_ns must be a 1-D integer array'):
        mc.encode_vector3_stamped_many(np.array([1.5, 2.5]), 'x', np.zeros((2, 3)))
    with pytest.raises(InputError, match='pose_covariance36 must have shape'):
        mc.OdometryEncoder('odom', 'base', np.zeros(35))


def _imu_bytes(stamp_ns: int, frame: str) -> bytes:
    return mc.encode_imu(stamp_ns, frame, (0, 0, 0, 1), np.zeros(9), (0, 0, 0), np.zeros(9),
                         (0.0, 0.0, 9.8), np.zeros(9))


def test_frame_id_cache_is_bounded_whatever_the_strings() -> None:
    """Issue 14: 300 distinct 100 kB frame ids once grew the cache to 25.6 MB (256 kept)."""
    bound = cdr.TEXT_CACHE_ENTRIES * 2 * cdr.MAX_FRAME_ID_BYTES   # key + value bytes

    def assert_bounded() -> None:
        entries, nbytes = cdr.text_cache_size()
        assert entries <= cdr.TEXT_CACHE_ENTRIES and nbytes <= bound

    for k in range(300):
        m = mc.decode_imu(_imu_bytes(k + 1, f'{k:04d}' + 'x' * 100_000))
        assert m.frame_id is None and m.stamp_ns == k + 1
        assert m.linear_acceleration == (0.0, 0.0, 9.8)
    assert_bounded()
    # the bulk decoder (the replay's) decodes long frame ids but does not keep them
    long = [_imu_bytes(k + 1, f'{k:04d}' + 'y' * 10_000) for k in range(300)]
    assert mc.decode_imu_many(long).frame_ids[-1] == '0299' + 'y' * 10_000
    assert_bounded()
    for k in range(1000):   # many distinct short ones: the entry count stays bounded too
        assert mc.decode_imu(_imu_bytes(1, f'f{k}' + 'z' * 250)).frame_id == f'f{k}' + 'z' * 250
    assert_bounded()


@pytest.mark.parametrize('n_bytes', [0, 1, 255, 256, 257, 10_000])
def test_frame_id_longer_than_the_limit_is_reported(n_bytes: int) -> None:
    frame = 'f' * n_bytes
    m = mc.decode_imu(_imu_bytes(7, frame))
    assert m.frame_id == (frame if n_bytes <= mc.MAX_FRAME_ID_BYTES else None)
    assert mc.decode_imu_many([_imu_bytes(7, frame)]).frame_id == frame


def test_no_ros_import() -> None:
    code = ('import sys\n'
            'for m in ("rclpy", "rosbags", "mcap", "sensor_msgs"):\n'
            '    sys.modules[m] = None\n'
            'import double_integrator_ros.msgcodec as mc\n'
            'b = mc.encode_vector3_stamped(1, "x", (1.0, 2.0, 3.0))\n'
            'assert mc.decode_vector3_stamped_many([b]).xyz.tolist() == [[1.0, 2.0, 3.0]]\n')
    subprocess.run([sys.executable, '-c', code], check=True)


@pytest.mark.parametrize(('frame', 'imu_frame', 'accepted'), [
    ('imu', '', True), ('f' * 256, '', True), ('f' * 257, '', False),
    ('\u00e9' * 128, '', True),             # 256 UTF-8 bytes (128 characters)
    ('\u00e9' * 129, '', False),            # 258 bytes, though only 129 characters
    (None, '', False),                      # not decoded (over the limit) by decode_imu
    ('imu', 'imu', True), ('imu2', 'imu', False), ('', 'imu', False), ('', '', True),
])
def test_frame_accepted_is_the_one_frame_rule(frame: str | None, imu_frame: str,
                                              accepted: bool) -> None:
    assert mc.frame_accepted(frame, imu_frame) is accepted


def test_imu_batch_frame_ok_applies_the_rule_per_message() -> None:
    frames = ['imu', 'f' * 257, 'imu', 'other', '\u00e9' * 129, 'imu']
    b = mc.decode_imu_many([_imu_bytes(k + 1, f) for k, f in enumerate(frames)])
    assert b.frame_ids == ('imu', 'f' * 257, 'other', '\u00e9' * 129)
    for want in ('', 'imu', 'other', 'nothing'):
        assert b.frame_ok(want).tolist() == [mc.frame_accepted(f, want) for f in frames]
    assert b.frame_ok('').tolist() == [True, False, True, True, False, True]
    # messages of several sizes (grouped by the decoder) keep their rows
    sized = ['a', 'bb' * 200, 'a', 'ccc', 'bb' * 200]
    b = mc.decode_imu_many([_imu_bytes(k + 1, f) for k, f in enumerate(sized)])
    assert [b.frame_ids[i] for i in b.frame_index.tolist()] == sized
