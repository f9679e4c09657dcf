"""The aiding-message decoders (one and many) against rosbags' and rclpy's serialisers."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import NavSatFix

from double_integrator_ros import msgcodec as mc
from double_integrator_ros.core.errors import InputError

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
FRAMES = ['', 'a', 'ab', 'abc', 'gnss', 'baro_', 'enu_12', 'w\u00fcrld', 'x' * 13]
STAMPS = [0, 1_533_226_488_270_777_000, -250_000_000]


def _header(stamp_ns: int, frame: str) -> object:
    sec, nsec = divmod(stamp_ns, 10 ** 9)
    return T['std_msgs/msg/Header'](T['builtin_interfaces/msg/Time'](sec, nsec), frame)


def _ser(msg: object, little: bool = True) -> bytes:
    return bytes(TS.serialize_cdr(msg, msg.__msgtype__, little_endian=little))


def _navsatfix(rng: np.random.Generator, stamp: int, frame: str) -> tuple[object, dict]:
    v = dict(status=int(rng.integers(-2, 3)), service=int(rng.integers(0, 16)),
             lat=float(rng.uniform(-90, 90)), lon=float(rng.uniform(-180, 180)),
             alt=float(rng.normal() * 100), cov=rng.normal(size=9) * 3.0,
             ctype=int(rng.integers(0, 4)))
    m = T['sensor_msgs/msg/NavSatFix'](
        _header(stamp, frame), T['sensor_msgs/msg/NavSatStatus'](v['status'], v['service']),
        v['lat'], v['lon'], v['alt'], v['cov'], v['ctype'])
    return m, v


def _vec3(v: np.ndarray) -> object:
    return T['geometry_msgs/msg/Vector3'](*map(float, v))


def _pose(v: np.ndarray) -> object:
    return T['geometry_msgs/msg/Pose'](T['geometry_msgs/msg/Point'](*map(float, v[:3])),
                                       T['geometry_msgs/msg/Quaternion'](*map(float, v[3:7])))


def _twist_cov(v: np.ndarray) -> object:
    return T['geometry_msgs/msg/TwistWithCovariance'](
        T['geometry_msgs/msg/Twist'](_vec3(v[:3]), _vec3(v[3:6])), v[6:42].copy())


def _pose_cov(v: np.ndarray) -> object:
    return T['geometry_msgs/msg/PoseWithCovariance'](_pose(v[:7]), v[7:43].copy())


@pytest.mark.parametrize('little', [True, False])
@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('stamp', STAMPS)
def test_navsatfix_one_and_many(frame: str, stamp: int, little: bool) -> None:
    rng = np.random.default_rng(len(frame) + abs(stamp) % 97)
    m, v = _navsatfix(rng, stamp, frame)
    buf = _ser(m, little)
    one = mc.decode_navsatfix(buf)
    assert one == mc.NavSatFixMsg(stamp, frame, v['status'], v['service'], v['lat'], v['lon'],
                                  v['alt'], tuple(v['cov']), v['ctype'])
    b = mc.decode_navsatfix_many([buf, buf])
    assert len(b) == 2 and b.frame_id == frame
    assert b.stamp_ns.tolist() == [stamp] * 2
    assert b.status.tolist() == [v['status']] * 2 and b.status.dtype == np.int8
    assert b.service.tolist() == [v['service']] * 2
    assert b.position_covariance_type.tolist() == [v['ctype']] * 2
    assert np.array_equal(b.latitude_deg, [v['lat']] * 2)
    assert np.array_equal(b.longitude_deg, [v['lon']] * 2)
    assert np.array_equal(b.altitude_m, [v['alt']] * 2)
    assert np.array_equal(b.position_covariance, [v['cov']] * 2)


def test_navsatfix_matches_rclpy_bytes() -> None:
    m = NavSatFix()
    m.header.stamp.sec, m.header.stamp.nanosec = 1_533_226_488, 270_777_000
    m.header.frame_id = 'gnss'
    m.status.status, m.status.service = 2, 5
    m.latitude, m.longitude, m.altitude = 37.721000009, -122.472299089, 31.6392
    m.position_covariance = [2.25, 0.1, 0.0, 0.1, 2.25, 0.0, 0.0, 0.0, 9.0]
    m.position_covariance_type = 3
    buf = serialize_message(m)
    one = mc.decode_navsatfix(buf)
    assert one.stamp_ns == 1_533_226_488_270_777_000 and one.frame_id == 'gnss'
    assert (one.status, one.service, one.position_covariance_type) == (2, 5, 3)
    assert (one.latitude_deg, one.longitude_deg, one.altitude_m) == (
        m.latitude, m.longitude, m.altitude)
    assert one.position_covariance == tuple(m.position_covariance)
    assert mc.decode_navsatfix_many([buf]).position_covariance.tolist() == [
        list(m.position_covariance)]


def test_navsatfix_many_mixed_frames_equals_one() -> None:
    rng = np.random.default_rng(3)
    bufs = [_ser(_navsatfix(rng, 10 ** 9 * k, FRAMES[k % len(FRAMES)])[0], k % 3 != 0)
            for k in range(40)]
    b = mc.decode_navsatfix_many(bufs)
    assert b.frame_ids == tuple(dict.fromkeys(FRAMES))
    for k, buf in enumerate(bufs):
        one = mc.decode_navsatfix(buf)
        assert (b.stamp_ns[k], b.status[k], b.service[k], b.latitude_deg[k], b.longitude_deg[k],
                b.altitude_m[k], b.position_covariance_type[k]) == (
            one.stamp_ns, one.status, one.service, one.latitude_deg, one.longitude_deg,
            one.altitude_m, one.position_covariance_type)
        assert tuple(b.position_covariance[k]) == one.position_covariance


@pytest.mark.parametrize('little', [True, False])
@pytest.mark.parametrize('frame', FRAMES)
def test_twist_with_covariance(frame: str, little: bool) -> None:
    rng = np.random.default_rng(len(frame))
    v = rng.normal(size=42)
    m = T['geometry_msgs/msg/TwistWithCovarianceStamped'](_header(123, frame), _twist_cov(v))
    buf = _ser(m, little)
    one = mc.decode_twist_cov_stamped(buf)
    assert one == mc.TwistCovMsg(123, frame, tuple(v[:3]), tuple(v[3:6]), tuple(v[6:]))
    b = mc.decode_twist_cov_stamped_many([buf, buf, buf])
    assert b.frame_id == frame and b.stamp_ns.tolist() == [123] * 3
    assert np.array_equal(b.linear_velocity_mps, [v[:3]] * 3)
    assert np.array_equal(b.angular_velocity_rad_s, [v[3:6]] * 3)
    assert np.array_equal(b.twist_covariance, [v[6:]] * 3)


@pytest.mark.parametrize('little', [True, False])
@pytest.mark.parametrize('frame', FRAMES)
def test_fluid_pressure(frame: str, little: bool) -> None:
    m = T['sensor_msgs/msg/FluidPressure'](_header(-5, frame), 101325.5, 0.25)
    buf = _ser(m, little)
    assert mc.decode_fluid_pressure(buf) == mc.FluidPressureMsg(-5, frame, 101325.5, 0.25)
    b = mc.decode_fluid_pressure_many([buf])
    assert (b.stamp_ns.tolist(), b.fluid_pressure_pa.tolist(), b.variance_pa2.tolist(),
            b.frame_id) == ([-5], [101325.5], [0.25], frame)


@pytest.mark.parametrize('little', [True, False])
@pytest.mark.parametrize('frame', FRAMES)
def test_pose_with_covariance(frame: str, little: bool) -> None:
    rng = np.random.default_rng(10 + len(frame))
    v = rng.normal(size=43)
    m = T['geometry_msgs/msg/PoseWithCovarianceStamped'](_header(7, frame), _pose_cov(v))
    buf = _ser(m, little)
    one = mc.decode_pose_cov_stamped(buf)
    assert one == mc.PoseCovMsg(7, frame, tuple(v[:3]), tuple(v[3:7]), tuple(v[7:]))
    b = mc.decode_pose_cov_stamped_many([buf, buf])
    assert b.msgtype == mc.POSE_COV_STAMPED_TYPE and b.frame_id == frame
    assert np.array_equal(b.position_m, [v[:3]] * 2)
    assert np.array_equal(b.orientation_xyzw, [v[3:7]] * 2)
    assert np.array_equal(b.pose_covariance, [v[7:]] * 2)
    assert b.twist_covariance is None and b.linear_velocity_mps is None


@pytest.mark.parametrize('little', [True, False])
@pytest.mark.parametrize(('frame', 'child'), [('', ''), ('odom', 'base_link'),
                                              ('w\u00fcrld', 'a'), ('abc', 'x' * 13)])
def test_odometry_with_covariances(frame: str, child: str, little: bool) -> None:
    rng = np.random.default_rng(len(frame) * 7 + len(child))
    v = rng.normal(size=85)
    m = T['nav_msgs/msg/Odometry'](_header(99, frame), child, _pose_cov(v[:43]),
                                   _twist_cov(v[43:]))
    buf = _ser(m, little)
    one = mc.decode_odometry(buf)
    assert one == mc.OdometryMsg(99, frame, child, tuple(v[:3]), tuple(v[3:7]),
                                 tuple(v[7:43]), tuple(v[43:46]), tuple(v[46:49]),
                                 tuple(v[49:85]))
    b = mc.decode_odometry_many([buf, buf])
    assert (b.frame_id, b.child_frame_id) == (frame, child)
    assert np.array_equal(b.pose_covariance, [v[7:43]] * 2)
    assert np.array_equal(b.twist_covariance, [v[49:85]] * 2)
    assert np.array_equal(b.linear_velocity_mps, [v[43:46]] * 2)
    assert np.array_equal(b.position_m, [v[:3]] * 2)


def test_many_of_nothing() -> None:
    for decode in (mc.decode_navsatfix_many, mc.decode_twist_cov_stamped_many,
                   mc.decode_fluid_pressure_many, mc.decode_pose_cov_stamped_many):
        assert len(decode([])) == 0


@pytest.mark.parametrize(('decode', 'name'), [
    (mc.decode_navsatfix, 'NavSatFix'), (mc.decode_navsatfix_many, 'NavSatFix'),
    (mc.decode_fluid_pressure, 'FluidPressure'), (mc.decode_odometry, 'Odometry'),
    (mc.decode_twist_cov_stamped, 'TwistWithCovarianceStamped'),
    (mc.decode_pose_cov_stamped, 'PoseWithCovarianceStamped')])
def test_errors_name_the_type(decode, name) -> None:
    rng = np.random.default_rng(0)
    good = {'NavSatFix': _ser(_navsatfix(rng, 0, 'gnss')[0]),
            'FluidPressure': _ser(T['sensor_msgs/msg/FluidPressure'](_header(0, 'b'), 1.0, 0.0)),
            'Odometry': _ser(T['nav_msgs/msg/Odometry'](_header(0, 'o'), 'b',
                                                        _pose_cov(np.zeros(43)),
                                                        _twist_cov(np.zeros(42)))),
            'TwistWithCovarianceStamped': _ser(T['geometry_msgs/msg/TwistWithCovarianceStamped'](
                _header(0, 'e'), _twist_cov(np.zeros(42)))),
            'PoseWithCovarianceStamped': _ser(T['geometry_msgs/msg/PoseWithCovarianceStamped'](
                _header(0, 'w'), _pose_cov(np.zeros(43))))}[name]
    wrap = (lambda b: decode([b])) if decode is mc.decode_navsatfix_many else decode
    with pytest.raises(InputError, match=f'{name}.*truncated'):
        wrap(good[:-1])
    with pytest.raises(InputError, match=f'{name}.*too short'):
        wrap(good[:10])
    with pytest.raises(InputError, match=f'{name}.*encapsulation'):
        wrap(b'\x00\x07' + good[2:])


def test_long_frame_id_is_not_decoded() -> None:
    m = T['sensor_msgs/msg/FluidPressure'](_header(0, 'f' * (mc.MAX_FRAME_ID_BYTES + 1)), 1.0,
                                           0.0)
    assert mc.decode_fluid_pressure(_ser(m)).frame_id is None
