"""Frequency analysis of the aided observer: closed forms, and the simulated sweep vs them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from double_integrator_ros.core import IntegratorParams
from double_integrator_ros.core.aiding import AidingConfig, Kind, SourceId
from double_integrator_ros.core.aiding.observer import OUT, AidedObserver
from double_integrator_ros.core.analysis.aided import (
    AIDED_CSV_COLUMNS,
    INPUTS,
    OUTPUTS,
    REGIMES,
    AidedSweepOptions,
    aided_model,
    bias_rejection,
    bode,
    model_from_config,
    sweep_aided,
    sweep_config,
)
from double_integrator_ros.core.errors import ConfigError

P = IntegratorParams(epsilon=0.2, k3=1.0, alpha3=1.0)      # tau = eps^4/k3 = 1.6 ms
FREQS = np.logspace(-3, 2, 41)


def _state_space_response(model, freq_hz):
    """(F, 4, 3): (j w I - A)^-1 B of the model's StateSpace."""
    ss = model.state_space()
    return np.array([np.linalg.solve(2j * np.pi * f * np.eye(4) - ss.A, ss.B)
                     for f in freq_hz])


@pytest.mark.parametrize('regime', REGIMES)
@pytest.mark.parametrize('bias_state', [True, False])
def test_derived_transfer_functions_equal_the_state_space(regime: str, bias_state: bool
                                                          ) -> None:
    m = aided_model(regime, 1.0, 3.0, P, bias_state=bias_state)
    h = _state_space_response(m, FREQS)
    for io, out in enumerate(OUTPUTS):
        for k, inp in enumerate(INPUTS):
            got = bode(m.transfer(out, inp), FREQS).value
            ref = h[:, io, k]
            if not np.any(ref):     # an input the regime does not use
                assert not np.any(got), (out, inp)
                continue
            np.testing.assert_allclose(got, ref, rtol=1e-8, err_msg=f'{out} <- {inp}')


@pytest.mark.parametrize('regime', REGIMES)
def test_a_consistent_reference_is_complementary_up_to_the_x3_lag(regime: str) -> None:
    m = aided_model(regime, 2.5, 30.0, P)
    n = 3 if regime == 'v' else 4
    d = m.characteristic()
    # 1 - sum = tau s^n / D, coefficient by coefficient
    err = m.complementary_error('x1')
    np.testing.assert_allclose(err.num, np.r_[1.0, np.zeros(n)], atol=1e-12)
    np.testing.assert_allclose(err.den, d / m.tau3_s, rtol=1e-12)
    # the paths add up: accel + reference = sum, and |sum| -> 1 as eps^4 -> 0
    acc, ref, tot = (bode(m.path('x1', p), FREQS).value for p in ('accel', 'reference', 'sum'))
    np.testing.assert_allclose(acc + ref, tot, rtol=1e-9, atol=1e-12)
    fast = aided_model(regime, 2.5, 30.0, IntegratorParams(epsilon=0.02, k3=1.0, alpha3=1.0))
    np.testing.assert_allclose(bode(fast.path('x1', 'sum'), FREQS).value, 1.0, atol=2e-4)
    # x2 per unit of the true velocity: the same in pv and v; tau s^3 (s + l1) / D in p
    e2 = m.complementary_error('x2')
    want = [1.0, m.gains.l1, 0, 0, 0] if regime == 'p' else np.r_[1.0, np.zeros(n)]
    np.testing.assert_allclose(e2.num, want, atol=1e-12)


def test_bias_rejection_closed_form() -> None:
    g = aided_model('pv', 2.5, 30.0, P).gains
    for regime in ('pv', 'p'):
        b = bias_rejection(aided_model(regime, 2.5, 30.0, P))
        assert b.x1_with_bias_state_m_per_mps2 == 0.0
        assert b.x2_with_bias_state_mps_per_mps2 == 0.0
        assert b.x1_without_bias_state_m_per_mps2 == pytest.approx(1.0 / g.c1)
    assert bias_rejection(aided_model('p', 2.5, 30.0, P)).x2_without_bias_state_mps_per_mps2 \
        == pytest.approx(g.l1 / g.c1)
    b = bias_rejection(aided_model('v', 2.5, 30.0, P))
    assert b.x1_with_bias_state_m_per_mps2 == pytest.approx(1.0 / g.c0v)   # x1 not observed
    assert b.x2_with_bias_state_mps_per_mps2 == 0.0
    assert b.x1_without_bias_state_m_per_mps2 == math.inf                 # drifts
    assert b.x2_without_bias_state_mps_per_mps2 == pytest.approx(1.0 / g.c2v)


@pytest.mark.parametrize('bias_state', [True, False])
def test_the_observer_meets_the_bias_rejection(bias_state: bool) -> None:
    # a constant bias, references at 0: x1 -> 0 with the bias state, -> beta / c1 without
    beta, dt_ns = 0.05, 10_000_000
    ob = AidedObserver(sweep_config(1.0, 1.0, bias_state=bias_state), P)
    for k in range(4000):
        st = 10**9 + k * dt_ns
        ob.step(st, beta, beta, beta)
        ob.fuse_row(st, SourceId.GNSS, Kind.POSITION, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))
        ob.fuse_row(st, SourceId.GNSS_VELOCITY, Kind.VELOCITY, (0.0, 0.0, 0.0), (1.0,) * 3)
    want = beta * bias_rejection(aided_model('pv', 1.0, 1.0, P)).x1_without_bias_state_m_per_mps2
    x1 = ob.outputs[OUT.P:OUT.P + 3]
    if bias_state:
        assert np.all(np.abs(x1) < 1e-4 * want)
        np.testing.assert_allclose(ob.outputs[OUT.B:OUT.B + 3], beta, rtol=1e-3)
    else:
        np.testing.assert_allclose(x1, want, rtol=1e-3)


def test_poles_and_crossover() -> None:
    # Tb = T: ArduPilot's triple pole at -1/T, and the fast x3 pole near -1/tau
    fast = IntegratorParams(epsilon=0.05, k3=1.0, alpha3=1.0)
    m = aided_model('pv', 2.0, None, fast)
    r = m.poles()
    # (a triple root splits as the cube root of the tau perturbation: compare (s + 1/T)^3)
    np.testing.assert_allclose(np.poly(r[:3]).real, [1.0, 1.5, 0.75, 0.125], atol=1e-3)
    assert r[3].real == pytest.approx(-1.0 / m.tau3_s, rel=1e-3)
    assert m.slowest_decay_s() == pytest.approx(2.0, rel=2e-2)
    # triple pole, tau -> 0: |s^3| = |3w s^2 + 3w^2 s + w^3| at r = W/w, r^6 - 9r^4 - 3r^2 - 1 = 0
    x = np.roots([1.0, -9.0, -3.0, -1.0])
    ratio = math.sqrt(max(x.real[abs(x.imag) < 1e-9]))
    c = m.crossover()
    assert c.freq_hz == pytest.approx(ratio * c.nominal_freq_hz, rel=1e-4)
    assert c.freq_hz / c.nominal_freq_hz == pytest.approx(3.06, abs=0.01)
    # T_h 2.5 s, Tb 30 s: the crossover is ~2.1 / T, not 1 / T
    d = model_from_config(AidingConfig(bias_time_constant_s=30.0), P).crossover()
    assert d.freq_hz == pytest.approx(0.136, abs=1e-3)
    assert d.nominal_freq_hz == pytest.approx(1.0 / (2.0 * math.pi * 2.5))
    # bias pole: one real pole near -1/Tb
    slow = min(abs(model_from_config(AidingConfig(bias_time_constant_s=30.0), P).poles()))
    assert slow == pytest.approx(1 / 30, rel=1e-2)


def _relative_error(res) -> np.ndarray:
    """|H_sim / H_closed - 1| from the gain and phase deviations, (F, 2)."""
    return np.abs(10.0 ** (res.dev_gain_db / 20.0) * np.exp(1j * np.radians(res.dev_phase_deg))
                  - 1.0)


#: The simulated response differs from the closed form by at most TOL_WDT * w * dt (plus a
#: fit floor): the observer integrates x2 += h x3, x1 += h x2 with the step's end values
#: (first order: phase lead w dt on x1, w dt / 2 on x2 above the crossover) and applies the
#: held innovation of the previous step. Measured over 0.02-8 Hz, all regimes and paths,
#: dt 2.5-10 ms: <= 2.1 w dt (docs/aiding_frequency.md).
TOL_WDT = 2.5
FLOOR = 1e-3


@pytest.mark.parametrize('regime', REGIMES)
@pytest.mark.parametrize('path', ['accel', 'reference', 'sum'])
def test_the_simulated_sweep_matches_the_closed_form(regime: str, path: str) -> None:
    opt = AidedSweepOptions(dt_s=0.005)
    res = sweep_aided(regime, path, [0.05, 0.3, 2.0], 1.0, time_constant_s=1.0,
                      bias_time_constant_s=2.0, params=P, options=opt)
    wdt = 2.0 * np.pi * res.freq_hz[:, None] * opt.dt_s
    err = _relative_error(res)
    assert np.all(err <= TOL_WDT * wdt + FLOOR), (err / wdt)
    assert np.all(res.r2 > 0.99999)
    assert np.all(res.thd < 1e-3)
    rows = res.to_rows()
    assert len(rows) == 3 * 2 and tuple(rows[0]) == AIDED_CSV_COLUMNS


def test_the_deviation_shrinks_with_the_step() -> None:
    # the same first-order bound at dt = 1 ms, and the x3 lag's term of the consistent sum
    # (1 - tau s^4 / D, not 1) resolved: with eps = 0.3 (tau 8.1 ms) it is ~6 deg at 2 Hz
    opt = AidedSweepOptions(dt_s=0.001)
    slow = IntegratorParams(epsilon=0.3, k3=1.0, alpha3=1.0)
    res = sweep_aided('pv', 'sum', [0.3, 2.0], 1.0, time_constant_s=1.0,
                      bias_time_constant_s=2.0, params=slow, options=opt)
    wdt = 2.0 * np.pi * res.freq_hz[:, None] * opt.dt_s
    assert np.all(_relative_error(res) <= TOL_WDT * wdt + FLOOR)
    assert res.closed_phase_deg[1, 0] < -5.0
    assert abs(res.dev_phase_deg[1, 0]) < 0.2 * abs(res.closed_phase_deg[1, 0])


def test_the_nonlinear_form_depends_on_the_amplitude() -> None:
    # alpha < 1: no closed form; small innovations are pulled harder (the reference path
    # follows more closely than the linear one), so the response depends on A / sigma
    kw = {'time_constant_s': 1.0, 'bias_time_constant_s': 2.0, 'params': P,
          'options': AidedSweepOptions(dt_s=0.01, settle_s=20.0, min_fit_s=10.0)}
    lin = sweep_aided('pv', 'reference', [0.5], 0.1, **kw)
    small = sweep_aided('pv', 'reference', [0.5], 0.1, alpha=0.5, **kw)
    big = sweep_aided('pv', 'reference', [0.5], 0.5, alpha=0.5, **kw)
    assert abs(small.gain_rel_db[0, 0]) < abs(lin.gain_rel_db[0, 0]) - 1.0
    assert abs(big.gain_rel_db[0, 0] - small.gain_rel_db[0, 0]) > 1.0
    np.testing.assert_allclose(small.closed_gain_db, lin.closed_gain_db)   # linear reference


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'regime': 'x'}, 'regime'),
    ({'path': 'imu'}, 'path'),
    ({'freq_hz': [30.0]}, 'Nyquist'),
    ({'amplitude': 0.0}, 'amplitude'),
])
def test_bad_sweep_arguments(kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        sweep_aided(**kwargs)


def test_bad_names() -> None:
    m = aided_model('pv', 1.0)
    with pytest.raises(ConfigError, match='output'):
        m.transfer('x3', 'a')
    with pytest.raises(ConfigError, match='input'):
        m.transfer('x1', 'b')
    with pytest.raises(ConfigError, match='dt_s'):
        AidedSweepOptions(dt_s=0.0)
