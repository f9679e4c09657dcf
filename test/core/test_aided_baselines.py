"""Aided baselines: GNSS held / interpolated, naive from aided, the loosely coupled KF."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from double_integrator_ros.core.aiding.config import AidingConfig
from double_integrator_ros.core.aiding.measurements import Kind, Measurements, SourceId
from double_integrator_ros.core.errors import ConfigError, InputError
from double_integrator_ros.core.evaluation.aided_baselines import (
    gnss_held,
    gnss_interpolated,
    naive_from_aided,
)
from double_integrator_ros.core.evaluation.baselines import naive_integration
from double_integrator_ros.core.evaluation.kalman_baseline import (
    KalmanBaselineConfig,
    gate_threshold,
    kalman_baseline,
    step_matrices,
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


# --- the loosely coupled Kalman filter --------------------------------------------------


def test_without_measurements_the_filter_is_the_trapezoid_integration() -> None:
    t, ts = _imu(10.0)
    rng = np.random.default_rng(0)
    a = rng.standard_normal((t.size, 3))
    meas = Measurements.concatenate([
        _pos_rows(t[:1], [[1.0, 2.0, 3.0]], 0.5),
        Measurements.rows(t[:1], SourceId.GNSS_VELOCITY, Kind.VELOCITY, [[0.1, 0.2, 0.3]],
                          0.2)])
    kb = kalman_baseline(t, a, meas)
    p, v = naive_integration(ts, a, p0=[1.0, 2.0, 3.0], v0=[0.1, 0.2, 0.3])
    np.testing.assert_allclose(kb.position_m, p, rtol=0, atol=1e-9)
    np.testing.assert_allclose(kb.velocity_mps, v, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(kb.bias_mps2, 0.0)
    assert (kb.fused, kb.gated, kb.unused, kb.start_ns) == (2, 0, 0, int(t[0]))
    np.testing.assert_allclose(kb.position_variance_m2[0], 0.25)
    np.testing.assert_allclose(kb.velocity_variance_m2ps2[0], 0.04)
    np.testing.assert_allclose(kb.bias_variance_m2ps4[0], 0.2 ** 2)
    assert np.all(np.diff(kb.position_variance_m2, axis=0) > 0)   # only grows


def test_a_constant_bias_is_learned_from_perfect_position_fixes() -> None:
    t, ts = _imu(60.0)
    p_true = np.stack([3.0 * np.sin(0.5 * ts), 2.0 * np.cos(0.3 * ts), 0.1 * ts], axis=1)
    a_true = np.stack([-0.75 * np.sin(0.5 * ts), -0.18 * np.cos(0.3 * ts), 0 * ts], axis=1)
    a = a_true + 0.1                          # accelerometer bias 0.1 m/s^2 on every axis
    fix = np.arange(0, t.size, 10)            # 10 Hz, sigma 1 mm
    kb = kalman_baseline(t, a, _pos_rows(t[fix], p_true[fix]))
    late = ts >= 40.0
    np.testing.assert_allclose(kb.bias_mps2[late], 0.1, atol=2e-3)
    np.testing.assert_allclose(kb.bias_mps2[-1], 0.1, atol=5e-4)
    assert np.abs(kb.position_m[late] - p_true[late]).max() < 2e-3
    err_early = np.abs(kb.position_m[(ts > 1) & (ts < 3)] - p_true[(ts > 1) & (ts < 3)]).max()
    assert np.abs(kb.position_m[ts >= 55] - p_true[ts >= 55]).max() < err_early / 3
    assert kb.fused == fix.size and kb.gated == 0
    # the learned bias bridges an outage: the drift of 10 s is far below 0.5 b t^2 = 5 m
    w = OutageSpec.parse('10:100:45').windows(int(t[0]), int(t[-1]))
    kept, dropped = drop_in_windows(_pos_rows(t[fix], p_true[fix]), w)
    assert dropped == 100
    ko = kalman_baseline(t, a, kept)
    end = int(np.flatnonzero(w.contains(t))[-1])
    assert np.linalg.norm(ko.position_m[end] - p_true[end]) < 0.1
    assert ko.position_variance_m2[end, 0] > 100 * ko.position_variance_m2[end - 1000, 0]


def test_rows_are_fused_at_their_measurement_time() -> None:
    t, ts = _imu(20.0)
    vel = np.array([10.0, 0.0, 0.0])          # 10 m/s: a 0.2 s delay is 2 m
    fix_t = T0 + np.arange(0, 20 * S, 200 * MS) + 3 * MS    # 5 Hz, off the IMU grid
    p_fix = np.outer((fix_t - T0) * 1e-9, vel)
    late = dataclasses.replace(_pos_rows(fix_t, p_fix, 0.01),
                               stamp_ns=fix_t + 200 * MS)  # stamped 0.2 s late
    a = np.zeros((t.size, 3))
    truth = np.outer(ts, vel)
    good = kalman_baseline(t, a, dataclasses.replace(late, delay_ns=late.delay_ns + 200 * MS))
    bad = kalman_baseline(t, a, late)         # delay not set: fused at the stamp
    settled = ts > 10.0
    assert np.abs(good.position_m[settled] - truth[settled]).max() < 0.01
    assert np.abs(bad.position_m[settled, 0] - truth[settled, 0]).mean() > 1.0
    assert good.start_ns == int(fix_t[0])
    assert np.isnan(good.position_m[ts < 0.003]).all()    # before the first fix


def test_unmeasured_axes_and_the_gate() -> None:
    t, ts = _imu(10.0)
    a = np.zeros((t.size, 3))
    fix = np.arange(0, t.size, 10)
    p = np.zeros((fix.size, 3))
    p[:, 2] = np.nan                          # horizontal-only fixes
    outlier = fix.size // 2
    p[outlier, 0] = 100.0
    baro = Measurements.rows(t[fix[::5]], SourceId.BARO, Kind.POSITION,
                             np.tile([np.nan, np.nan, 5.0], (fix[::5].size, 1)), 0.5)
    meas = Measurements.concatenate([_pos_rows(t[fix], p, 0.5), baro])
    kb = kalman_baseline(t, a, meas)
    assert kb.gated == 1                      # the 100 m jump
    assert np.abs(kb.position_m[:, 0]).max() < 2.0
    assert kb.position_m[-1, 2] == pytest.approx(5.0, abs=0.3)
    free = kalman_baseline(t, a, meas, KalmanBaselineConfig(gate_sigma=None))
    assert free.gated == 0 and np.abs(free.position_m[:, 0]).max() > 10.0
    # the first fix does not measure z: z starts unknown (sigma 1 km), and the barometer row
    # of the same instant sets it
    assert kb.position_m[0, 2] == pytest.approx(5.0, abs=1e-5)
    assert kb.position_variance_m2[0, 2] == pytest.approx(0.25, rel=1e-5)


def test_without_position_rows_there_is_no_estimate() -> None:
    t, _ = _imu(1.0)
    vel = Measurements.rows(t[:3], SourceId.GNSS_VELOCITY, Kind.VELOCITY, np.zeros((3, 3)), 1.0)
    kb = kalman_baseline(t, np.zeros((t.size, 3)), vel)
    assert kb.start_ns is None and np.isnan(kb.position_m).all() and kb.unused == 3


def test_step_matrices_are_the_exact_discretisation() -> None:
    # Van Loan: expm of [[-A, G Qc G^T], [0, A^T]] dt gives Q = Phi^T-block^T @ upper block
    from scipy.linalg import expm
    dt, na, nb = 0.37, 0.2, 0.05
    a_c = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 0.0]])
    qc = np.diag([0.0, na ** 2, nb ** 2])
    m = expm(np.block([[-a_c, qc], [np.zeros((3, 3)), a_c.T]]) * dt)
    phi = m[3:, 3:].T
    q = phi @ m[:3, 3:]
    f, b, qd = step_matrices(dt, na, nb)
    np.testing.assert_allclose(f[:3, :3], phi, atol=1e-14)
    np.testing.assert_allclose(qd[:3, :3], q, atol=1e-14)
    np.testing.assert_allclose(qd[3:6, 3:6], q, atol=1e-14)
    assert np.count_nonzero(qd[:3, 3:]) == 0
    np.testing.assert_allclose(b[:3, 0], [dt * dt / 2, dt, 0.0])


def test_gate_threshold_and_config() -> None:
    assert gate_threshold(5.0, 1) == pytest.approx(25.0)
    assert gate_threshold(None, 3) == math.inf
    assert gate_threshold(3.0, 3) > gate_threshold(3.0, 1)
    cfg = KalmanBaselineConfig.from_aiding(AidingConfig(gate_sigma=4.0, accel_noise_density=0.1),
                                           velocity_sigma_initial_mps=2.0)
    assert (cfg.gate_sigma, cfg.accel_noise_density, cfg.velocity_sigma_initial_mps) == (
        4.0, 0.1, 2.0)
    with pytest.raises(ConfigError, match='gate_sigma must be None or in'):
        KalmanBaselineConfig(gate_sigma=0.5)
    with pytest.raises(ConfigError, match='accel_noise_density must be in'):
        KalmanBaselineConfig(accel_noise_density=-1.0)
    with pytest.raises(InputError, match='accel_mps2 must have shape'):
        kalman_baseline(np.arange(3), np.zeros((2, 3)), Measurements.empty())


def test_the_outage_protocol_end_to_end() -> None:
    """Simulated GNSS, outages, the baselines and their scores, as the replay wires them."""
    from double_integrator_ros.core.evaluation.outages import score_outages
    from double_integrator_ros.core.evaluation.simulated_gnss import GnssSimSpec, simulate_gnss
    t, ts = _imu(120.0)
    w_ = np.array([0.5, 0.3, 0.2])
    amp = np.array([4.0, 3.0, 1.0])
    p_true = amp * np.sin(np.outer(ts, w_))
    v_true = amp * w_ * np.cos(np.outer(ts, w_))
    a_true = -amp * w_ ** 2 * np.sin(np.outer(ts, w_))
    rng = np.random.default_rng(4)
    density = 0.02                             # m/s^2/sqrt(Hz): 0.2 m/s^2 per 100 Hz sample
    a = a_true + 0.05 + density * 10.0 * rng.standard_normal(a_true.shape)
    gnss = simulate_gnss(t, p_true, GnssSimSpec(5.0, 0.5, 1.0, 0.2, seed=1, markov_share=0.0))
    gnss = dataclasses.replace(gnss, delay_ns=gnss.delay_ns + 200 * MS)   # the configured delay
    windows = OutageSpec.parse('10:30').windows(int(t[0]), int(t[-1]))
    kept, dropped = drop_in_windows(gnss, windows)
    assert dropped == 3 * 50 and windows.complete.tolist() == [True, True, True]  # 30, 60, 90 s
    cfg = KalmanBaselineConfig(accel_noise_density=density, bias_random_walk=1e-4)
    kb = kalman_baseline(t, a, kept, cfg)
    rows = {'kalman': score_outages(t, *kb.track, p_true, v_true, windows,
                                    position_variance_m2=kb.position_variance_m2),
            'naive from kalman': score_outages(t, *naive_from_aided(t, a, *kb.track, windows),
                                               p_true, v_true, windows),
            'gnss held': score_outages(t, *gnss_held(t, kept), p_true, v_true, windows)}
    assert all(r.count == 3 for r in rows.values())
    kf, naive, held = rows['kalman'], rows['naive from kalman'], rows['gnss held']
    assert kf.end_drift_h_median_m < naive.end_drift_h_median_m   # the bias it learned
    assert kf.end_drift_h_median_m < held.end_drift_h_median_m
    assert kf.aided_position_h_rms_m < 0.5                       # below the fixes' noise
    assert math.isnan(held.aided_velocity_h_rms_mps)            # no velocity rows to hold
    overall = kf.position_2sigma_fraction_outages_overall
    assert overall is not None and 0.85 < overall <= 1.0         # a consistent filter
    assert [{'name': k, 'metrics': r.to_json()} for k, r in rows.items()][0]['metrics'][
        'count'] == 3
