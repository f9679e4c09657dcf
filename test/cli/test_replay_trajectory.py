"""The replay's trajectory metrics: alignment options, ATE/RPE keys, TUM export against evo."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from double_integrator_ros import replay as RP
from double_integrator_ros.bag import GroundTruth, write_imu_bag
from double_integrator_ros.cli import replay as R
from double_integrator_ros.core.errors import ConfigError
from double_integrator_ros.msgcodec import ODOMETRY_TYPE, ImuBatch
from double_integrator_ros.replay.trajectory import (
    TrajectoryOptions,
    default_align,
    parse_span,
    truth_in_world_frame,
)

EPOCH = 1_685_620_800_000_000_000
YAW = math.radians(37.0)
SHIFT = np.array([3.0, -2.0, 0.5])
# The level, non-rotating ellipse below accelerates by ~2 m/s^2 without any rotation: to an
# IMU alone it looks still (|a| ~ g, no turn rate), so the detector would hold it at rest.
# These tests are about the alignment: stillness off.
FAST = ['--grid-epsilon', '0.2', '--grid-alpha3', '1', '--horizons', '2', '--window-step',
        '1', '--no-progress', '--no-plots', '--param', 'stillness=false']


def _imu(n: int = 1200, rate: float = 100.0) -> ImuBatch:
    """A level IMU (ENU, identity orientation) moving on an ellipse."""
    t = np.arange(n) / rate
    w = 2 * np.pi * 0.3
    a = np.stack([-0.6 * w ** 2 * np.sin(w * t), -0.4 * w ** 2 * np.cos(w * t),
                  0.05 * np.sin(3 * t)], axis=1)
    f = a + [0.0, 0.0, 9.80665]
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    stamps = EPOCH + np.round(t * 1e9).astype(np.int64)
    return ImuBatch(stamps, 'imu', q, np.zeros(n), np.zeros((n, 3)), f, ('imu',))


@pytest.fixture(scope='module')
def moved_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, np.ndarray]:
    """A bag whose truth (frame 'mocap_world') is the node's estimate rotated and shifted."""
    root = tmp_path_factory.mktemp('traj')
    imu = _imu()
    write_imu_bag(root / 'imu_only', imu, None, 'mcap')
    RP.replay_bag(root / 'imu_only', root / 'est', {'stillness': False},
                  RP.ReplayOptions(use_ground_truth=False, plots=False))
    csv = np.genfromtxt(root / 'est' / 'estimates.csv', delimiter=',', names=True, dtype=None,
                        encoding='utf-8')
    p = np.stack([csv['position_x_m'], csv['position_y_m'], csv['position_z_m']], axis=1)
    v = np.stack([csv['velocity_x_mps'], csv['velocity_y_mps'], csv['velocity_z_mps']], axis=1)
    c, s = math.cos(YAW), math.sin(YAW)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    gt = GroundTruth(imu.stamp_ns, p @ rot.T + SHIFT, np.tile([0, 0, 0, 1.0], (len(imu), 1)),
                     v @ rot.T, 'mocap_world', 'foot', ODOMETRY_TYPE, '/ground_truth/odom')
    write_imu_bag(root / 'moved', imu, gt, 'mcap')
    return root / 'moved', p


def _traj(out: Path) -> dict:
    return json.loads((out / 'metrics.json').read_text())['evaluation']['trajectory']


def _row(tr: dict, name: str = 'node (as configured)') -> dict:
    return next(r for r in tr['rows'] if r['name'] == name)


def test_default_yaw_alignment_recovers_the_known_transform(
        moved_bag: tuple[Path, np.ndarray], tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    bag, _ = moved_bag
    assert R.main([str(bag), '--out', str(tmp_path / 'yaw'), *FAST]) == 0
    text = capsys.readouterr().out
    assert 'trajectory: yaw + translation alignment (default' in text
    tr = _traj(tmp_path / 'yaw')
    assert tr['align'] == 'yaw' and tr['align_reason'].startswith('default')
    node = _row(tr)
    assert node['metrics']['ate_rms_m'] < 1e-6 and node['metrics']['end_point_m'] < 1e-6
    assert node['alignment']['yaw_deg'] == pytest.approx(37.0, abs=1e-6)
    assert node['alignment']['translation_m'] == pytest.approx(SHIFT.tolist(), abs=1e-6)
    assert all(node['rpe'][k]['rms_m'] < 1e-6 for k in ('1s', '10s', '1m'))
    assert node['rpe']['10m'] is None or node['rpe']['10m']['rms_m'] < 1e-6
    assert tr['truth_distance_m'] > 5.0
    assert {r['name'] for r in tr['rows']} == {'node (as configured)', 'naive'}
    assert set(tr['tum_files']) == {'estimate.tum', 'naive.tum', 'truth.tum'}
    # the existing metrics are still there
    ev = json.loads((tmp_path / 'yaw' / 'metrics.json').read_text())['evaluation']
    assert 'band_position_rms_m' in ev['rows'][0]['metrics']


def test_no_alignment_is_large_and_se3_is_exact(moved_bag: tuple[Path, np.ndarray],
                                                tmp_path: Path) -> None:
    bag, _ = moved_bag
    assert R.main([str(bag), '--out', str(tmp_path / 'none'), '--align', 'none', *FAST]) == 0
    none = _row(_traj(tmp_path / 'none'))
    assert none['alignment'] is None and none['metrics']['ate_rms_m'] > 3.0
    assert none['metrics']['ate_rms_pct'] > 10.0
    assert R.main([str(bag), '--out', str(tmp_path / 'se3'), '--align', 'se3', *FAST]) == 0
    tr = _traj(tmp_path / 'se3')
    assert tr['align'] == 'se3' and tr['align_reason'] == '--align'
    assert _row(tr)['metrics']['ate_rms_m'] < 1e-6


def test_align_span_fits_over_the_span_only(moved_bag: tuple[Path, np.ndarray],
                                            tmp_path: Path) -> None:
    bag, _ = moved_bag
    assert R.main([str(bag), '--out', str(tmp_path / 'span'), '--align-span', '2:5',
                   *FAST]) == 0
    tr = _traj(tmp_path / 'span')
    assert tr['align_span_s'] == [2.0, 5.0]
    al = _row(tr)['alignment']
    assert al['span_s'][0] >= 2.0 and al['span_s'][1] <= 5.0 and al['samples'] == 301
    assert _row(tr)['metrics']['ate_rms_m'] < 1e-6      # exact transform: any span finds it


def test_tum_round_trip_and_evo_ape_equals_se3_ate(moved_bag: tuple[Path, np.ndarray],
                                                   tmp_path: Path) -> None:
    file_interface = pytest.importorskip('evo.tools.file_interface')
    from evo.core import metrics, sync

    bag, est_csv = moved_bag
    out = tmp_path / 'se3'
    assert R.main([str(bag), '--out', str(out), '--align', 'se3', *FAST]) == 0
    tr = _traj(out)
    ref = file_interface.read_tum_trajectory_file(str(out / 'truth.tum'))
    for fname, row in (('estimate.tum', 'node (as configured)'), ('naive.tum', 'naive')):
        est = file_interface.read_tum_trajectory_file(str(out / fname))
        assert est.num_poses == ref.num_poses == tr['samples']
        np.testing.assert_array_equal(est.timestamps, ref.timestamps)
        r, e = sync.associate_trajectories(ref, est)
        e.align(r, correct_scale=False)
        ape = metrics.APE(metrics.PoseRelation.translation_part)
        ape.process_data((r, e))
        rmse = ape.get_statistic(metrics.StatisticsType.rmse)
        mine = _row(tr, row)['metrics']['ate_rms_m']
        assert abs(rmse - mine) <= 1e-9 * max(1.0, mine), (fname, rmse, mine)
    # estimate.tum holds the node's estimate (as estimates.csv, to its 9 digits)
    est = file_interface.read_tum_trajectory_file(str(out / 'estimate.tum'))
    np.testing.assert_allclose(est.positions_xyz, est_csv[:est.num_poses], rtol=1e-8,
                               atol=1e-9)
    np.testing.assert_allclose(est.timestamps - est.timestamps[0],
                               np.arange(est.num_poses) / 100.0, atol=1e-6)


def test_default_frame_rule_and_span_parsing() -> None:
    for fid in ('world_ned', 'ENU', 'map', 'world', 'odom', 'my-odom'):
        assert truth_in_world_frame(fid, 'my-odom'), fid
    for fid in ('mocap_world', 'lab', 'vicon', 'denu'):
        assert not truth_in_world_frame(fid, 'odom'), fid
    assert default_align('mocap_world')[0] == 'yaw'
    assert default_align('world_ned')[0] == 'none'
    assert parse_span('1.5:20') == (1.5, 20.0)
    assert parse_span(':20') == (-math.inf, 20.0)
    for bad in ('5', '3:1', 'a:b', 'nan:1'):
        with pytest.raises(ConfigError):
            parse_span(bad)
    with pytest.raises(ConfigError, match='align must be one of'):
        TrajectoryOptions(align='sim3')


def test_bad_align_flags_exit_2(moved_bag: tuple[Path, np.ndarray], tmp_path: Path,
                                capsys: pytest.CaptureFixture[str]) -> None:
    bag, _ = moved_bag
    for flags in (['--align', 'sim3'], ['--align-span', '4:2']):
        with pytest.raises(SystemExit) as exc:
            R.main([str(bag), '--out', str(tmp_path / 'x'), *flags])
        assert exc.value.code == 2
        assert capsys.readouterr().err.count('\n') >= 1


# ------------------------------------------------------------------ bench/foot.py's logic

def _bench_foot():
    spec = importlib.util.spec_from_file_location(
        'bench_foot', Path(__file__).resolve().parents[2] / 'bench' / 'foot.py')
    mod = importlib.util.module_from_spec(spec)
    sys.modules['bench_foot'] = mod      # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_bench_foot_scores_metrics_json_and_tum_alike(moved_bag: tuple[Path, np.ndarray],
                                                      tmp_path: Path) -> None:
    foot = _bench_foot()
    from double_integrator_ros.bag import read_imu

    bag, p = moved_bag
    imu = read_imu(bag, '/imu/data')
    t = (imu.stamp_ns - imu.stamp_ns[0]) * 1e-9
    # truth = the estimate rotated, shifted and bent by a slow drift: errors are not 0
    c, s = math.cos(YAW), math.sin(YAW)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    drift = np.stack([0.01 * t ** 2, 0.05 * t, np.zeros_like(t)], axis=1)
    gt = GroundTruth(imu.stamp_ns, p @ rot.T + SHIFT + drift,
                     np.tile([0, 0, 0, 1.0], (t.size, 1)), None, 'mocap_world', 'foot',
                     'geometry_msgs/msg/PoseStamped', '/ground_truth/odom')
    write_imu_bag(tmp_path / 'drift', imu, gt, 'mcap')
    out = tmp_path / 'out'
    foot.replay_foot(tmp_path / 'drift', out, {})
    _, truth, t0 = foot.read_foot(tmp_path / 'drift')
    from_json = foot.score_replay_out(out, truth, t0)
    assert from_json.source.endswith('metrics.json') and from_json.ate_m > 0.05
    (out / 'metrics.json').write_text(json.dumps({'evaluation': {}}))   # force the TUM path
    from_tum = foot.score_replay_out(out, truth, t0)
    assert from_tum.source.endswith('estimate.tum')
    assert from_tum.ate_m == pytest.approx(from_json.ate_m, rel=1e-6)
    assert from_tum.end_m == pytest.approx(from_json.end_m, rel=1e-6, abs=1e-9)
    assert from_tum.distance_m == pytest.approx(from_json.distance_m, rel=1e-9)
    assert from_tum.ate_pct == pytest.approx(100 * from_tum.ate_m / from_tum.distance_m)
    table = foot.format_rows([('left', 'gaitmap', from_json),
                              ('left', 'package', 'replay refused the bag: InputError: x')])
    assert 'replay refused the bag' in table and f'{from_json.ate_pct:.3f}' in table


def test_bench_foot_says_how_to_get_gaitmap(moved_bag: tuple[Path, np.ndarray]) -> None:
    foot = _bench_foot()
    from double_integrator_ros.bag import read_imu

    if importlib.util.find_spec('gaitmap') is not None:
        pytest.skip('gaitmap is installed here')
    imu = read_imu(moved_bag[0], '/imu/data')
    with pytest.raises(LookupError, match='requirements-foot.txt'):
        foot.gaitmap_positions(imu, None)
    # the worker in an interpreter without gaitmap: the same one-line instruction
    with pytest.raises(LookupError, match='--gaitmap-python'):
        foot.gaitmap_positions(imu, sys.executable)
