from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.linalg import expm

from double_integrator_ros.core import ConfigError, InputError, IntegratorParams
from double_integrator_ros.core.analysis.signals import (
    PAPER_X0,
    Scenario,
    Sine,
    SineSum,
    chatter_amplitude,
    chatter_prediction,
    paper_noise,
    paper_reference,
    paper_scenario,
    rms_windows,
    run_scenario,
    slow_mode_time_constant_s,
)


def test_paper_truth_formulas():
    t = np.linspace(0.0, 7.0, 701)
    r = paper_reference()
    np.testing.assert_allclose(r(t), -0.1 * 3.14 ** 2 * np.sin(3.14 * t), atol=1e-15)
    np.testing.assert_allclose(r.antiderivative(t, 1), 0.1 * 3.14 * np.cos(3.14 * t),
                               atol=1e-15)
    np.testing.assert_allclose(r.antiderivative(t, 2), 0.1 * np.sin(3.14 * t), atol=1e-15)
    d = paper_noise()(t)
    np.testing.assert_allclose(d, 0.1 * np.sin(10 * t) + 0.1 * np.cos(10 * t)
                               + 0.05 * np.sin(50 * t) + 0.05 * np.cos(50 * t), atol=1e-15)


def test_truth_at_start_differs_from_paper_x0():
    sc = paper_scenario()
    x1, x2, x3 = sc.truth(np.array([0.0]))
    assert x1[0] == pytest.approx(0.0, abs=1e-15)
    assert x2[0] == pytest.approx(0.314)
    assert x3[0] == pytest.approx(0.0, abs=1e-15)
    assert sc.x0 == PAPER_X0 == (0.0, 1.0, 0.0)


@pytest.mark.parametrize('order', [1, 2])
def test_integral_from_matches_numerical_quadrature(order):
    s = SineSum((Sine(0.7, 2.0, 0.3), Sine(-0.2, 11.0)))
    t = np.linspace(0.5, 4.0, 40001)
    i1 = cumulative_trapezoid(s(t), t, initial=0.0)
    want = i1 if order == 1 else cumulative_trapezoid(i1, t, initial=0.0)
    np.testing.assert_allclose(s.integral_from(t, 0.5, order), want, atol=1e-7)


def test_antiderivatives_are_derivative_consistent():
    s = SineSum((Sine(1.3, 4.0, -1.0),))
    t = np.linspace(0, 3, 30001)
    np.testing.assert_allclose(np.gradient(s.antiderivative(t, 1), t)[1:-1], s(t)[1:-1],
                               atol=1e-6)
    np.testing.assert_allclose(np.gradient(s.antiderivative(t, 2), t)[1:-1],
                               s.antiderivative(t, 1)[1:-1], atol=1e-6)


def test_rms_of_paper_noise():
    # two pairs: amplitudes 0.1*sqrt(2) and 0.05*sqrt(2) -> rms sqrt(0.01 + 0.0025)
    assert paper_noise().rms() == pytest.approx(math.sqrt(0.0125))
    t = np.arange(0, 2 * math.pi * 10, 1e-4)  # whole periods of 10 and 50 rad/s
    assert np.sqrt(np.mean(paper_noise()(t) ** 2)) == pytest.approx(math.sqrt(0.0125), 1e-4)


def test_scenario_samples():
    sc = paper_scenario(1.0, 2.0)
    assert sc.n_samples == 2001
    assert sc.time()[-1] == pytest.approx(2.0)
    assert sc.params.alpha3 == 1.0 and sc.params.R == pytest.approx(5.0)
    assert np.all(paper_scenario(noise=False).signal() == paper_scenario().truth()[2])


@pytest.mark.parametrize('kwargs, match', [
    ({'duration_s': -1.0}, 'duration_s'),
    ({'dt_s': 0.0}, 'dt_s must be > 0'),
    ({'dt_s': float('nan')}, 'dt_s must be finite'),
    ({'x0': (0.0, 1.0)}, 'x0 must have 3'),
])
def test_scenario_rejects_bad_values(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        Scenario(**kwargs)


def test_sine_rejects_bad_values():
    with pytest.raises(ConfigError, match='omega_rad_s must be > 0'):
        Sine(1.0, 0.0)
    with pytest.raises(ConfigError, match='amplitude must be a real number'):
        Sine('x', 1.0)
    with pytest.raises(ConfigError, match='order must be 0, 1 or 2'):
        paper_reference().antiderivative(np.zeros(2), 3)


def test_rms_windows_rejects_empty():
    t = np.linspace(0, 1, 11)
    assert rms_windows(t, np.ones(11), [(0, 1)]) == [1.0]
    with pytest.raises(InputError, match='contains no sample'):
        rms_windows(t, np.ones(11), [(2.0, 3.0)])


def _linear_exact(p: IntegratorParams, sc: Scenario, t: np.ndarray) -> np.ndarray:
    """Continuous-time solution of eq. 5 for a sine-sum input from x0 (phasors + expm)."""
    e = p.epsilon
    a_mat = np.array([[0, 1, 0], [0, 0, 1],
                      [-p.k1 * e / e ** 4, -p.k2 * e ** 2 / e ** 4, -p.k3 / e ** 4]])
    b = np.array([0, 0, p.k3 / e ** 4])
    comps = sc.reference.components + sc.noise.components
    xss = np.zeros((t.size, 3))
    for c in comps:
        # steady state of input Im(A e^{j(wt+phi)})
        g = np.linalg.solve(1j * c.omega_rad_s * np.eye(3) - a_mat, b)
        z = c.amplitude * g[None, :] * np.exp(1j * (c.omega_rad_s * t + c.phase_rad))[:, None]
        xss += z.imag
    x = np.empty_like(xss)
    d0 = np.asarray(sc.x0) - xss[0]
    for i, ti in enumerate(t):
        x[i] = xss[i] + expm(a_mat * ti) @ d0
    return x


def test_linear_scenario_matches_closed_form():
    sc = paper_scenario(1.0, 20.0)
    run = run_scenario(sc, method='implicit', max_step=2.5e-5)
    idx = np.arange(0, sc.n_samples, 500)
    want = _linear_exact(sc.params, sc, run.t_s[idx])
    # backward Euler is first order: with h = 2.5e-5 s the global error measured here is
    # 2e-5..3.5e-5 (x3, x2, x1); 1e-4 leaves room for the platform, not for a wrong model
    # (a 1 % gain error on the 50 rad/s noise alone would give 7e-4 in x3)
    np.testing.assert_allclose(run.x3[idx], want[:, 2], atol=1e-4)
    np.testing.assert_allclose(run.x2[idx], want[:, 1], atol=1e-4)
    np.testing.assert_allclose(run.x1[idx], want[:, 0], atol=1e-4)


def test_nonlinear_x3_stays_in_invariant_band():
    # eps^4 de3/dt = -k3 phi3(e3) - eps^4 da/dt - (k1 phi1 + k2 phi2): once |e3| is inside
    # ((eps^4 max|da/dt| + k1 max|phi1| + k2 max|phi2|) / k3)^(1/alpha3) it stays inside.
    sc = paper_scenario(0.3, 20.0)
    run = run_scenario(sc, method='implicit', max_step=1e-4)
    p = sc.params
    amax = (sc.reference + sc.noise).max_abs_derivative()
    f1 = np.max(np.abs(p.epsilon * run.x1)) ** p.alpha1
    f2 = np.max(np.abs(p.epsilon ** 2 * run.x2)) ** p.alpha2
    bound = ((p.epsilon ** 4 * amax + p.k1 * f1 + p.k2 * f2) / p.k3) ** (1 / p.alpha3)
    after = run.t_s > 1.0
    err = np.abs(run.x3 - run.a)[after]
    assert err.max() <= bound
    # and x3 follows the noisy input, not the reference: its error is the noise itself
    rms3 = run.rms([(1.0, 20.0)])['x3'][0]
    assert rms3 == pytest.approx(paper_noise().rms(), rel=0.02)


def test_slow_mode_of_paper_linear_case():
    # eps^4 s^3 + k3 s^2 + k2 eps^2 s + k1 eps ~ s^2 + 0.004 s + 0.02: tau = 1/0.002 s
    assert slow_mode_time_constant_s(IntegratorParams.from_R(5, alpha3=1.0)) == \
        pytest.approx(500.0, rel=0.02)


def test_chatter_prediction_and_measurement():
    p = IntegratorParams.from_R(5.0, alpha3=0.3)
    pred = chatter_prediction(p, 1e-3)
    assert pred == pytest.approx((1e-3 / (2 * 0.2 ** 4)) ** (1 / 0.7))
    assert chatter_prediction(IntegratorParams.from_R(5.0, alpha3=1.0), 1e-3) == 0.0
    # constant input, no k1/k2 pull near x = 0: the pure 2-cycle of the Euler map
    sc = Scenario(params=p, reference=SineSum(), noise=SineSum(), x0=(0.0, 0.0, 0.5),
                  duration_s=0.5)
    run = run_scenario(sc, method='euler')
    got = chatter_amplitude(run.t_s, run.x3, run.a, (0.2, 0.5))
    assert got == pytest.approx(pred, rel=0.05)
    smooth = run_scenario(sc, method='implicit')
    assert chatter_amplitude(smooth.t_s, smooth.x3, smooth.a, (0.2, 0.5)) < 1e-3 * pred
