"""sweep_node against integrator_node, both installed executables, on a random ROS domain.

The end-to-end result must be identical (bit for bit, compared as CSV bytes) to the
offline sweep of the same samples in lockstep mode.
"""

from __future__ import annotations

import csv
import json
import math
import random
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from double_integrator_ros.core.analysis.sweep import fit_records
from double_integrator_ros.core.analysis.sweep_plan import (
    SweepPlan,
    offline_records,
    offline_sweep,
)
from double_integrator_ros.core.params import IntegratorParams
from double_integrator_ros.csvio import write_sweep_csv

pytest.importorskip('rclpy')

SWEEP_TIMEOUT_S = 120.0
#: The node under test runs the paper's Section IV setting with stillness off
#: (config/paper.yaml): the sweep's sinusoids are smooth and vibration-free, which the
#: stillness detector cannot tell from rest (the node's default stillness:=true would hold
#: them at zero velocity), and the offline references below use IntegratorParams().
PAPER_ARGS = ['--params-file', str(Path(__file__).resolve().parents[2] / 'config' / 'paper.yaml')]


@pytest.fixture(autouse=True)
def _own_domain(ros_env: dict[str, str], monkeypatch: pytest.MonkeyPatch) -> None:
    """A random domain in 101..232, away from the 1..100 the other suites draw from: a
    second node on the same domain would (detectably) spoil the sweep."""
    domain = str(random.SystemRandom().randint(101, 232))
    ros_env['ROS_DOMAIN_ID'] = domain
    monkeypatch.setenv('ROS_DOMAIN_ID', domain)


def _run_sweep_node(launch: Callable, params: dict) -> tuple[int, str]:
    proc = launch('sweep_node', {'wait_for_node': 30.0, **params})
    try:
        code = proc.proc.wait(timeout=SWEEP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        code = None
    return code, proc.output()


def _offline_csv(tmp_path: Path, res) -> bytes:
    path = tmp_path / 'offline.csv'
    write_sweep_csv(res, path)
    return path.read_bytes()


def test_lockstep_paper_is_identical_to_offline(launch: Callable, tmp_path: Path) -> None:
    launch('integrator_node', ros_args=PAPER_ARGS)
    out = tmp_path / 'out'
    code, log = _run_sweep_node(launch, {
        'freqs': '1,4,13', 'n_samples': 1500, 'estimator': 'paper', 'plot': True,
        'output_dir': str(out), 'sample_period_ns': 1_000_000})
    assert code == 0, log
    params = IntegratorParams()          # config/paper.yaml: the paper's Section IV set
    plan = SweepPlan('1,4,13', 1.0, 1_000_000, 1500)
    records = np.load(out / 'records.npy')
    assert np.array_equal(records, offline_records(params, plan))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)
        ref = offline_sweep(params, plan, estimator='paper', start='zero')
    assert (out / 'sweep.csv').read_bytes() == _offline_csv(tmp_path, ref)
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['lost'] == 0 and summary['fitted'] == [True, True, True]
    assert summary['samples_complete'] == 3 * 1500
    rows = list(csv.DictReader((out / 'samples.csv').open()))
    assert [int(r['complete']) for r in rows] == [1500, 1500, 1500]
    assert '[3/3] 13 Hz' in log
    for png in ('bode.png', 'bode_relative.png', 'quality.png'):   # the offline sweep's
        assert (out / png).stat().st_size > 10_000


def test_lockstep_window_steady_offline_start(launch: Callable, ros, tmp_path: Path) -> None:
    """Linear node, window of 4, start=auto: the node is set to the periodic steady state
    before each reset, so the result equals run_sweep's default steady sweep."""
    launch('integrator_node', {'alpha3': 1.0, 'initial_velocity': [0.0, 0.5, 0.0]},
           ros_args=PAPER_ARGS)
    out = tmp_path / 'out'
    code, log = _run_sweep_node(launch, {
        'freqs': '0.5:1.5:3.5', 'n_samples': 2000, 'estimator': 'steady', 'start': 'auto',
        'window': 4, 'amplitude': 2.0, 'output_dir': str(out), 'plot': False})
    assert code == 0, log
    params = IntegratorParams(alpha3=1.0)
    plan = SweepPlan('0.5:1.5:3.5', 2.0, 1_000_000, 2000)
    x0 = plan.lanes(params, start='periodic').x0
    assert np.array_equal(np.load(out / 'records.npy'), offline_records(params, plan, x0=x0))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)
        ref = offline_sweep(params, plan, estimator='steady', start=None)
    assert ref.start == ('periodic',)
    assert (out / 'sweep.csv').read_bytes() == _offline_csv(tmp_path, ref)
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['start'] == 'periodic' and summary['lost'] == 0
    # the node under test got its own initial state back
    assert ros.get_parameters('integrator_node', 'initial_velocity') == [[0.0, 0.5, 0.0]]


def test_realtime_never_fits_a_frequency_with_losses(launch: Callable,
                                                     tmp_path: Path) -> None:
    """Realtime pacing: every fitted frequency equals the offline fit; one with a lost
    sample is reported and left NaN (on a quiet machine usually nothing is lost)."""
    launch('integrator_node', ros_args=PAPER_ARGS)
    out = tmp_path / 'out'
    code, log = _run_sweep_node(launch, {
        'freqs': '5,20', 'n_samples': 600, 'pacing': 'realtime', 'estimator': 'paper',
        'sample_period_ns': 2_000_000, 'plot': False, 'output_dir': str(out)})
    assert code == 0, log
    params = IntegratorParams()
    plan = SweepPlan('5,20', 1.0, 2_000_000, 600)
    records = np.load(out / 'records.npy')
    summary = json.loads((out / 'summary.json').read_text())
    fitted = np.array(summary['fitted'])
    stats = summary['per_frequency']
    assert [s['lost'] == 0 for s in stats] == fitted.tolist()
    assert all(s['rate_hz'] > 0 for s in stats)
    ref_rec = offline_records(params, plan)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)
        got = fit_records(plan.lanes(params, estimator='paper', start='zero'),
                          np.where(fitted[:, None, None], records, 0.0), valid=fitted)
        ref = offline_sweep(params, plan, estimator='paper', start='zero')
    rows = list(csv.DictReader((out / 'sweep.csv').open()))
    for i in range(plan.n_freqs):
        sel = [r for r in rows if float(r['freq_hz']) == plan.freq_hz[i]]
        if fitted[i]:
            assert np.array_equal(records[i], ref_rec[i])
            assert np.array_equal(got.gain_db[0, 0, i], ref.gain_db[0, 0, i])
            assert [float(r['gain_db']) for r in sel] == ref.gain_db[0, 0, i].tolist()
        else:
            assert all(math.isnan(float(r['gain_db'])) for r in sel)


def _run_failing(env: dict[str, str], params: dict) -> tuple[int, str]:
    """Run sweep_node outside the launch fixture (which requires exit status 0)."""
    cmd = [str(Path(sys.executable).parent / 'sweep_node'), '--ros-args']
    for k, v in params.items():
        cmd += ['-p', f'{k}:={v}']
    done = subprocess.run(cmd, env=env, capture_output=True, text=True,
                          timeout=SWEEP_TIMEOUT_S, check=False)
    return done.returncode, done.stdout + done.stderr


@pytest.mark.parametrize(('param', 'value', 'match'), [
    ('axis', 'w', "axis must be one of x, y, z, got 'w'"),
    ('pacing', 'fast', "pacing must be one of lockstep, realtime, got 'fast'"),
    ('freqs', "'3:-1:1'", "frequency grid step must be > 0, got -1.0 in '3:-1:1'"),
    ('window', '0', 'Parameter window out of range'),
    ('amplitude', '2', "'amplitude' to '2' of type 'INTEGER', expecting type 'DOUBLE'"),
    ('frame_id', '/imu', "frame_id must not start with '/' (tf2 refuses it)"),
])
def test_bad_parameters_exit_2_with_the_reason(ros_env: dict[str, str], tmp_path: Path,
                                               param: str, value: str, match: str) -> None:
    code, log = _run_failing(ros_env, {param: value, 'output_dir': str(tmp_path / 'o')})
    assert code == 2, log
    assert match in log


def test_no_node_under_test_is_a_clear_error(ros_env: dict[str, str],
                                             tmp_path: Path) -> None:
    code, log = _run_failing(ros_env, {'wait_for_node': 1.0,
                                       'output_dir': str(tmp_path / 'o')})
    assert code == 1, log
    assert "node under test 'integrator_node' not found within wait_for_node=1.0 s" in log


def test_shipped_config_is_the_parameter_table() -> None:
    from double_integrator_ros.settings import SWEEP_PARAMS, load_params_yaml
    path = Path(__file__).resolve().parents[2] / 'config' / 'sweep.yaml'
    assert path.read_text(encoding='utf-8') == SWEEP_PARAMS.render_yaml(), (
        'config/sweep.yaml is out of date: python -m double_integrator_ros.settings '
        '--node sweep_node config/sweep.yaml')
    assert load_params_yaml(path, 'sweep_node') == SWEEP_PARAMS.defaults()


def test_a_second_node_on_the_topics_is_refused(launch: Callable, ros_env: dict[str, str],
                                                tmp_path: Path) -> None:
    """Two nodes answering on the same topics would mix their outputs into one record."""
    nodes = [launch('integrator_node', ros_args=PAPER_ARGS),
             # renamed: the file's integrator_node section does not apply to it
             launch('integrator_node', {'stillness': False},
                    ros_args=['-r', '__node:=other_integrator'])]
    t0 = time.monotonic()
    while not all('integrating imu/data' in n.output() for n in nodes):
        assert time.monotonic() - t0 < 60.0, [n.output() for n in nodes]
        time.sleep(0.2)
    code, log = _run_failing(ros_env, {'wait_for_node': 3.0,
                                       'output_dir': str(tmp_path / 'o')})
    assert code == 1, log
    assert '2 publishers on /integrator/position' in log and 'other_integrator' in log


def test_settle_mode_vertical_axis_ned(launch: Callable, tmp_path: Path) -> None:
    """No resets between frequencies (state carried over), sine on z through NED gravity:
    the records equal the offline run through the whole schedule of what the node sees."""
    launch('integrator_node', {'world_frame': 'ned', 'imu_frame': 'imu_z'},   # frame: auto
           ros_args=PAPER_ARGS)
    out = tmp_path / 'out'
    code, log = _run_sweep_node(launch, {
        'freqs': '2,6', 'n_samples': 1200, 'between': 'settle', 'axis': 'z',
        'estimator': 'steady', 'plot': False, 'output_dir': str(out)})
    assert code == 0, log
    params = IntegratorParams()
    plan = SweepPlan('2,6', 1.0, 1_000_000, 1200, axis='z', world_frame='ned',
                     between='settle')
    records = np.load(out / 'records.npy')
    ref = offline_records(params, plan)             # seen=True: (a + g) - g, as the node
    assert np.array_equal(records, ref)
    assert records[1, 0, 1] != 0.0                  # the state carried over
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)
        fit = fit_records(plan.lanes(params, estimator='steady', start='zero'), ref)
    write_sweep_csv(fit, tmp_path / 'offline.csv')
    assert (out / 'sweep.csv').read_bytes() == (tmp_path / 'offline.csv').read_bytes()


def test_frame_id_the_node_rejects_is_refused(launch: Callable, ros_env: dict[str, str],
                                              tmp_path: Path) -> None:
    launch('integrator_node', {'imu_frame': 'imu_a'}, ros_args=PAPER_ARGS)
    code, log = _run_failing(ros_env, {'frame_id': 'imu_b', 'output_dir': str(tmp_path / 'o')})
    assert code == 2, log
    assert "frame_id='imu_b' but the node under test accepts only imu_frame='imu_a'" in log


def test_target_with_stillness_on_is_refused(launch: Callable, ros_env: dict[str, str],
                                             tmp_path: Path) -> None:
    """Zero-velocity updates would corrupt the response: one line naming the parameter."""
    launch('integrator_node', {'stillness': True})
    code, log = _run_failing(ros_env, {'output_dir': str(tmp_path / 'o')})
    assert code == 2, log
    assert 'the node under test has stillness=True' in log and 'stillness:=false' in log
