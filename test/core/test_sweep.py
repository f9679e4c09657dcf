"""Frequency sweep: grid parsing, sine fits, batched sweep vs eq. 12, paper procedure, laws."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from double_integrator_ros.core import ConfigError, InputError, IntegratorParams, kernels
from double_integrator_ros.core.analysis import analytic as an
from double_integrator_ros.core.analysis.sweep import (
    CSV_COLUMNS,
    LanePlan,
    SweepOptions,
    fit_records,
    fit_sine,
    homogeneity_scale,
    homogeneous_frequency,
    parse_freq_grid,
    resolve_start,
    run_sweep,
    settle_samples,
    wrap_deg,
)

LIN = IntegratorParams.from_R(5, alpha3=1.0)
NL = IntegratorParams.from_R(3, alpha3=0.3)
PAPER_GRID = '0.1:0.5:100'


# -- grid ---------------------------------------------------------------------------------
def test_paper_grid_is_matlab_colon() -> None:
    f = parse_freq_grid(PAPER_GRID)
    assert f.size == 200
    assert f[0] == 0.1
    assert f[-1] == pytest.approx(99.6)
    np.testing.assert_allclose(np.diff(f), 0.5)


@pytest.mark.parametrize(('spec', 'expected'), [
    ('1:1:3', [1.0, 2.0, 3.0]),              # stop included when hit
    ('0.1:0.1:0.3', [0.1, 0.2, 0.3]),        # ... also within rounding
    ('1, 2,5', [1.0, 2.0, 5.0]),
    ('2.5', [2.5]),
    (3.0, [3.0]),
    ([1, 10, 100], [1.0, 10.0, 100.0]),
])
def test_grid_forms(spec: object, expected: list[float]) -> None:
    np.testing.assert_allclose(parse_freq_grid(spec), expected)


@pytest.mark.parametrize(('spec', 'match'), [
    ('1:0:5', 'step must be > 0'),
    ('5:1:1', 'empty grid'),
    ('abc', "'abc'"),
    ('0,1', 'got 0.0'),
    ([], 'non-empty'),
    ('1,nan', 'nan'),
])
def test_grid_errors(spec: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_freq_grid(spec)


# -- fit_sine -------------------------------------------------------------------------------
def _harmonic_signal(t: np.ndarray, f: float) -> np.ndarray:
    th = 2 * np.pi * f * t
    return 0.3 + 2.0 * np.sin(th - 0.7) + 0.2 * np.sin(3 * th + 0.1) + 0.1 * np.cos(5 * th)


def test_steady_fit_recovers_gain_phase_thd() -> None:
    t = np.arange(5000) * 1e-3
    fit = fit_sine(t, _harmonic_signal(t, 4.0), 4.0, 0.5)
    assert fit.gain_db == pytest.approx(20 * np.log10(2.0 / 0.5), abs=1e-9)
    assert fit.phase_deg == pytest.approx(np.degrees(-0.7), abs=1e-9)
    assert fit.offset == pytest.approx(0.3, abs=1e-9)
    assert fit.thd == pytest.approx(np.hypot(0.2, 0.1) / 2.0, abs=1e-9)
    np.testing.assert_allclose(fit.harmonic_amp, [2.0, 0.0, 0.2, 0.0, 0.1], atol=1e-9)
    assert fit.r2 == pytest.approx(1.0, abs=1e-12)
    assert fit.resid_rms < 1e-10
    assert int(fit.harmonics_used) == 5


def test_fit_is_vectorised_and_nonuniform_times_work() -> None:
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 8000))
    f = np.array([[1.0, 2.0, 7.0], [3.0, 11.0, 13.0]])
    phase = np.array([[0.1, -2.0, 3.0], [1.0, -0.5, 2.9]])
    y = 0.5 * np.sin(2 * np.pi * f[..., None] * t + phase[..., None])
    fit = fit_sine(t, y, f, 2.0)
    assert fit.gain_db.shape == (2, 3)
    np.testing.assert_allclose(fit.gain_db, 20 * np.log10(0.25), atol=1e-9)
    np.testing.assert_allclose(fit.phase_deg, np.degrees(phase), atol=1e-7)
    # a trailing signal axis (S = 2) shares the lane's frequency
    ys = np.stack([y, -y], axis=-1)
    fs = fit_sine(t, ys, f, 2.0, signal_axis=True)
    assert fs.phase_deg.shape == (2, 3, 2)
    np.testing.assert_allclose(fs.phase_deg[..., 0], np.degrees(phase), atol=1e-7)
    np.testing.assert_allclose(wrap_deg(fs.phase_deg[..., 1] - 180.0), np.degrees(phase),
                               atol=1e-7)


def test_paper_fit_uses_atan2_beyond_90_degrees() -> None:
    # x1-like output: -cos-like, phase near -180; arctan(c2/c1) would fold it to near 0
    t = np.arange(50000) * 1e-3
    y = 0.01 * np.sin(2 * np.pi * 1.1 * t - np.radians(170.0))
    fit = fit_sine(t, y, 1.1, 1.0, estimator='paper')
    assert fit.phase_deg == pytest.approx(-170.0, abs=1e-6)
    c2_over_c1 = np.tan(np.radians(-170.0))
    assert np.degrees(np.arctan(c2_over_c1)) == pytest.approx(10.0)
    assert np.isnan(fit.thd)
    assert fit.gain_db == pytest.approx(-40.0, abs=1e-9)


def test_steady_trend_regressor_absorbs_a_drift() -> None:
    t = np.arange(20000) * 1e-3
    y = np.sin(2 * np.pi * 2.0 * t + 0.4) + 0.05 * t
    plain = fit_sine(t, y, 2.0, 1.0)
    drift = fit_sine(t, y, 2.0, 1.0, trend=True)
    assert drift.phase_deg == pytest.approx(np.degrees(0.4), abs=1e-8)
    assert drift.r2 == pytest.approx(1.0, abs=1e-12)
    assert plain.r2 < drift.r2


def test_settle_and_whole_periods_window() -> None:
    t = np.arange(10000) * 1e-3
    y = np.sin(2 * np.pi * 3.3 * t)
    y[:2000] += 5.0 * np.exp(-t[:2000])          # a transient in the first 2 s
    fit = fit_sine(t, y, 3.3, 1.0, settle_s=2.0)
    assert fit.gain_db == pytest.approx(0.0, abs=1e-9)
    periods = fit.n_fit * 1e-3 * 3.3
    assert periods == pytest.approx(round(float(periods)), abs=3.3e-3)
    assert fit.n_fit <= 8000


def test_fit_warnings_and_errors() -> None:
    t = np.arange(1000) * 1e-3
    y = np.sin(2 * np.pi * 5 * t)
    with pytest.warns(RuntimeWarning, match='Nyquist'):
        fit_sine(t, y, 600.0, 1.0)
    with pytest.warns(RuntimeWarning, match='shorter than one period'):
        fit_sine(t, y, 0.5, 1.0)
    with pytest.raises(ConfigError, match="'kalman'"):
        fit_sine(t, y, 5.0, 1.0, estimator='kalman')
    with pytest.raises(ConfigError, match='harmonics'):
        fit_sine(t, y, 5.0, 1.0, harmonics=0)
    with pytest.raises(ConfigError, match='amplitude'):
        fit_sine(t, y, 5.0, -1.0)
    with pytest.raises(ConfigError, match='freq_hz'):
        fit_sine(t, y, 0.0, 1.0)
    with pytest.raises(InputError, match='1000 samples'):
        fit_sine(t, y[:-1], 5.0, 1.0)
    with pytest.raises(InputError, match='strictly increasing'):
        fit_sine(t[::-1], y, 5.0, 1.0)
    bad = y.copy()
    bad[3] = np.nan
    with pytest.raises(InputError, match='finite'):
        fit_sine(t, bad, 5.0, 1.0)
    with pytest.raises(ConfigError, match='settle_s'):
        fit_sine(t, y, 5.0, 1.0, settle_s=5.0)


# -- sweep: linear case against eq. 12 -------------------------------------------------------
@pytest.mark.parametrize(('method', 'max_step', 'rs'), [
    ('implicit', 1e-3, (5.0, 3.0)), ('euler', 1e-3, (5.0,)), ('exact', 1e-3, (4.0,)),
    ('implicit', 2.5e-4, (3.0,))])
def test_linear_steady_sweep_matches_discrete_eq12(method: str, max_step: float,
                                                   rs: tuple[float, ...]) -> None:
    plist = [IntegratorParams.from_R(r, alpha3=1.0) for r in rs]
    res = run_sweep(plist, [1.0], PAPER_GRID, method=method, max_step=max_step)
    assert res.gain_db.shape == (len(rs), 1, 200, 3)
    assert np.abs(res.gain_db - res.analytic_gain_db).max() < 0.05
    assert np.abs(wrap_deg(res.phase_deg - res.analytic_phase_deg)).max() < 0.5
    # in fact to numerical precision: the start is the exact periodic state
    assert np.abs(res.gain_db - res.analytic_gain_db).max() < 1e-6
    assert np.nanmax(res.thd) < 1e-8                       # linear: no harmonics
    assert res.r2.min() > 1.0 - 1e-12
    assert np.nanmax(np.abs(res.transient_db)) < 1e-6
    assert res.start == ('periodic',) * len(rs)


def test_relative_columns_compare_with_ideal_operators() -> None:
    res = run_sweep(LIN, [1.0], [5.0, 20.0], method='exact')
    h = an.discrete_response(LIN, res.freq_hz, res.dt_s, 'exact')
    rel = h / an.ideal_response(res.freq_hz)
    g, ph = an.gain_phase(rel)
    np.testing.assert_allclose(res.gain_rel_db[0, 0], g, atol=1e-7)
    np.testing.assert_allclose(res.phase_rel_deg[0, 0], ph, atol=1e-6)


# -- the paper's procedure -------------------------------------------------------------------
def _paper_prediction(params: IntegratorParams, f: float, n: int, dt: float) -> np.ndarray:
    """Zero-state response of the euler recursion in closed form: x_k = xss_k - Phi^k xss_0."""
    phi, _, _ = an.discrete_matrices(params, dt, 'euler', dt)
    t = np.arange(n) * dt
    xss = an.sine_response(params, t, f, 1.0, dt, 'euler', dt)
    e = np.empty((n, 3))
    e[0] = -xss[0]
    for k in range(1, n):
        e[k] = phi @ e[k - 1]
    return xss + e


def test_paper_procedure_is_deterministic_and_predicted() -> None:
    kw = {'method': 'euler', 'max_step': 1e-3, 'estimator': 'paper'}
    freqs = [0.1, 5.1, 50.1]
    a = run_sweep(LIN, [1.0], freqs, **kw)
    b = run_sweep(LIN, [1.0], freqs, **kw)
    np.testing.assert_array_equal(a.gain_db, b.gain_db)
    np.testing.assert_array_equal(a.phase_deg, b.phase_deg)
    assert a.start == ('zero',)
    t = np.arange(50000) * 1e-3
    for j, f in enumerate(freqs):
        pred = fit_sine(t, _paper_prediction(LIN, f, 50000, 1e-3), f, 1.0, estimator='paper',
                        signal_axis=True)
        np.testing.assert_allclose(a.gain_db[0, 0, j], pred.gain_db, atol=1e-6)
        np.testing.assert_allclose(a.phase_deg[0, 0, j], pred.phase_deg, atol=1e-5)


def test_paper_window_error_on_x1_in_the_linear_case() -> None:
    # The slow mode (0.14 rad/s, zeta 0.014, decay ~500 s) is still ringing in the paper's
    # 50 s window, and x1 from zero state carries the ramp of the non-zero-mean integral:
    # the paper's x1 gain is off by well over 1 dB at every frequency, x3 is not.
    freqs = [0.1, 5.1, 20.1]
    paper = run_sweep(LIN, [1.0], freqs, method='euler', max_step=1e-3, estimator='paper')
    steady = run_sweep(LIN, [1.0], freqs, method='euler', max_step=1e-3)
    err_paper = paper.gain_db - paper.analytic_gain_db
    err_steady = steady.gain_db - steady.analytic_gain_db
    assert np.all(err_paper[0, 0, :, 0] > 1.0)                  # x1: > 1 dB too high
    assert np.all(np.abs(err_steady) < 1e-6)
    assert np.all(np.abs(err_paper[0, 0, 1:, 2]) < 1e-3)        # x3 fine above 1 Hz
    assert np.abs(err_paper[0, 0, 0, 0]) == pytest.approx(1.52, abs=0.05)


# -- nonlinear case --------------------------------------------------------------------------
def test_thd_detects_harmonics_of_the_nonlinear_integrator() -> None:
    res = run_sweep([NL, IntegratorParams.from_R(3, alpha3=1.0)], [1.0], [20.0],
                    n_samples=20000)
    thd_nl = res.thd[0, 0, 0]
    assert thd_nl[2] > 0.03              # x3: several percent of distortion
    assert np.all(thd_nl > 1e-3)
    assert np.all(res.thd[1] < 1e-8)     # linear: none
    assert res.start == ('ideal', 'periodic')
    assert np.all(res.r2[0, 0, 0, 1:] > 0.5)


def test_homogeneity_law_exact_for_the_scaled_discretisation() -> None:
    # eq. 1 with eps, k fixed: a -> lam a, x3 -> lam x3, x2 -> lam/mu x2, x1 -> lam/mu^2 x1,
    # t -> t/mu is a symmetry iff mu = lam^(alpha3 - 1) (and eq. 3's alpha1, alpha2 make the
    # x1, x2 terms scale like the x3 term).  Backward Euler with h -> h/mu inherits it.
    lam = 5.0
    mu = lam ** (NL.alpha3 - 1.0)
    f = np.array([3.0, 10.0])
    base = run_sweep(NL, [1.0], f, n_samples=20000)
    scaled = run_sweep(NL, [lam], f * mu, n_samples=20000, dt_s=1e-3 / mu,
                       max_step=1e-3 / mu)
    np.testing.assert_allclose(scaled.gain_rel_db, base.gain_rel_db, atol=1e-8)
    np.testing.assert_allclose(wrap_deg(scaled.phase_rel_deg - base.phase_rel_deg), 0.0,
                               atol=1e-7)


def test_homogeneity_law_of_the_converged_response() -> None:
    # Same 1 kHz sampling, converged substeps: the normalised response depends on
    # w A^(1 - alpha3) only, within the fit's accuracy (x1 chatters: R^2 < 1).
    lam = 5.0
    mu = homogeneity_scale(NL.alpha3, lam)
    f = np.array([10.0, 20.0])
    np.testing.assert_allclose(homogeneous_frequency(f * mu, lam, NL.alpha3),
                               homogeneous_frequency(f, 1.0, NL.alpha3))
    kw = {'n_samples': 20000, 'max_step': 1e-4}
    base = run_sweep(NL, [1.0], f, **kw)
    scaled = run_sweep(NL, [lam], f * mu, **kw)
    unscaled = run_sweep(NL, [lam], f, **kw)
    dg = np.abs(scaled.gain_rel_db - base.gain_rel_db)
    dp = np.abs(wrap_deg(scaled.phase_rel_deg - base.phase_rel_deg))
    assert dg.max() < 0.1
    assert dp.max() < 1.5
    assert np.abs(unscaled.gain_rel_db - base.gain_rel_db)[..., 1:].min() > 3.0


# -- result object, chunking, csv ------------------------------------------------------------
def test_chunking_does_not_change_results() -> None:
    kw = {'n_samples': 4000}
    a = run_sweep([LIN, NL], [1.0, 0.5], [1.0, 9.0, 30.0], **kw)
    b = run_sweep([LIN, NL], [1.0, 0.5], [1.0, 9.0, 30.0], max_chunk_mb=0.1, **kw)
    np.testing.assert_array_equal(a.gain_db, b.gain_db)
    np.testing.assert_array_equal(a.phase_deg, b.phase_deg)


def test_result_selection_and_rows() -> None:
    res = run_sweep([LIN, NL], [1.0, 2.0], [1.0, 4.0], n_samples=4000)
    assert res.index(alpha3=0.3) == 1
    assert res.index(R=5.0) == 0
    with pytest.raises(ConfigError, match='2 parameter sets'):
        res.index(k1=0.1)
    c = res.curve(NL, 2.0, 'x2')
    np.testing.assert_array_equal(c.gain_db, res.gain_db[1, 1, :, 1])
    assert res.curve(1, 1, 'x2').amplitude == 2.0
    assert np.all(np.isnan(c.analytic_gain_db))
    assert np.all(np.isfinite(res.curve(0, 0, 'x1').eq12_gain_db))
    with pytest.raises(ConfigError, match="'x4'"):
        res.curve(0, 0, 'x4')
    with pytest.raises(ConfigError, match='amplitude 3.0'):
        res.curve(0, 3.0, 'x1')
    rows = res.to_rows()
    assert len(rows) == 2 * 2 * 2 * 3
    assert all(tuple(r) == CSV_COLUMNS for r in rows)
    assert CSV_COLUMNS[:12] == ('alpha3', 'epsilon', 'amplitude', 'k1', 'k2', 'k3', 'method',
                                'estimator', 'freq_hz', 'signal', 'gain_db', 'phase_deg')
    # order: parameter set, amplitude, frequency, signal
    r = rows[1 * 12 + 1 * 6 + 1 * 3 + 1]
    assert (r['alpha3'], r['amplitude'], r['freq_hz'], r['signal']) == (0.3, 2.0, 4.0, 'x2')
    assert r['gain_db'] == res.gain_db[1, 1, 1, 1]
    assert r['phase_rel_deg'] == res.phase_rel_deg[1, 1, 1, 1]
    assert r['start'] == 'ideal' and rows[0]['start'] == 'periodic'


def test_options_object_and_keywords_are_one_setting() -> None:
    opt = SweepOptions(n_samples=3000, method='euler', max_step=5e-4, estimator='paper')
    a = run_sweep(NL, [1.0], [2.0, 7.0], opt)
    b = run_sweep(NL, [1.0], [2.0, 7.0], n_samples=3000, method='euler', max_step=5e-4,
                  estimator='paper')
    c = run_sweep(NL, [1.0], [2.0, 7.0], dataclasses.replace(opt, n_samples=16),
                  n_samples=3000)
    for other in (b, c):
        np.testing.assert_array_equal(a.gain_db, other.gain_db)
        np.testing.assert_array_equal(a.phase_deg, other.phase_deg)
    with pytest.raises(TypeError, match='samples'):
        run_sweep(NL, [1.0], [2.0], samples=3000)


def test_start_and_settle_defaults() -> None:
    assert resolve_start(NL, 'steady', None) == 'ideal'
    assert resolve_start(LIN, 'steady', None) == 'periodic'
    assert resolve_start(NL, 'paper', None) == 'zero'
    assert resolve_start(LIN, 'paper', 'ideal') == 'ideal'
    with pytest.raises(ConfigError, match="start 'periodic' needs a linear"):
        resolve_start(NL, 'steady', 'periodic')
    opt = SweepOptions(n_samples=1001)
    assert settle_samples('periodic', opt) == 0
    assert settle_samples('ideal', opt) == 500            # round(0.5 * 1001), half to even
    assert settle_samples('zero', SweepOptions(n_samples=1000, settle_fraction=0.3)) == 300
    assert settle_samples('zero', SweepOptions(estimator='paper', settle_fraction=0.3)) == 0


def test_lane_plan_layout_and_start_states() -> None:
    lp = LanePlan.build([LIN, NL], [1.0, 2.0], [1.0, 4.0, 9.0], SweepOptions(n_samples=400))
    assert lp.shape == (2, 2, 3) and lp.n_lanes == 12 and lp.start == ('periodic', 'ideal')
    assert list(lp.lane_param) == [0] * 6 + [1] * 6
    assert list(lp.lane_amp[:6]) == [1.0] * 3 + [2.0] * 3
    assert list(lp.lane_freq[:6]) == [1.0, 4.0, 9.0] * 2
    assert list(lp.settle) == [0] * 6 + [200] * 6
    # nonlinear: the ideal integrals (0, -A/w, 0); linear: the periodic state
    w = 2.0 * np.pi * lp.lane_freq[6:]
    np.testing.assert_array_equal(lp.x0[6:, 1], -lp.lane_amp[6:] / w)
    assert np.all(lp.x0[6:, [0, 2]] == 0.0)
    want = an.periodic_state(LIN, lp.lane_freq[:6], lp.lane_amp[:6], 1e-3)
    np.testing.assert_array_equal(lp.x0[:6], want)
    np.testing.assert_array_equal(lp.times_s, np.arange(400) * 1e-3)


def test_fit_records_of_the_simulated_lanes_is_the_sweep() -> None:
    lp = LanePlan.build(NL, [1.0], [3.0, 11.0], SweepOptions(n_samples=2000))
    out = np.empty((lp.n_lanes, 2000, 3))
    a = np.sin(2.0 * np.pi * lp.lane_freq[:, None] * lp.times_s[None, :])
    kernels.run_lanes(lp.table, lp.lane_param, np.full(2000, 1e-3), a, lp.x0,
                      lp.method_code, 1e-3, out)
    got = fit_records(lp, out)
    want = run_sweep(NL, [1.0], [3.0, 11.0], lp.options)
    np.testing.assert_array_equal(got.gain_db, want.gain_db)
    np.testing.assert_array_equal(got.transient_deg, want.transient_deg)
    part = fit_records(lp, out, valid=[False, True])
    assert np.all(np.isnan(part.gain_db[0, 0, 0])) and np.all(part.n_fit[0, 0, 0] == 0)
    np.testing.assert_array_equal(part.gain_db[0, 0, 1], want.gain_db[0, 0, 1])
    with pytest.raises(ConfigError, match=r'records must have shape \(2, 2000, 3\)'):
        fit_records(lp, out[:, :10])


def test_sweep_errors() -> None:
    with pytest.raises(ConfigError, match="'rk4'"):
        run_sweep(LIN, [1.0], [1.0], method='rk4')
    with pytest.raises(ConfigError, match='alpha3=0.3'):
        run_sweep(NL, [1.0], [1.0], method='exact')
    with pytest.raises(ConfigError, match="start 'periodic'"):
        run_sweep(NL, [1.0], [1.0], start='periodic')
    with pytest.raises(ConfigError, match='amplitudes'):
        run_sweep(LIN, [0.0], [1.0])
    with pytest.raises(ConfigError, match='n_samples'):
        run_sweep(LIN, [1.0], [1.0], n_samples=3)
    with pytest.raises(ConfigError, match='settle_fraction'):
        run_sweep(LIN, [1.0], [1.0], settle_fraction=1.0)
    with pytest.raises(ConfigError, match='none'):
        run_sweep([], [1.0], [1.0])
    with pytest.raises(ConfigError, match="start must be one of zero, periodic, ideal"):
        SweepOptions(start='rest')
    with pytest.raises(ConfigError, match='dt_s must be finite'):
        SweepOptions(dt_s=0.0)
    with pytest.raises(ConfigError, match='harmonics'):
        SweepOptions(harmonics=0)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        with pytest.raises(RuntimeWarning, match='Nyquist'):
            run_sweep(LIN, [1.0], [600.0], n_samples=100)
