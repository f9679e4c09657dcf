"""Bag reading/writing: round trips in every format, the real bags, and every error path."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from double_integrator_ros.bag import (
    STORAGES,
    GroundTruth,
    bag_info,
    encode_imu_batch,
    iter_raw,
    list_topics,
    read_ground_truth,
    read_imu,
    read_raw,
    write_bag,
    write_imu_bag,
)
from double_integrator_ros.core.errors import BagError, InputError
from double_integrator_ros.core.frames import rotate
from double_integrator_ros.msgcodec import (
    IMU_TYPE,
    ODOMETRY_TYPE,
    POINT_STAMPED_TYPE,
    POSE_STAMPED_TYPE,
    VECTOR3_STAMPED_TYPE,
    ImuBatch,
    Vector3StampedEncoder,
    decode_vector3_stamped_many,
)

#: the shared bags beside the checkout (CI: a copy of shared/ next to the clone), else here
SHARED = next((p for p in (Path(__file__).resolve().parents[3] / 'shared' / 'bags',
                          Path('/work/shared/bags')) if p.is_dir()), Path('/work/shared/bags'))
REAL_BAGS = sorted(p.parent for p in SHARED.glob('*/*/metadata.yaml'))
NAMES = {'mcap': 'bag_mcap', 'sqlite3': 'bag_sqlite3', 'ros1': 'bag.bag', 'mcapfile': 'bag.mcap'}


def _unit_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _imu(rng: np.random.Generator, n: int = 300, frame: str = 'imu_link') -> ImuBatch:
    st = 1_685_620_800_000_000_000 + np.cumsum(rng.integers(1, 10_000_000, n))
    cov0 = np.where(rng.random(n) < 0.2, -1.0, rng.random(n))
    return ImuBatch(st.astype(np.int64), frame, _unit_quats(rng, n), cov0,
                    rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) + [0, 0, 9.8], (frame,))


def _gt(rng: np.random.Generator, n: int = 40, t0: int = 1_685_620_800_050_000_000
        ) -> GroundTruth:
    st = t0 + np.arange(n, dtype=np.int64) * 100_000_000
    return GroundTruth(st, rng.normal(size=(n, 3)), _unit_quats(rng, n), rng.normal(size=(n, 3)),
                       'world_ned', 'body_frd', ODOMETRY_TYPE)


def _assert_imu_equal(a: ImuBatch, b: ImuBatch) -> None:
    assert np.array_equal(a.stamp_ns, b.stamp_ns)
    assert np.array_equal(a.orientation_xyzw, b.orientation_xyzw)
    assert np.array_equal(a.orientation_cov0, b.orientation_cov0)
    assert np.array_equal(a.angular_velocity_rad_s, b.angular_velocity_rad_s)
    assert np.array_equal(a.linear_acceleration_mps2, b.linear_acceleration_mps2)
    assert a.frame_id == b.frame_id


def _no_leftovers(d: Path, keep: set[str]) -> None:
    assert {p.name for p in d.iterdir()} == keep


@pytest.fixture(scope='module')
def written(tmp_path_factory: pytest.TempPathFactory):
    """The same IMU + ground-truth samples written in every storage format."""
    rng = np.random.default_rng(42)
    imu, gt = _imu(rng), _gt(rng)
    d = tmp_path_factory.mktemp('formats')
    paths = {s: write_imu_bag(d / NAMES[s], imu, gt, storage=s) for s in STORAGES}
    return imu, gt, paths


@pytest.mark.parametrize('storage', STORAGES)
def test_round_trip_every_format(written, storage: str) -> None:
    imu, gt, paths = written
    p = paths[storage]
    assert p.is_dir() == (storage in ('mcap', 'sqlite3'))
    assert list_topics(p) == {'/imu/data': IMU_TYPE, '/ground_truth/odom': ODOMETRY_TYPE}
    info = bag_info(p)
    assert info.counts == {'/imu/data': len(imu), '/ground_truth/odom': len(gt)}
    assert info.kind == ('ros1' if storage == 'ros1' else 'ros2')
    back = read_imu(p)
    _assert_imu_equal(back, imu)
    assert back.has_orientation.tolist() == (imu.orientation_cov0 != -1).tolist()
    g = read_ground_truth(p)
    assert g is not None and g.topic == '/ground_truth/odom' and g.msgtype == ODOMETRY_TYPE
    assert np.array_equal(g.stamp_ns, gt.stamp_ns)
    assert np.array_equal(g.position_m, gt.position_m)
    assert np.array_equal(g.orientation_xyzw, gt.orientation_xyzw)
    # stored in the body frame (nav_msgs), read back rotated to the world frame
    np.testing.assert_allclose(g.velocity_world_mps, gt.velocity_world_mps, atol=1e-13)
    np.testing.assert_allclose(g.velocity_body_mps,
                               rotate(gt.orientation_xyzw, gt.velocity_world_mps, inverse=True),
                               atol=1e-13)
    assert (g.frame_id, g.child_frame_id) == ('world_ned', 'body_frd')


def test_all_formats_give_the_same_arrays(written) -> None:
    _, _, paths = written
    ref = read_imu(paths['mcap'])
    ref_gt = read_ground_truth(paths['mcap'])
    for s in STORAGES:
        _assert_imu_equal(read_imu(paths[s]), ref)
        g = read_ground_truth(paths[s])
        assert np.array_equal(g.velocity_world_mps, ref_gt.velocity_world_mps)
        # the raw CDR stream is the same in every format (ROS 1 converted back to CDR)
        raw = [(t, st, d) for t, st, d in iter_raw(paths[s])]
        raw_ref = [(t, st, d) for t, st, d in iter_raw(paths['mcap'])]
        assert [r[:2] for r in raw] == [r[:2] for r in raw_ref]
        assert [r[2][16:] for r in raw] == [r[2][16:] for r in raw_ref]


def test_bare_db3_file(written) -> None:
    imu, _, paths = written
    db3 = next(paths['sqlite3'].glob('*.db3'))
    assert list_topics(db3) == list_topics(paths['sqlite3'])
    _assert_imu_equal(read_imu(db3), imu)


def test_write_bag_merges_topics_by_stamp(tmp_path: Path) -> None:
    enc_a, enc_b = Vector3StampedEncoder('a'), Vector3StampedEncoder('odom')
    st_a = np.array([10, 20, 30, 40], np.int64)
    st_b = np.array([5, 20, 35], np.int64)
    da = enc_a.encode_many(st_a, np.arange(12.0).reshape(4, 3))
    db = enc_b.encode_many(st_b, -np.arange(9.0).reshape(3, 3))
    out = write_bag(tmp_path / 'merged', [('/a', VECTOR3_STAMPED_TYPE, st_a, da),
                                          ('/b', VECTOR3_STAMPED_TYPE, st_b, db)])
    got = list(iter_raw(out))
    assert [(t, s) for t, s, _ in got] == [('/b', 5), ('/a', 10), ('/a', 20), ('/b', 20),
                                           ('/a', 30), ('/b', 35), ('/a', 40)]
    assert [d for t, _, d in got if t == '/a'] == da
    assert [d for t, _, d in iter_raw(out, topics=['/b'])] == db
    log, data = read_raw(out, '/a')
    assert log.tolist() == st_a.tolist() and data == da
    v = decode_vector3_stamped_many(data)
    assert v.frame_id == 'a' and v.xyz.tolist() == np.arange(12.0).reshape(4, 3).tolist()
    _no_leftovers(tmp_path, {'merged'})


@pytest.mark.parametrize('msgtype', [POSE_STAMPED_TYPE, POINT_STAMPED_TYPE])
def test_ground_truth_pose_and_point(tmp_path: Path, msgtype: str) -> None:
    rng = np.random.default_rng(1)
    imu = _imu(rng, 50)
    g = _gt(rng, 20)
    g = GroundTruth(g.stamp_ns, g.position_m, None if msgtype == POINT_STAMPED_TYPE
                    else g.orientation_xyzw, None, 'map', '', msgtype)
    out = write_imu_bag(tmp_path / 'b', imu, g, gt_topic='/mocap/pose')
    back = read_ground_truth(out)          # no /ground_truth/odom: first GT-typed topic
    assert back.topic == '/mocap/pose' and back.msgtype == msgtype
    assert np.array_equal(back.position_m, g.position_m)
    assert back.velocity_world_mps is None
    assert (back.orientation_xyzw is None) == (msgtype == POINT_STAMPED_TYPE)


def test_ground_truth_absent_is_none(tmp_path: Path) -> None:
    out = write_imu_bag(tmp_path / 'b', _imu(np.random.default_rng(2), 10))
    assert read_ground_truth(out) is None
    with pytest.raises(BagError, match=r"topic '/gt' not in bag .*available topics: /imu/data"):
        read_ground_truth(out, '/gt')


def test_default_imu_topic_is_first_imu_topic(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    imu = _imu(rng, 30, 'imu_a')
    enc = Vector3StampedEncoder('x')
    out = write_bag(tmp_path / 'b', [
        ('/vel', VECTOR3_STAMPED_TYPE, imu.stamp_ns[:3], enc.encode_many(imu.stamp_ns[:3],
                                                                         np.zeros((3, 3)))),
        ('/sensors/imu', IMU_TYPE, imu.stamp_ns, encode_imu_batch(imu)),
    ])
    back = read_imu(out)
    _assert_imu_equal(back, imu)
    with pytest.raises(BagError, match="topic '/vel' in bag .* has message type "
                                       "'geometry_msgs/msg/Vector3Stamped', expected "
                                       "sensor_msgs/msg/Imu"):
        read_imu(out, '/vel')
    with pytest.raises(BagError, match="has message type 'sensor_msgs/msg/Imu', expected "
                                       "nav_msgs/msg/Odometry or"):
        read_ground_truth(out, '/sensors/imu')


def test_progress_callback(tmp_path: Path) -> None:
    out = write_imu_bag(tmp_path / 'b', _imu(np.random.default_rng(4), 100))
    calls: list[tuple[int, int]] = []
    read_imu(out, progress=lambda done, total: calls.append((done, total)))
    assert calls[-1] == (100, 100)


# ------------------------------------------------------------------- real bags
def _verification(bagdir: Path) -> dict:
    entries = json.loads((bagdir.parent / 'verification.json').read_text())
    return next(e for e in entries if e['bag'].endswith(f'{bagdir.parent.name}/{bagdir.name}'))


@pytest.mark.skipif(not REAL_BAGS, reason='shared real bags not present')
@pytest.mark.parametrize('bagdir', REAL_BAGS, ids=lambda p: p.name)
def test_real_bags(bagdir: Path) -> None:
    ver = _verification(bagdir)
    assert list_topics(bagdir) == ver['topics']
    imu = read_imu(bagdir)
    assert len(imu) == ver['imu']['count']
    assert imu.frame_id == ver['frames']['imu'] and not imu.mixed_frames
    assert imu.stamp_ns[0] * 1e-9 == pytest.approx(ver['imu']['first_stamp_s'], abs=1e-6)
    assert imu.stamp_ns[-1] * 1e-9 == pytest.approx(ver['imu']['last_stamp_s'], abs=1e-6)
    assert bool(np.all(np.diff(imu.stamp_ns) > 0)) == ver['imu']['monotonic']
    assert bool(imu.has_orientation.all()) == ver['imu']['has_orientation']
    assert np.linalg.norm(imu.linear_acceleration_mps2, axis=1).mean() == pytest.approx(
        ver['imu']['acc_norm_mean_all'], abs=1e-3)
    gt = read_ground_truth(bagdir)
    assert gt.topic == '/ground_truth/odom' and len(gt) == ver['gt']['count']
    assert [gt.frame_id, gt.child_frame_id] == ver['frames']['gt']
    # twist.linear is in the body frame; rotated to the world it matches d(position)/dt
    dpos = np.gradient(gt.position_m, (gt.stamp_ns - gt.stamp_ns[0]) * 1e-9, axis=0)
    rms = np.sqrt(np.mean((gt.velocity_world_mps - dpos) ** 2, axis=0))
    np.testing.assert_allclose(rms, ver['gt']['vel_minus_dpos_rms_mps'], atol=2e-3)
    rms_wrong = np.sqrt(np.mean((gt.velocity_body_mps - dpos) ** 2, axis=0))
    np.testing.assert_allclose(rms_wrong, ver['gt']['twist_unrotated_minus_dpos_rms_mps'],
                               atol=2e-3)


@pytest.mark.skipif(not REAL_BAGS, reason='shared real bags not present')
def test_real_bag_in_every_format(tmp_path: Path) -> None:
    src = REAL_BAGS[0]
    imu, gt = read_imu(src), read_ground_truth(src)
    for s in STORAGES:
        out = write_imu_bag(tmp_path / NAMES[s], imu, gt, storage=s)
        _assert_imu_equal(read_imu(out), imu)
        g = read_ground_truth(out)
        np.testing.assert_allclose(g.velocity_world_mps, gt.velocity_world_mps, atol=1e-12)


# ------------------------------------------------------------------- errors
def test_missing_path(tmp_path: Path) -> None:
    with pytest.raises(BagError, match='bag path does not exist: .*nope'):
        read_imu(tmp_path / 'nope')


def test_not_a_bag(tmp_path: Path) -> None:
    (tmp_path / 'notes.txt').write_text('hello')
    with pytest.raises(BagError, match=r'not a bag: .*notes\.txt'):
        list_topics(tmp_path / 'notes.txt')
    (tmp_path / 'dir').mkdir()
    with pytest.raises(BagError, match='not a rosbag2 directory .no metadata.yaml.'):
        read_imu(tmp_path / 'dir')


@pytest.mark.parametrize('name', ['garbage.mcap', 'garbage.bag', 'garbage.db3'])
def test_garbage_file(tmp_path: Path, name: str) -> None:
    p = tmp_path / name
    p.write_bytes(np.random.default_rng(0).bytes(5000))
    with pytest.raises(BagError, match='cannot (open|read) bag .* corrupt or truncated'):
        read_imu(p)


def test_garbage_metadata(tmp_path: Path) -> None:
    (tmp_path / 'b').mkdir()
    (tmp_path / 'b' / 'metadata.yaml').write_text('rosbag2_bagfile_information: [1, 2')
    with pytest.raises(BagError, match='cannot open bag .* corrupt or truncated .ReaderError'):
        read_imu(tmp_path / 'b')


def test_metadata_lists_a_missing_file(written, tmp_path: Path) -> None:
    dst = tmp_path / 'b'
    shutil.copytree(written[2]['mcap'], dst)
    next(dst.glob('*.mcap')).unlink()
    with pytest.raises(BagError, match='cannot open bag .*Some database files are missing'):
        read_imu(dst)


def test_empty_file(tmp_path: Path) -> None:
    (tmp_path / 'e.mcap').write_bytes(b'')
    with pytest.raises(BagError, match=r'the file is empty \(0 bytes\)'):
        read_imu(tmp_path / 'e.mcap')


@pytest.mark.parametrize('storage', STORAGES)
@pytest.mark.parametrize('frac', [0.3, 0.98])
def test_truncated(written, tmp_path: Path, storage: str, frac: float) -> None:
    src = written[2][storage]
    dst = tmp_path / src.name
    if src.is_dir():
        shutil.copytree(src, dst)
        f = next(x for x in dst.iterdir() if x.suffix in ('.mcap', '.db3'))
    else:
        shutil.copy(src, dst)
        f = dst
    data = f.read_bytes()
    f.write_bytes(data[:int(len(data) * frac)])
    with pytest.raises(BagError, match='corrupt or truncated'):
        read_imu(dst)


def test_empty_bag_and_empty_topic(tmp_path: Path) -> None:
    empty = write_bag(tmp_path / 'empty', [])
    assert list_topics(empty) == {}
    with pytest.raises(BagError, match='is empty .no topics, no messages.'):
        read_imu(empty)
    assert read_ground_truth(empty) is None
    none = write_bag(tmp_path / 'none', [('/imu/data', IMU_TYPE, np.zeros(0, np.int64), [])])
    with pytest.raises(BagError, match="topic '/imu/data' in bag .* has no messages"):
        read_imu(none)


def test_undecodable_messages(tmp_path: Path) -> None:
    out = write_bag(tmp_path / 'bad', [('/imu/data', IMU_TYPE, np.arange(2),
                                        [b'\x00\x01\x00\x00' + bytes(40), b'abc'])])
    with pytest.raises(BagError, match="cannot decode sensor_msgs/msg/Imu messages of topic "
                                       "'/imu/data'.*too short: 3 bytes"):
        read_imu(out)


def test_iter_raw_missing_topic(written) -> None:
    with pytest.raises(BagError, match="topic '/nope' not in bag"):
        list(iter_raw(written[2]['mcap'], topics=['/nope']))


def test_write_refuses_existing_and_overwrites_atomically(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    a, b = _imu(rng, 20), _imu(rng, 30)
    out = write_imu_bag(tmp_path / 'out', a)
    with pytest.raises(BagError, match='exists already; pass overwrite=True'):
        write_imu_bag(tmp_path / 'out', b)
    _assert_imu_equal(read_imu(out), a)
    write_imu_bag(tmp_path / 'out', b, overwrite=True)
    _assert_imu_equal(read_imu(out), b)
    f = write_imu_bag(tmp_path / 'out.bag', a, storage='ros1')
    write_imu_bag(f, b, storage='ros1', overwrite=True)
    _assert_imu_equal(read_imu(f), b)
    _no_leftovers(tmp_path, {'out', 'out.bag'})


def test_failed_write_leaves_nothing(tmp_path: Path) -> None:
    st = np.arange(3, dtype=np.int64)
    msgs = [b'\x00\x01\x00\x00' + bytes(40), b'\x00\x01\x00\x00' + bytes(40), 'not bytes']
    with pytest.raises(BagError, match=r"cannot write bag .*/out' .TypeError"):
        write_bag(tmp_path / 'out', [('/v', VECTOR3_STAMPED_TYPE, st, msgs)])
    with pytest.raises(BagError, match=r"cannot write bag .*out\.bag"):
        write_bag(tmp_path / 'out.bag', [('/v', VECTOR3_STAMPED_TYPE, st, msgs)], 'ros1')
    _no_leftovers(tmp_path, set())
    # a failed overwrite keeps the old output
    good = write_bag(tmp_path / 'out', [('/v', VECTOR3_STAMPED_TYPE, st[:2], msgs[:2])])
    with pytest.raises(BagError, match='cannot write bag'):
        write_bag(good, [('/v', VECTOR3_STAMPED_TYPE, st, msgs)], overwrite=True)
    assert bag_info(good).counts == {'/v': 2}
    _no_leftovers(tmp_path, {'out'})


def test_write_input_errors(tmp_path: Path) -> None:
    st = np.arange(2, dtype=np.int64)
    m = [b'\x00\x01\x00\x00' + bytes(40)] * 2
    with pytest.raises(InputError, match="storage must be one of .* got 'hdf5'"):
        write_bag(tmp_path / 'o', [], storage='hdf5')
    with pytest.raises(InputError, match="storage 'ros1' writes a .bag file"):
        write_bag(tmp_path / 'o', [], storage='ros1')
    with pytest.raises(InputError, match="topic '/v' has 2 stamps but 1 messages"):
        write_bag(tmp_path / 'o', [('/v', VECTOR3_STAMPED_TYPE, st, m[:1])])
    with pytest.raises(InputError, match="stamps of topic '/v' must be a 1-D integer array"):
        write_bag(tmp_path / 'o', [('/v', VECTOR3_STAMPED_TYPE, st * 1.5, m)])
    with pytest.raises(InputError, match="unknown message type 'foo/msg/Bar'"):
        write_bag(tmp_path / 'o', [('/v', 'foo/msg/Bar', st, m)])
    with pytest.raises(InputError, match="topic '/v' given twice"):
        write_bag(tmp_path / 'o', [('/v', VECTOR3_STAMPED_TYPE, st, m)] * 2)
    with pytest.raises(BagError, match='output directory .* does not exist'):
        write_bag(tmp_path / 'no' / 'o', [])
    assert not os.listdir(tmp_path)
