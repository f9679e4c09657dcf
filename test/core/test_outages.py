"""Outage windows, dropping the aiding inside them, and the outage scores (closed forms)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from double_integrator_ros.core.aiding.measurements import Kind, Measurements, SourceId
from double_integrator_ros.core.errors import ConfigError, InputError
from double_integrator_ros.core.evaluation.consistency import NORMAL_INSIDE_2SIGMA
from double_integrator_ros.core.evaluation.outages import (
    OutageSpec,
    OutageWindows,
    drop_in_windows,
    score_outages,
)

S = 1_000_000_000
T0 = 1_685_620_800 * S   # an epoch stamp, as the bags have


def test_parse_and_windows_of_the_example() -> None:
    spec = OutageSpec.parse('10:20:15')
    assert (spec.duration_s, spec.period_s, spec.start_s) == (10.0, 20.0, 15.0)
    w = spec.windows(T0, T0 + 60 * S)
    np.testing.assert_array_equal((w.ns - T0) // S, [[15, 25], [35, 45], [55, 65]])
    assert w.ns.dtype == np.int64
    np.testing.assert_array_equal(w.complete, [True, True, False])  # 55-65 s is cut
    assert OutageSpec.parse(spec.describe()) == spec


def test_start_defaults_to_the_period_and_windows_end_at_the_bag() -> None:
    w = OutageSpec.parse('5:30').windows(T0, T0 + 90 * S)
    np.testing.assert_array_equal((w.ns - T0) // S, [[30, 35], [60, 65]])  # 90 s: not listed
    assert w.complete.all()
    w = OutageSpec.parse('5:30').windows(T0, T0 + 64 * S)
    np.testing.assert_array_equal(w.complete, [True, False])
    assert len(OutageSpec.parse('5:30').windows(T0, T0 + 10 * S)) == 0
    # a window ending exactly at the last stamp is complete
    assert OutageSpec.parse('5:30').windows(T0, T0 + 35 * S).complete.tolist() == [True]


def test_period_equal_to_duration_is_back_to_back() -> None:
    w = OutageSpec.parse('2:2:0').windows(T0, T0 + 6 * S)
    np.testing.assert_array_equal((w.ns - T0) // S, [[0, 2], [2, 4], [4, 6]])


@pytest.mark.parametrize(('text', 'match'), [
    ('x:20', "outage spec 'x:20'.*could not convert"),
    ('10', "outage spec '10'.*two or three fields"),
    ('1:2:3:4', "outage spec '1:2:3:4'"),
    ('0:20', "outage spec '0:20'.*duration must be in"),
    ('-1:20', "outage spec '-1:20'.*duration"),
    ('10:5', "outage spec '10:5'.*period must be >= the duration"),
    ('10:20:-1', "outage spec '10:20:-1'.*start must be in"),
    ('nan:20', "outage spec 'nan:20'.*finite"),
])
def test_bad_specs_are_one_line_config_errors(text: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match) as err:
        OutageSpec.parse(text)
    assert '\n' not in str(err.value)


def test_window_checks() -> None:
    with pytest.raises(InputError, match='t_end_ns must be >= t0_ns'):
        OutageSpec(1.0, 2.0).windows(10, 5)
    with pytest.raises(InputError, match='outage window 1'):
        OutageWindows(np.array([[0, 10], [5, 20]]), np.array([True, True]))
    with pytest.raises(InputError, match='complete must have shape'):
        OutageWindows(np.array([[0, 10]]), np.array([True, False]))


def test_index_of_is_half_open() -> None:
    w = OutageWindows(np.array([[10, 20], [30, 40]]), np.array([True, True]))
    t = np.array([0, 10, 19, 20, 29, 30, 39, 40, 50])
    np.testing.assert_array_equal(w.index_of(t), [-1, 0, 0, -1, -1, 1, 1, -1, -1])
    empty = OutageWindows(np.zeros((0, 2), np.int64), np.zeros(0, bool))
    assert not empty.contains(t).any()


def test_drop_in_windows_uses_the_measurement_time() -> None:
    stamps = T0 + np.arange(0, 60) * S // 2        # 2 Hz for 30 s
    meas = Measurements.rows(stamps, SourceId.GNSS, Kind.POSITION, np.zeros((60, 3)), 1.0,
                             delay_s=1.0)           # measured 1 s before the stamp
    w = OutageSpec.parse('4:10:10').windows(T0, T0 + 30 * S)
    kept, dropped = drop_in_windows(meas, w)
    assert dropped == 16                             # 10-14 s and 20-24 s measured, 8 each
    assert len(kept) == 44
    assert not w.contains(kept.time_ns).any()
    # stamped inside the window but measured before it: kept
    assert np.any(w.contains(kept.stamp_ns))


def _run(n: int = 3001, dt_ns: int = 10_000_000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = T0 + np.arange(n) * dt_ns
    ts = (t - T0) * 1e-9
    p = np.stack([np.cos(ts), np.sin(ts), 0.1 * ts], axis=1)
    v = np.stack([-np.sin(ts), np.cos(ts), 0.1 + 0 * ts], axis=1)
    return t, p, v


def test_score_of_a_perfect_estimate_is_zero() -> None:
    t, p, v = _run()
    w = OutageSpec.parse('5:10').windows(int(t[0]), int(t[-1]))
    sc = score_outages(t, p, v, p, v, w)
    assert sc.count == 2                       # 10-15 and 20-25 s; 30 s starts at the end
    assert sc.end_drift_h_median_m == 0.0 and sc.end_drift_v_median_m == 0.0
    assert sc.aided_position_h_rms_m == 0.0 and sc.aided_velocity_h_rms_mps == 0.0
    assert sc.position_2sigma_fraction_outages is None
    out = sc.to_json()
    assert 'position_2sigma_fraction_outages' not in out
    json.dumps(out)


def test_end_drift_is_taken_at_the_last_sample_inside_each_window() -> None:
    t, p, v = _run()
    ts = (t - T0) * 1e-9
    w = OutageSpec.parse('5:10').windows(int(t[0]), int(t[-1]))
    est = p.copy()
    inside = w.index_of(t)
    k = inside >= 0
    # drift growing from the window start: 0.3 t_in in x, 0.4 t_in in y, -0.2 t_in in z
    t_in = ts - np.where(k, (w.ns[np.maximum(inside, 0), 0] - T0) * 1e-9, 0.0)
    est[k] += np.outer(t_in[k], [0.3, 0.4, -0.2])
    sc = score_outages(t, est, v, p, v, w)
    end = 4.99                                  # last 100 Hz sample before 15 s and 25 s
    assert sc.count == 2
    assert sc.end_drift_h_m == pytest.approx((0.5 * end, 0.5 * end), abs=1e-9)
    assert sc.end_drift_h_median_m == pytest.approx(0.5 * end, abs=1e-9)
    assert sc.end_drift_h_p95_m == pytest.approx(0.5 * end, abs=1e-9)
    assert sc.end_drift_v_median_m == pytest.approx(0.2 * end, abs=1e-9)
    assert sc.aided_position_h_rms_m == 0.0     # the errors are all inside the windows


def test_cut_windows_and_nan_estimates_are_not_scored() -> None:
    t, p, v = _run()
    w = OutageSpec.parse('5:10:8').windows(int(t[0]), int(t[-1]))   # 8-13, 18-23, 28-33
    assert w.complete.tolist() == [True, True, False]
    est = p.copy()
    est[w.index_of(t) == 1] = np.nan            # the baseline had nothing in window 1
    sc = score_outages(t, est, v, p, v, w)
    assert sc.count == 1
    assert math.isnan(score_outages(t, est, v, p, v, OutageWindows(
        np.zeros((0, 2), np.int64), np.zeros(0, bool))).end_drift_h_median_m)


def test_aided_rms_skips_the_settling_time_and_the_windows() -> None:
    t, p, v = _run()
    ts = (t - T0) * 1e-9
    w = OutageSpec.parse('5:10').windows(int(t[0]), int(t[-1]))
    est, vel = p.copy(), v.copy()
    est[ts < 5.0] += 100.0                      # the settling time: ignored
    est[w.contains(t)] += 50.0                  # the outages: not aided
    aided = (ts >= 5.0) & ~w.contains(t)
    est[aided, 0] += 0.3
    est[aided, 1] -= 0.4
    est[aided, 2] += 2.0
    vel[aided, 1] += 0.25
    sc = score_outages(t, est, vel, p, v, w, settle_s=5.0)
    assert sc.aided_position_h_rms_m == pytest.approx(0.5)
    assert sc.aided_position_v_rms_m == pytest.approx(2.0)
    assert sc.aided_velocity_h_rms_mps == pytest.approx(0.25)
    assert sc.aided_samples == int(np.count_nonzero(aided))


def test_two_sigma_fraction_of_a_consistent_variance() -> None:
    rng = np.random.default_rng(3)
    t = T0 + np.arange(200_001) * 10_000_000    # 2000 s
    p = np.zeros((t.size, 3))
    sigma = np.array([0.5, 1.0, 2.0])
    est = rng.standard_normal((t.size, 3)) * sigma
    w = OutageSpec.parse('50:100').windows(int(t[0]), int(t[-1]))
    sc = score_outages(t, est, p, p, p, w, position_variance_m2=np.tile(sigma ** 2,
                                                                         (t.size, 1)))
    frac = sc.position_2sigma_fraction_outages
    assert frac is not None and len(frac) == 3
    np.testing.assert_allclose(frac, NORMAL_INSIDE_2SIGMA, atol=0.005)
    assert sc.position_2sigma_fraction_outages_overall == pytest.approx(NORMAL_INSIDE_2SIGMA,
                                                                         abs=0.003)
    np.testing.assert_allclose(sc.position_nees_per_dof_outages, 1.0, atol=0.02)
    # an overconfident variance (sigma / 2): inside 2 sigma only P(|z| <= 1) = 68 %
    sc2 = score_outages(t, est, p, p, p, w, position_variance_m2=(sigma / 2) ** 2 + 0 * est)
    np.testing.assert_allclose(sc2.position_2sigma_fraction_outages, math.erf(1 / math.sqrt(2)),
                               atol=0.005)
    json.dumps(sc.to_json())
    assert sc.to_json()['position_2sigma_fraction_outages_overall'] == pytest.approx(
        sc.position_2sigma_fraction_outages_overall)


def test_score_input_checks() -> None:
    t, p, v = _run(11)
    w = OutageSpec.parse('0.02:0.05').windows(int(t[0]), int(t[-1]))
    with pytest.raises(InputError, match='position_m must have shape'):
        score_outages(t, p[:5], v, p, v, w)
    with pytest.raises(InputError, match='truth_position_m must be finite'):
        score_outages(t, p, v, p + np.nan, v, w)
    with pytest.raises(InputError, match='strictly increasing'):
        score_outages(t[::-1], p, v, p, v, w)
    with pytest.raises(InputError, match='position_variance_m2 must have shape'):
        score_outages(t, p, v, p, v, w, position_variance_m2=np.ones(3))
    with pytest.raises(ConfigError, match='settle_s'):
        score_outages(t, p, v, p, v, w, settle_s=-1.0)
