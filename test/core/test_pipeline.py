from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest

from double_integrator_ros.core import frames, kernels
from double_integrator_ros.core.errors import InputError
from double_integrator_ros.core.estimation.bias import BiasParams
from double_integrator_ros.core.estimation.config import PipelineConfig
from double_integrator_ros.core.estimation.pipeline import (
    ImuPipeline,
    PipelineOutput,
    SampleStatus,
)
from double_integrator_ros.core.estimation.stillness import StillnessParams
from double_integrator_ros.core.params import IntegratorParams

S = SampleStatus
#: The integrator-only pipeline of these tests: the message's orientation, no stillness.
MSG = {'stillness': False, 'orientation_source': 'message'}


def _pipe(**kw):
    return ImuPipeline(PipelineConfig(**{**MSG, **kw}))

T0 = 1_685_620_800_000_000_000  # a Unix-epoch stamp (ns), as in the shipped bags
DT_NS = 5_000_000               # 200 Hz


def _profile(n, world='enu', tilt=True, seed=0):
    """Stamps, body specific force and orientation of a known world acceleration."""
    rng = np.random.default_rng(seed)
    stamps = T0 + np.arange(n, dtype=np.int64) * DT_NS + rng.integers(-100_000, 100_000, n)
    t = (stamps - stamps[0]) * 1e-9
    a_world = np.stack([np.sin(2 * np.pi * 0.5 * t), 0.3 * np.cos(2 * np.pi * 1.3 * t),
                        0.2 * np.sin(2 * np.pi * 2.0 * t)], axis=1)
    angle = 0.4 * np.sin(t) if tilt else np.zeros(n)
    q = np.stack([frames.quat_from_axis_angle([1.0, 0.5, 0.2], a) for a in angle])
    f_world = a_world - frames.gravity_vector(world)
    f_body = frames.rotate(q, f_world, inverse=True)
    return stamps, f_body, q, a_world


def _core_batch(cfg, stamps, a_world):
    """The core's batch integration (run_lanes) of world acceleration, one lane per axis."""
    dts = np.zeros(len(stamps))
    dts[1:] = (stamps[1:] - stamps[:-1]) * 1e-9
    out = np.empty((3, len(stamps), 3))
    x0 = np.ascontiguousarray(np.asarray(cfg.x0))
    kernels.run_lanes(cfg.params.as_row()[None, :], np.zeros(3, dtype=np.int64), dts,
                      np.ascontiguousarray(a_world.T), x0, 0 if cfg.method == 'implicit'
                      else (1 if cfg.method == 'euler' else 2), cfg.max_step_s, out)
    return out.transpose(1, 0, 2)


@pytest.mark.parametrize('world', ['enu', 'ned'])
@pytest.mark.parametrize('params', [{}, {'params': IntegratorParams(alpha3=1.0),
                                         'method': 'exact'},
                                    {'method': 'euler', 'max_step_s': 5e-4}])
def test_known_profile_equals_core_batch(world, params):
    x0 = ((0.0, 0.5, 0.0), (0.0, -0.2, 0.0), (0.0, 0.1, 0.0))   # initial velocity only
    cfg = PipelineConfig(world_frame=world, x0=x0, **MSG, **params)
    stamps, f_body, q, a_world = _profile(400, world)
    out = ImuPipeline(cfg).process(stamps, f_body, q)
    assert out.status[0] == S.START and np.all(out.status[1:] == S.OK)
    assert out.reset[0] and not out.reset[1:].any()
    np.testing.assert_allclose(out.accel_world_mps2, a_world, atol=1e-12)
    want = _core_batch(cfg, stamps, out.accel_world_mps2)
    assert np.array_equal(out.state, want)  # bit-identical to the core kernel
    assert out.state[0, 1, 1] == -0.2      # initial state at the first sample
    qn = q / np.sqrt(q[:, 0] * q[:, 0] + q[:, 1] * q[:, 1] + q[:, 2] * q[:, 2]
                     + q[:, 3] * q[:, 3])[:, None]
    assert np.array_equal(out.orientation_xyzw, qn)   # what Odometry carries
    v_body = frames.rotate(q, out.velocity_mps, inverse=True)
    np.testing.assert_allclose(out.velocity_body_mps, v_body, atol=1e-12)


@pytest.mark.parametrize('world', ['enu', 'ned'])
def test_still_tilted_imu_stays_at_rest(world):
    # zero world acceleration: a REP-145 IMU at rest, tilted, reads -g_vec in its own axes
    q = frames.quat_from_axis_angle([0.3, -1.0, 0.2], 0.6)
    f_body = frames.rotate(q, frames.specific_force_at_rest(world, 9.80665), inverse=True)
    n = 400
    stamps = T0 + np.arange(n, dtype=np.int64) * DT_NS
    out = _pipe(world_frame=world).process(stamps, np.tile(f_body, (n, 1)),
                                                      np.tile(q, (n, 1)))
    assert np.all(out.has_estimate)
    np.testing.assert_allclose(out.state, 0.0, atol=1e-12)
    # the wrong convention would integrate 2 g: the sign matters
    other = 'ned' if world == 'enu' else 'enu'
    wrong = _pipe(world_frame=other).process(
        stamps, np.tile(f_body, (n, 1)), np.tile(q, (n, 1)))
    assert abs(wrong.accel_world_mps2[-1, 2]) == pytest.approx(2 * 9.80665)


def _messy_input(n, seed):
    """A profile with every bad-input class sprinkled in."""
    stamps, f, q, _ = _profile(n, 'enu', seed=seed)
    hasq = np.ones(n, dtype=bool)
    fok = np.ones(n, dtype=bool)
    rng = np.random.default_rng(seed)
    for k in rng.choice(np.arange(5, n), size=n // 6, replace=False):
        kind = rng.integers(0, 9)
        if kind == 0:
            f[k, 1] = np.nan
        elif kind == 1:
            stamps[k] = 0
        elif kind == 2:
            stamps[k] = stamps[k - 1]
        elif kind == 3:
            stamps[k] = stamps[k - 1] - 1000
        elif kind == 4:
            f[k] = [1e5, 0, 0]
        elif kind == 5:
            q[k] = [0.0, 0.0, 0.0, 0.5]
        elif kind == 6:
            fok[k] = False
        elif kind == 7:
            stamps[k:] += 2_000_000_000   # gap
        else:
            stamps[k:] -= 5_000_000_000   # time jump back
    return stamps, f, q, hasq, fok


def test_chunk_invariance_random_splits_and_one_by_one():
    n = 600
    stamps, f, q, hasq, fok = _messy_input(n, seed=3)
    ref = _pipe().process(stamps, f, q, hasq, fok)
    assert len(set(ref.status.tolist())) >= 8  # the mix exercises many classes
    rng = np.random.default_rng(7)
    for _ in range(5):
        cuts = np.sort(rng.choice(np.arange(1, n), size=rng.integers(1, 30), replace=False))
        p = _pipe()
        parts = [p.process(stamps[a:b], f[a:b], q[a:b], hasq[a:b], fok[a:b])
                 for a, b in zip(np.r_[0, cuts], np.r_[cuts, n], strict=True)]
        for field in ('status', 'reset', 'accel_world_mps2', 'velocity_body_mps', 'state',
                      'orientation_xyzw'):
            got = np.concatenate([getattr(o, field) for o in parts])
            assert np.array_equal(got, getattr(ref, field), equal_nan=field != 'reset')
    p = _pipe()
    for k in range(n):
        code = p.process_one(int(stamps[k]), *map(float, f[k]), *map(float, q[k]),
                             bool(hasq[k]), bool(fok[k]))
        assert code == ref.status[k] and p.restarted == ref.reset[k]
        assert np.array_equal(p.state, ref.state[k])
        assert np.array_equal(p.velocity_body, ref.velocity_body_mps[k])
        assert np.array_equal(p.orientation, ref.orientation_xyzw[k])
        assert np.array_equal(p.accel_world, ref.accel_world_mps2[k], equal_nan=True)


def test_empty_batch():
    out = _pipe().process(np.zeros(0, dtype=np.int64), np.zeros((0, 3)))
    assert isinstance(out, PipelineOutput) and out.state.shape == (0, 3, 3)


def _run(p, stamps, f, q=None, hasq=None, fok=None):
    return p.process(np.asarray(stamps, dtype=np.int64), np.asarray(f, dtype=float),
                     None if q is None else np.asarray(q, dtype=float), hasq, fok)


G = [0.0, 0.0, 9.80665]
I4 = [0.0, 0.0, 0.0, 1.0]


@pytest.mark.parametrize(('bad', 'status'), [
    ({'stamp': 0}, S.REJECT_STAMP),
    ({'stamp': -5}, S.REJECT_STAMP),
    ({'f': [np.nan, 0.0, 9.8]}, S.REJECT_NONFINITE),
    ({'f': [np.inf, 0.0, 9.8]}, S.REJECT_NONFINITE),
    ({'q': [np.nan, 0.0, 0.0, 1.0]}, S.REJECT_NONFINITE),
    ({'f': [0.0, 0.0, 250.0]}, S.REJECT_ABSURD),
    ({'q': [0.0, 0.0, 0.0, 0.0]}, S.REJECT_BAD_ORIENTATION),
    ({'q': [0.0, 0.0, 0.0, 1.1]}, S.REJECT_BAD_ORIENTATION),
    ({'stamp': T0 + 2 * DT_NS}, S.REJECT_DUPLICATE),
    ({'stamp': T0 + DT_NS}, S.REJECT_OUT_OF_ORDER),
    ({'fok': False}, S.REJECT_FRAME),
    ({'hasq': False}, S.REJECT_NO_ORIENTATION),
])
def test_each_bad_input_is_rejected_and_leaves_state(bad, status):
    p = _pipe()
    good = _run(p, [T0, T0 + DT_NS, T0 + 2 * DT_NS], [[1.0, 0, 9.80665]] * 3, [I4] * 3)
    before = p.state.copy()
    stamp = bad.get('stamp', T0 + 3 * DT_NS)
    out = _run(p, [stamp], [bad.get('f', G)], [bad.get('q', I4)], [bad.get('hasq', True)],
               [bad.get('fok', True)])
    assert out.status[0] == status and not out.accepted[0] and not out.has_estimate[0]
    assert np.array_equal(p.state, before) and np.array_equal(out.state[0], good.state[-1])
    assert np.isnan(out.accel_world_mps2[0]).all()
    assert p.counters()[status.name.lower()] == 1 and p.counters()['rejected'] == 1
    # the next good sample integrates from the last accepted one
    nxt = _run(p, [T0 + 4 * DT_NS], [[1.0, 0, 9.80665]], [I4])
    assert nxt.status[0] == S.OK


def test_frame_ok_helper():
    p = _pipe(imu_frame='imu_link')
    assert p.frame_ok(['imu_link', 'other']).tolist() == [True, False]
    assert _pipe().frame_ok(['anything']).tolist() == [True]


def test_gap_and_time_jump_restart_from_initial_state():
    p = _pipe(max_gap_s=0.1, x0=((1.0, 0.0, 0.0), (2.0, 0.0, 0.0), (3.0, 0.0, 0.0)))
    st = [T0, T0 + DT_NS, T0 + DT_NS + 200_000_000, T0 + 3 * DT_NS + 200_000_000,
          T0 - 10**9, T0 - 10**9 + DT_NS]
    out = _run(p, st, [[1.0, 0, 9.80665]] * 6, [I4] * 6)
    assert out.status.tolist() == [S.START, S.OK, S.RESET_GAP, S.OK, S.RESET_TIME_JUMP, S.OK]
    assert out.reset.tolist() == [True, False, True, False, True, False]
    for k in (0, 2, 4):
        assert np.array_equal(out.position_m[k], [1.0, 2.0, 3.0])
    c = p.counters()
    assert c['gap_restarts'] == 1 and c['time_jump_restarts'] == 1


def test_configure_gains_keep_state_restart_params_reset():
    p = _pipe()
    _run(p, [T0, T0 + DT_NS], [[1.0, 0, 9.80665]] * 2, [I4] * 2)
    before = p.state.copy()
    assert p.configure(replace(p.config, params=IntegratorParams(epsilon=0.1),
                               method='euler', max_step_s=1e-5)) is False
    assert np.array_equal(p.state, before) and p.integrating
    out = _run(p, [T0 + 2 * DT_NS], [[1.0, 0, 9.80665]], [I4])
    assert out.status[0] == S.OK
    assert p.configure(replace(p.config, world_frame='ned')) is True
    assert not p.integrating and p.last_stamp_ns is None


@pytest.mark.parametrize('config', [{'epsilon': 0.1}, None])
def test_only_a_pipeline_config_is_accepted(config):
    # a parameter dict is the settings' business (settings.validate builds the config)
    with pytest.raises(TypeError, match=r'ImuPipeline needs a core.config.PipelineConfig'):
        _pipe().configure(config)
    if config is not None:
        with pytest.raises(TypeError, match=r'got dict'):
            ImuPipeline(config)


def test_reset_restarts_and_counts():
    p = _pipe()
    _run(p, [T0, T0 + DT_NS], [[1.0, 0, 9.80665]] * 2, [I4] * 2)
    p.reset()
    out = _run(p, [T0 + 2 * DT_NS], [[1.0, 0, 9.80665]], [I4])
    assert out.status[0] == S.START and np.array_equal(out.state[0], np.zeros((3, 3)))
    assert p.counters()['external_resets'] == 1
    # a reset also forgets the time base: an older stamp is accepted
    p.reset()
    assert _run(p, [T0], [G], [I4]).status[0] == S.START


def test_state_stays_finite_under_garbage():
    rng = np.random.default_rng(11)
    p = _pipe(max_accel_mps2=1e6)
    n = 3000
    stamps = T0 + np.cumsum(rng.integers(-3 * DT_NS, 4 * DT_NS, n))
    stamps[rng.random(n) < 0.05] = 0
    f = rng.normal(scale=rng.choice([1.0, 1e3, 1e5], size=(n, 1)), size=(n, 3))
    f[rng.random((n, 3)) < 0.02] = np.nan
    q = rng.normal(size=(n, 4))
    q /= np.where(rng.random((n, 1)) < 0.8, np.linalg.norm(q, axis=1, keepdims=True), 1.0)
    out = p.process(stamps, f, q, rng.random(n) < 0.95)
    assert np.isfinite(out.state).all() and np.isfinite(p.state).all()
    c = p.counters()
    assert c['accepted'] + c['rejected'] == n and c['accepted'] > 0


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'stamp_ns': np.zeros(3), 'accel_body': np.zeros((3, 3))}, r'integer array of ns'),
    ({'stamp_ns': np.zeros(3, dtype=np.int64), 'accel_body': np.zeros((3, 2))},
     r'accel_body must have shape \(3, 3\), got \(3, 2\)'),
    ({'stamp_ns': np.zeros(3, dtype=np.int64), 'accel_body': np.zeros((3, 3)),
      'orientation_xyzw': np.zeros((3, 3))}, r'orientation_xyzw must have shape \(3, 4\)'),
    ({'stamp_ns': np.zeros(3, dtype=np.int64), 'accel_body': np.zeros((3, 3)),
      'has_orientation': [True]}, r'has_orientation must have shape \(3,\)'),
])
def test_process_shape_errors(kwargs, match):
    with pytest.raises(InputError, match=match):
        _pipe().process(**kwargs)


# --- issue 12: orientation source, stillness, bias, zero-velocity updates, covariance ---

def test_message_source_refuses_messages_without_orientation():
    p = _pipe()
    out = _run(p, T0 + np.arange(10) * DT_NS, [G] * 10)
    assert np.all(out.status == S.REJECT_NO_ORIENTATION)
    assert np.array_equal(out.state, np.zeros((10, 3, 3))) and not p.integrating


def test_auto_source_switch_is_rejected_until_restart():
    p = ImuPipeline(PipelineConfig(orientation_source='auto', stillness=False))
    out = _run(p, [T0, T0 + DT_NS, T0 + 2 * DT_NS, T0 + 3 * DT_NS], [G] * 4, [I4] * 4,
               [True, True, False, True])
    assert out.status.tolist() == [S.START, S.OK, S.REJECT_ORIENTATION_CHANGED, S.OK]
    p.reset()
    out = _run(p, [T0 + 4 * DT_NS, T0 + 5 * DT_NS], [G] * 2, [I4] * 2, [False, False])
    assert out.status.tolist() == [S.START, S.OK] and p.mode == 'estimated'


def _quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def _still_then_moving(world='enu', n_still=200, n_move=400, seed=1):
    """A tilted sensor with a sensor-frame bias: still, then turning at 1.2 rad/s + moving."""
    rng = np.random.default_rng(seed)
    n = n_still + n_move
    stamps = T0 + np.arange(n, dtype=np.int64) * DT_NS
    t = np.arange(n) * DT_NS * 1e-9
    q0 = frames.quat_from_axis_angle([1.0, -0.4, 0.3], 0.6)
    w_body = np.array([0.3, -0.5, 1.0])
    w_body *= 1.2 / np.linalg.norm(w_body)
    tm = np.maximum(t - t[n_still], 0.0)
    q = np.stack([_quat_mul(q0, frames.quat_from_axis_angle(w_body, np.linalg.norm(w_body) * x))
                  for x in tm])
    a_world = np.zeros((n, 3))
    a_world[n_still:, 0] = 2.0 * np.sin(2 * np.pi * 1.0 * tm[n_still:])
    a_world[n_still:, 1] = 1.0 * np.sin(2 * np.pi * 0.7 * tm[n_still:])
    gyro = np.zeros((n, 3))
    gyro[n_still:] = w_body
    bias = np.array([0.12, -0.2, 0.15])
    f = frames.rotate(q, a_world - frames.gravity_vector(world), inverse=True) + bias
    f += 0.005 * rng.normal(size=f.shape)
    gyro += 0.002 * rng.normal(size=gyro.shape)
    return stamps, f, q, gyro, a_world, bias


@pytest.mark.parametrize('world', ['enu', 'ned'])
def test_still_then_moving_bias_zupt_and_no_detection_in_motion(world):
    stamps, f, q, gyro, a_world, bias = _still_then_moving(world)
    p = ImuPipeline(PipelineConfig(world_frame=world, orientation_source='message',
                                   stillness=True))
    out = p.process(stamps, f, q, angular_velocity=gyro)
    n_still = 200
    still = out.still
    # the detector needs a full 0.1 s window, then stays still until the motion starts
    first = int(np.argmax(still))
    assert 18 <= first <= 25 and still[first:n_still].all()
    # causal: the window still holds rest samples for < 0.1 s after the motion starts
    assert not still[n_still + 20:].any()                 # never in motion
    # the sensor-frame bias is recovered (noise 5 mm/s^2 over ~180 samples)
    np.testing.assert_allclose(out.bias_mps2[n_still - 1], bias, atol=2e-3)
    # the causal detector's lag adds the first < 0.1 s of motion to the run (as measured)
    np.testing.assert_allclose(p.bias_estimate, bias, atol=0.03)
    assert p.counters()['bias_accepted'] == 1 and p.bias_status == 'held'
    # zero velocity (exactly) and a held position while still
    assert np.array_equal(out.velocity_mps[first:n_still], np.zeros((n_still - first, 3)))
    assert np.ptp(out.position_m[first:n_still], axis=0).max() == 0.0
    assert p.counters()['zero_velocity_updates'] == 1
    # moving and turning: the bias stays right in the sensor frame
    moving = slice(n_still + 20, None)
    np.testing.assert_allclose(out.accel_world_mps2[moving], a_world[moving], atol=0.05)


def _vibrating(n, amplitude=0.8, bias=(0.0, 0.0, 0.0)):
    """A level table vibrating horizontally at 63.7 Hz (2 rad per 5 ms sample): |a| ~ g,
    mean |a_world| = 2 A / pi, the residual std on x A / sqrt(2)."""
    f = np.tile(G, (n, 1)) + np.asarray(bias)
    f[:, 0] += amplitude * np.sin(np.arange(n) * 2.0)
    return f


def test_bias_from_a_vibrating_table_is_refused_with_reason_and_value():
    n = 200
    stamps = T0 + np.arange(n, dtype=np.int64) * DT_NS
    p = ImuPipeline(PipelineConfig(orientation_source='message', stillness=True))
    out = p.process(stamps, _vibrating(n), np.tile(I4, (n, 1)))
    assert out.still.any()                               # the detector's tests pass...
    assert p.bias_estimate is None and p.bias_status == 'refused: not still'
    c = p.counters()
    assert c['bias_refused'] == c['bias_refused_noisy'] == 1 and c['bias_accepted'] == 0
    assert c['bias_refused_large'] == 0
    assert not out.bias_mps2.any()
    assert re.fullmatch(r'refused: not still \(residual std on some axis 0\.5\d+ m/s\^2 > '
                        r'bias_max_std 0\.5 m/s\^2\)', p.last_bias_refusal)


def test_motion_during_the_start_up_calibration_withdraws_its_estimate():
    """Quiet for 0.3 s (an estimate is accepted), then the table vibrates within the same
    still run: the run is refused, its estimate withdrawn (none before it), and it stays
    refused; a later quiet run after a knock is accepted."""
    bias = np.array([0.05, -0.03, 0.08])
    n1, n2, n3 = 60, 140, 100
    f = np.concatenate([_vibrating(n1, 0.0, bias), _vibrating(n2, 0.8, bias),
                        _vibrating(n3, 0.0, bias)])
    f[n1 + n2:n1 + n2 + 3] += [0.0, 0.0, 6.0]            # the knock ends the run
    n = len(f)
    stamps = T0 + np.arange(n, dtype=np.int64) * DT_NS
    p = ImuPipeline(PipelineConfig(orientation_source='message', stillness=True))
    out = p.process(stamps, f, np.tile(I4, (n, 1)))
    assert out.still[25:n1 + 10].all()
    np.testing.assert_allclose(out.bias_mps2[n1 - 1], bias, atol=1e-9)   # accepted ...
    k = n1 + np.flatnonzero(~out.bias_mps2[n1:n1 + n2].any(axis=1))[0]
    assert out.still[k] and not out.bias_mps2[k:n1 + n2].any()         # ... then withdrawn
    assert p.counters()['bias_refused_noisy'] == 1
    np.testing.assert_allclose(out.bias_mps2[-1], bias, atol=1e-9)      # the quiet run
    assert p.counters()['bias_accepted'] == 2 and p.bias_status == 'accepted'


def test_bias_above_its_limit_is_refused_as_too_large():
    n = 100
    stamps = T0 + np.arange(n, dtype=np.int64) * DT_NS
    cfg = PipelineConfig(orientation_source='message', stillness=True,
                         still=StillnessParams(world_accel_max_mps2=2.0),
                         bias=BiasParams(max_bias_mps2=0.5))
    p = ImuPipeline(cfg)
    p.process(stamps, np.tile(G, (n, 1)) + [0.8, 0.0, 0.0], np.tile(I4, (n, 1)))
    assert p.counters()['bias_refused_large'] == 1 and p.bias_estimate is None
    assert p.last_bias_refusal == ('refused: bias too large (|mean residual| 0.8 m/s^2 > '
                                   'bias_max 0.5 m/s^2)')


def test_steady_horizontal_acceleration_is_not_taken_for_rest():
    """1 m/s^2 sideways changes |a| by 0.05 m/s^2: the world test refuses it."""
    n = 200
    stamps = T0 + np.arange(n, dtype=np.int64) * DT_NS
    p = ImuPipeline(PipelineConfig(orientation_source='message', stillness=True))
    out = p.process(stamps, np.tile(G, (n, 1)) + [1.0, 0.0, 0.0], np.tile(I4, (n, 1)))
    assert not out.still.any() and p.counters()['zero_velocity_updates'] == 0
    assert out.velocity_mps[-1, 0] > 0.5


def test_covariance_model_since_the_last_zero_velocity_update():
    stamps, f, q, gyro, _, _ = _still_then_moving(n_still=100, n_move=100)
    cfg = PipelineConfig(orientation_source='message', stillness=True)
    out = ImuPipeline(cfg).process(stamps, f, q, angular_velocity=gyro)
    nm = cfg.noise
    sv0, n_d = nm.velocity_sigma_at_zupt_mps, nm.accel_noise_density_mps2_per_sqrt_hz
    gd = cfg.gravity_mps2 * nm.tilt_sigma_rad
    kappa = nm.dynamic_error_fraction
    t = (stamps - stamps[0]) * 1e-9
    # the dynamic error's integrals dv (a_world dt) and dp (dv dt) since the last still
    # sample, as norms
    aw = out.accel_world_mps2
    dv, dp = np.zeros((t.size, 3)), np.zeros((t.size, 3))
    for i in range(1, t.size):
        dt = t[i] - t[i - 1]
        if out.still[i]:
            continue
        dp[i] = dp[i - 1] + (dv[i - 1] + 0.5 * aw[i] * dt) * dt
        dv[i] = dv[i - 1] + aw[i] * dt
    j, kk = np.linalg.norm(dv, axis=1), np.linalg.norm(dp, axis=1)
    # before any zero-velocity update: since the start (initial velocity sigma), uncalibrated
    k = 10
    assert not out.still[:k + 1].any()
    sa2 = nm.bias_sigma_mps2 ** 2 + gd ** 2
    assert out.velocity_variance_m2ps2[k] == pytest.approx(
        nm.velocity_sigma_initial_mps ** 2 + n_d ** 2 * t[k] + sa2 * t[k] ** 2
        + (kappa * j[k]) ** 2, rel=1e-12)
    # while still: sigma_v0; the position variance is that of the anchor
    assert np.all(out.velocity_variance_m2ps2[out.still] == sv0 ** 2)
    last = np.flatnonzero(out.still)[-1]
    k = last + 50
    tau = t[k] - t[last]
    sa2 = cfg.bias_sigma_calibrated_mps2 ** 2 + gd ** 2     # calibrated bias + tilt
    assert out.velocity_variance_m2ps2[k] == pytest.approx(
        sv0 ** 2 + n_d ** 2 * tau + sa2 * tau ** 2 + (kappa * j[k]) ** 2, rel=1e-9)
    anchor = out.position_variance_m2[last]
    assert out.position_variance_m2[k] == pytest.approx(
        anchor + (sv0 * tau) ** 2 + n_d ** 2 * tau ** 3 / 3 + sa2 * (tau ** 2 / 2) ** 2
        + (kappa * kk[k]) ** 2, rel=1e-9)
    assert np.all(np.diff(out.position_variance_m2) >= 0.0)


def test_estimated_orientation_without_message_orientation():
    stamps, f, q, gyro, a_world, _ = _still_then_moving(n_still=200, n_move=200)
    p = ImuPipeline(PipelineConfig(orientation_source='auto', stillness=True))
    out = p.process(stamps, f, q, np.zeros(len(stamps), dtype=bool), angular_velocity=gyro)
    assert p.mode == 'estimated' and np.all(out.status[1:] == S.OK)
    assert out.still[30:200].all() and not out.still[220:].any()
    # at rest, the estimated tilt matches the truth up to heading (gravity direction)
    up_true = frames.rotate(q[150], [0.0, 0.0, 1.0], inverse=True)
    up_est = frames.rotate(out.orientation_xyzw[150], [0.0, 0.0, 1.0], inverse=True)
    assert np.degrees(np.arccos(np.clip(up_true @ up_est, -1, 1))) < 2.0
    assert np.abs(out.velocity_mps[200:]).max() < 1.0


def _messy_with_gyro(n, seed):
    stamps, f, q, hasq, fok = _messy_input(n, seed=seed)
    rng = np.random.default_rng(seed)
    gyro = 0.01 * rng.normal(size=(n, 3))
    gyro[rng.random(n) < 0.01] = np.nan
    hasq = hasq & (rng.random(n) < 0.5)   # auto: some estimated, some from the message
    return stamps, f, q, hasq, fok, gyro


@pytest.mark.parametrize('source', ['auto', 'estimate'])
def test_chunk_invariance_with_estimated_orientation_and_stillness(source):
    n = 500
    stamps, f, q, hasq, fok, gyro = _messy_with_gyro(n, seed=5)
    cfg = PipelineConfig(orientation_source=source, stillness=True)
    ref = ImuPipeline(cfg).process(stamps, f, q, hasq, fok, gyro)
    rng = np.random.default_rng(9)
    cuts = np.sort(rng.choice(np.arange(1, n), size=12, replace=False))
    p = ImuPipeline(cfg)
    parts = [p.process(stamps[a:b], f[a:b], q[a:b], hasq[a:b], fok[a:b], gyro[a:b])
             for a, b in zip(np.r_[0, cuts], np.r_[cuts, n], strict=True)]
    for field in ('status', 'reset', 'accel_world_mps2', 'state', 'orientation_xyzw', 'still',
                  'bias_mps2', 'position_variance_m2', 'velocity_variance_m2ps2'):
        got = np.concatenate([getattr(o, field) for o in parts])
        assert np.array_equal(got, getattr(ref, field), equal_nan=field != 'reset')
    p = ImuPipeline(cfg)
    for k in range(n):
        code = p.process_one(int(stamps[k]), *map(float, f[k]), *map(float, q[k]),
                             bool(hasq[k]), bool(fok[k]), *map(float, gyro[k]))
        assert code == ref.status[k] and p.restarted == ref.reset[k]
        assert np.array_equal(p.state, ref.state[k])
        assert np.array_equal(p.orientation, ref.orientation_xyzw[k])
        assert p.position_variance == ref.position_variance_m2[k]
        assert p.velocity_variance == ref.velocity_variance_m2ps2[k]
