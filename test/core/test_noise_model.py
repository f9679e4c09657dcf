"""Covariance model since the last zero-velocity update (core.noise_model)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from double_integrator_ros.core.errors import ConfigError
from double_integrator_ros.core.estimation.noise_model import (
    NoiseModelParams,
    orientation_covariance,
    position_variance,
    velocity_variance,
)


@pytest.mark.parametrize(('sv0', 'n', 'b', 'dyn', 't', 'var_v', 'var_p'), [
    (0.0, 0.0, 0.0, 0.0, 5.0, 0.0, 0.0),                     # zero
    (0.1, 0.0, 0.0, 0.0, 2.0, 0.01, 0.04),                   # constant: v0 only
    (0.0, 0.0, 0.3, 0.0, 2.0, 0.36, 0.36),                   # ramp: bias only, b t, b t^2/2
    (0.0, 0.02, 0.0, 0.0, 3.0, 0.0004 * 3.0, 0.0004 * 9.0),  # random walk: N^2 t, N^2 t^3/3
    (0.0, 0.0, 0.0, 0.5, 3.0, 0.25, 0.25),                   # dynamic term: (kappa J)^2
    (0.1, 0.02, 0.3, 0.0, -1.0, 0.01, 0.0),                  # before the update: as at 0
])
def test_closed_forms(sv0: float, n: float, b: float, dyn: float, t: float, var_v: float,
                      var_p: float) -> None:
    assert velocity_variance(t, sv0, n, b, dyn) == pytest.approx(var_v, rel=1e-12, abs=1e-15)
    assert position_variance(t, sv0, n, b, dyn) == pytest.approx(var_p, rel=1e-12, abs=1e-15)


def test_tilt_error_adds_g_delta_to_the_bias() -> None:
    params = NoiseModelParams(bias_sigma_mps2=0.3, tilt_sigma_rad=0.04)
    assert params.accel_sigma(10.0) == pytest.approx(0.5, rel=1e-12)
    assert params.accel_sigma(10.0, 0.0) == pytest.approx(0.4, rel=1e-12)
    assert params.velocity_variance(2.0, 10.0) == pytest.approx(0.02**2 + 0.01**2 * 2 + 1.0)


def test_random_walk_simulation_is_consistent() -> None:
    """Many runs of v0 + bias + white noise integrated at 100 Hz: ~95 % inside 2 sigma."""
    params = NoiseModelParams(accel_noise_density_mps2_per_sqrt_hz=0.05, bias_sigma_mps2=0.02,
                              velocity_sigma_at_zupt_mps=0.03, tilt_sigma_rad=0.0)
    rng = np.random.default_rng(12)
    runs, rate_hz, steps = 4000, 100.0, 500
    dt = 1.0 / rate_hz
    n = params.accel_noise_density_mps2_per_sqrt_hz
    v0 = rng.normal(0.0, params.velocity_sigma_at_zupt_mps, runs)
    bias = rng.normal(0.0, params.bias_sigma_mps2, runs)
    # white noise of density N sampled at rate fs has standard deviation N sqrt(fs)
    acc = bias[:, None] + rng.normal(0.0, n * math.sqrt(rate_hz), (runs, steps))
    v = v0[:, None] + np.cumsum(acc, axis=1) * dt
    p = np.cumsum(v, axis=1) * dt
    for k in (49, 199, 499):
        t = (k + 1) * dt
        sv = math.sqrt(params.velocity_variance(t, 9.81))
        sp = math.sqrt(params.position_variance(t, 9.81))
        assert np.std(v[:, k]) == pytest.approx(sv, rel=0.05)
        assert np.std(p[:, k]) == pytest.approx(sp, rel=0.05)
        assert np.mean(np.abs(v[:, k]) < 2 * sv) == pytest.approx(0.954, abs=0.012)
        assert np.mean(np.abs(p[:, k]) < 2 * sp) == pytest.approx(0.954, abs=0.012)


def test_method_equals_kernel() -> None:
    params = NoiseModelParams()
    a = math.hypot(0.2, 9.81 * 0.035)
    assert params.velocity_variance(1.5, 9.81, 2.0) == velocity_variance(1.5, 0.02, 0.01, a,
                                                                         0.1 * 2.0)
    assert params.position_variance(1.5, 9.81, 2.0, initial=True) == position_variance(
        1.5, 3.0, 0.01, a, 0.1 * 2.0)


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'accel_noise_density_mps2_per_sqrt_hz': -0.01},
     r'accel_noise_density_mps2_per_sqrt_hz must be in \[0, 10\], got -0.01'),
    ({'bias_sigma_mps2': float('nan')}, 'bias_sigma_mps2 must be finite'),
    ({'velocity_sigma_at_zupt_mps': 'fast'},
     "velocity_sigma_at_zupt_mps must be a real number, got 'fast'"),
    ({'velocity_sigma_at_zupt_mps': 1e3}, r'velocity_sigma_at_zupt_mps must be in \[0, 100\]'),
    ({'tilt_sigma_rad': 4.0}, r'tilt_sigma_rad must be in \[0, 3.14'),
    ({'dynamic_error_fraction': -1.0}, r'dynamic_error_fraction must be in \[0, 10\]'),
])
def test_params_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        NoiseModelParams(**kwargs)


def test_orientation_covariance_rules() -> None:
    """REP-145 pass-through; all-zero (unknown) -> -1; estimated -> tilt^2, heading -1."""
    full = np.array([4e-4, 1e-5, -2e-5, 1e-5, 5e-4, 3e-5, -2e-5, 3e-5, 9e-3])
    cov = np.stack([full, np.zeros(9), full, np.r_[-1.0, np.zeros(8)]])
    out = orientation_covariance(cov, [True, True, False, False], 0.05)
    assert out[0].tolist() == full.tolist()
    assert out[1].tolist() == np.diag([-1.0, -1.0, -1.0]).reshape(9).tolist()
    est = np.diag([0.05 ** 2, 0.05 ** 2, -1.0]).reshape(9).tolist()
    assert out[2].tolist() == est and out[3].tolist() == est
    bad = full.copy()
    bad[4] = np.nan
    assert orientation_covariance(bad, True, 0.05)[0].tolist() == out[1].tolist()
    # one message (the node's call)
    assert orientation_covariance(tuple(full), True, 0.05).shape == (1, 9)
