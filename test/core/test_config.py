"""core.config.PipelineConfig: the pipeline's own configuration, validated in the core."""

from __future__ import annotations

import math

import pytest

from double_integrator_ros.core.errors import ConfigError
from double_integrator_ros.core.estimation.config import PipelineConfig
from double_integrator_ros.core.params import IntegratorParams


def test_defaults_are_the_papers_and_the_tables():
    from dataclasses import replace

    from double_integrator_ros.settings import NODE_DEFAULTS, validate

    cfg = PipelineConfig()
    assert cfg.params == IntegratorParams() and cfg.method == 'implicit'
    assert cfg.x0 == ((0.0, 0.0, 0.0),) * 3
    # the table's defaults come from here, except the node's tuned gains and stillness
    gains = {k: NODE_DEFAULTS[k] for k in ('epsilon', 'k1', 'k2', 'k3', 'alpha3')}
    node = replace(cfg, params=IntegratorParams(**gains), stillness=NODE_DEFAULTS['stillness'])
    assert set(NODE_DEFAULTS) == {*gains, 'stillness'}
    assert validate().pipeline == node


def test_x0_rows_become_float_tuples():
    cfg = PipelineConfig(x0=[[1, 2, 3], [4, 5, 6], [7, 8, 9]])
    assert cfg.x0 == ((1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0))


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'params': {'epsilon': 0.2}}, r'params must be an IntegratorParams'),
    ({'method': 'rk4'}, r"method must be one of implicit, euler, exact, got 'rk4'"),
    ({'method': 'exact'}, r"'exact'.*alpha3 = 1, got alpha3=0.3"),
    ({'method': 'euler', 'max_step_s': 0.01}, r"'euler' is unstable.*max_step=0.01"),
    ({'max_step_s': 0.0}, r'max_step must be >= 1e-06 s'),
    ({'world_frame': 'nwu'}, r"world_frame must be one of enu, ned, got 'nwu'"),
    ({'orientation_source': 'imu'},
     r"orientation_source must be one of message, estimate, auto, got 'imu'"),
    ({'stillness': 1}, r'stillness must be a bool, got 1'),
    ({'ahrs_gain': 0.0}, r'gain must be in \(0, 10\], got 0.0'),
    ({'bias_sigma_calibrated_mps2': -1.0}, r'bias_sigma_mps2 must be in \[0, 100\], got -1.0'),
    ({'still': 0.1}, r'still must be a StillnessParams, got 0.1'),
    ({'gravity_mps2': -9.8}, r'gravity_mps2 must be a finite number > 0, got -9.8'),
    ({'max_gap_s': math.nan}, r'max_gap_s must be a finite number > 0, got nan'),
    ({'max_accel_mps2': True}, r'max_accel_mps2 must be a finite number > 0, got True'),
    ({'imu_frame': None}, r'imu_frame must be a string, got None'),
    ({'x0': ((0.0, 0.0),) * 3}, r'x0 must be 3 finite \(x1, x2, x3\) rows'),
    ({'x0': ((math.inf, 0.0, 0.0),) + ((0.0, 0.0, 0.0),) * 2}, r'x0 must be 3 finite'),
])
def test_invalid_configs_are_refused_with_the_value(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        PipelineConfig(**kwargs)
