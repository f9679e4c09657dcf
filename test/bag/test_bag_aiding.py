"""Aiding topics from bags: write-then-read in every format, errors, the real shared bags."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from double_integrator_ros.bag import (
    STORAGES,
    bag_datum,
    read_aiding,
    read_custom_data,
    read_ground_truth,
    read_raw,
    write_bag,
)
from double_integrator_ros.core.aiding import (
    BaroConverter,
    BaroParams,
    GnssFixConverter,
    GnssFixParams,
    GnssVelocityConverter,
    GnssVelocityParams,
    SourceConverters,
    SourceId,
)
from double_integrator_ros.core.errors import BagError
from double_integrator_ros.msgcodec import (
    FLUID_PRESSURE_TYPE,
    NAVSATFIX_TYPE,
    ODOMETRY_TYPE,
    POSE_COV_STAMPED_TYPE,
    TWIST_COV_STAMPED_TYPE,
    decode_navsatfix,
    decode_twist_cov_stamped,
)

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
SHARED = next((p for p in (Path(__file__).resolve().parents[3] / 'shared' / 'bags',
                          Path('/work/shared/bags')) if p.is_dir()), Path('/work/shared/bags'))
COMMA = SHARED / 'comma2k19' / 'highway_280_seg40'
PX4 = SHARED / 'px4_rest' / 'cubeorange_rest_6s'
NAMES = {'mcap': 'bag_mcap', 'sqlite3': 'bag_sqlite3', 'ros1': 'bag.bag', 'mcapfile': 'bag.mcap'}
DATUM = {'gnss_datum_latitude_deg': '37.721000009', 'gnss_datum_longitude_deg': '-122.472299089',
         'gnss_datum_altitude_m': '31.6392'}
TOPICS = {'gnss': '/gnss/fix', 'gnss_velocity': '/gnss/vel', 'baro': '/baro',
          'odometry': '/odom', 'pose': '/pose'}


def _header(stamp_ns: int, frame: str) -> object:
    return T['std_msgs/msg/Header'](T['builtin_interfaces/msg/Time'](*divmod(stamp_ns, 10 ** 9)),
                                    frame)


def _cdr(msg: object) -> bytes:
    return bytes(TS.serialize_cdr(msg, msg.__msgtype__))


def _pose_cov(v: np.ndarray) -> object:
    pose = T['geometry_msgs/msg/Pose'](T['geometry_msgs/msg/Point'](*map(float, v[:3])),
                                       T['geometry_msgs/msg/Quaternion'](*map(float, v[3:7])))
    return T['geometry_msgs/msg/PoseWithCovariance'](pose, v[7:43].copy())


def _twist_cov(v: np.ndarray) -> object:
    vec = T['geometry_msgs/msg/Vector3']
    tw = T['geometry_msgs/msg/Twist'](vec(*map(float, v[:3])), vec(*map(float, v[3:6])))
    return T['geometry_msgs/msg/TwistWithCovariance'](tw, v[6:42].copy())


def _aiding_topics(rng: np.random.Generator, n: int = 25) -> tuple[list, dict]:
    st = 1_533_226_488_000_000_000 + np.arange(n, dtype=np.int64) * 100_000_000
    v = {'lat': 37.7 + rng.normal(size=n) * 1e-4, 'lon': -122.4 + rng.normal(size=n) * 1e-4,
         'alt': 30 + rng.normal(size=n), 'cov': rng.random((n, 9)),
         'status': rng.integers(-1, 3, n), 'twist': rng.normal(size=(n, 42)),
         'p': 1e5 + rng.normal(size=n), 'var': rng.random(n), 'odom': rng.normal(size=(n, 85)),
         'pose': rng.normal(size=(n, 43))}
    msgs = {
        'gnss': [T['sensor_msgs/msg/NavSatFix'](
            _header(s, 'gnss'), T['sensor_msgs/msg/NavSatStatus'](int(v['status'][k]), 3),
            v['lat'][k], v['lon'][k], v['alt'][k], v['cov'][k], 2) for k, s in enumerate(st)],
        'gnss_velocity': [T['geometry_msgs/msg/TwistWithCovarianceStamped'](
            _header(s, 'enu'), _twist_cov(v['twist'][k])) for k, s in enumerate(st)],
        'baro': [T['sensor_msgs/msg/FluidPressure'](_header(s, 'baro'), v['p'][k], v['var'][k])
                 for k, s in enumerate(st)],
        'odometry': [T['nav_msgs/msg/Odometry'](_header(s, 'odom'), 'base_link',
                                                _pose_cov(v['odom'][k, :43]),
                                                _twist_cov(v['odom'][k, 43:]))
                     for k, s in enumerate(st)],
        'pose': [T['geometry_msgs/msg/PoseWithCovarianceStamped'](
            _header(s, 'map'), _pose_cov(v['pose'][k])) for k, s in enumerate(st)]}
    types = {'gnss': NAVSATFIX_TYPE, 'gnss_velocity': TWIST_COV_STAMPED_TYPE,
             'baro': FLUID_PRESSURE_TYPE, 'odometry': ODOMETRY_TYPE,
             'pose': POSE_COV_STAMPED_TYPE}
    topics = [(TOPICS[k], types[k], st, [_cdr(m) for m in ms]) for k, ms in msgs.items()]
    v['stamp'] = st
    return topics, v


@pytest.fixture(scope='module')
def written(tmp_path_factory: pytest.TempPathFactory):
    """The same aiding messages in every storage format (custom data where it exists)."""
    topics, values = _aiding_topics(np.random.default_rng(5))
    d = tmp_path_factory.mktemp('aiding')
    paths = {s: write_bag(d / NAMES[s], topics, s,
                          custom_data=DATUM if s in ('mcap', 'sqlite3') else None)
             for s in STORAGES}
    return values, paths


@pytest.mark.parametrize('storage', STORAGES)
def test_round_trip_every_format(written, storage: str) -> None:
    v, paths = written
    b = read_aiding(paths[storage], **TOPICS)
    assert b.counts() == dict.fromkeys(TOPICS, 25) and dict(b.topics) == TOPICS
    for batch in (b.gnss, b.gnss_velocity, b.baro, b.odometry, b.pose):
        assert np.array_equal(batch.stamp_ns, v['stamp'])
    assert np.array_equal(b.gnss.latitude_deg, v['lat'])
    assert np.array_equal(b.gnss.longitude_deg, v['lon'])
    assert np.array_equal(b.gnss.altitude_m, v['alt'])
    assert np.array_equal(b.gnss.position_covariance, v['cov'])
    assert b.gnss.status.tolist() == v['status'].tolist()
    assert (b.gnss.service == 3).all() and (b.gnss.position_covariance_type == 2).all()
    assert np.array_equal(b.gnss_velocity.linear_velocity_mps, v['twist'][:, :3])
    assert np.array_equal(b.gnss_velocity.twist_covariance, v['twist'][:, 6:])
    assert np.array_equal(b.baro.fluid_pressure_pa, v['p'])
    assert np.array_equal(b.baro.variance_pa2, v['var'])
    assert np.array_equal(b.odometry.pose_covariance, v['odom'][:, 7:43])
    assert np.array_equal(b.odometry.twist_covariance, v['odom'][:, 49:85])
    assert np.array_equal(b.odometry.linear_velocity_mps, v['odom'][:, 43:46])
    assert np.array_equal(b.pose.position_m, v['pose'][:, :3])
    assert np.array_equal(b.pose.pose_covariance, v['pose'][:, 7:])
    assert (b.gnss.frame_id, b.odometry.child_frame_id, b.pose.frame_id) == (
        'gnss', 'base_link', 'map')
    want = (37.721000009, -122.472299089, 31.6392) if storage in ('mcap', 'sqlite3') else None
    assert b.datum == want


def test_only_the_configured_topics_are_read(written) -> None:
    _, paths = written
    b = read_aiding(paths['mcap'], baro='/baro')
    assert b.gnss is None and b.pose is None and len(b.baro) == 25
    assert b.counts() == {'baro': 25}
    assert read_aiding(paths['mcap']).counts() == {}


def test_missing_or_wrong_topic_is_one_bag_error(written) -> None:
    _, paths = written
    with pytest.raises(BagError, match=r"topic '/gnss/fixx' not in bag .*available topics: "
                                       r'/baro \(sensor_msgs/msg/FluidPressure\)'):
        read_aiding(paths['mcap'], gnss='/gnss/fixx')
    with pytest.raises(BagError, match=r"topic '/baro' in bag .* has message type "
                                       r"'sensor_msgs/msg/FluidPressure', expected "
                                       r'sensor_msgs/msg/NavSatFix'):
        read_aiding(paths['sqlite3'], gnss='/baro')
    with pytest.raises(BagError, match="topic '/pose' .*expected nav_msgs/msg/Odometry"):
        read_aiding(paths['ros1'], odometry='/pose')


def test_custom_data_and_datum(written) -> None:
    _, paths = written
    assert read_custom_data(paths['mcap']) == DATUM
    assert read_custom_data(paths['ros1']) == {}
    assert bag_datum({}) is None
    with pytest.raises(BagError, match=r"custom_data has \['gnss_datum_latitude_deg'\] but not"):
        bag_datum({'gnss_datum_latitude_deg': '1.0'}, 'b')
    with pytest.raises(BagError, match=r"custom_data gnss_datum_longitude_deg must be a number "
                                       r"in \[-180, 180\], got 'east'"):
        bag_datum({**DATUM, 'gnss_datum_longitude_deg': 'east'}, 'b')


def test_a_corrupt_message_names_the_topic(tmp_path: Path) -> None:
    fix = T['sensor_msgs/msg/NavSatFix'](_header(1, 'g'), T['sensor_msgs/msg/NavSatStatus'](0, 1),
                                         1.0, 2.0, 3.0, np.zeros(9), 0)
    good = _cdr(fix)
    p = write_bag(tmp_path / 'b', [('/fix', NAVSATFIX_TYPE, [1, 2], [good, good[:-3]])])
    with pytest.raises(BagError, match=r"cannot decode sensor_msgs/msg/NavSatFix messages of "
                                       r"topic '/fix'.*truncated"):
        read_aiding(p, gnss='/fix')


# ------------------------------------------------------------------------ the shared bags
def _at(stamps: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(stamps, t, x[:, i]) for i in range(x.shape[1])], axis=1)


@pytest.mark.skipif(not COMMA.is_dir(), reason='shared comma2k19 bag not present')
def test_comma2k19_fixes_against_the_reference() -> None:
    """The bag README's numbers: 0.44 m horizontal RMS, 1.14 m vertical, 0.12 m/s velocity."""
    b = read_aiding(COMMA, gnss='/gnss/fix', gnss_velocity='/gnss/vel')
    assert b.datum == (37.721000009, -122.472299089, 31.6392)
    gt = read_ground_truth(COMMA)
    conv = SourceConverters(GnssFixConverter(GnssFixParams(), 'enu', datum=b.datum),
                            GnssVelocityConverter(GnssVelocityParams(), 'enu'))
    rows, dropped = conv.convert(b)
    assert dropped == {SourceId.GNSS: 0, SourceId.GNSS_VELOCITY: 0}
    fix = rows.of_source(SourceId.GNSS)
    assert len(fix) == 579
    d = fix.value - _at(fix.stamp_ns, gt.stamp_ns, gt.position_m)
    h = np.hypot(d[:, 0], d[:, 1])
    assert np.sqrt(np.mean(h ** 2)) == pytest.approx(0.44, abs=0.02)
    assert h.max() < 0.8
    assert np.sqrt(np.mean(d[:, 2] ** 2)) == pytest.approx(1.14, abs=0.03)
    # type 1 (approximated) nominal covariance diag(1.5^2, 1.5^2, 3^2): taken from the message
    assert (fix.sigma == [1.5, 1.5, 3.0]).all()
    vel = rows.of_source(SourceId.GNSS_VELOCITY)
    dv = vel.value[:, :2] - _at(vel.stamp_ns, gt.stamp_ns, gt.velocity_world_mps)[:, :2]
    assert np.sqrt(np.mean(np.sum(dv ** 2, axis=1))) == pytest.approx(0.12, abs=0.02)
    assert np.isnan(vel.value[:, 2]).all()            # vertical variance 1e6: not measured
    assert np.allclose(vel.sigma[:, :2], 0.2)
    # the first fix is within a metre or two of the reference's first position (the datum);
    # taken as the datum itself, it is the origin
    assert np.linalg.norm(fix.value[0]) < 2.0
    first = GnssFixConverter(GnssFixParams(), 'enu')
    assert np.array_equal(first.convert(b.gnss).rows.value[0], [0.0, 0.0, 0.0])


@pytest.mark.skipif(not COMMA.is_dir(), reason='shared comma2k19 bag not present')
def test_one_message_at_a_time_gives_the_batch_rows() -> None:
    """The node's path (decode one raw message, convert it) equals the replay's (bulk)."""
    b = read_aiding(COMMA, gnss='/gnss/fix', gnss_velocity='/gnss/vel')
    for topic, decode, make, batch in (
            ('/gnss/fix', decode_navsatfix,
             lambda: GnssFixConverter(GnssFixParams(), 'ned'), b.gnss),
            ('/gnss/vel', decode_twist_cov_stamped,
             lambda: GnssVelocityConverter(GnssVelocityParams(), 'ned'), b.gnss_velocity)):
        _, raw = read_raw(COMMA, topic)
        live = make()
        one = [live.convert(decode(m)).rows for m in raw[:50]]
        bulk = make().convert(batch).rows.select(np.arange(50))
        for f in ('stamp_ns', 'delay_ns', 'source', 'kind', 'value', 'sigma'):
            assert np.array_equal(np.concatenate([getattr(r, f) for r in one]), getattr(bulk, f),
                                  equal_nan=f in ('value', 'sigma'))


@pytest.mark.skipif(not PX4.is_dir(), reason='shared PX4 bag not present')
def test_px4_at_rest_gnss_and_baro() -> None:
    b = read_aiding(PX4, gnss='/gnss/fix', gnss_velocity='/gnss/vel', baro='/baro')
    assert b.counts() == {'gnss': 32, 'gnss_velocity': 32, 'baro': 119}
    assert b.datum is not None
    conv = SourceConverters(GnssFixConverter(GnssFixParams(), 'ned', datum=b.datum),
                            GnssVelocityConverter(GnssVelocityParams(), 'ned'),
                            BaroConverter(BaroParams(), 'ned'))
    rows, dropped = conv.convert(b)
    assert sum(dropped.values()) == 0
    fix = rows.of_source(SourceId.GNSS)
    # at rest about the median fix: the receiver's wander (eph 2.5 - 3.3 m), sigma from it
    assert np.abs(fix.value[:, :2]).max() < 3.0 and np.abs(fix.value[:, 2]).max() < 5.0
    assert ((fix.sigma[:, :2] >= 2.5) & (fix.sigma[:, :2] <= 3.3)).all()
    baro = rows.of_source(SourceId.BARO)
    assert baro.value[0, 2] == 0.0 and np.abs(baro.value[:, 2]).max() < 1.0
    assert (baro.sigma[:, 2] == 0.5).all()                  # variance 0 (unknown)
    vel = rows.of_source(SourceId.GNSS_VELOCITY)
    assert np.abs(vel.value).max() < 0.5                    # at rest
