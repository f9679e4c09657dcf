from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from double_integrator_ros.core import frames, kernels
from double_integrator_ros.core.config import PipelineConfig
from double_integrator_ros.core.errors import InputError
from double_integrator_ros.core.params import IntegratorParams
from double_integrator_ros.core.pipeline import ImuPipeline, PipelineOutput, SampleStatus

S = SampleStatus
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
    cfg = PipelineConfig(world_frame=world, x0=x0, **params)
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
    out = ImuPipeline(PipelineConfig(world_frame=world)).process(stamps, np.tile(f_body, (n, 1)),
                                                      np.tile(q, (n, 1)))
    assert np.all(out.has_estimate)
    np.testing.assert_allclose(out.state, 0.0, atol=1e-12)
    # the wrong convention would integrate 2 g: the sign matters
    other = 'ned' if world == 'enu' else 'enu'
    wrong = ImuPipeline(PipelineConfig(world_frame=other)).process(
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
    ref = ImuPipeline().process(stamps, f, q, hasq, fok)
    assert len(set(ref.status.tolist())) >= 8  # the mix exercises many classes
    rng = np.random.default_rng(7)
    for _ in range(5):
        cuts = np.sort(rng.choice(np.arange(1, n), size=rng.integers(1, 30), replace=False))
        p = ImuPipeline()
        parts = [p.process(stamps[a:b], f[a:b], q[a:b], hasq[a:b], fok[a:b])
                 for a, b in zip(np.r_[0, cuts], np.r_[cuts, n], strict=True)]
        for field in ('status', 'reset', 'accel_world_mps2', 'velocity_body_mps', 'state',
                      'orientation_xyzw'):
            got = np.concatenate([getattr(o, field) for o in parts])
            assert np.array_equal(got, getattr(ref, field), equal_nan=field != 'reset')
    p = ImuPipeline()
    for k in range(n):
        code = p.process_one(int(stamps[k]), *map(float, f[k]), *map(float, q[k]),
                             bool(hasq[k]), bool(fok[k]))
        assert code == ref.status[k] and p.restarted == ref.reset[k]
        assert np.array_equal(p.state, ref.state[k])
        assert np.array_equal(p.velocity_body, ref.velocity_body_mps[k])
        assert np.array_equal(p.orientation, ref.orientation_xyzw[k])
        assert np.array_equal(p.accel_world, ref.accel_world_mps2[k], equal_nan=True)


def test_empty_batch():
    out = ImuPipeline().process(np.zeros(0, dtype=np.int64), np.zeros((0, 3)))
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
    p = ImuPipeline()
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
    p = ImuPipeline(PipelineConfig(imu_frame='imu_link'))
    assert p.frame_ok(['imu_link', 'other']).tolist() == [True, False]
    assert ImuPipeline().frame_ok(['anything']).tolist() == [True]


def test_gap_and_time_jump_restart_from_initial_state():
    p = ImuPipeline(PipelineConfig(max_gap_s=0.1, x0=((1.0, 0.0, 0.0), (2.0, 0.0, 0.0),
                                                      (3.0, 0.0, 0.0))))
    st = [T0, T0 + DT_NS, T0 + DT_NS + 200_000_000, T0 + 3 * DT_NS + 200_000_000,
          T0 - 10**9, T0 - 10**9 + DT_NS]
    out = _run(p, st, [[1.0, 0, 9.80665]] * 6, [I4] * 6)
    assert out.status.tolist() == [S.START, S.OK, S.RESET_GAP, S.OK, S.RESET_TIME_JUMP, S.OK]
    assert out.reset.tolist() == [True, False, True, False, True, False]
    for k in (0, 2, 4):
        assert np.array_equal(out.position_m[k], [1.0, 2.0, 3.0])
    c = p.counters()
    assert c['gap_restarts'] == 1 and c['time_jump_restarts'] == 1


def test_orientation_appearing_is_rejected_until_restart():
    p = ImuPipeline(PipelineConfig(no_orientation='estimate', still_period_s=0.01))
    out = _run(p, [T0, T0 + DT_NS, T0 + 2 * DT_NS, T0 + 3 * DT_NS], [G] * 4, [I4] * 4,
               [True, True, False, True])
    assert out.status.tolist() == [S.START, S.OK, S.REJECT_ORIENTATION_CHANGED, S.OK]
    p.reset()
    out = _run(p, [T0 + 4 * DT_NS], [G], [I4], [False])
    assert out.status[0] == S.STILL and p.mode == 'sensor'


def test_no_orientation_refuse_never_integrates_gravity():
    p = ImuPipeline()
    out = _run(p, T0 + np.arange(10) * DT_NS, [G] * 10)
    assert np.all(out.status == S.REJECT_NO_ORIENTATION)
    assert np.array_equal(out.state, np.zeros((10, 3, 3))) and not p.integrating


def test_no_orientation_estimate_still_period_then_sensor_frame():
    p = ImuPipeline(PipelineConfig(no_orientation='estimate', still_period_s=0.1))
    rng = np.random.default_rng(0)
    bias = np.array([0.3, -9.7, 0.2])          # sensor mounted sideways
    n_still = 21                               # 0.1 s at 200 Hz
    f_still = bias + 0.01 * rng.normal(size=(n_still, 3))
    f_move = bias + np.array([0.5, 0.0, 0.0])
    f = np.vstack([f_still, np.tile(f_move, (20, 1))])
    stamps = T0 + np.arange(len(f), dtype=np.int64) * DT_NS
    out = _run(p, stamps, f)
    assert np.all(out.status[:n_still - 1] == S.STILL)
    assert out.status[n_still - 1] == S.START and np.all(out.status[n_still:] == S.OK)
    est = f_still.mean(axis=0)
    np.testing.assert_allclose(p.gravity_estimate, est, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out.accel_world_mps2[n_still:], np.tile(f_move - est, (20, 1)),
                               atol=1e-12)
    assert out.velocity_mps[-1, 0] > 0.0 and abs(out.velocity_mps[-1, 1]) < 1e-2
    assert p.mode == 'sensor' and p.counters()['still_estimates'] == 1


def test_no_orientation_noisy_still_period_restarts():
    p = ImuPipeline(PipelineConfig(no_orientation='estimate', still_period_s=0.05,
                                   still_max_std_mps2=0.1))
    f = np.tile(G, (30, 1))
    f[::2, 0] = 2.0   # shaking: std 1 m/s^2
    out = _run(p, T0 + np.arange(30) * DT_NS, f)
    assert np.all(out.status == S.STILL) and p.gravity_estimate is None
    assert p.counters()['still_restarts'] >= 2


def test_configure_gains_keep_state_restart_params_reset():
    p = ImuPipeline()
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
        ImuPipeline().configure(config)
    if config is not None:
        with pytest.raises(TypeError, match=r'got dict'):
            ImuPipeline(config)


def test_reset_restarts_and_counts():
    p = ImuPipeline()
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
    p = ImuPipeline(PipelineConfig(max_accel_mps2=1e6))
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
        ImuPipeline().process(**kwargs)
