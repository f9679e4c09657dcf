"""Analytic responses: eq. 12 against the state space, discrete maps against the kernels."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from double_integrator_ros.core import ConfigError, InputError, IntegratorParams, kernels
from double_integrator_ros.core.analysis import analytic as an
from double_integrator_ros.core.params import METHOD_CODES, params_table

LIN = IntegratorParams.from_R(5, k1=0.1, k2=0.1, k3=1.0, alpha3=1.0)
CASES = [('exact', 1e-3), ('implicit', 1e-3), ('implicit', 2.5e-4), ('implicit', 3e-4),
         ('euler', 1e-3), ('euler', 3e-4)]


@pytest.mark.parametrize('params', [LIN, IntegratorParams.from_R(3, alpha3=1.0),
                                    IntegratorParams(epsilon=0.5, k1=2.0, k2=1.5, k3=0.7,
                                                     alpha3=1.0)])
def test_eq12_equals_state_space_resolvent(params: IntegratorParams) -> None:
    a, b = an.state_space(params)
    f = np.array([0.01, 0.3, 1.0, 17.0, 250.0])
    ref = np.array([np.linalg.solve(2j * np.pi * fk * np.eye(3) - a, b) for fk in f])
    np.testing.assert_allclose(an.continuous_response(params, f), ref, rtol=1e-10, atol=0)


def test_eq12_limits() -> None:
    # DC: x3 -> 0, x1 -> k3 / (k1 eps); in band: close to the ideal 1/s^2, 1/s, 1
    h0 = an.continuous_response(LIN, 0.0)
    assert abs(h0[2]) == 0.0
    assert h0[0] == pytest.approx(LIN.k3 / (LIN.k1 * LIN.epsilon))
    rel = an.continuous_response(LIN, 5.0) / an.ideal_response(5.0)
    np.testing.assert_allclose(rel, 1.0, atol=0.06)


@pytest.mark.parametrize('dt', [1e-3, 0.0137, 0.2])
def test_exact_map_is_the_zoh_closed_form(dt: float) -> None:
    # Phi = expm(A dt), G0 = A^-1 (Phi - I) B (A is invertible: k1 eps != 0)
    a, b = an.state_space(LIN)
    phi, g0, g1 = an.discrete_matrices(LIN, dt, 'exact')
    want = scipy.linalg.expm(a * dt)
    np.testing.assert_allclose(phi, want, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(g0, np.linalg.solve(a, (want - np.eye(3)) @ b), rtol=1e-7,
                               atol=1e-14)
    assert np.all(g1 == 0.0)


@pytest.mark.parametrize(('method', 'max_step'), CASES)
def test_discrete_map_is_the_kernel_step(method: str, max_step: float) -> None:
    rng = np.random.default_rng(7)
    phi, g0, g1 = an.discrete_matrices(LIN, 1e-3, method, max_step)
    for _ in range(5):
        x = rng.normal(size=3)
        a0, a1 = rng.normal(size=2)
        y = x.copy()
        kernels.advance(y, a0, a1, 1e-3, LIN.as_row(), METHOD_CODES[method], max_step,
                        np.zeros(kernels.EXACT_BLOCK))
        np.testing.assert_allclose(y, phi @ x + g0 * a0 + g1 * a1, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize(('method', 'max_step'), CASES)
@pytest.mark.parametrize('freq', [0.1, 7.3, 99.6])
def test_simulated_sine_equals_discrete_response(method: str, max_step: float,
                                                 freq: float) -> None:
    dt, n = 1e-3, 20000
    t = np.arange(n) * dt
    x0 = an.periodic_state(LIN, freq, 2.0, dt, method, max_step)
    out = np.empty((1, n, 3))
    a = 2.0 * np.sin(2.0 * np.pi * freq * t)[None, :]
    kernels.run_lanes(params_table(LIN), np.zeros(1, np.int64), np.full(n, dt), a, x0[None],
                      METHOD_CODES[method], max_step, out)
    ref = an.sine_response(LIN, t, freq, 2.0, dt, method, max_step)
    scale = np.abs(ref).max(axis=0)
    np.testing.assert_array_less(np.abs(out[0] - ref).max(axis=0), 1e-7 * scale)


def test_discrete_responses_converge_to_eq12_at_low_frequency() -> None:
    f = np.array([0.5, 1.0, 2.0])
    hc = an.continuous_response(LIN, f)
    errs = []
    for h in (1e-3, 1e-4, 1e-5):
        hd = an.discrete_response(LIN, f, 1e-3, 'implicit', h)
        errs.append(np.abs(hd / hc - 1.0).max())
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 2e-3
    # ZOH of the older sample: half a sample of delay on the integrals x1, x2 at low
    # frequency (x3 also sees the fast pole k3/eps^4 = 625 rad/s, not slow against 1 kHz)
    hz = an.discrete_response(LIN, f, 1e-3, 'exact')
    np.testing.assert_allclose(np.angle(hz / hc)[:, :2], -np.pi * f[:, None] * 1e-3 * [1, 1],
                               atol=1e-5)


def test_substep_count_matches_kernel_rule() -> None:
    assert an.substeps(1e-3, 1e-3) == 1
    assert an.substeps(1e-3, 3e-4) == 4
    assert an.substeps(1e-3, 2.5e-4) == 4
    assert an.substeps(1e-4, 1e-3) == 1


def test_poles_and_slow_mode() -> None:
    p = an.poles(LIN)
    np.testing.assert_allclose(np.polyval(an.denominator(LIN), p), 0.0, atol=1e-9)
    a, _ = an.state_space(LIN)
    np.testing.assert_allclose(np.sort_complex(p), np.sort_complex(np.linalg.eigvals(a)),
                               rtol=1e-8)
    mode = an.slow_mode(LIN)
    # slow pair: wn^2 ~ k1 eps / k3, 2 zeta wn ~ k2 eps^2 / k3
    assert mode.wn_rad_s == pytest.approx(np.sqrt(LIN.k1 * LIN.epsilon / LIN.k3), rel=1e-3)
    assert mode.zeta == pytest.approx(0.014, abs=5e-4)
    assert mode.time_constant_s > 400.0
    assert abs(p[-1].real) == pytest.approx(LIN.k3 / LIN.epsilon ** 4, rel=1e-3)


def test_gain_phase() -> None:
    g, ph = an.gain_phase(np.array([10j, -1.0]))
    np.testing.assert_allclose(g, [20.0, 0.0])
    np.testing.assert_allclose(ph, [90.0, 180.0])


def test_errors_name_the_value() -> None:
    with pytest.raises(ConfigError, match='alpha3=0.3'):
        an.continuous_response(IntegratorParams(alpha3=0.3), 1.0)
    with pytest.raises(ConfigError, match='dt_s'):
        an.discrete_matrices(LIN, -1.0, 'implicit')
    with pytest.raises(ConfigError, match="'rk4'"):
        an.discrete_matrices(LIN, 1e-3, 'rk4')
    with pytest.raises(InputError, match='-1.0'):
        an.continuous_response(LIN, [1.0, -1.0])
    with pytest.raises(InputError, match='f > 0'):
        an.ideal_response(0.0)
    with pytest.raises(ConfigError, match='dt_s'):
        an.sine_response(LIN, [0.0, 1e-3], 1.0, 1.0, None, 'implicit')
