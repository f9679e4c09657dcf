"""Consistency of a covariance with the errors (core.consistency)."""

from __future__ import annotations

import numpy as np
import pytest

from double_integrator_ros.core.errors import InputError
from double_integrator_ros.core.evaluation.consistency import (
    NORMAL_INSIDE_2SIGMA,
    covariance_consistency,
    normalised_errors,
)
from double_integrator_ros.core.evaluation.metrics import TruthArrays


def _truth(t: np.ndarray) -> TruthArrays:
    p = np.stack([np.sin(t), 0.5 * t, np.zeros_like(t)], axis=1)
    v = np.stack([np.cos(t), np.full_like(t, 0.5), np.zeros_like(t)], axis=1)
    return TruthArrays(t, p, v)


def test_gaussian_errors_with_the_stated_sigma() -> None:
    """Errors N(0, sigma^2) with sigma growing in time: 95.4 % inside 2 sigma, NEES 1."""
    rng = np.random.default_rng(7)
    n = 200_000
    t = np.linspace(0.0, 100.0, n)
    sv = 0.05 + 0.01 * t
    sp = 0.1 + 0.02 * t
    truth = _truth(t)
    v = truth.velocity_mps + rng.normal(size=(n, 3)) * sv[:, None]
    # the position error is measured from the first sample's: start it at the truth
    dp = rng.normal(size=(n, 3)) * sp[:, None]
    dp[0] = 0.0
    p = truth.position_m - truth.position_m[0] + dp
    c = covariance_consistency(t, p, v, sp**2, sv**2, truth)
    assert c.samples == n
    for a in (c.velocity, c.position):
        assert a.inside_2sigma == pytest.approx([NORMAL_INSIDE_2SIGMA] * 3, abs=0.003)
        assert a.nees_per_dof == pytest.approx([1.0] * 3, abs=0.01)
        assert a.nees_mean_per_dof == pytest.approx(1.0, abs=0.01)
    assert NORMAL_INSIDE_2SIGMA == pytest.approx(0.9545, abs=1e-4)
    # a sigma twice too small: overconfident (inside 2 sigma of N(0, 4): 68.3 %), NEES 4
    c2 = covariance_consistency(t, p, v, sp**2 / 4, sv**2 / 4, truth)
    assert c2.velocity.inside_2sigma[0] == pytest.approx(0.683, abs=0.004)
    assert c2.velocity.nees_mean_per_dof == pytest.approx(4.0, abs=0.05)
    js = c.to_json()
    assert js['velocity']['samples'] == n and js['expected_inside_2sigma'] == NORMAL_INSIDE_2SIGMA


def test_rotation_and_segments() -> None:
    """A yaw-rotated estimate, restarted at the origin: zero errors once rotated back."""
    t = np.linspace(0.0, 10.0, 1001)
    truth = _truth(t)
    yaw = 0.7
    rz = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0],
                   [0.0, 0.0, 1.0]])
    starts = np.zeros(t.size, dtype=bool)
    starts[600] = True
    p = truth.position_m.copy()
    p[:600] -= p[0]
    p[600:] -= p[600]          # a restart: the displacement counts from there
    p = p @ rz                 # the estimate's frame = the truth's turned by -yaw
    v = truth.velocity_mps @ rz
    var = np.full(t.size, 1e-6)
    c = covariance_consistency(t, p, v, var, var, truth, segment_start=starts, rotation=rz)
    assert c.position.nees_per_dof == pytest.approx([0.0] * 3, abs=1e-20)
    assert c.velocity.nees_per_dof == pytest.approx([0.0] * 3, abs=1e-20)
    wrong = covariance_consistency(t, p, v, var, var, truth, rotation=rz)
    assert wrong.position.inside_2sigma[1] == pytest.approx(0.6, abs=0.001)  # before 600


def test_zero_variance_left_out() -> None:
    e = np.zeros((4, 3))
    a = normalised_errors(e, np.array([0.0, 1.0, 1.0, 1.0]))
    assert a.samples == 3 and a.inside_2sigma == (1.0, 1.0, 1.0)
    none = normalised_errors(e, np.zeros(4))
    assert none.samples == 0 and np.isnan(none.nees_mean_per_dof)
    assert none.to_json()['inside_2sigma'] == [None, None, None]


def test_refused() -> None:
    t = np.linspace(0.0, 1.0, 5)
    truth = _truth(t + 10.0)
    z = np.zeros((5, 3))
    with pytest.raises(InputError, match='do not overlap'):
        covariance_consistency(t, z, z, np.ones(5), np.ones(5), truth)
    with pytest.raises(InputError, match=r'velocity_variance_m2ps2 must have shape \(5,\)'):
        covariance_consistency(t, z, z, np.ones(5), np.ones(4), _truth(t))
    with pytest.raises(InputError, match=r'rotation must have shape \(3, 3\)'):
        covariance_consistency(t, z, z, np.ones(5), np.ones(5), _truth(t), rotation=np.eye(2))
