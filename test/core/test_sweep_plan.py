"""Tests of the end-to-end sweep's ROS-free part: schedule, lanes, records, bookkeeping."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from double_integrator_ros.core.analysis.sweep import SweepOptions, fit_records
from double_integrator_ros.core.analysis.sweep_plan import (
    SampleTracker,
    SweepPlan,
    offline_records,
    offline_sweep,
)
from double_integrator_ros.core.errors import ConfigError
from double_integrator_ros.core.estimation.config import PipelineConfig
from double_integrator_ros.core.estimation.pipeline import ImuPipeline
from double_integrator_ros.core.integrator import simulate
from double_integrator_ros.core.params import IntegratorParams

NONLIN = IntegratorParams(epsilon=0.2, k1=0.1, k2=0.1, k3=1.0, alpha3=0.3)
LIN = IntegratorParams(epsilon=0.2, k1=0.1, k2=0.1, k3=1.0, alpha3=1.0)


@pytest.fixture(autouse=True)
def _quiet() -> None:
    warnings.simplefilter('ignore', RuntimeWarning)     # short-window warnings of the fit


@pytest.mark.parametrize(('params', 'estimator', 'start'), [
    (NONLIN, 'steady', 'ideal'), (LIN, 'steady', 'periodic'), (NONLIN, 'paper', 'zero')])
def test_records_of_the_schedule_give_the_offline_sweep(params: IntegratorParams,
                                                        estimator: str, start: str) -> None:
    """offline_records (what the node must publish) is the simulation of run_sweep: the
    fits of both are one code path, so this checks the inputs and the start states."""
    plan = SweepPlan('0.7,3,11', 1.5, 1_000_000, 2500)
    lanes = plan.lanes(params, method='euler', max_step=1e-4, estimator=estimator,
                       start=start)
    assert lanes.start == (start,)
    rec = offline_records(params, plan, method='euler', max_step=1e-4, x0=lanes.x0)
    got = fit_records(lanes, rec)
    want = offline_sweep(params, plan, lanes.options)
    for name in ('gain_db', 'phase_deg', 'thd', 'transient_db', 'n_fit'):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))


def test_lanes_take_the_schedule_dt_and_samples() -> None:
    plan = SweepPlan('2,5', 1.0, 2_000_000, 300)
    opt = plan.options(SweepOptions(method='euler'), harmonics=3)
    assert (opt.dt_s, opt.n_samples, opt.method, opt.harmonics) == (2e-3, 300, 'euler', 3)
    lanes = plan.lanes(NONLIN)
    assert lanes.start == ('ideal',) and lanes.x0.shape == (2, 3)
    np.testing.assert_array_equal(lanes.times_s, plan.times_s)
    with pytest.raises(ConfigError, match="start 'periodic' needs a linear"):
        plan.lanes(NONLIN, start='periodic')


def test_a_perturbed_record_changes_the_fit() -> None:
    plan = SweepPlan('2', 1.0, 1_000_000, 2000)
    rec = offline_records(NONLIN, plan)
    lanes = plan.lanes(NONLIN, estimator='paper')
    ref = fit_records(lanes, rec)
    rec[0, 1000, 1] += 1e-12
    other = fit_records(lanes, rec)
    assert not np.array_equal(ref.gain_db, other.gain_db)


def test_invalid_frequencies_are_not_fitted() -> None:
    plan = SweepPlan('1,2', 1.0, 1_000_000, 1000)
    rec = offline_records(NONLIN, plan)
    rec[1, 500:] = np.nan            # lost samples
    lanes = plan.lanes(NONLIN, estimator='paper')
    res = fit_records(lanes, rec, valid=[True, False])
    assert np.all(np.isfinite(res.gain_db[0, 0, 0]))
    assert np.all(np.isnan(res.gain_db[0, 0, 1]))
    assert np.all(res.n_fit[0, 0, 1] == 0)
    with pytest.raises(ConfigError, match='must be finite'):
        fit_records(lanes, rec)


@pytest.mark.parametrize('world_frame', ['enu', 'ned'])
@pytest.mark.parametrize('axis', ['x', 'y', 'z'])
def test_the_pipeline_sees_the_sine(world_frame: str, axis: str) -> None:
    """The node's pipeline (identity orientation, gravity removed) recovers the sine."""
    plan = SweepPlan('3', 2.0, 1_000_000, 400, axis=axis, world_frame=world_frame)
    sf = plan.specific_force(0)
    # at rest the specific force is the gravity reaction: +g up (REP-145)
    up = 1.0 if world_frame == 'enu' else -1.0
    assert np.array_equal(sf[0], [0.0, 0.0, up * 9.80665])      # sin(0) = 0
    pipe = ImuPipeline(PipelineConfig(world_frame=world_frame, stillness=False))
    n = plan.n_samples
    out = pipe.process(plan.stamps_ns(0), sf, np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)),
                       np.ones(n, dtype=bool))
    seen = out.accel_world_mps2[:, plan.axis_index]
    assert np.array_equal(seen, plan.seen_accel(0))
    others = np.delete(out.accel_world_mps2, plan.axis_index, axis=1)
    assert np.all(others == 0.0)
    if axis == 'z':
        assert np.max(np.abs(seen - plan.accel(0))) <= 4e-15
    else:
        assert np.array_equal(seen, plan.accel(0))
    # and integrates exactly what the offline records integrate
    rec = offline_records(NONLIN, plan)
    assert np.array_equal(out.state[:, plan.axis_index, :], rec[0])


def test_settle_mode_carries_the_state() -> None:
    plan = SweepPlan('1,2', 1.0, 2_000_000, 500, between='settle')
    rec = offline_records(NONLIN, plan)
    a = np.concatenate([plan.accel(0), plan.accel(1)])
    t = np.arange(1000) * plan.dt_s
    tr = simulate(NONLIN, t, a, method='implicit', max_step=1e-3)
    assert np.allclose(rec[1, :, 1], tr.x2[500:], rtol=0, atol=1e-12)
    assert rec[1, 0, 1] != 0.0
    with pytest.raises(ConfigError, match="needs between='reset'"):
        offline_sweep(NONLIN, plan)


def test_schedule_stamps_and_dt() -> None:
    plan = SweepPlan('1:1:3', 1.0, 1_000_000, 100)
    assert plan.dt_s == 1e-3
    assert list(plan.freq_hz) == [1.0, 2.0, 3.0]
    s = plan.stamps_ns(2)
    assert s[0] == plan.t0_ns + 200 * 1_000_000 and np.all(np.diff(s) == 1_000_000)
    assert plan.index_of(2, int(s[7])) == 7
    assert plan.index_of(2, int(s[7]) + 1) == -1
    assert plan.index_of(1, int(s[7])) == -1
    assert np.array_equal(plan.times_s, np.arange(100) * 1e-3)


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'axis': 'w'}, "axis must be one of x, y, z, got 'w'"),
    ({'dt_ns': 0}, 'dt_ns must be an integer >= 1, got 0'),
    ({'dt_ns': 1.5}, 'dt_ns must be an integer >= 1, got 1.5'),
    ({'n_samples': 8}, 'n_samples must be an integer >= 16, got 8'),
    ({'amplitude': -1.0}, 'amplitude must be finite and > 0'),
    ({'between': 'never'}, "between must be one of reset, settle, got 'never'"),
    ({'world_frame': 'xyz'}, "world_frame must be one of enu, ned, got 'xyz'"),
    ({'freq_hz': '5:-1:1'}, 'step must be > 0'),
])
def test_plan_rejects_bad_values(kwargs: dict, match: str) -> None:
    args = {'freq_hz': '1', 'amplitude': 1.0, 'dt_ns': 1_000_000, 'n_samples': 100}
    args.update(kwargs)
    with pytest.raises(ConfigError, match=match):
        SweepPlan(**args)


def test_tracker_window_and_counts() -> None:
    tr = SampleTracker(5, 3, window=2)
    assert tr.can_send()
    assert tr.mark_sent(1_000_000) == 0 and tr.mark_sent(2_000_000) == 1
    assert not tr.can_send()                     # window of 2 full
    assert not tr.receive(0, 0, 3_000_000) and not tr.receive(1, 0, 3_000_000)
    assert tr.receive(2, 0, 4_000_000)           # all three topics: complete
    assert tr.can_send() and tr.done_prefix == 1
    tr.receive(0, 0, 5_000_000)
    assert tr.duplicates == 1
    tr.receive(0, 4, 5_000_000)                  # not sent yet
    tr.receive(0, -1, 5_000_000)                 # not of this frequency
    assert tr.stray == 2
    tr.mark_sent(6_000_000)                      # sample 2
    for j in range(3):
        tr.receive(j, 2, 8_000_000)
    assert tr.done_prefix == 1                   # sample 1 still missing
    tr.receive(0, 1, 9_000_000)
    assert tr.out_of_order == 1                  # 1 arrived after 2 on topic 0
    assert tr.lost == 1 and not tr.finished
    s = tr.summary()
    assert s == {'sent': 3, 'complete': 2, 'lost': 1, 'unsent': 2, 'out_of_order': 1,
                 'duplicates': 1, 'stray': 2}
    # latencies of the complete samples 0 and 2: 3 ms and 2 ms
    tm = tr.timing(0.5)
    assert tm['rate_hz'] == 4.0 and tm['latency_max_ms'] == 3.0
    assert tm['latency_median_ms'] == 2.5
    assert tr.problems(True) == ['1 lost, 2 unsent samples', '1 duplicate outputs']
    assert tr.problems(False)[-1] == 'non-finite outputs'
    with pytest.raises(ConfigError, match='window must be an integer >= 1'):
        SampleTracker(5, 3, window=0)
    empty = SampleTracker(2, 1, window=1)
    assert math.isnan(empty.timing(0.0)['rate_hz'])
    assert math.isnan(empty.timing(1.0)['latency_p99_ms'])
