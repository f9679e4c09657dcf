from __future__ import annotations

import math

import numpy as np
import pytest

from double_integrator_ros.core.errors import ConfigError, InputError
from double_integrator_ros.core.evaluation import baselines as B
from double_integrator_ros.core.evaluation import metrics as M


def _truth_sine(t: np.ndarray, f_hz: float = 0.5, amp: float = 1.0) -> M.TruthArrays:
    w = 2 * math.pi * f_hz
    p = np.zeros((t.size, 3))
    v = np.zeros((t.size, 3))
    p[:, 0] = amp * np.sin(w * t)
    v[:, 0] = amp * w * np.cos(w * t)
    return M.TruthArrays(t, p, v)


def test_bandpass_errors_perfect_and_zero_estimate() -> None:
    t = np.arange(0.0, 60.0, 0.01)
    tr = _truth_sine(t, f_hz=0.5)
    band = M.Band(0.1, 2.0)
    perfect = M.bandpass_errors(t, tr.position_m, tr.velocity_mps, tr, band)
    assert perfect['velocity_rms_mps'] < 1e-9 and perfect['position_rms_m'] < 1e-9
    zero = M.bandpass_errors(t, 0 * tr.position_m, 0 * tr.velocity_mps, tr, band)
    assert zero['velocity_rel'] == pytest.approx(1.0)
    assert zero['position_rel'] == pytest.approx(1.0)
    # a constant offset and a linear drift lie outside the band: ignored
    drift = tr.position_m.copy()
    drift[:, 1] += 3.0 + 0.01 * t
    off = M.bandpass_errors(t, drift, tr.velocity_mps, tr, band)
    assert off['position_rms_m'] < 0.02


def test_bandpass_errors_truth_at_lower_rate() -> None:
    t_est = np.arange(0.0, 60.0, 1 / 120)
    t_gt = np.arange(0.3, 59.0, 0.1)
    est = _truth_sine(t_est, 0.4)
    gt = _truth_sine(t_gt, 0.4)
    out = M.bandpass_errors(t_est, est.position_m, est.velocity_mps, gt, M.Band(0.1, 2.0))
    assert out['velocity_rel'] < 0.02 and out['position_rel'] < 0.02


def test_bandpass_errors_bad_band() -> None:
    t = np.arange(0.0, 30.0, 0.1)
    tr = _truth_sine(t)
    with pytest.raises(ConfigError, match='Nyquist'):
        M.bandpass_errors(t, tr.position_m, tr.velocity_mps, tr, M.Band(0.1, 6.0))
    with pytest.raises(ConfigError, match='lo_hz=2.0'):
        M.Band(2.0, 1.0)


def test_dead_reckoning_naive_exact_on_exact_acceleration() -> None:
    t = np.arange(0.0, 30.0, 0.001)
    tr = _truth_sine(t, 0.2)
    a = np.zeros((t.size, 3))
    a[:, 0] = -(2 * math.pi * 0.2) ** 2 * np.sin(2 * math.pi * 0.2 * t)
    bias = a.copy()
    bias[:, 2] += 0.1

    def naive(ts, aa, p0, v0):
        return B.naive_integration(ts, aa, p0, v0)

    out = M.dead_reckoning_errors(t, a, tr, {'naive': naive}, horizons_s=(5, 10, 20),
                                  step_s=2.0)
    row = out['naive'][0]
    assert row['h5_windows'] == 13 and row['h20_windows'] == 5
    assert row['h20_position_median_m'] < 1e-4
    biased = M.dead_reckoning_errors(t, bias, tr, {'naive': naive}, horizons_s=(5, 10),
                                     step_s=2.0)['naive'][0]
    assert biased['h5_position_median_m'] == pytest.approx(0.5 * 0.1 * 25, rel=1e-3)
    assert biased['h10_velocity_median_mps'] == pytest.approx(1.0, rel=1e-3)


def test_dead_reckoning_batch_variants_and_short_data() -> None:
    t = np.arange(0.0, 8.0, 0.01)
    tr = _truth_sine(t, 0.5)
    a = np.zeros((t.size, 3))

    def two(ts, aa, p0, v0):
        p, v = B.naive_integration(ts, aa, p0, v0)
        return np.stack([p, p + 1.0]), np.stack([v, v])

    out = M.dead_reckoning_errors(t, a, tr, {'two': two}, horizons_s=(5, 20))
    rows = out['two']
    assert len(rows) == 2
    assert rows[0]['h20_windows'] == 0 and 'h20_position_median_m' not in rows[0]
    assert rows[0]['h5_windows'] == 2
    assert rows[1]['h5_position_median_m'] > rows[0]['h5_position_median_m']
    with pytest.raises(ConfigError, match='horizons_s'):
        M.dead_reckoning_errors(t, a, tr, {'two': two}, horizons_s=(-1,))
    # shorter than every horizon: still one (empty) row per batch member (was one row in
    # all, and evaluate() then failed with an IndexError on a 3 s bag)
    short = M.dead_reckoning_errors(t[:300], a[:300], tr, {'two': two}, horizons_s=(5, 20))
    assert [r['h5_windows'] for r in short['two']] == [0.0, 0.0]


def test_boundedness_bias_vs_bounded() -> None:
    t = np.arange(0.0, 100.0, 0.01)
    p = np.zeros((t.size, 3))
    v = np.zeros((t.size, 3))
    p[:, 0] = 0.5 * 0.1 * t ** 2
    v[:, 0] = 0.1 * t
    out = M.boundedness(t, p, v)
    assert out['position_growth'] == pytest.approx(4.0, rel=1e-3)
    assert out['velocity_growth'] == pytest.approx(2.0, rel=1e-3)
    s = np.sin(t)[:, None] * np.ones(3)
    assert M.boundedness(t, s, s)['position_growth'] == pytest.approx(1.0, rel=1e-3)


def test_full_run_errors_and_best_per_metric() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    tr = _truth_sine(t)
    out = M.full_run_errors(t, tr.position_m + [0, 0, 2.0], tr.velocity_mps, tr)
    assert out['position_rms_m'] == pytest.approx(2.0)
    assert out['velocity_rms_mps'] == pytest.approx(0.0, abs=1e-12)
    rows = [{'a': 3.0, 'b': 1.0}, {'a': 1.0, 'b': float('nan')}, {'b': 0.5}]
    assert M.best_per_metric(rows, ['a', 'b', 'c']) == {'a': 1, 'b': 2}


def test_input_validation() -> None:
    t = np.array([0.0, 1.0, 1.0])
    tr = _truth_sine(np.arange(3.0))
    with pytest.raises(InputError, match=r't\[2\]'):
        M.full_run_errors(t, np.zeros((3, 3)), np.zeros((3, 3)), tr)
    with pytest.raises(InputError, match='shape'):
        M.boundedness(np.arange(3.0), np.zeros((4, 3)), np.zeros((3, 3)))
    bad = np.zeros((3, 3))
    bad[1, 1] = np.nan
    with pytest.raises(InputError, match='finite'):
        M.TruthArrays(np.arange(3.0), bad, np.zeros((3, 3)))
