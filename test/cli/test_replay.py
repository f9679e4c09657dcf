from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from double_integrator_ros import replay as RP
from double_integrator_ros.bag import (
    GroundTruth,
    read_ground_truth,
    read_imu,
    read_raw,
    write_bag,
    write_imu_bag,
)
from double_integrator_ros.cli import replay as R
from double_integrator_ros.core.estimation.pipeline import ImuPipeline
from double_integrator_ros.core.evaluation.consistency import covariance_consistency
from double_integrator_ros.msgcodec import (
    ODOMETRY_TYPE,
    ImuBatch,
    decode_odometry_many,
    decode_point_stamped_many,
    decode_vector3_stamped_many,
)
from double_integrator_ros.replay import evaluation as RE
from double_integrator_ros.settings import validate

REPO = Path(__file__).resolve().parents[2]
QUAD = REPO / 'bags' / 'ansfl_quadrotor' / 'horizontal_path11'
SMALL_GRID = ['--grid-epsilon', '0.2,0.3', '--grid-alpha3', '0.5,1', '--horizons', '2,4',
              '--window-step', '1', '--no-progress']
EPOCH = 1_685_620_800_000_000_000


def _samples(n: int = 1500, rate: float = 100.0, seed: int = 1) -> tuple[ImuBatch, GroundTruth]:
    """A tilted, rotating IMU (ENU) with a known world acceleration and exact truth."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    w = 2 * np.pi * 0.4
    a_w = np.stack([-0.5 * w ** 2 * np.sin(w * t), -0.3 * w ** 2 * np.cos(w * t),
                    np.zeros(n)], axis=1)
    yaw = 0.3 * t
    q = np.stack([np.zeros(n), np.zeros(n), np.sin(yaw / 2), np.cos(yaw / 2)], axis=1)
    f_w = a_w + [0.0, 0.0, 9.80665]
    c, s = np.cos(yaw), np.sin(yaw)
    f_b = np.stack([c * f_w[:, 0] + s * f_w[:, 1], -s * f_w[:, 0] + c * f_w[:, 1],
                    f_w[:, 2]], axis=1) + 0.01 * rng.standard_normal((n, 3))
    stamps = EPOCH + np.round(t * 1e9).astype(np.int64)
    imu = ImuBatch(stamps, 'imu', q, np.zeros(n), np.zeros((n, 3)), f_b, ('imu',))
    tg = t[::5]
    pos = np.stack([0.5 * np.sin(w * tg), 0.3 * np.cos(w * tg), np.zeros(tg.size)], axis=1)
    vel = np.stack([0.5 * w * np.cos(w * tg), -0.3 * w * np.sin(w * tg), np.zeros(tg.size)],
                   axis=1)
    gt = GroundTruth(stamps[::5], pos, np.tile([0, 0, 0, 1.0], (tg.size, 1)), vel, 'world',
                     'base_link', ODOMETRY_TYPE, '/ground_truth/odom')
    return imu, gt


@pytest.fixture(scope='module')
def small_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    imu, gt = _samples()
    out = tmp_path_factory.mktemp('bags') / 'small'
    write_imu_bag(out, imu, gt, 'mcap')
    return out


def _run(args: list[str]) -> int:
    return R.main([str(a) for a in args])


def _leftovers(parent: Path) -> list[str]:
    return [p.name for p in parent.iterdir() if p.name.startswith('.')]


def test_replay_outputs_and_identity_with_pipeline(small_bag: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'r'
    assert _run([small_bag, '--out', out, *SMALL_GRID]) == 0
    text = capsys.readouterr().out
    assert 'naive' in text and 'nonlinear (paper)' in text and 'best setting per metric' in text
    for name in ('metrics.json', 'estimates.csv', 'trajectory.png', 'position.png',
                 'velocity.png', 'errors.png', 'bag/metadata.yaml'):
        assert (out / name).is_file(), name
    assert _leftovers(tmp_path) == []
    # the output bag holds exactly what ImuPipeline gives for the same samples
    imu = read_imu(small_bag)
    ref = ImuPipeline(validate().pipeline).process(
        imu.stamp_ns, imu.linear_acceleration_mps2, imu.orientation_xyzw, imu.has_orientation)
    keep = ref.has_estimate
    st, raw = read_raw(out / 'bag', RP.TOPIC_POSITION)
    pos = decode_point_stamped_many(raw)
    np.testing.assert_array_equal(pos.stamp_ns, ref.stamp_ns[keep])
    np.testing.assert_array_equal(st, ref.stamp_ns[keep])
    np.testing.assert_array_equal(pos.position_m, ref.position_m[keep])
    vel = decode_vector3_stamped_many(read_raw(out / 'bag', RP.TOPIC_VELOCITY)[1])
    np.testing.assert_array_equal(vel.xyz, ref.velocity_mps[keep])
    acc = decode_vector3_stamped_many(read_raw(out / 'bag', RP.TOPIC_ACCELERATION)[1])
    np.testing.assert_array_equal(acc.xyz, ref.accel_tracked_mps2[keep])
    odom = decode_odometry_many(read_raw(out / 'bag', RP.TOPIC_ODOMETRY)[1])
    np.testing.assert_array_equal(odom.position_m, ref.position_m[keep])
    np.testing.assert_array_equal(odom.linear_velocity_mps, ref.velocity_body_mps[keep])
    assert odom.frame_id == 'odom' and odom.child_frame_id == 'base_link'
    # CSV: same numbers (9 significant digits)
    csv = np.genfromtxt(out / 'estimates.csv', delimiter=',', skip_header=1,
                        usecols=range(3, 9))
    np.testing.assert_allclose(csv[:, :3], ref.position_m, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(csv[:, 3:6], ref.velocity_mps, rtol=1e-8, atol=1e-12)
    m = json.loads((out / 'metrics.json').read_text())
    names = [r['name'] for r in m['evaluation']['rows']]
    assert names[:3] == ['node (as configured)', 'naive', 'high-pass 0.1 Hz']
    assert any(n.startswith('linear (tuned') for n in names)
    assert any(n.startswith('nonlinear (tuned') for n in names)
    assert len(m['evaluation']['grid']) == 4
    assert 'dr4_position_median_m' in m['evaluation']['best_per_metric']
    assert m['pipeline_counters']['accepted'] == len(imu)
    # the consistency of the published covariance, from the same numbers (the truth, every
    # 5th sample, ends 4 samples before the IMU)
    assert 'covariance consistency' in text
    gt = read_ground_truth(small_bag)
    truth = RE.truth_arrays(gt, int(imu.stamp_ns[0]))
    t = (ref.stamp_ns - imu.stamp_ns[0]) * 1e-9
    c = covariance_consistency(t, ref.position_m, ref.velocity_mps, ref.position_variance_m2,
                               ref.velocity_variance_m2ps2, truth)
    js = m['evaluation']['consistency']
    assert js == json.loads(json.dumps(c.to_json()))
    assert js['samples'] == len(imu) - 4 and 0.0 <= js['velocity']['inside_2sigma'][0] <= 1.0


def test_storage_formats_give_the_same_result(small_bag: Path, tmp_path: Path) -> None:
    imu = read_imu(small_bag)
    from double_integrator_ros.bag import read_ground_truth

    gt = read_ground_truth(small_bag)
    inputs = {'mcap': small_bag}
    for storage, name in (('sqlite3', 'sq'), ('ros1', 'r1.bag'), ('mcapfile', 'bare.mcap')):
        inputs[storage] = tmp_path / name
        write_imu_bag(inputs[storage], imu, gt, storage)
    results = {}
    for storage, path in inputs.items():
        out = tmp_path / f'out_{storage}'
        assert _run([path, '--out', out, '--no-plots', *SMALL_GRID]) == 0
        m = json.loads((out / 'metrics.json').read_text())
        results[storage] = (m['evaluation'], (out / 'estimates.csv').read_bytes(),
                            read_raw(out / 'bag', RP.TOPIC_ODOMETRY)[1])
    ref = results['mcap']
    for storage, res in results.items():
        assert res[0] == ref[0], storage
        assert res[1] == ref[1], storage
        assert res[2] == ref[2], storage


def _expect_error(args: list[object], match: str, capsys: pytest.CaptureFixture[str],
                  out: Path) -> None:
    assert _run([*args, '--out', out, '--no-progress']) == 2
    err = capsys.readouterr().err
    assert match in err, err
    assert not out.exists()
    assert _leftovers(out.parent) == []


def test_missing_topic_wrong_type_and_no_imu(small_bag: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'o'
    _expect_error([small_bag, '--imu-topic', '/nope'], "topic '/nope' not in bag", capsys, out)
    _expect_error([small_bag, '--imu-topic', '/ground_truth/odom'],
                  "has message type 'nav_msgs/msg/Odometry', expected sensor_msgs/msg/Imu",
                  capsys, out)
    _expect_error([small_bag, '--gt-topic', '/imu/data'], "expected nav_msgs/msg/Odometry",
                  capsys, out)
    gt_only = tmp_path / 'gt_only'
    _, gt = _samples(100)
    from double_integrator_ros.bag import encode_ground_truth

    msgtype, data = encode_ground_truth(gt)
    write_bag(gt_only, [('/ground_truth/odom', msgtype, gt.stamp_ns, data)])
    _expect_error([gt_only], 'no sensor_msgs/msg/Imu topic', capsys, out)


def test_empty_truncated_corrupt_and_missing(small_bag: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'o'
    empty = tmp_path / 'empty'
    write_bag(empty, [('/imu/data', 'sensor_msgs/msg/Imu', np.zeros(0, np.int64), [])])
    _expect_error([empty], 'has no messages', capsys, out)
    trunc = tmp_path / 'trunc'
    shutil.copytree(small_bag, trunc)
    f = next(trunc.glob('*.mcap'))
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    _expect_error([trunc], 'BagError', capsys, out)
    corrupt = tmp_path / 'corrupt'
    shutil.copytree(small_bag, corrupt)
    f = next(corrupt.glob('*.mcap'))
    raw = bytearray(f.read_bytes())
    rng = np.random.default_rng(3)
    idx = rng.integers(64, len(raw) - 64, 4000)
    raw_arr = np.frombuffer(bytes(raw), np.uint8).copy()
    raw_arr[idx] ^= 0xFF
    f.write_bytes(raw_arr.tobytes())
    _expect_error([corrupt], 'BagError', capsys, out)
    _expect_error([tmp_path / 'does_not_exist'], 'does not exist', capsys, out)
    garbage = tmp_path / 'garbage.bag'
    garbage.write_bytes(b'not a bag at all' * 10)
    _expect_error([garbage], 'BagError', capsys, out)


def test_output_dir_rules(small_bag: Path, tmp_path: Path,
                          capsys: pytest.CaptureFixture[str]) -> None:
    before = sorted(p.name for p in small_bag.iterdir())
    out = tmp_path / 'o'
    out.mkdir()
    (out / 'keep.txt').write_text('old')
    assert _run([small_bag, '--out', out, '--no-plots', *SMALL_GRID]) == 2
    assert 'exists; use --force' in capsys.readouterr().err
    assert (out / 'keep.txt').read_text() == 'old'
    assert _run([small_bag, '--out', out, '--no-plots', '--force', *SMALL_GRID]) == 0
    assert not (out / 'keep.txt').exists() and (out / 'metrics.json').is_file()
    assert _leftovers(tmp_path) == []
    for bad in (small_bag, small_bag / 'sub', small_bag.parent):
        assert _run([small_bag, '--out', bad, '--force', '--no-plots']) == 2
        assert 'overlap the input' in capsys.readouterr().err
    assert sorted(p.name for p in small_bag.iterdir()) == before


def test_parameters_by_node_names(small_bag: Path, tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    yml = tmp_path / 'p.yaml'
    yml.write_text('integrator_node:\n  ros__parameters:\n    epsilon: 0.3\n    alpha3: 1.0\n'
                   '    method: exact\n    k2: 0.1\n')
    out = tmp_path / 'o'
    assert _run([small_bag, '--out', out, '--params-file', yml, '--param', 'k1=0.2',
                 '--no-plots', *SMALL_GRID]) == 0
    m = json.loads((out / 'metrics.json').read_text())
    p = m['node_parameters']
    assert (p['epsilon'], p['alpha3'], p['method'], p['k1']) == (0.3, 1.0, 'exact', 0.2)
    imu = read_imu(small_bag)
    cfg = validate({'epsilon': 0.3, 'alpha3': 1.0, 'method': 'exact', 'k1': 0.2, 'k2': 0.1})
    ref = ImuPipeline(cfg.pipeline)
    r = ref.process(imu.stamp_ns, imu.linear_acceleration_mps2, imu.orientation_xyzw,
                    imu.has_orientation)
    pos = decode_point_stamped_many(read_raw(out / 'bag', RP.TOPIC_POSITION)[1]).position_m
    np.testing.assert_array_equal(pos, r.position_m)
    capsys.readouterr()
    out2 = tmp_path / 'o2'
    assert _run([small_bag, '--out', out2, '--param', 'epsilon=1.5', '--no-plots']) == 2
    assert 'epsilon=1.5' in capsys.readouterr().err
    assert _run([small_bag, '--out', out2, '--param', 'bogus', '--no-plots']) == 2
    assert 'NAME=VALUE' in capsys.readouterr().err
    assert _run([small_bag, '--out', out2, '--param', 'nosuch=1', '--no-plots']) == 2
    assert "unknown parameter 'nosuch'" in capsys.readouterr().err
    assert not out2.exists()


def test_no_orientation_is_refused_with_a_hint(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    imu, gt = _samples(300)
    noq = ImuBatch(imu.stamp_ns, imu.frame_id, np.zeros((len(imu), 4)), -np.ones(len(imu)),
                   imu.angular_velocity_rad_s, imu.linear_acceleration_mps2, imu.frame_ids)
    bag = tmp_path / 'noq'
    write_imu_bag(bag, noq, gt)
    out = tmp_path / 'o'
    _expect_error([bag, '--param', 'orientation_source=message'],
                  'orientation_source=auto', capsys, out)


def test_grid_reports_best_and_skips_invalid(small_bag: Path, tmp_path: Path) -> None:
    out = tmp_path / 'o'
    assert _run([small_bag, '--out', out, '--no-plots', '--no-csv', '--grid-epsilon', '0.2,0.4',
                 '--grid-alpha3', '0.3,1', '--grid-k1', '0.1,1', '--grid-k2', '0.0001',
                 '--horizons', '3', '--no-progress']) == 0
    ev = json.loads((out / 'metrics.json').read_text())['evaluation']
    # k2 > eps^(3 alpha3) k1 / k3 (eq. 4) fails for some combinations: they are listed
    assert ev['grid_skipped'] and all('k2 must be >' in s for s in ev['grid_skipped'])
    assert len(ev['grid']) + len(ev['grid_skipped']) == 8
    for metric, best in ev['best_per_metric'].items():
        vals = [g['metrics'].get(metric) for g in ev['grid']]
        assert best['value'] == min(v for v in vals if v is not None)
    assert not (out / 'estimates.csv').exists()


def test_no_ground_truth(small_bag: Path, tmp_path: Path,
                         capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'o'
    assert _run([small_bag, '--out', out, '--gt-topic', 'none', '--no-progress']) == 0
    assert 'no ground truth' in capsys.readouterr().out
    m = json.loads((out / 'metrics.json').read_text())
    assert 'evaluation' not in m and (out / 'estimates.png').is_file()


@pytest.mark.skipif(not QUAD.is_dir(), reason='bundled quadrotor bag missing')
def test_bundled_quadrotor_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'demo'
    assert _run([QUAD, '--out', out, '--no-plots', '--no-csv', '--grid-epsilon', '0.2',
                 '--grid-alpha3', '1', '--window-step', '1', '--no-progress']) == 0
    text = capsys.readouterr().out
    assert 'world_frame=ned' in text  # taken from the ground truth frame world_ned
    m = json.loads((out / 'metrics.json').read_text())
    rows = {r['name']: r['metrics'] for r in m['evaluation']['rows']}
    naive = rows['naive']
    # the bag README's independent naive strapdown check: ~1.3-1.5 m / ~0.5 m/s after 5 s,
    # ~4.6 m after 10 s, ~15.6 m after 20 s (median over 1-s restarts)
    assert 1.0 < naive['dr5_position_median_m'] < 2.0
    assert 0.3 < naive['dr5_velocity_median_mps'] < 0.7
    assert 3.0 < naive['dr10_position_median_m'] < 6.5
    assert 11.0 < naive['dr20_position_median_m'] < 20.0
    # the accelerometer bias makes naive position grow without bound; the integrators stay
    # bounded (the honest other side: they lose the sustained ~2 m/s cruise velocity)
    assert naive['position_growth'] > 2.0
    assert rows['nonlinear (paper)']['position_growth'] < 1.5
    # the covariance model is not overconfident on this flight (docs/node.md's table)
    con = m['evaluation']['consistency']
    assert min(con['velocity']['inside_2sigma'] + con['position']['inside_2sigma']) >= 0.9


def test_progress_bar_point_truth_and_shipped_yaml(small_bag: Path, tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from double_integrator_ros.bag import read_ground_truth
    from double_integrator_ros.msgcodec import POINT_STAMPED_TYPE, encode_point_stamped_many

    imu = read_imu(small_bag)
    gt = read_ground_truth(small_bag)
    bag = tmp_path / 'point'
    from double_integrator_ros.bag import encode_imu_batch

    write_bag(bag, [('/imu/data', 'sensor_msgs/msg/Imu', imu.stamp_ns, encode_imu_batch(imu)),
                    ('/mocap/point', POINT_STAMPED_TYPE, gt.stamp_ns,
                     encode_point_stamped_many(gt.stamp_ns, 'world', gt.position_m))])
    from double_integrator_ros.replay import progress

    monkeypatch.setattr(progress, 'PROGRESS_MIN_MESSAGES', 0)
    out = tmp_path / 'o'
    yml = REPO / 'config' / 'integrator.yaml'
    extra = ['--params-file', yml] if yml.is_file() else []
    assert _run([bag, '--out', out, '--gt-topic', '/mocap/point', '--no-plots', *extra,
                 *[a for a in SMALL_GRID if a != '--no-progress']]) == 0
    err = capsys.readouterr().err
    assert 'integrate' in err and 'msg' in err  # tqdm bars on stderr
    m = json.loads((out / 'metrics.json').read_text())
    assert m['ground_truth']['frame_id'] == 'world'
    rows = {r['name']: r['metrics'] for r in m['evaluation']['rows']}
    # velocity truth differentiated from the points: naive stays close in band
    assert rows['naive']['band_velocity_rel'] < 0.2


def test_replay_runs_without_ros(small_bag: Path, tmp_path: Path) -> None:
    """The laptop case: no rclpy, no message packages (imports of them fail)."""
    import subprocess
    import sys

    code = ('import sys\n'
            "for m in ('rclpy', 'sensor_msgs', 'nav_msgs', 'geometry_msgs',\n"
            "          'rosidl_runtime_py'):\n"
            '    sys.modules[m] = None\n'
            'from double_integrator_ros.cli import replay\n'
            f"rc = replay.main([{str(small_bag)!r}, '--out', {str(tmp_path / 'o')!r}, "
            "'--no-plots', '--grid-epsilon', '0.2', '--grid-alpha3', '1', '--horizons', '2'])\n"
            "assert not any(sys.modules.get(m) for m in ('rclpy', 'sensor_msgs'))\n"
            'sys.exit(rc)\n')
    res = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=300, check=False)
    assert res.returncode == 0, res.stderr[-3000:]
    assert (tmp_path / 'o' / 'metrics.json').is_file()
