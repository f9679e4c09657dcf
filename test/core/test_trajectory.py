"""Trajectory alignment, ATE / RPE and TUM export (core.trajectory), checked against evo."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from double_integrator_ros.core.errors import ConfigError, InputError
from double_integrator_ros.core.evaluation import trajectory as T
from double_integrator_ros.core.frames import quat_from_axis_angle, rotate


def _walk(n: int = 600, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.05
    ref = np.column_stack([3.0 * np.cos(0.2 * t), 2.0 * np.sin(0.3 * t), 0.2 * np.sin(t)])
    ref += rng.normal(0.0, 0.01, ref.shape)
    return t, ref


def _moved(ref: np.ndarray, yaw: float, tilt: float, shift: np.ndarray,
           noise: float, seed: int = 2) -> np.ndarray:
    """ref in another frame, turned by yaw about z, then tilted: est = Q^T (ref - shift)."""
    q = quat_from_axis_angle([0.0, 0.0, 1.0], yaw)
    est = rotate(np.tile(q, (len(ref), 1)), ref - shift, inverse=True)
    if tilt:
        est = rotate(np.tile(quat_from_axis_angle([1.0, 0.3, 0.0], tilt), (len(ref), 1)), est)
    return est + np.random.default_rng(seed).normal(0.0, noise, ref.shape)


@pytest.mark.parametrize('method', T.ALIGNMENTS)
@pytest.mark.parametrize('yaw', [0.0, 1.0, -2.8])
def test_exact_rigid_motion_is_undone(method: str, yaw: float) -> None:
    t, ref = _walk()
    est = _moved(ref, yaw, 0.0, np.array([5.0, -3.0, 1.0]), 0.0)
    al = T.align(t, est, ref, method)
    np.testing.assert_allclose(al.apply(est), ref, atol=1e-9)
    assert al.yaw_rad == pytest.approx(yaw, abs=1e-12)
    err = T.absolute_error(al.apply(est), ref)
    assert err.rms_m < 1e-9 and err.end_point_m < 1e-9


def test_yaw_translation_does_not_tilt() -> None:
    t, ref = _walk()
    est = _moved(ref, 0.0, 0.05, np.zeros(3), 0.0)
    yaw_t = T.align(t, est, ref, 'yaw_translation')
    assert yaw_t.rotation[2, 2] == 1.0 and (yaw_t.rotation[2, :2] == 0.0).all()
    se3 = T.align(t, est, ref, 'se3')
    assert T.absolute_error(se3.apply(est), ref).rms_m < 1e-9
    assert T.absolute_error(yaw_t.apply(est), ref).rms_m > 1e-3


def test_span_selects_the_fitted_samples() -> None:
    t, ref = _walk()
    est = _moved(ref, 0.5, 0.0, np.array([1.0, 2.0, 0.0]), 0.0)
    est[300:] += [0.0, 0.0, 4.0]  # the later half is off: a fit on the first half ignores it
    al = T.align(t, est, ref, 'se3', span_s=(0.0, t[299]))
    assert al.samples == 300 and al.span_s == (0.0, t[299])
    np.testing.assert_allclose(al.apply(est[:300]), ref[:300], atol=1e-9)


def test_se3_alignment_and_ape_match_evo() -> None:
    pytest.importorskip('evo')
    from evo.core import metrics
    from evo.core.trajectory import PoseTrajectory3D

    t, ref = _walk()
    est = _moved(ref, 0.7, 0.1, np.array([2.0, 1.0, -0.5]), 0.05)
    quats_wxyz = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    traj_ref = PoseTrajectory3D(positions_xyz=ref, orientations_quat_wxyz=quats_wxyz,
                                timestamps=t)
    traj_est = PoseTrajectory3D(positions_xyz=est.copy(), orientations_quat_wxyz=quats_wxyz,
                                timestamps=t)
    r_evo, t_evo, _ = traj_est.align(traj_ref, correct_scale=False)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((traj_ref, traj_est))
    al = T.align(t, est, ref, 'se3')
    np.testing.assert_allclose(al.rotation, r_evo, atol=1e-9)
    np.testing.assert_allclose(al.translation_m, t_evo, atol=1e-9)
    np.testing.assert_allclose(al.apply(est), traj_est.positions_xyz, atol=1e-9)
    err = T.absolute_error(al.apply(est), ref)
    stats = ape.get_all_statistics()
    assert err.rms_m == pytest.approx(stats['rmse'], abs=1e-9)
    assert err.max_m == pytest.approx(stats['max'], abs=1e-9)


def test_tum_file_reads_back_exactly_with_evo(tmp_path: Path) -> None:
    pytest.importorskip('evo')
    from evo.tools import file_interface

    rng = np.random.default_rng(4)
    n = 50
    stamps = 1.7e9 + np.cumsum(rng.uniform(0.001, 0.01, n))
    pos = rng.normal(0.0, 10.0, (n, 3))
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    path = tmp_path / 'est.tum'
    T.write_tum(path, stamps, pos, q)
    traj = file_interface.read_tum_trajectory_file(str(path))
    assert np.array_equal(traj.timestamps, stamps)
    assert np.array_equal(traj.positions_xyz, pos)
    assert np.array_equal(np.roll(traj.orientations_quat_wxyz, -1, axis=1), q)
    assert np.array_equal(np.loadtxt(path), np.column_stack([stamps, pos, q]))


@pytest.mark.parametrize(('unit', 'delta', 'expect'), [('s', 2.0, 0.1 * 2.0),
                                                       ('m', 3.0, 0.1 * 3.0 / 1.5)])
def test_relative_error_of_a_constant_velocity_drift(unit: str, delta: float,
                                                     expect: float) -> None:
    t = np.arange(0.0, 20.0, 0.01)
    ref = np.column_stack([1.5 * t, np.zeros_like(t), np.zeros_like(t)])  # 1.5 m/s along x
    est = ref + np.column_stack([np.zeros_like(t), 0.1 * t, np.zeros_like(t)])  # 0.1 m/s drift
    rpe = T.relative_error(t, est, ref, delta, unit)
    assert rpe.rms_m == pytest.approx(expect, rel=1e-6)
    assert rpe.max_m == pytest.approx(expect, rel=1e-6)
    assert rpe.pairs == int(round((20.0 - delta / (1.0 if unit == 's' else 1.5)) / 0.01))


def test_relative_error_matches_evo_rpe_for_fixed_orientation() -> None:
    pytest.importorskip('evo')
    from evo.core import filters, metrics
    from evo.core.trajectory import PoseTrajectory3D

    t = np.arange(0.0, 10.0, 0.1)
    ref = np.column_stack([t, 0.5 * t, np.zeros_like(t)])  # straight, 1.118 m/s
    est = ref + np.column_stack([0.02 * t * t, np.zeros_like(t), 0.05 * t])
    eye = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    trajs = (PoseTrajectory3D(positions_xyz=ref, orientations_quat_wxyz=eye, timestamps=t),
             PoseTrajectory3D(positions_xyz=est, orientations_quat_wxyz=eye, timestamps=t))
    step = float(np.hypot(0.1, 0.05))
    delta = 10 * step
    rpe = metrics.RPE(metrics.PoseRelation.translation_part, delta=delta,
                      delta_unit=metrics.Unit.meters, rel_delta_tol=1e-6, all_pairs=True,
                      pairs_from_reference=True)
    rpe.process_data(trajs)
    pairs = filters.filter_pairs_by_path(trajs[0].poses_se3, delta, delta * 1e-6, True)
    ours = T.relative_error(t, est, ref, delta, 'm')
    assert ours.pairs == len(pairs)
    assert ours.rms_m == pytest.approx(rpe.get_statistic(metrics.StatisticsType.rmse), abs=1e-9)


@pytest.mark.parametrize(('call', 'exc', 'match'), [
    (lambda t, p: T.align(t, p, p, 'sim3'), ConfigError,
     "method must be one of yaw_translation, se3, got 'sim3'"),
    (lambda t, p: T.align(t, p, p[:-1]), InputError, r'ref_m must have shape \(10, 3\)'),
    (lambda t, p: T.align(t[::-1], p, p), InputError, 'stamps_s must be finite and non-decr'),
    (lambda t, p: T.align(t, p, p, 'se3', span_s=(5.0, 1.0)), ConfigError,
     r'span_s must be \(start, end\) with start <= end, got \(5.0, 1.0\)'),
    (lambda t, p: T.align(t, p, p, 'se3', span_s=(0.0, 0.1)), InputError,
     'se3 alignment needs at least 3 samples in span_s, got 2'),
    (lambda t, p: T.align(t, np.zeros_like(p), p, 'se3'), InputError, 'degenerate'),
    (lambda t, p: T.absolute_error(p[:0], p[:0]), InputError, 'at least one sample'),
    (lambda t, p: T.absolute_error(p * math.nan, p), InputError,
     'est_aligned_m must be finite, got a non-finite value in row 0'),
    (lambda t, p: T.relative_error(t, p, p, 1.0, 'frames'), ConfigError,
     "unit must be one of m, s, got 'frames'"),
    (lambda t, p: T.relative_error(t, p, p, -1.0, 's'), ConfigError,
     'delta must be > 0 s, got -1.0'),
    (lambda t, p: T.relative_error(t, p, p, 100.0, 's'), InputError,
     'no pair of samples is 100.0 s apart'),
    (lambda t, p: T.write_tum('/nonexistent/x.tum', t, p, p), InputError,
     r'quats_xyzw must be finite with shape \(10, 4\), got \(10, 3\)'),
])
def test_errors(call, exc: type[Exception], match: str) -> None:
    t = np.arange(10) * 0.1
    p = np.column_stack([t, t * t, np.sin(t)])
    with pytest.raises(exc, match=match):
        call(t, p)
