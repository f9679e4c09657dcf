"""Baselines: closed-form truths, the RC formula, and scipy's trapezoid as the reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from double_integrator_ros.core.errors import ConfigError, InputError
from double_integrator_ros.core.evaluation import baselines as B


@pytest.mark.parametrize('kind', ['zero', 'constant', 'ramp'])
def test_naive_integration_closed_form(kind: str) -> None:
    t = np.linspace(0.0, 3.0, 301)
    a = np.zeros((t.size, 3))
    if kind == 'constant':
        a[:, 1] = 2.0
        v_ref = 2.0 * t + 0.5
        p_ref = t ** 2 + 0.5 * t + 1.0
    elif kind == 'ramp':
        a[:, 1] = t  # trapezoid is exact for the velocity of a ramp
        v_ref = 0.5 * t ** 2 + 0.5
        p_ref = t ** 3 / 6.0 + 0.5 * t + 1.0
    else:
        v_ref = 0.5 + 0.0 * t
        p_ref = 1.0 + 0.5 * t
    p, v = B.naive_integration(t, a, p0=[0, 1.0, 0], v0=[0, 0.5, 0])
    np.testing.assert_allclose(v[:, 1], v_ref, atol=1e-12)
    tol = 1e-12 if kind != 'ramp' else 1e-4  # trapezoid on a cubic: O(h^2)
    np.testing.assert_allclose(p[:, 1], p_ref, atol=tol)
    np.testing.assert_array_equal(p[:, 0], 0.0)


def test_highpass_integration_rejects_bias_naive_does_not() -> None:
    t = np.arange(0.0, 60.0, 0.01)
    a = np.zeros((t.size, 3))
    a[:, 2] = 0.05  # accelerometer bias
    p_n, v_n = B.naive_integration(t, a)
    p_h, v_h = B.highpass_integration(t, a, cutoff_hz=0.2)
    assert p_n[-1, 2] == pytest.approx(0.5 * 0.05 * t[-1] ** 2, rel=1e-9)
    assert abs(v_h[-1, 2]) < 1e-6 and abs(p_h[-1, 2]) < 1e-4
    # but it also forgets a true constant velocity (the honest cost of high-pass filtering)
    _, v_c = B.highpass_integration(t, np.zeros((t.size, 3)), cutoff_hz=0.2, v0=[1.0, 0, 0])
    tau = 1.0 / (2 * math.pi * 0.2)
    assert v_c[-1, 0] < 1e-6
    assert v_c[1, 0] == pytest.approx(tau / (tau + 0.01))


def test_highpass_unequal_steps_matches_rc_formula() -> None:
    t = np.array([0.0, 0.1, 0.15, 0.4])
    u = np.zeros((4, 3))
    _, v = B.highpass_integration(t, u, cutoff_hz=1.0, v0=[1.0, 2.0, 3.0])
    tau = 1.0 / (2 * math.pi)
    expect = np.cumprod([1.0] + [tau / (tau + d) for d in np.diff(t)])
    np.testing.assert_allclose(v[:, 0], expect)
    np.testing.assert_allclose(v[:, 2], 3.0 * expect)


def test_highpass_passes_band_signal() -> None:
    t = np.arange(0.0, 90.0, 0.005)
    w = 2 * math.pi * 2.0  # truth: x = sin(w t)
    a = np.zeros((t.size, 3))
    a[:, 0] = -w ** 2 * np.sin(w * t)
    p, v = B.highpass_integration(t, a, cutoff_hz=0.05, v0=[w, 0.0, 0.0])
    late = t > 70.0  # after the filter transients (tau = 3.2 s, 3 stages) have died out
    # steady state: each RC stage leads by atan(fc / f) = 0.025 rad at 2 Hz
    lead = math.atan(0.05 / 2.0)
    err_v = np.max(np.abs(v[late, 0] - w * np.cos(w * t[late]))) / w
    err_p = np.max(np.abs(p[late, 0] - np.sin(w * t[late])))
    assert err_v == pytest.approx(2 * lead, rel=0.1)
    assert err_p == pytest.approx(3 * lead, rel=0.1)


def test_trapezoid_is_scipys_and_input_validation() -> None:
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(1e-4, 0.02, 500))
    a = rng.standard_normal((500, 3))
    p, v = B.naive_integration(t, a, p0=[1.0, 2.0, 3.0], v0=[0.1, 0.2, 0.3])
    v_ref = np.array([0.1, 0.2, 0.3]) + cumulative_trapezoid(a, t, axis=0, initial=0)
    np.testing.assert_array_equal(v, v_ref)
    np.testing.assert_array_equal(
        p, np.array([1.0, 2.0, 3.0]) + cumulative_trapezoid(v_ref, t, axis=0, initial=0))
    t = np.array([0.0, 1.0, 1.0])
    with pytest.raises(InputError, match=r't\[2\]'):
        B.naive_integration(t, np.zeros((3, 3)))
    with pytest.raises(InputError, match='shape'):
        B.naive_integration(np.arange(3.0), np.zeros((4, 3)))
    with pytest.raises(ConfigError, match='cutoff_hz'):
        B.highpass_integration(np.arange(3.0), np.zeros((3, 3)), cutoff_hz=0.0)
