"""Attitude for raw IMUs (core.attitude, imufusion)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from double_integrator_ros.core.errors import ConfigError, InputError
from double_integrator_ros.core.estimation.attitude import AttitudeEstimator
from double_integrator_ros.core.frames import (
    quat_from_axis_angle,
    rotate,
    specific_force_at_rest,
    world_acceleration,
)

RATE_HZ = 200.0
DT = 1.0 / RATE_HZ


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def _angle_between(q1: np.ndarray, q2: np.ndarray) -> float:
    rel = _quat_mul(np.array([-q1[0], -q1[1], -q1[2], q1[3]]), q2)  # well-conditioned near 0
    return 2.0 * math.atan2(float(np.linalg.norm(rel[:3])), abs(float(rel[3])))


def _run(world: str, q0: np.ndarray, axis_body: np.ndarray, rate_rad_s: float, n: int,
         **kwargs: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Simulate a rigid body turning at a constant body rate; IMU = (w, R^T f_rest)."""
    est = AttitudeEstimator(world, **kwargs)
    rest = specific_force_at_rest(world)
    step = quat_from_axis_angle(axis_body, rate_rad_s * DT)
    q = q0.copy()
    gyro = np.asarray(axis_body, float) / np.linalg.norm(axis_body) * rate_rad_s
    out, truth, acc = np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 3))
    for k in range(n):
        acc[k] = rotate(q, rest, inverse=True)
        out[k] = est.update(DT, gyro, acc[k])
        truth[k] = q
        q = _quat_mul(q, step)
    return out, truth, acc


@pytest.mark.parametrize('world', ['enu', 'ned'])
@pytest.mark.parametrize('tilt_rad', [0.0, 0.4, 1.2, math.pi])
def test_gravity_removal_on_a_still_tilted_imu_gives_zero(world: str, tilt_rad: float) -> None:
    q0 = quat_from_axis_angle([0.6, -0.8, 0.0], tilt_rad)
    out, truth, acc = _run(world, q0, np.array([0.0, 0.0, 1.0]), 0.0, 400)
    a_world = world_acceleration(out, acc, world)
    assert np.abs(a_world).max() < 1e-4
    if tilt_rad == math.pi:  # upside down: which horizontal axis it turned about is unknowable
        return
    # the tilt exactly, with heading 0 (no turn about the vertical)
    assert max(_angle_between(o, t) for o, t in zip(out, truth, strict=True)) < 1e-4


@pytest.mark.parametrize('world', ['enu', 'ned'])
@pytest.mark.parametrize(('axis', 'rate'), [([0, 0, 1], 0.5), ([0, 0, 1], -3.0),
                                            ([1, 0, 0], 1.0), ([0.3, -0.5, 0.8], 2.0)])
def test_pure_rotation_is_tracked(world: str, axis: list[float], rate: float) -> None:
    n = 2 * int(RATE_HZ)
    out, truth, acc = _run(world, np.array([0.0, 0.0, 0.0, 1.0]), np.array(axis, float), rate, n)
    err = np.array([_angle_between(o, t) for o, t in zip(out, truth, strict=True)])
    # imufusion compares sample k's accelerometer with the attitude of k-1, so it settles
    # (time constant 1 / gain) one sample's turn ahead when the tilt changes: |w| dt at most
    lead = abs(rate) * DT if axis != [0, 0, 1] else 0.0
    assert err.max() < lead + 1e-4 * (1.0 + abs(rate)), err.max()  # float32 integration
    assert np.abs(world_acceleration(out, acc, world)).max() < 9.81 * lead + 1e-3


def test_yaw_about_up_is_counterclockwise_in_enu() -> None:
    out, _, _ = _run('enu', np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]), 1.0,
                     int(RATE_HZ) + 1)
    x_axis = rotate(out[-1], [1.0, 0.0, 0.0])  # after 1 s at 1 rad/s
    np.testing.assert_allclose(x_axis, [math.cos(1.0), math.sin(1.0), 0.0], atol=1e-4)


def test_reset_restarts_from_the_accelerometer() -> None:
    est = AttitudeEstimator('enu')
    for _ in range(50):
        est.update(DT, (0.0, 0.0, 2.0), (0.0, 0.0, 9.81))
    assert est.started
    est.reset()
    assert not est.started
    q = est.update(DT, (0.0, 0.0, 0.0), (0.0, 9.81, 0.0))  # y up: roll -90 deg
    np.testing.assert_allclose(rotate(q, [0.0, 1.0, 0.0]), [0.0, 0.0, 1.0], atol=1e-12)


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'world_frame': 'nwu'}, "world_frame must be one of enu, ned, got 'nwu'"),
    ({'gain': 0.0}, r'gain must be in \(0, 10\], got 0.0'),
    ({'gain': float('nan')}, 'gain must be finite'),
    ({'acceleration_rejection_deg': -1.0},
     r'acceleration_rejection_deg must be in \[0, 90\] deg, got -1.0'),
    ({'acceleration_rejection_deg': 120.0}, r'acceleration_rejection_deg must be in \[0, 90\]'),
    ({'rejection_timeout_s': 0.0}, r'rejection_timeout_s must be in \(0, 600\] s, got 0.0'),
    ({'sample_rate_hz': -5.0}, r'sample_rate_hz must be in \(0, 100000\] Hz, got -5.0'),
    ({'gravity_mps2': 1.62}, r'gravity_mps2 must be in \(9.7, 9.9\] m/s\^2, got 1.62'),
])
def test_settings_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        AttitudeEstimator(**kwargs)


def test_bad_samples_refused() -> None:
    est = AttitudeEstimator()
    with pytest.raises(InputError, match='gyro and accel must be finite, accel non-zero'):
        est.update(DT, (0.0, math.nan, 0.0), (0.0, 0.0, 9.8))
    with pytest.raises(InputError, match='accel non-zero'):
        est.update(DT, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    est.update(DT, (0.0, 0.0, 0.0), (0.0, 0.0, 9.8))
    with pytest.raises(InputError, match='dt_s must be > 0 s, got 0.0'):
        est.update(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 9.8))
