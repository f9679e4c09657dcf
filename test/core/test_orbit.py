"""The orbit estimator: its period map, shooting, refinement and independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest

from double_integrator_ros.core import ConfigError, IntegratorParams, kernels, simulate
from double_integrator_ros.core.analysis import analytic
from double_integrator_ros.core.analysis.sweep import (
    ORBIT_COLUMNS,
    OrbitOptions,
    homogeneity_scale,
    orbit_sweep,
    radau_orbit,
    wrap_deg,
)
from double_integrator_ros.core.params import params_table

NL3 = IntegratorParams.from_R(3, alpha3=0.3)
NL5 = IntegratorParams.from_R(5, alpha3=0.5)
LIN = IntegratorParams.from_R(4, alpha3=1.0)
#: The goal of the converged curves (0.01 dB / 0.1 deg of the orbit) and the estimator's own
#: refinement tolerance (0.001 dB / 0.01 deg).
GOAL_DB, GOAL_DEG = 0.01, 0.1


def _period(p: IntegratorParams, freq: float, n: int, x0: np.ndarray, amp: float = 1.0):
    """One call of the kernel for a single lane."""
    x_end = np.empty((1, 3))
    mono = np.empty((1, 3, 3))
    sums = np.empty((1, 3, 12))
    dfund = np.empty((1, 3, 3, 2))
    kernels.period_lanes(params_table([p]), np.zeros(1, np.int64), np.array([0, 1]),
                         np.zeros(1, np.int64), np.array([n]), np.array([amp]),
                         np.array(x0, dtype=np.float64).reshape(1, 3), np.array([freq]), 5,
                         x_end, mono, sums, dfund)
    return x_end[0], mono[0], sums[0], dfund[0]


@pytest.mark.parametrize('p', [NL3, NL5, LIN])
def test_period_map_is_the_implicit_simulation(p: IntegratorParams) -> None:
    # h = 2^-10 s is exact, so simulate's sample intervals are the kernel's step
    n, freq = 64, 1024.0 / 64
    x0 = np.array([1e-4, -0.01, 0.02])
    a = np.array([math.sin(2.0 * math.pi * (k % n) / n) for k in range(n + 1)])
    tr = simulate(p, np.arange(n + 1) * 2.0 ** -10, a, method='implicit', max_step=2.0 ** -10,
                  x0=x0)
    x_end, _, sums, _ = _period(p, freq, n, x0)
    np.testing.assert_array_equal(x_end, [tr.x1[-1], tr.x2[-1], tr.x3[-1]])
    rec = np.stack([tr.x1[:n], tr.x2[:n], tr.x3[:n]], axis=1)
    k = np.arange(n)
    np.testing.assert_allclose(sums[:, 0], rec.mean(axis=0), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(sums[:, 1], (rec ** 2).mean(axis=0), rtol=1e-12)
    for m in range(1, 6):
        s = 2.0 / n * rec.T @ np.sin(2.0 * np.pi * m * k / n)
        c = 2.0 / n * rec.T @ np.cos(2.0 * np.pi * m * k / n)
        np.testing.assert_allclose(sums[:, 2 * m], s, rtol=1e-9, atol=1e-14)
        np.testing.assert_allclose(sums[:, 2 * m + 1], c, rtol=1e-9, atol=1e-14)


@pytest.mark.parametrize(('p', 'rel_step'), [(NL5, 1e-6), (LIN, 1e-4)])
def test_tangent_is_the_derivative_of_the_period_map(p: IntegratorParams,
                                                     rel_step: float) -> None:
    # central differences: small steps on the non-smooth map, larger on the linear one
    # (whose differences are exact but for rounding)
    freq, n = 2.0, 256
    w = 2.0 * np.pi * freq
    scale = np.array([1.0 / w ** 2, 1.0 / w, 1.0])
    x0 = analytic.periodic_state(LIN, freq, 1.0, 1.0 / (freq * n), 'implicit', 1.0 / (freq * n))
    _, mono, _, dfund = _period(p, freq, n, x0)
    for i in range(3):
        dx = np.zeros(3)
        dx[i] = rel_step * scale[i]
        hi = _period(p, freq, n, x0 + dx)
        lo = _period(p, freq, n, x0 - dx)
        col = (hi[0] - lo[0]) / (2.0 * dx[i])
        np.testing.assert_allclose(mono[:, i], col, rtol=1e-4,
                                   atol=1e-5 * np.max(np.abs(col)))
        dsin = (hi[2][:, 2] - lo[2][:, 2]) / (2.0 * dx[i])
        np.testing.assert_allclose(dfund[:, i, 0], dsin, rtol=1e-4,
                                   atol=1e-5 * np.max(np.abs(dsin)))


def test_linear_orbit_is_eq12() -> None:
    # alpha3 = 1: the closed form eq. 12; the nonlinear code path at alpha3 = 1 - 1e-9
    # (powers, Halley solver, tangent slopes) has the same limit
    freqs = np.array([0.1, 0.5, 2.0, 10.0, 31.6, 99.6])
    near = IntegratorParams.from_R(4, alpha3=1.0 - 1e-9)
    r = orbit_sweep([LIN, near], [1.0], freqs)
    g, ph = analytic.gain_phase(analytic.continuous_response(LIN, freqs))
    assert np.all(r.converged)
    assert np.abs(r.gain_db[:, 0] - g).max() < 1e-3
    assert np.abs(wrap_deg(r.phase_deg[:, 0] - ph)).max() < 1e-2
    np.testing.assert_array_equal(r.eq12_gain_db[0, 0], g)
    assert np.all(np.isnan(r.eq12_gain_db[1]))
    # a linear set starts at every level from its exact periodic state: one period each
    levels = np.log2(r.samples_per_period[0] / r.options.samples0) + 1
    np.testing.assert_array_equal(r.periods[0], levels)
    assert np.all(r.floquet_max < 1.0)


def test_orbit_matches_radau_shooting() -> None:
    # independent: eq. 1 in plain Python, scipy's Radau at rtol 1e-8, its own shooting
    freqs = [10.0, 31.6]
    r = orbit_sweep(NL5, [1.0], freqs)
    for j, f in enumerate(freqs):
        ref = radau_orbit(NL5, f)
        dg = r.gain_db[0, 0, j] - ref.gain_db
        dp = wrap_deg(r.phase_deg[0, 0, j] - ref.phase_deg)
        assert np.abs(dg).max() < 0.1 * GOAL_DB, (f, dg)
        assert np.abs(dp).max() < 0.1 * GOAL_DEG, (f, dp)
        assert r.floquet_max[0, 0, j] == pytest.approx(ref.floquet_max, abs=1e-3)


def test_alpha3_03_by_refinement_and_homogeneity() -> None:
    # Radau stalls on |e|^0.3: a tighter refinement moves the result by less than the
    # tolerance, and the homogeneity law of eq. 1 (exact for N samples per period, since the
    # step scales with the period) holds to rounding
    freqs = np.array([1.0, 10.0])
    base = orbit_sweep(NL3, [1.0], freqs)
    tight = orbit_sweep(NL3, [1.0], freqs, OrbitOptions(tol_db=1e-4, tol_deg=1e-3, levels=12))
    assert np.all(base.converged) and np.all(tight.converged)
    assert np.abs(tight.gain_db - base.gain_db).max() < base.options.tol_db
    assert np.abs(wrap_deg(tight.phase_deg - base.phase_deg)).max() < base.options.tol_deg
    lam = 5.0
    scaled = orbit_sweep(NL3, [lam], freqs * homogeneity_scale(NL3.alpha3, lam))
    w = 2.0 * np.pi * freqs
    ideal = np.log10(np.r_[w, w * homogeneity_scale(NL3.alpha3, lam)])
    rel = np.r_[base.gain_db[0, 0], scaled.gain_db[0, 0]] + 20.0 * ideal[:, None] * [2, 1, 0]
    np.testing.assert_allclose(rel[2:], rel[:2], atol=1e-8)


def test_batching_does_not_change_results() -> None:
    freqs = [0.5, 20.0]
    both = orbit_sweep([NL5, LIN], [1.0, 2.0], freqs)
    one = orbit_sweep(NL5, [2.0], freqs)
    np.testing.assert_array_equal(both.harmonic[0, 1], one.harmonic[0, 0])
    np.testing.assert_array_equal(both.samples_per_period[0, 1], one.samples_per_period[0, 0])


def test_rows_and_sweep_view() -> None:
    r = orbit_sweep([NL5, LIN], [1.0], [1.0, 5.0])
    rows = r.to_rows()
    assert len(rows) == 2 * 2 * 3 and tuple(rows[0]) == ORBIT_COLUMNS
    assert {row['method'] for row in rows} == {'implicit-orbit'}
    assert float(rows[0]['gain_db']) == pytest.approx(r.gain_db[0, 0, 0, 0], rel=1e-5)
    sw = r.to_sweep_result()
    assert sw.estimator == 'orbit' and math.isnan(sw.dt_s)
    np.testing.assert_array_equal(sw.gain_db, r.gain_db)
    np.testing.assert_array_equal(sw.analytic_gain_db[1], r.eq12_gain_db[1])
    assert np.all(sw.n_fit[..., 0] == r.samples_per_period)
    assert np.all(r.thd[1] < 1e-6) and np.all(r.thd[0] > 1e-6)   # linear: one harmonic
    assert np.all(r.r2 > 0.99)
    js = r.to_json()
    assert js['n_not_converged'] == 0 and js['check_max_db'] < r.options.tol_db


@pytest.mark.parametrize(('kw', 'match'), [
    ({'samples0': 4}, 'samples0 must be an integer >= 8'),
    ({'harmonics': 20}, 'harmonics must be below samples0/2'),
    ({'tol_db': 0.0}, 'tol_db must be finite and > 0'),
    ({'levels': 1.5}, 'levels must be an integer'),
])
def test_options_errors(kw: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        OrbitOptions(**kw)


def test_sweep_errors() -> None:
    with pytest.raises(ConfigError, match='amplitudes must be'):
        orbit_sweep(NL5, [0.0], [1.0])
    with pytest.raises(ConfigError, match='frequencies must be finite and > 0'):
        orbit_sweep(NL5, [1.0], [-1.0])
    with pytest.raises(ConfigError, match='orbit_sweep needs IntegratorParams'):
        orbit_sweep([], [1.0], [1.0])
