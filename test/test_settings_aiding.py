"""The aided-navigation parameters: table entries, AidingSettings, converters, errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from double_integrator_ros.core.aiding import AIDING_RANGES, AidingConfig, SourceId
from double_integrator_ros.core.errors import ConfigError
from double_integrator_ros.settings import INTEGRATOR_PARAMS, load_params_yaml, validate
from double_integrator_ros.settings.aiding import AIDING_SPECS, CONFIG_FIELDS

DATUM = [37.721000009, -122.472299089, 31.6392]


def test_off_by_default_and_the_rest_unchanged() -> None:
    s = validate()
    assert not s.aiding.enabled and s.aiding.topics.enabled == ()
    conv = s.aiding.converters()
    assert all(getattr(conv, f.name) is None for f in dataclasses.fields(conv))
    assert s.aiding.config == AidingConfig()
    # aiding parameters never touch the pipeline or the node-only settings
    other = validate({'aiding_time_constant_h': 10.0, 'gnss_sigma_h': 3.0,
                      'gnss_datum': DATUM, 'odometry_use': 'both'})
    assert other.pipeline == s.pipeline
    for f in dataclasses.fields(s):
        if f.name not in ('values', 'aiding'):
            assert getattr(other, f.name) == getattr(s, f.name)


def test_every_config_field_has_its_parameter() -> None:
    assert set(CONFIG_FIELDS.values()) == {f.name for f in dataclasses.fields(AidingConfig)}
    for name, field in CONFIG_FIELDS.items():
        spec = INTEGRATOR_PARAMS[name]
        assert spec.default == getattr(AidingConfig(), field)
        if field in AIDING_RANGES:
            r = AIDING_RANGES[field]
            assert (spec.low, spec.high, spec.open_low) == (r.lo, r.hi, not r.lo_closed)
    cfg = validate({'aiding_time_constant_v': 7.5, 'aiding_alpha': 0.5, 'heading_speed': 2.0,
                    'accel_noise_density': 0.02}).aiding.config
    assert (cfg.time_constant_v_s, cfg.alpha, cfg.heading_speed_mps,
            cfg.accel_noise_density) == (7.5, 0.5, 2.0, 0.02)


def test_every_aiding_entry_is_read_only_with_a_unit_or_choices() -> None:
    for spec in AIDING_SPECS:
        assert spec.read_only and spec.description
        assert spec.unit or spec.choices or spec.type == 'string', spec.name


def test_source_settings_and_converters() -> None:
    s = validate({'gnss_topic': '/gnss/fix', 'baro_topic': 'baro', 'pose_topic': '~/pose',
                  'gnss_sigma_h': 2.0, 'gnss_delay': 0.1, 'gnss_axes': 'xy',
                  'baro_sigma': 0.8, 'pose_axes': 'z', 'world_frame': 'ned'}).aiding
    assert s.enabled and s.topics.enabled == ('gnss', 'baro', 'pose')
    assert s.topics.as_dict() == {'gnss': '/gnss/fix', 'gnss_velocity': '', 'baro': 'baro',
                                  'odometry': '', 'pose': '~/pose'}
    assert (s.gnss.sigma_h_m, s.gnss.delay_s, s.gnss.axes, s.gnss.datum) == (2.0, 0.1, 'xy',
                                                                               None)
    assert s.baro.sigma_m == 0.8 and s.pose.axes == 'z' and s.world_frame == 'ned'
    conv = s.converters()
    assert conv.gnss_velocity is None and conv.odometry is None
    assert conv.gnss.world_frame == 'ned' and conv.baro.world_frame == 'ned'
    assert conv.gnss.datum is None                       # the first good fix, later
    assert s.converters(datum=tuple(DATUM)).gnss.datum == tuple(DATUM)   # e.g. the bag's
    a, b = s.converters(), s.converters()
    assert a.gnss is not b.gnss                          # fresh state per run


def test_datum_parameter_wins() -> None:
    s = validate({'gnss_topic': '/gnss/fix', 'gnss_datum': DATUM}).aiding
    assert s.gnss.datum == tuple(DATUM)
    assert s.converters(datum=(0.0, 0.0, 0.0)).gnss.datum == tuple(DATUM)
    fix = dataclasses.make_dataclass('F', ['stamp_ns', 'status', 'latitude_deg',
                                           'longitude_deg', 'altitude_m',
                                           'position_covariance', 'position_covariance_type'])
    rows = s.converters().gnss.convert(fix(5, 0, *DATUM, np.zeros(9), 0)).rows
    assert rows.value.tolist() == [[0.0, 0.0, 0.0]] and rows.source.tolist() == [SourceId.GNSS]


def test_gnss_datum_empty_none_and_three_numbers() -> None:
    assert validate().values['gnss_datum'] == []
    # ROS: an untyped [] in a parameter file (or -p gnss_datum:=[]) arrives as NOT_SET, None
    assert validate({'gnss_datum': None}).aiding.gnss.datum is None
    assert validate({'gnss_datum': [37, -122, 31]}).aiding.gnss.datum == (37.0, -122.0, 31.0)


@pytest.mark.parametrize(('params', 'match'), [
    ({'gnss_datum': [1.0, 2.0]}, r'gnss_datum must be a list of 0 or 3 numbers \(deg, deg, m\)'),
    ({'gnss_datum': 'here'}, 'gnss_datum must be a list of 0 or 3 numbers'),
    ({'gnss_datum': [91.0, 0.0, 0.0]}, r'gnss_datum: GNSS datum must be .* got \[91.0'),
    ({'gnss_sigma_h': 0.0}, r'gnss_sigma_h must be in \(0, 100\) m, got gnss_sigma_h=0.0'),
    ({'gnss_velocity_sigma': 100.0}, 'gnss_velocity_sigma must be in'),
    ({'baro_delay': 11.0}, r'baro_delay must be in \[0, 10\] s'),
    ({'gnss_axes': 'xyzw'}, 'gnss_axes must be one of xyz, xy, z, x, y, xz, yz'),
    ({'odometry_use': 'all'}, 'odometry_use must be one of position, velocity, both'),
    ({'aiding_alpha': 0.0}, r'aiding_alpha must be in \(0, 1\]'),
    ({'aiding_time_constant_h': 0.01}, 'aiding_time_constant_h must be in'),
    ({'gnss_topic': 'gnss fix'}, "gnss_topic must be '' .* got 'gnss fix'"),
    ({'pose_topic': '/1pose'}, "pose_topic must be '' .* got '/1pose'"),
    ({'baro_topic': '/baro/'}, "baro_topic must be ''"),
    ({'gnss_topic': '/fix', 'gnss_delay': 2.0},
     r'gnss_delay must be at most aiding_history \(1.0 s\).*got gnss_delay=2.0'),
])
def test_invalid_values_are_named(params, match) -> None:
    with pytest.raises(ConfigError, match=match):
        validate(params)


def test_a_long_delay_of_a_source_that_is_off_is_accepted() -> None:
    assert validate({'gnss_delay': 2.0}).aiding.gnss.delay_s == 2.0
    assert validate({'gnss_topic': '/fix', 'gnss_delay': 2.0,
                     'aiding_history': 3.0}).aiding.gnss.delay_s == 2.0


def test_params_file_with_aiding(tmp_path) -> None:
    p = tmp_path / 'p.yaml'
    p.write_text('integrator_node:\n  ros__parameters:\n    gnss_topic: /gnss/fix\n'
                 '    gnss_velocity_topic: /gnss/vel\n    gnss_datum: [37.7, -122.4, 31.6]\n'
                 '    world_frame: ned\n', encoding='utf-8')
    s = validate(load_params_yaml(p)).aiding
    assert s.topics.enabled == ('gnss', 'gnss_velocity') and s.gnss.datum == (37.7, -122.4,
                                                                               31.6)
