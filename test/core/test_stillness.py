"""Stillness detector (core.stillness) and sensor-frame bias estimator (core.bias)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from double_integrator_ros.core.errors import ConfigError, InputError
from double_integrator_ros.core.estimation import bias as B
from double_integrator_ros.core.estimation import stillness as S
from double_integrator_ros.core.frames import quat_from_axis_angle, rotate

G = 9.80665
#: the shared bags beside the checkout (CI: a copy of shared/ next to the clone), else here
BAGS = next((p for p in (Path(__file__).resolve().parents[3] / 'shared' / 'bags',
                          Path('/work/shared/bags')) if p.is_dir()), Path('/work/shared/bags'))


def _reference(an: np.ndarray, wn: np.ndarray, n_win: int) -> tuple[np.ndarray, ...]:
    """Brute force at a steady rate: full from sample n_win + 1 on, window = last n_win."""
    k_all = len(an)
    sd = np.full(k_all, np.nan)
    mw = np.full(k_all, np.nan)
    ma = np.full(k_all, np.nan)
    for k in range(n_win + 1, k_all):
        sd[k] = np.std(an[k - n_win + 1:k + 1], ddof=1)
        mw[k] = np.mean(wn[k - n_win + 1:k + 1])
        ma[k] = np.mean(an[k - n_win + 1:k + 1])
    return sd, mw, ma


@pytest.mark.parametrize(('module', 'prefix', 'fields', 'offsets'), [
    (S, 'D_', S.DETECTOR_FIELDS, S.DETECTOR_OFFSETS),
    (B, 'B_', B.BIAS_FIELDS, B.BIAS_OFFSETS)])
def test_layout_constants_follow_the_field_list(module, prefix, fields, offsets) -> None:
    pos = 0
    for name, size in fields:
        assert getattr(module, prefix + name.upper()) == offsets[name] == pos
        pos += size
    assert offsets['size'] == pos


@pytest.mark.parametrize(('rate_hz', 'n_win'), [(120.0, 12), (204.8, 20), (100.0, 10)])
@pytest.mark.parametrize('level', [G, 1e4])
def test_window_statistics_match_numpy(rate_hz: float, n_win: int, level: float) -> None:
    rng = np.random.default_rng(int(rate_hz))
    n = 3000
    acc = rng.normal(0.0, 0.2, (n, 3))
    acc[:, 2] += level
    gyr = rng.normal(0.0, 0.3, (n, 3))
    # microsecond-quantised stamps, as the ANSFL bags have
    stamps_ns = np.round(np.arange(n) * 1e9 / rate_hz, -3).astype(np.int64)
    dt = np.diff(stamps_ns, prepend=stamps_ns[0]) * 1e-9
    res = S.detect_still(dt, acc, gyr)
    sd, mw, _ = _reference(np.linalg.norm(acc, axis=1), np.linalg.norm(gyr, axis=1), n_win)
    assert np.array_equal(np.isnan(res.accel_norm_std_mps2), np.isnan(sd))
    ok = ~np.isnan(sd)
    np.testing.assert_allclose(res.accel_norm_std_mps2[ok], sd[ok], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.gyro_norm_mean_rad_s[ok], mw[ok], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize('world', ['enu', 'ned'])
def test_batch_equals_per_sample_bits(world: str) -> None:
    rng = np.random.default_rng(3)
    n = 4000
    q = np.tile(quat_from_axis_angle([0.3, -1.0, 0.2], 0.8), (n, 1))
    up = G if world == 'enu' else -G
    acc = rng.normal(0.0, 0.1, (n, 3)) + rotate(q, [0.0, 0.0, up], inverse=True)
    acc[1500:2500] += rng.normal(0.0, 2.0, (1000, 3))
    gyr = rng.normal(0.0, 0.1, (n, 3))
    dt = rng.uniform(0.004, 0.006, n)
    dt[3000] = 0.5  # a gap
    res = S.detect_still(dt, acc, gyr, quat_xyzw=q, world_frame=world)
    state = S.new_detector_state(S.StillnessParams(), world)
    still = np.zeros(n, bool)
    out = np.empty((n, 2))
    for k in range(n):
        still[k] = S.detector_update(state, dt[k], *acc[k], *gyr[k], *q[k])
        out[k] = state[S.D_MARGIN], state[S.D_MEAN_E]
    assert np.array_equal(still, res.still)
    assert np.array_equal(out[:, 0].view(np.int64), res.margin.view(np.int64))
    assert np.array_equal(out[:, 1].view(np.int64), res.world_accel_mean_mps2.view(np.int64))
    assert still.any() and not still.all()


@pytest.mark.parametrize(('accel_h', 'still'), [(0.0, True), (0.5, True), (1.0, False),
                                                 (2.0, False)])
def test_world_test_refuses_a_steady_horizontal_acceleration(accel_h: float,
                                                             still: bool) -> None:
    """|a| = sqrt(g^2 + a_h^2) passes the norm test (1 m/s^2: |a| - g = 0.05 m/s^2); the
    gravity-removed world acceleration is a_h, the world test's window mean."""
    n = 100
    acc = np.tile([accel_h, 0.0, G], (n, 1))
    res = S.detect_still(np.full(n, 0.005), acc, np.zeros((n, 3)))
    assert np.nanmax(np.abs(res.accel_norm_mean_mps2 - G)) < 0.5 * S.StillnessParams(
    ).gravity_tol_mps2
    np.testing.assert_allclose(res.world_accel_mean_mps2[30:], accel_h, atol=1e-12)
    assert bool(res.still[-1]) is still


@pytest.mark.parametrize('world', ['enu', 'ned'])
def test_world_test_uses_the_orientation(world: str) -> None:
    """A tilted sensor at rest is still with its orientation, not with the identity."""
    n = 100
    q = quat_from_axis_angle([1.0, 0.0, 0.0], 0.5)
    acc = _still_imu(q, np.zeros(3), world, n)
    qs = np.tile(q, (n, 1))
    assert S.detect_still(np.full(n, 0.005), acc, np.zeros((n, 3)), quat_xyzw=qs,
                          world_frame=world).still[-1]
    wrong = S.detect_still(np.full(n, 0.005), acc, np.zeros((n, 3)), world_frame=world)
    assert not wrong.still[30:].any()
    # |R a - g e_up| for a 0.5 rad tilt error: 2 g sin(0.25)
    np.testing.assert_allclose(wrong.world_accel_mean_mps2[-1], 2.0 * G * math.sin(0.25),
                               rtol=1e-12)


@pytest.mark.parametrize(('name', 'slope_mps3', 'rate_z', 'still'), [
    ('constant at rest', 0.0, 0.0, True),
    ('slow ramp of |a|', 8.0, 0.0, True),
    ('fast ramp of |a|', 12.0, 0.0, False),
    ('slow pure rotation', 0.0, 0.5, True),
    ('fast pure rotation', 0.0, 1.0, False),
])
def test_closed_form_truths(name: str, slope_mps3: float, rate_z: float, still: bool) -> None:
    rate_hz, n, n_win, k = 200.0, 400, 20, 200
    dt_s = 1.0 / rate_hz
    t = np.arange(n) * dt_s
    # |a| = g + c (t - centre of the window ending at k): its mean there is g, and the std of
    # n_win samples of a ramp is c dt sqrt(n_win (n_win + 1) / 12)
    acc = np.zeros((n, 3))
    acc[:, 2] = G + slope_mps3 * (t - (t[k] - 0.5 * (n_win - 1) * dt_s))
    gyr = np.zeros((n, 3))
    gyr[:, 2] = rate_z
    res = S.detect_still(np.full(n, dt_s), acc, gyr)
    sd = slope_mps3 * dt_s * math.sqrt(n_win * (n_win + 1) / 12.0)
    assert res.accel_norm_std_mps2[k] == pytest.approx(sd, abs=1e-9)
    assert res.gyro_norm_mean_rad_s[k] == pytest.approx(rate_z, abs=1e-12)
    assert bool(res.still[k]) is still, name
    assert not res.still[:n_win + 1].any()  # never before the window is full


def test_never_fires_on_accel_norm_std_of_3() -> None:
    rng = np.random.default_rng(7)
    n = 200_000
    acc = rng.normal(0.0, 3.0, (n, 3)) + [0.0, 0.0, G]
    res = S.detect_still(np.full(n, 0.005), acc, np.zeros((n, 3)))
    assert not res.still.any()
    assert np.nanmin(res.margin) > 2.0


def test_gap_and_bad_sample_empty_the_window() -> None:
    n = 200
    acc = np.tile([0.0, 0.0, G], (n, 1))
    dt = np.full(n, 0.005)
    dt[100] = 0.1
    acc[150, 0] = np.nan
    res = S.detect_still(dt, acc, np.zeros((n, 3)))
    assert res.still[90:100].all()
    assert not res.still[100:121].any() and res.still[121:150].all()
    assert not res.still[150:172].any() and res.still[172:].all()  # 151 starts afresh


def test_input_faster_than_max_rate_never_fires_and_flags_overflow() -> None:
    state = S.new_detector_state(S.StillnessParams(window_s=0.1, max_rate_hz=100.0))
    fired = [S.detector_update(state, 0.001, 0.0, 0.0, G, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
             for _ in range(300)]
    assert not any(fired) and state[S.D_OVERFLOW] == 1.0
    S.detector_reset(state)
    assert state[S.D_OVERFLOW] == 0.0


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'window_s': 20.0}, r'window_s must be in \(0.001, 10\] s, got 20.0'),
    ({'window_s': float('nan')}, 'window_s must be finite'),
    ({'accel_std_max_mps2': -0.3}, r'accel_std_max_mps2 must be in \(0, 1\] m/s\^2, got -0.3'),
    ({'accel_std_max_mps2': 3.0}, r'accel_std_max_mps2 must be in \(0, 1\] m/s\^2, got 3.0'),
    ({'gravity_mps2': 1.62}, r'gravity_mps2 must be in \(9.7, 9.9\] m/s\^2, got 1.62'),
    ({'gyro_mean_max_rad_s': 'x'}, "gyro_mean_max_rad_s must be a real number, got 'x'"),
    ({'gravity_tol_mps2': 0.0}, r'gravity_tol_mps2 must be in \(0, 2\] m/s\^2, got 0.0'),
    ({'world_accel_max_mps2': 3.0},
     r'world_accel_max_mps2 must be in \(0, 2\] m/s\^2, got 3.0'),
    ({'min_samples': 1}, 'min_samples must be an integer >= 2, got 1'),
    ({'min_samples': True}, 'min_samples must be an integer >= 2, got True'),
    ({'window_s': 0.01, 'max_rate_hz': 100.0},
     r'window_s \* max_rate_hz must hold min_samples \(5\) samples'),
])
def test_stillness_params_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        S.StillnessParams(**kwargs)


def test_detect_still_shapes_refused() -> None:
    with pytest.raises(InputError, match=r'accel_mps2 must have shape \(3, 3\), got \(3, 2\)'):
        S.detect_still(np.zeros(3), np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(InputError, match=r'dt_s must be one-dimensional, got shape \(3, 1\)'):
        S.detect_still(np.zeros((3, 1)), np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(InputError, match=r'quat_xyzw must have shape \(3, 4\), got \(3, 3\)'):
        S.detect_still(np.zeros(3), np.zeros((3, 3)), np.zeros((3, 3)),
                       quat_xyzw=np.zeros((3, 3)))


@pytest.mark.skipif(not (BAGS / 'ansfl_quadrotor').is_dir(), reason='shipped bags not here')
def test_never_fires_on_any_ansfl_flight() -> None:
    from double_integrator_ros.bag.reader import read_imu

    flights = sorted(p for p in (BAGS / 'ansfl_quadrotor').iterdir() if p.is_dir())
    assert len(flights) == 11
    p = S.StillnessParams()
    margins, world = [], []
    for flight in flights:
        imu = read_imu(flight)
        assert imu.has_orientation.all()
        dt = np.diff(imu.stamp_ns, prepend=imu.stamp_ns[0]) * 1e-9
        res = S.detect_still(dt, imu.linear_acceleration_mps2, imu.angular_velocity_rad_s,
                             quat_xyzw=imu.orientation_xyzw, world_frame='ned')
        assert not res.still.any(), flight.name
        margins.append(float(np.nanmin(res.margin)))
        world.append(float(np.nanmin(res.world_accel_mean_mps2)) / p.world_accel_max_mps2)
    # bench/stillness.py (docs/node.md): 3.060 on vertical_path22 (std(|a|) sets it; 2.185
    # without the world test), and the world test alone never below 1.798 (vertical_path22)
    assert min(margins) == pytest.approx(3.060, abs=1e-3)
    assert min(world) == pytest.approx(1.798, abs=1e-3)


# ------------------------------------------------------------------------------ bias


def _still_imu(q_xyzw: np.ndarray, bias: np.ndarray, world: str, n: int) -> np.ndarray:
    rest_world = np.array([0.0, 0.0, G if world == 'enu' else -G])
    return np.tile(rotate(q_xyzw, rest_world, inverse=True) + bias, (n, 1))


@pytest.mark.parametrize('world', ['enu', 'ned'])
@pytest.mark.parametrize('angle', [0.0, 0.7, 2.5])
def test_bias_of_a_constant_offset_in_a_tilted_sensor(world: str, angle: float) -> None:
    q = quat_from_axis_angle([1.0, -0.4, 0.3], angle)
    bias = np.array([0.05, -0.12, 0.2])
    n = 40
    acc = _still_imu(q, bias, world, n)
    still = np.ones(n, bool)
    still[:5] = False
    rest_z = G if world == 'enu' else -G
    est, status = B.estimate_bias(still, np.full(n, 0.005), np.tile(q, (n, 1)), acc, rest_z)
    # 0.05 s after onset at 200 Hz = 10 intervals: accepted from sample 15 on
    assert (status[:5] == B.BIAS_NONE).all() and (status[5:15] == B.BIAS_NONE).all()
    assert (status[15:] == B.BIAS_ACCEPTED).all()
    np.testing.assert_allclose(est[15:], np.tile(bias, (n - 15, 1)), atol=1e-12)
    assert (est[:15] == 0.0).all()


def test_bias_held_then_refused_runs_keep_the_previous_estimate() -> None:
    q = np.array([0.0, 0.0, 0.0, 1.0])
    n = 200
    good = np.array([0.02, 0.03, -0.1])
    acc = _still_imu(q, good, 'enu', n)
    acc[80:120] += [1.5, 0.0, 0.0]                        # run 80-119: bias too large
    acc[131:200, 1] += 1.0 * np.sin(np.arange(69) * 1.3)  # run 131-199: not still on y
    still = np.ones(n, bool)
    still[[60, 79, 120, 130]] = False
    est, status = B.estimate_bias(still, np.full(n, 0.005), np.tile(q, (n, 1)), acc, G)
    assert status[59] == B.BIAS_ACCEPTED and status[60] == B.BIAS_HELD
    assert (status[61:71] == B.BIAS_HELD).all() and (status[71:79] == B.BIAS_ACCEPTED).all()
    assert (status[80:90] == B.BIAS_HELD).all() and (status[90:120] == B.BIAS_REFUSED_LARGE).all()
    assert (status[120:141] == B.BIAS_HELD).all()  # 121-129 is shorter than min_still_s
    assert (status[141:] == B.BIAS_REFUSED_NOISY).all()
    np.testing.assert_allclose(est[10:], np.tile(good, (n - 10, 1)), atol=1e-12)
    assert B.BIAS_STATUS_NAMES[B.BIAS_REFUSED_NOISY] == 'refused: not still'


def test_refused_run_withdraws_its_estimate_and_stays_refused() -> None:
    """A run accepted at first, then inconsistent: the estimate from before the run comes
    back, and a quiet end of the same run does not make it acceptable again."""
    q = np.array([0.0, 0.0, 0.0, 1.0])
    first, second = np.array([0.01, 0.02, -0.05]), np.array([0.1, -0.1, 0.0])
    n = 300
    acc = _still_imu(q, first, 'enu', n)
    acc[50:] = _still_imu(q, second, 'enu', n - 50)
    acc[100:140, 0] += 1.2 * np.sin(np.arange(40) * 2.0)   # vibration inside run 50-299
    still = np.ones(n, bool)
    still[49] = False
    est, status = B.estimate_bias(still, np.full(n, 0.005), np.tile(q, (n, 1)), acc, G)
    np.testing.assert_allclose(est[48], first, atol=1e-12)
    assert (status[60:100] == B.BIAS_ACCEPTED).all()
    np.testing.assert_allclose(est[99], second, atol=1e-12)
    k = 100 + int(np.argmax(status[100:] == B.BIAS_REFUSED_NOISY))
    assert k < 140 and (status[k:] == B.BIAS_REFUSED_NOISY).all()
    np.testing.assert_allclose(est[k:], np.tile(first, (n - k, 1)), atol=1e-12)
    state = B.new_bias_state(B.BiasParams(), G)
    for j in range(n):
        B.bias_update(state, still[j], 0.005, *q, *acc[j])
    assert state[B.B_REFUSAL] == B.BIAS_REFUSED_NOISY
    assert B.describe_refusal(B.BIAS_REFUSED_NOISY, state[B.B_REFUSAL_VALUE], B.BiasParams(
    )).startswith('refused: not still (residual std on some axis 0.')


def test_bias_batch_equals_per_sample_bits() -> None:
    rng = np.random.default_rng(5)
    n = 1000
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    acc = rng.normal(0.0, 0.1, (n, 3)) + rotate(q, [0.0, 0.0, G], inverse=True)
    still = (np.arange(n) // 70) % 2 == 0
    dt = rng.uniform(0.004, 0.006, n)
    est, status = B.estimate_bias(still, dt, q, acc, G)
    state = B.new_bias_state(B.BiasParams(), G)
    for k in range(n):
        code = B.bias_update(state, still[k], dt[k], *q[k], *acc[k])
        assert code == status[k]
        assert np.array_equal(state[B.B_BIAS:B.B_BIAS + 3], est[k])
    B.bias_reset(state)
    assert state[B.B_STATUS] == B.BIAS_NONE and (state[B.B_BIAS:B.B_BIAS + 3] == 0).all()


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'min_still_s': -1.0}, r'min_still_s must be in \[0, 60\] s, got -1.0'),
    ({'max_bias_mps2': 0.0}, r'max_bias_mps2 must be in \(0, 5\] m/s\^2, got 0.0'),
    ({'max_std_mps2': 3.0}, r'max_std_mps2 must be in \(0, 2\] m/s\^2, got 3.0'),
    ({'max_std_mps2': float('inf')}, 'max_std_mps2 must be finite'),
])
def test_bias_params_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        B.BiasParams(**kwargs)


def test_bias_inputs_refused() -> None:
    with pytest.raises(ConfigError, match='rest_z_mps2 must be finite'):
        B.new_bias_state(B.BiasParams(), float('nan'))
    with pytest.raises(InputError, match=r'must have shapes \(N,\), \(N,\), \(N, 4\)'):
        B.estimate_bias(np.ones(3, bool), np.zeros(3), np.zeros((3, 3)), np.zeros((3, 3)), G)
