"""Aided baselines: GNSS held / interpolated, naive from aided, the loosely coupled KF."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from double_integrator_ros.core.aiding.measurements import Kind, Measurements, SourceId
from double_integrator_ros.core.errors import InputError
from double_integrator_ros.core.evaluation.aided_baselines import (
    gnss_held,
    gnss_interpolated,
    naive_from_aided,
)
from double_integrator_ros.core.evaluation.outages import OutageSpec, drop_in_windows

S = 1_000_000_000
MS = 1_000_000
T0 = 1_685_620_800 * S
DT = 10 * MS     # 100 Hz IMU


def _imu(duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    t = T0 + np.arange(int(round(duration_s * 100)) + 1) * DT
    return t, (t - T0) * 1e-9


def _pos_rows(t_ns: np.ndarray, p: np.ndarray, sigma: float = 1e-3,
              delay_s: float = 0.0) -> Measurements:
    return Measurements.rows(t_ns, SourceId.GNSS, Kind.POSITION, p, sigma, delay_s=delay_s)


# --- GNSS alone -------------------------------------------------------------------------


def test_held_is_causal_on_the_stamp_and_per_axis() -> None:
    t, _ = _imu(3.0)
    stamps = T0 + np.array([500, 1500, 2500]) * MS
    val = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, np.nan], [7.0, 8.0, 9.0]])
    meas = _pos_rows(stamps, val, delay_s=0.2)   # measured 0.2 s earlier: held from the stamp
    p, v = gnss_held(t, meas)
    ts = (t - T0) * 1e-9
    assert np.isnan(p[ts < 0.5]).all() and np.isnan(v).all()
    np.testing.assert_array_equal(p[(ts >= 0.5) & (ts < 1.5)], np.tile(val[0], (100, 1)))
    mid = (ts >= 1.5) & (ts < 2.5)
    np.testing.assert_array_equal(p[mid, :2], np.tile(val[1, :2], (100, 1)))
    np.testing.assert_array_equal(p[mid, 2], 3.0)    # z not measured: the previous z held
    np.testing.assert_array_equal(p[ts >= 2.5], np.tile(val[2], (51, 1)))


def test_held_velocity_from_velocity_rows() -> None:
    t, ts = _imu(2.0)
    meas = Measurements.concatenate([
        _pos_rows(T0 + np.array([0, S]), np.zeros((2, 3))),
        Measurements.rows(T0 + np.array([S // 2]), SourceId.GNSS_VELOCITY, Kind.VELOCITY,
                          [[1.0, 2.0, 3.0]], 0.1)])
    _, v = gnss_held(t, meas)
    assert np.isnan(v[ts < 0.5]).all()
    np.testing.assert_array_equal(v[ts >= 0.5], np.tile([1.0, 2.0, 3.0], (151, 1)))


def test_interpolated_is_exact_on_a_linear_track_across_an_outage() -> None:
    t, ts = _imu(20.0)
    vel = np.array([2.0, -1.0, 0.5])
    fix_t = T0 + np.arange(1, 20) * S + 3 * MS   # 1 Hz, off the IMU grid
    fix_s = (fix_t - T0) * 1e-9
    meas = _pos_rows(fix_t, np.outer(fix_s, vel) + [10.0, 20.0, 30.0], delay_s=0.1)
    meas = dataclasses.replace(meas, stamp_ns=meas.stamp_ns + 100 * MS)  # time_ns = fix_t
    w = OutageSpec.parse('6:100:5').windows(int(t[0]), int(t[-1]))
    kept, dropped = drop_in_windows(meas, w)
    assert dropped == 6
    p, v = gnss_interpolated(t, kept)
    ok = (ts >= fix_s[0]) & (ts <= fix_s[-1])
    np.testing.assert_allclose(p[ok], np.outer(ts[ok], vel) + [10.0, 20.0, 30.0], atol=1e-9)
    np.testing.assert_allclose(v[ok], np.tile(vel, (int(ok.sum()), 1)), atol=1e-9)
    assert np.isnan(p[~ok]).all() and np.isnan(v[~ok]).all()


def test_interpolated_velocity_rows_win_over_the_slope() -> None:
    t, ts = _imu(2.0)
    meas = Measurements.concatenate([
        _pos_rows(T0 + np.array([0, 2 * S]), [[0.0, 0, 0], [2.0, 0, 0]]),
        Measurements.rows(T0 + np.array([0, 2 * S]), SourceId.GNSS_VELOCITY, Kind.VELOCITY,
                          [[0.0, 0, 0], [4.0, 0, 0]], 0.1)])
    _, v = gnss_interpolated(t, meas)
    np.testing.assert_allclose(v[:, 0], 2.0 * ts, atol=1e-12)   # the rows, not the slope 1
    np.testing.assert_array_equal(v[:, 1:], 0.0)


# --- naive from the aided state ---------------------------------------------------------


@pytest.mark.parametrize('accel', [0.0, 0.7])
def test_naive_from_aided_is_exact_on_constant_velocity_and_acceleration(accel: float) -> None:
    t, ts = _imu(40.0)
    v0 = np.array([1.5, -0.5, 0.2])
    a = np.tile([accel, 0.0, -accel], (t.size, 1))
    p_true = np.outer(ts, v0) + 0.5 * np.outer(ts ** 2, a[0])
    v_true = v0 + np.outer(ts, a[0])
    w = OutageSpec.parse('10:20:5').windows(int(t[0]), int(t[-1]))  # 5-15, 25-35 s
    est_p, est_v = p_true.copy(), v_true.copy()
    inside = w.index_of(t)
    first = np.r_[True, inside[1:] != inside[:-1]] & (inside >= 0)
    spoilt = (inside >= 0) & ~first          # the estimate drifts inside the outages
    est_p[spoilt] += 3.0
    est_v[spoilt] -= 1.0
    p, v = naive_from_aided(t, a, est_p, est_v, w)
    np.testing.assert_allclose(p, p_true, atol=1e-9)
    np.testing.assert_allclose(v, v_true, atol=1e-12)
    np.testing.assert_array_equal(p[inside < 0], est_p[inside < 0])   # outside: the estimate


def test_naive_from_aided_checks_its_inputs() -> None:
    t, _ = _imu(1.0)
    w = OutageSpec.parse('0.2:0.5').windows(int(t[0]), int(t[-1]))
    z = np.zeros((t.size, 3))
    with pytest.raises(InputError, match='accel_mps2 must be finite'):
        naive_from_aided(t, z + np.nan, z, z, w)
    with pytest.raises(InputError, match='position_m must have shape'):
        naive_from_aided(t, z, z[:3], z, w)
