"""Simulated GNSS fixes: the spec, the stamps, the seed, the error's sigma and correlation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from double_integrator_ros.core.aiding.measurements import Kind, SourceId
from double_integrator_ros.core.errors import ConfigError, InputError
from double_integrator_ros.core.evaluation.simulated_gnss import GnssSimSpec, simulate_gnss

S = 1_000_000_000
T0 = 1_685_620_800 * S


def _truth(n: int, dt_ns: int = 10_000_000) -> tuple[np.ndarray, np.ndarray]:
    t = T0 + np.arange(n) * dt_ns
    ts = (t - T0) * 1e-9
    return t, np.stack([np.cos(ts), np.sin(ts), 0.1 * ts], axis=1)



def test_gnss_sim_parse() -> None:
    spec = GnssSimSpec.parse('5:1.5:3:0.1:7')
    assert (spec.rate_hz, spec.sigma_h_m, spec.sigma_v_m, spec.delay_s, spec.seed) == (
        5.0, 1.5, 3.0, 0.1, 7)
    assert GnssSimSpec.parse('5:1.5:3:0.1').seed == 0
    assert GnssSimSpec.parse(spec.describe()) == spec


@pytest.mark.parametrize(('text', 'match'), [
    ('5:1:2', "GNSS simulation '5:1:2'.*four or five"),
    ('0:1:2:0', "'0:1:2:0'.*rate_hz must be in"),
    ('5:0:2:0', "'5:0:2:0'.*sigma_h_m must be in"),
    ('5:1:200:0', "'5:1:200:0'.*sigma_v_m must be in"),
    ('5:1:2:-0.1', "'5:1:2:-0.1'.*delay_s must be in"),
    ('5:1:2:0:x', "'5:1:2:0:x'.*invalid literal"),
    ('5:1:2:0:-3', "'5:1:2:0:-3'.*seed must be an integer >= 0"),
    ('a:1:2:0', "'a:1:2:0'.*could not convert"),
])
def test_gnss_sim_bad_specs(text: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match) as err:
        GnssSimSpec.parse(text)
    assert '\n' not in str(err.value)


def test_gnss_sim_stamps_rows_and_seed() -> None:
    t, p = _truth(3001)                         # 30 s at 100 Hz
    spec = GnssSimSpec.parse('5:1.5:3:0.25:11')
    m = simulate_gnss(t, p, spec)
    assert len(m) == 151                         # 0, 0.2, ..., 30 s
    np.testing.assert_array_equal(m.stamp_ns, T0 + np.arange(151) * 200_000_000
                                  + 250_000_000)
    np.testing.assert_array_equal(m.delay_ns, 0)
    assert (m.source == SourceId.GNSS).all() and (m.kind == Kind.POSITION).all()
    np.testing.assert_array_equal(m.sigma, np.tile([1.5, 1.5, 3.0], (151, 1)))
    again = simulate_gnss(t, p, spec)
    np.testing.assert_array_equal(again.value, m.value)
    other = simulate_gnss(t, p, GnssSimSpec.parse('5:1.5:3:0.25:12'))
    assert not np.allclose(other.value, m.value)
    # the truth under the noise: zero sigma is refused, so compare with a tiny one
    tiny = simulate_gnss(t, p, GnssSimSpec(5.0, 1e-9, 1e-9, 0.25))
    ts = (tiny.stamp_ns - 250_000_000 - T0) * 1e-9
    np.testing.assert_allclose(tiny.value, np.stack([np.cos(ts), np.sin(ts), 0.1 * ts], 1),
                               atol=1e-4)       # linear interpolation of the 100 Hz truth


def test_gnss_sim_noise_sigma_and_its_white_part() -> None:
    t = np.arange(0, 40_001) * 100_000_000     # 4000 s of truth at 10 Hz
    p = np.zeros((t.size, 3))
    spec = GnssSimSpec(10.0, 1.5, 3.0, 0.0, seed=5, markov_time_constant_s=20.0)
    e = simulate_gnss(t, p, spec).value
    sigma = np.array([1.5, 1.5, 3.0])
    # total: white + Gauss-Markov, 200 time constants -> ~7 % on each axis's sigma
    np.testing.assert_allclose(e.std(axis=0) / sigma, 1.0, atol=0.12)
    assert np.mean(e[:, :2].std(axis=0)) == pytest.approx(1.5, rel=0.08)
    # first differences: 2 var_white + (2 - 2 phi) var_markov ~ 2 var_white
    white = np.diff(e, axis=0).std(axis=0) / math.sqrt(2.0)
    phi = math.exp(-0.1 / 20.0)
    expect = np.sqrt(0.5 * sigma ** 2 + 0.5 * sigma ** 2 * (1 - phi))
    np.testing.assert_allclose(white, expect, rtol=0.02)
    # the slow part: lag-1 s autocorrelation of the smoothed error ~ exp(-1 / 20)
    lag = 10
    x = e[:, 0] - e[:, 0].mean()
    r = np.dot(x[:-lag], x[lag:]) / np.dot(x, x)
    assert r == pytest.approx(0.5 * math.exp(-1.0 / 20.0), abs=0.08)


def test_gnss_sim_input_checks() -> None:
    spec = GnssSimSpec.parse('1:1:1:0')
    with pytest.raises(InputError, match='>= 2 truth samples'):
        simulate_gnss(np.array([0]), np.zeros((1, 3)), spec)
    with pytest.raises(InputError, match='truth_position_m must have shape'):
        simulate_gnss(np.array([0, 1]), np.zeros((3, 3)), spec)
    with pytest.raises(InputError, match='integer array'):
        simulate_gnss(np.array([0.0, 1.0]), np.zeros((2, 3)), spec)
