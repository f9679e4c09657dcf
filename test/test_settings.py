from __future__ import annotations

import math
from pathlib import Path

import pytest

from double_integrator_ros import settings
from double_integrator_ros.core.errors import ConfigError
from double_integrator_ros.core.estimation.config import PipelineConfig
from double_integrator_ros.core.params import IntegratorParams
from double_integrator_ros.settings import (
    INTEGRATOR_PARAMS,
    NODE_DEFAULTS,
    SWEEP_PARAMS,
    load_params_yaml,
    parse_value,
    validate,
    validate_sweep,
)

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'integrator.yaml'
PAPER = CONFIG.with_name('paper.yaml')
QUADROTOR = CONFIG.with_name('quadrotor.yaml')


def test_defaults_validate_to_the_node_defaults():
    s = validate()
    cfg = s.pipeline
    p = cfg.params
    # the tuned general-purpose setting (docs/evaluation.md), stillness on
    assert (p.epsilon, p.k1, p.k2, p.k3, p.alpha3) == (0.1, 1e-6, 1e-3, 1.0, 1.0)
    assert cfg.stillness is True and cfg.orientation_source == 'auto'
    assert {k: s.values[k] for k in NODE_DEFAULTS} == dict(NODE_DEFAULTS)
    assert cfg.method == 'implicit' and cfg.world_frame == 'enu'
    assert cfg.gravity_mps2 == 9.80665
    assert cfg.x0 == ((0.0, 0.0, 0.0),) * 3
    assert set(s.values) == set(INTEGRATOR_PARAMS.names)
    assert (s.odom_frame, s.base_frame, s.imu_queue_depth) == ('odom', 'base_link', 50)
    assert s.fast_path and s.publish_odometry and s.publish_vectors
    assert (s.diagnostics_period_s, s.log_throttle_s) == (1.0, 5.0)


@pytest.mark.parametrize('table', [INTEGRATOR_PARAMS, SWEEP_PARAMS])
def test_every_spec_is_complete(table):
    check = validate if table is INTEGRATOR_PARAMS else validate_sweep
    for spec in table:
        assert spec.type in settings.TYPES
        assert spec.description
        check({spec.name: spec.default})  # the default is valid on its own
        if spec.low is not None and spec.high is not None:
            assert spec.low < spec.high


def test_core_defaults_stay_the_papers():
    """The node's defaults differ; the core's (paper reproduction, core tests) do not."""
    core = PipelineConfig()
    assert core.params == IntegratorParams(epsilon=0.2, k1=0.1, k2=0.1, k3=1.0, alpha3=0.3)
    assert core.stillness is False
    assert validate().pipeline.params != core.params


def test_paper_yaml_is_section_iv():
    values = load_params_yaml(PAPER)
    cfg = validate(values).pipeline
    assert cfg.params == IntegratorParams()      # eps 0.2, k (0.1, 0.1, 1), alpha3 0.3
    assert cfg.stillness is False and cfg.orientation_source == 'message'
    # everything else is the node's default
    rest = {k: v for k, v in validate(values).values.items() if k not in values}
    assert rest == {k: v for k, v in validate().values.items() if k not in values}


def test_quadrotor_yaml_validates():
    values = load_params_yaml(QUADROTOR)
    p = validate(values).pipeline
    assert (p.params.epsilon, p.params.k1, p.params.k2, p.params.alpha3) == (
        values['epsilon'], values['k1'], values['k2'], values['alpha3'])
    assert p.stillness is True


def test_partial_dict_and_base():
    cfg = validate({'epsilon': 0.3, 'k2': 0.1})
    assert cfg.pipeline.params.epsilon == 0.3
    cfg2 = validate({'k3': 2.0}, base=cfg.values)
    assert cfg2.pipeline.params.epsilon == 0.3 and cfg2.pipeline.params.k3 == 2.0
    assert cfg2.replace(k1=0.2).pipeline.params.k1 == 0.2


def test_initial_state_layout():
    cfg = validate({'initial_position': [1, 2, 3], 'initial_velocity': [4, 5, 6]})
    assert cfg.pipeline.x0 == ((1.0, 4.0, 0.0), (2.0, 5.0, 0.0), (3.0, 6.0, 0.0))


@pytest.mark.parametrize(('params', 'match'), [
    ({'epsilon': 1.0}, r'epsilon must be in \(0, 1\).*epsilon=1.0'),
    ({'epsilon': 0.0}, r'epsilon must be in \(0, 1\).*epsilon=0.0'),
    ({'epsilon': 'a'}, r"epsilon must be a number.*'a'"),
    ({'epsilon': math.nan}, r'epsilon must be finite, got nan'),
    ({'k1': -1.0}, r'k1 must be in \(0, inf\).*k1=-1.0'),
    ({'alpha3': 1.5}, r'alpha3 must be in \(0, 1\].*alpha3=1.5'),
    ({'k2': 0.001, 'k1': 0.1, 'epsilon': 0.9, 'alpha3': 1.0}, r'k2 must be > .*eq. 7.*k2=0.001'),
    ({'k2': 0.01, 'k1': 0.1, 'epsilon': 0.9, 'alpha3': 0.3}, r'k2 must be > .*eq. 4.*k2=0.01'),
    ({'method': 'rk4'}, r"method must be one of implicit, euler, exact, got 'rk4'"),
    ({'method': 'exact', 'alpha3': 0.3}, r"'exact'.*alpha3 = 1, got alpha3=0.3"),
    ({'method': 'euler', 'max_step': 0.01}, r"'euler' is unstable.*max_step=0.01"),
    ({'world_frame': 'nwu'}, r"world_frame must be one of enu, ned, got 'nwu'"),
    ({'gravity': -9.8}, r'gravity must be in \(0, 100\] m/s\^2, got gravity=-9.8'),
    ({'stillness': 1}, r'stillness must be a bool, got 1'),
    ({'orientation_source': 'imu'}, r"orientation_source must be one of message, estimate, auto"),
    ({'still_window': 0.0}, r'still_window must be in \(0.001, 10\] s'),
    ({'still_accel_std_max': 1.5}, r'still_accel_std_max must be in \(0, 1\] m/s\^2'),
    ({'bias_max': 0.0}, r'bias_max must be in \(0, 5\] m/s\^2'),
    ({'still_world_accel_max': 0.0}, r'still_world_accel_max must be in \(0, 2\] m/s\^2'),
    ({'still_world_accel_max': 2.5}, r'still_world_accel_max must be in \(0, 2\] m/s\^2'),
    ({'ahrs_accel_rejection': 91.0}, r'ahrs_accel_rejection must be in \[0, 90\] deg'),
    ({'bias_sigma': -0.1}, r'bias_sigma must be in \[0, 100\]'),
    ({'max_gap': 0.0}, r'max_gap must be in \(0, 3600\] s, got max_gap=0.0'),
    ({'initial_position': [1.0, 2.0]}, r'initial_position must be a list of 3 numbers'),
    ({'initial_velocity': [1.0, math.inf, 0.0]}, r'initial_velocity must be finite'),
    ({'odom_frame': 3}, r'odom_frame must be a string, got 3'),
    ({'epsilonn': 0.2}, r"unknown parameter 'epsilonn'"),
    ({'imu_queue_depth': 2.5}, r'imu_queue_depth must be an integer, got 2.5'),
    ({'imu_queue_depth': 0}, r'imu_queue_depth must be in \[1, 10000\] messages, got'),
])
def test_invalid_values_are_named(params, match):
    with pytest.raises(ConfigError, match=match):
        validate(params)


def test_ros_standard_params_are_ignored():
    assert validate({'use_sim_time': True}).values == validate().values


def test_shipped_yaml_matches_table():
    assert CONFIG.read_text(encoding='utf-8') == INTEGRATOR_PARAMS.render_yaml(), (
        'config/integrator.yaml is out of date: python -m double_integrator_ros.settings '
        'config/integrator.yaml')


def test_render_cli_writes_the_file(tmp_path, capsys):
    from double_integrator_ros.settings.__main__ import main

    assert main([str(tmp_path / 'i.yaml')]) == 0
    assert (tmp_path / 'i.yaml').read_text(encoding='utf-8') == CONFIG.read_text(
        encoding='utf-8')
    assert main(['--node', 'sweep_node']) == 0
    assert capsys.readouterr().out == SWEEP_PARAMS.render_yaml()


def test_shipped_yaml_loads_to_defaults():
    values = load_params_yaml(CONFIG)
    assert set(values) == set(INTEGRATOR_PARAMS.names)
    assert validate(values).values == validate().values


def test_yaml_comments_give_unit_and_default():
    text = INTEGRATOR_PARAMS.render_yaml()
    assert '# === Integrator' in text
    comments = ' '.join(line.strip().lstrip('#').strip() for line in text.splitlines())
    assert '[double; m/s^2; (0, 100]; default 9.80665]' in comments
    assert 'read-only: set at start' in text


def test_load_params_yaml_sections(tmp_path):
    p = tmp_path / 'p.yaml'
    p.write_text('/**:\n  ros__parameters:\n    use_sim_time: true\n    epsilon: 0.3\n'
                 'integrator_node:\n  ros__parameters:\n    epsilon: 0.1\n    k1: 0.2\n'
                 'other_node:\n  ros__parameters:\n    epsilon: 0.5\n', encoding='utf-8')
    values = load_params_yaml(p)
    assert values == {'use_sim_time': True, 'epsilon': 0.1, 'k1': 0.2}
    assert validate(values).pipeline.params.epsilon == 0.1
    assert load_params_yaml(p, node_name='other_node')['epsilon'] == 0.5


def test_load_params_yaml_namespaced(tmp_path):
    p = tmp_path / 'p.yaml'
    p.write_text('/robot/integrator_node:\n  ros__parameters:\n    k1: 0.3\n'
                 '/robot/other_integrator_node:\n  ros__parameters:\n    k1: 0.4\n',
                 encoding='utf-8')
    assert load_params_yaml(p) == {'k1': 0.3}


def test_load_params_yaml_slash_and_nested(tmp_path):
    p = tmp_path / 'p.yaml'
    p.write_text('/integrator_node:\n  ros__parameters:\n    a:\n      b: 1\n', encoding='utf-8')
    assert load_params_yaml(p) == {'a.b': 1}


@pytest.mark.parametrize(('text', 'match'), [
    ('other:\n  ros__parameters:\n    k1: 1\n', r"no ros__parameters for node 'integrator_node'"),
    ('integrator_node:\n  k1: 1\n', r"section 'integrator_node' must contain ros__parameters"),
    ('[1, 2', r'is not valid YAML'),
    ('- 1\n', r'must map node names to ros__parameters'),
])
def test_load_params_yaml_errors(tmp_path, text, match):
    p = tmp_path / 'p.yaml'
    p.write_text(text, encoding='utf-8')
    with pytest.raises(ConfigError, match=match):
        load_params_yaml(p)


def test_huge_params_file_is_refused_before_parsing(tmp_path, capsys):
    """A parameter file is parsed whole (pure-Python YAML, ~1 s per MB): bounded first."""
    from double_integrator_ros.cli import replay
    from double_integrator_ros.settings.yamlio import MAX_PARAMS_FILE_BYTES

    p = tmp_path / 'p.yaml'
    body = b'integrator_node:\n  ros__parameters:\n    k1: 0.2\n'
    for size in (MAX_PARAMS_FILE_BYTES, MAX_PARAMS_FILE_BYTES + 1):
        p.write_bytes(body + b'#' + b'x' * (size - len(body) - 2) + b'\n')
        assert p.stat().st_size == size
        if size == MAX_PARAMS_FILE_BYTES:
            assert load_params_yaml(p) == {'k1': 0.2}
    with pytest.raises(ConfigError, match=rf"parameter file {str(p)!r} is {size} bytes, more "
                                          rf"than the {MAX_PARAMS_FILE_BYTES}"):
        load_params_yaml(p)
    # the replay CLI: one line, exit 2, before the bag is read
    assert replay.main([str(tmp_path / 'no-bag'), '--out', str(tmp_path / 'out'),
                        '--params-file', str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and f'is {size} bytes' in err, err


def test_load_params_yaml_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r'cannot read parameter file'):
        load_params_yaml(tmp_path / 'nope.yaml')


# --- issue 14 item 8: frame ids are TF frame ids ------------------------------------------

@pytest.mark.parametrize(('params', 'match'), [
    ({'odom_frame': ''}, r"odom_frame must not be empty"),
    ({'base_frame': ''}, r"base_frame must not be empty"),
    ({'odom_frame': 'x' * 1_000_000}, r"odom_frame must be at most 256 characters.*"
                                      r"odom_frame='xxx.*\(1000000 characters\)"),
    ({'base_frame': 'b' * 257}, r'base_frame must be at most 256 characters'),
    ({'imu_frame': 'i' * 257}, r'imu_frame must be at most 256 characters'),
    ({'odom_frame': '/odom'}, r"odom_frame must not start with '/'.*odom_frame='/odom'"),
    ({'imu_frame': '/imu'}, r"imu_frame must not start with '/'"),
    ({'base_frame': 'base link'}, r"base_frame must be a TF frame id.*'base link'"),
    ({'odom_frame': 'odöm'}, r"odom_frame must be a TF frame id"),
    ({'imu_frame': 'imu\n'}, r"imu_frame must be a TF frame id"),
])
def test_frame_ids_are_validated(params, match):
    with pytest.raises(ConfigError, match=match):
        validate(params)


def test_valid_frame_ids_and_empty_imu_frame():
    s = validate({'imu_frame': '', 'odom_frame': 'robot_1/odom', 'base_frame': 'a.b-c_9'})
    assert s.pipeline.imu_frame == '' and s.odom_frame == 'robot_1/odom'
    assert validate({'base_frame': 'b' * 256}).base_frame == 'b' * 256


def test_sweep_frame_id_is_validated():
    assert validate_sweep({'frame_id': ''})['frame_id'] == ''
    with pytest.raises(ConfigError, match=r"frame_id must not start with '/'"):
        validate_sweep({'frame_id': '/imu'})


# --- issue 14 item 9: values parse as YAML 1.2 --------------------------------------------

@pytest.mark.parametrize(('text', 'value'), [
    ('2e-1', 0.2), ('1E3', 1000.0), ('.5', 0.5), ('-3', -3), ('2.0e-1', 0.2),
    ('true', True), ('false', False), ("'abc'", 'abc'), ('abc', 'abc'), ('', ''),
    ('[1, 2, 3]', [1, 2, 3]), ("'2e-1'", '2e-1'), ('{', '{'),
])
def test_parse_value_is_yaml_1_2(text, value):
    got = parse_value(text)
    assert got == value and type(got) is type(value)


def test_replay_param_accepts_2e_minus_1():
    from double_integrator_ros.cli.replay import node_parameters

    values = node_parameters(None, ['epsilon=2e-1', 'max_gap=1E0', 'k1=.05'])
    assert values == {'epsilon': 0.2, 'max_gap': 1.0, 'k1': 0.05}
    assert validate(values).pipeline.params.epsilon == 0.2


def test_params_file_numbers_are_yaml_1_2(tmp_path):
    p = tmp_path / 'p.yaml'
    p.write_text('integrator_node:\n  ros__parameters:\n    epsilon: 2e-1\n    k1: 1E-1\n',
                 encoding='utf-8')
    assert load_params_yaml(p) == {'epsilon': 0.2, 'k1': 0.1}


# --- the table machinery ----------------------------------------------------------------

def test_usage_lists_every_parameter():
    text = INTEGRATOR_PARAMS.usage(['usage: x'])
    assert text.startswith('usage: x\n')
    for spec in INTEGRATOR_PARAMS:
        assert f'  {spec.name}' in text
    assert 'gravity [m/s^2] = 9.80665 ((0, 100]): magnitude of gravity' in text


def test_sweep_table_yaml_round_trip():
    values = load_params_yaml_text(SWEEP_PARAMS.render_yaml(), 'sweep_node')
    assert values == SWEEP_PARAMS.defaults()
    assert validate_sweep(values) == validate_sweep()


def load_params_yaml_text(text, node):
    import tempfile
    from pathlib import Path as P

    with tempfile.TemporaryDirectory() as d:
        f = P(d) / 'p.yaml'
        f.write_text(text, encoding='utf-8')
        return load_params_yaml(f, node_name=node)


@pytest.mark.parametrize(('params', 'match'), [
    ({'axis': 'w'}, r"axis must be one of x, y, z, got 'w'"),
    ({'window': 0}, r'window must be in \[1, 1000\] samples, got window=0'),
    ({'freqs': '3:-1:1'}, r'frequency grid step must be > 0'),
    ({'target_node': ' '}, r'target_node must name the node under test'),
    ({'between': 'settle', 'start': 'ideal'}, r"between='settle' never resets"),
    ({'amplitude': 'a'}, r'amplitude must be a number'),
])
def test_sweep_invalid_values_are_named(params, match):
    with pytest.raises(ConfigError, match=match):
        validate_sweep(params)


def test_sweep_grid_as_number_or_list():
    assert validate_sweep({'freqs': 5})['freqs'] == '5'
    assert validate_sweep({'freqs': [1, 2.5]})['freqs'] == '1.0,2.5'
