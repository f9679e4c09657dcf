"""Tests of the end-to-end sweep's ROS-free part: schedule, bookkeeping, fits vs run_sweep."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from double_integrator_ros.core.config import PipelineConfig
from double_integrator_ros.core.errors import ConfigError
from double_integrator_ros.core.integrator import simulate
from double_integrator_ros.core.params import IntegratorParams
from double_integrator_ros.core.pipeline import ImuPipeline
from double_integrator_ros.core.sweep_plan import (
    SampleTracker,
    SweepPlan,
    fit_records,
    offline_records,
    offline_sweep,
    resolve_start,
    start_states,
)

NONLIN = IntegratorParams(epsilon=0.2, k1=0.1, k2=0.1, k3=1.0, alpha3=0.3)
LIN = IntegratorParams(epsilon=0.2, k1=0.1, k2=0.1, k3=1.0, alpha3=1.0)


def _same_rows(a: list[dict], b: list[dict]) -> bool:
    """Row dicts equal, NaN equal to NaN (bit-identical floats otherwise)."""
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b, strict=True):
        for k in ra:
            va, vb = ra[k], rb[k]
            if isinstance(va, float) and math.isnan(va) and math.isnan(vb):
                continue
            if va != vb:
                return False
    return True


@pytest.fixture(autouse=True)
def _quiet() -> None:
    warnings.simplefilter('ignore', RuntimeWarning)     # short-window warnings of the fit


@pytest.mark.parametrize(('params', 'estimator', 'start'), [
    (NONLIN, 'paper', 'zero'), (NONLIN, 'steady', 'zero'), (NONLIN, 'steady', 'ideal'),
    (LIN, 'paper', 'zero'), (LIN, 'steady', 'zero'), (LIN, 'steady', 'periodic')])
@pytest.mark.parametrize('method', ['implicit', 'euler'])
def test_fit_records_of_offline_records_is_run_sweep(params: IntegratorParams, estimator: str,
                                                     start: str, method: str,
                                                     tmp_path) -> None:
    plan = SweepPlan('0.7,3,11', 1.5, 1_000_000, 2500)
    h = 1e-3 if method == 'implicit' else 1e-4
    x0 = start_states(params, plan, start, method, h)
    rec = offline_records(params, plan, method=method, max_step=h, x0=x0)
    got = fit_records(params, plan, rec, method=method, max_step=h, estimator=estimator,
                      start=start)
    want = offline_sweep(params, plan, method=method, max_step=h, estimator=estimator,
                         start=start)
    assert _same_rows(got.rows(), want.rows())
    got.to_csv(tmp_path / 'a.csv')
    want.to_csv(tmp_path / 'b.csv')
    assert (tmp_path / 'a.csv').read_bytes() == (tmp_path / 'b.csv').read_bytes()


def test_default_start_matches_run_sweep_default() -> None:
    assert resolve_start(NONLIN, 'steady', None) == 'ideal'
    assert resolve_start(LIN, 'steady', None) == 'periodic'
    assert resolve_start(NONLIN, 'paper', None) == 'zero'
    with pytest.raises(ConfigError, match="start 'periodic' needs a linear"):
        resolve_start(NONLIN, 'steady', 'periodic')


def test_a_perturbed_record_changes_the_fit() -> None:
    plan = SweepPlan('2', 1.0, 1_000_000, 2000)
    rec = offline_records(NONLIN, plan)
    ref = fit_records(NONLIN, plan, rec, estimator='paper')
    rec[0, 1000, 1] += 1e-12
    other = fit_records(NONLIN, plan, rec, estimator='paper')
    assert not np.array_equal(ref.gain_db, other.gain_db)


def test_invalid_frequencies_are_not_fitted() -> None:
    plan = SweepPlan('1,2', 1.0, 1_000_000, 1000)
    rec = offline_records(NONLIN, plan)
    rec[1, 500:] = np.nan            # lost samples
    res = fit_records(NONLIN, plan, rec, estimator='paper', valid=[True, False])
    assert np.all(np.isfinite(res.gain_db[0, 0, 0]))
    assert np.all(np.isnan(res.gain_db[0, 0, 1]))
    assert np.all(res.n_fit[0, 0, 1] == 0)
    with pytest.raises(ConfigError, match='must be finite'):
        fit_records(NONLIN, plan, rec, estimator='paper')


@pytest.mark.parametrize('world_frame', ['enu', 'ned'])
@pytest.mark.parametrize('axis', ['x', 'y', 'z'])
def test_the_pipeline_sees_the_sine(world_frame: str, axis: str) -> None:
    """The node's pipeline (identity orientation, gravity removed) recovers the sine."""
    plan = SweepPlan('3', 2.0, 1_000_000, 400, axis=axis, world_frame=world_frame)
    sf = plan.specific_force(0)
    # at rest the specific force is the gravity reaction: +g up (REP-145)
    up = 1.0 if world_frame == 'enu' else -1.0
    assert np.array_equal(sf[0], [0.0, 0.0, up * 9.80665])      # sin(0) = 0
    pipe = ImuPipeline(PipelineConfig(world_frame=world_frame))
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
    assert tr.mark_sent() == 0 and tr.mark_sent() == 1
    assert not tr.can_send()                     # window of 2 full
    assert not tr.receive(0, 0) and not tr.receive(1, 0)
    assert tr.receive(2, 0)                      # all three topics: complete
    assert tr.can_send() and tr.done_prefix == 1
    tr.receive(0, 0)
    assert tr.duplicates == 1
    tr.receive(0, 4)                             # not sent yet
    tr.receive(0, -1)                            # not of this frequency
    assert tr.stray == 2
    tr.mark_sent()                               # sample 2
    for j in range(3):
        tr.receive(j, 2)
    assert tr.done_prefix == 1                   # sample 1 still missing
    tr.receive(0, 1)
    assert tr.out_of_order == 1                  # 1 arrived after 2 on topic 0
    assert tr.lost == 1 and not tr.finished
    s = tr.summary()
    assert s == {'sent': 3, 'complete': 2, 'lost': 1, 'unsent': 2, 'out_of_order': 1,
                 'duplicates': 1, 'stray': 2}
    with pytest.raises(ConfigError, match='window must be an integer >= 1'):
        SampleTracker(5, 3, window=0)
