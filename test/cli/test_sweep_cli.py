"""The sweep command: CSV + PNGs written, numbers equal to the library call, clear errors."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from double_integrator_ros.cli.sweep import build_parser, main
from double_integrator_ros.core import IntegratorParams
from double_integrator_ros.core.analysis.sweep import (
    CSV_COLUMNS,
    ORBIT_COLUMNS,
    orbit_sweep,
    run_sweep,
)


def test_sweep_writes_csv_and_plots(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'o'
    rc = main(['--alpha3', '0.3,1', '--R', '3', '--amplitude', '1', '0.5', '--freqs', '1,8,30',
               '--samples', '4000', '--out', str(out), '--no-progress'])
    assert rc == 0
    for name in ('sweep.csv', 'bode.png', 'bode_relative.png', 'quality.png',
                 'describing_map.png'):
        f = out / name
        assert f.is_file() and f.stat().st_size > 0, name
    assert (out / 'bode.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    with (out / 'sweep.csv').open(newline='') as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 * 2 * 3 * 3
    assert tuple(rows[0]) == CSV_COLUMNS
    # same numbers as the library call
    ref = run_sweep([IntegratorParams.from_R(3, alpha3=0.3), IntegratorParams.from_R(3,
                                                                                   alpha3=1)],
                    [1.0, 0.5], [1.0, 8.0, 30.0], n_samples=4000)
    got = np.array([float(r['gain_db']) for r in rows])
    np.testing.assert_array_equal(got, [r['gain_db'] for r in ref.to_rows()])
    text = capsys.readouterr().out
    assert '12 lanes of 4000 samples' in text
    assert 'max |fit - discrete eq. 12|' in text


def test_paper_estimator_and_method_options(tmp_path: Path) -> None:
    rc = main(['--alpha3', '1', '--epsilon', '0.2', '--freqs', '0.1:5:10.1',
               '--method', 'euler', '--estimator', 'paper', '--samples', '5000',
               '--out', str(tmp_path), '--no-plots'])
    assert rc == 0
    with (tmp_path / 'sweep.csv').open(newline='') as fh:
        rows = list(csv.DictReader(fh))
    assert {r['method'] for r in rows} == {'euler'}
    assert {r['estimator'] for r in rows} == {'paper'}
    assert sorted({float(r['freq_hz']) for r in rows}) == pytest.approx([0.1, 5.1, 10.1])
    assert not (tmp_path / 'bode.png').exists()


def test_orbit_estimator(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(['--alpha3', '0.5,1', '--R', '4', '--freqs', '1,20', '--estimator', 'orbit',
               '--out', str(tmp_path)])
    assert rc == 0
    with (tmp_path / 'sweep.csv').open(newline='') as fh:
        rows = list(csv.DictReader(fh))
    with (tmp_path / 'orbit.csv').open(newline='') as fh:
        orbit = list(csv.DictReader(fh))
    assert tuple(rows[0]) == CSV_COLUMNS and tuple(orbit[0]) == ORBIT_COLUMNS
    assert {r['estimator'] for r in rows} == {'orbit'} and len(orbit) == len(rows) == 12
    ref = orbit_sweep([IntegratorParams.from_R(4, alpha3=0.5),
                       IntegratorParams.from_R(4, alpha3=1.0)],
                      [1.0], [1.0, 20.0])
    np.testing.assert_array_equal([float(r['gain_db']) for r in rows],
                                  [r['gain_db'] for r in ref.to_sweep_result().to_rows()])
    assert all(abs(float(r['check_db'])) < 1e-3 for r in orbit)
    assert (tmp_path / 'bode.png').is_file()
    assert '4 periodic orbits, estimator=orbit' in capsys.readouterr().out


@pytest.mark.parametrize(('argv', 'match'), [
    (['--freqs', '5:1:1'], 'empty grid'),
    (['--R', '0.5'], 'R=0.5'),
    (['--alpha3', '0.3', '--method', 'exact'], 'alpha3=0.3'),
    (['--k2', '0'], 'k2'),
    (['--amplitude', 'x'], "'x'"),
])
def test_errors_exit_2_with_message(argv: list[str], match: str,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['--freqs', '1', '--samples', '100'] + argv) == 2
    err = capsys.readouterr().err
    assert err.startswith('sweep: error:')
    assert match in err


def test_parser_defaults_are_the_papers() -> None:
    args = build_parser().parse_args([])
    assert args.freqs == '0.1:0.5:100'
    assert args.dt == 0.001
    assert args.samples == 50000
    assert args.method == 'implicit'
    assert args.max_step == 0.001
    assert args.estimator == 'steady'


def test_module_entry_point_help() -> None:
    env = dict(os.environ)
    proc = subprocess.run([sys.executable, '-m', 'double_integrator_ros', 'sweep', '--help'],
                          capture_output=True, text=True, env=env, timeout=120, check=False)
    assert proc.returncode == 0
    assert '--estimator' in proc.stdout and '--max-step' in proc.stdout


# --- sweep --aided: the aided observer's sweep (cli/sweep_aided.py) ----------------------
_AIDED = ['--aided', '--aided-tc', '1', '--aided-tb', '1', '--freqs', '0.1,1', '--dt', '0.01',
          '--epsilon', '0.2']


def test_aided_sweep_writes_csv_and_plots(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    from double_integrator_ros.core.analysis.aided import (
        AIDED_CSV_COLUMNS,
        AidedSweepOptions,
        sweep_aided,
    )
    out = tmp_path / 'a'
    rc = main(_AIDED + ['--aided-regime', 'pv', 'v', '--paths', 'accel', 'sum',
                        '--alpha', '1', '0.5', '--amplitude', '0.2', '--out', str(out)])
    assert rc == 0
    for name in ('sweep.csv', 'bode_aided.png', 'bode_aided_complementary.png',
                 'describing_aided.png'):
        f = out / name
        assert f.is_file() and f.stat().st_size > 0, name
    assert (out / 'bode_aided.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    with (out / 'sweep.csv').open(newline='') as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == AIDED_CSV_COLUMNS
    assert len(rows) == 2 * 2 * 2 * 2 * 2      # regime, path, alpha, frequency, signal
    # the numbers of the library call
    ref = sweep_aided('v', 'sum', [0.1, 1.0], 0.2, time_constant_s=1.0,
                      bias_time_constant_s=1.0,
                      params=IntegratorParams(epsilon=0.2, k3=1.0, alpha3=1.0),
                      options=AidedSweepOptions(dt_s=0.01))
    got = [float(r['gain_db']) for r in rows
           if (r['regime'], r['path'], r['alpha']) == ('v', 'sum', '1.0')]
    np.testing.assert_array_equal(got, [r['gain_db'] for r in ref.to_rows()])
    lin = [r for r in rows if r['alpha'] == '1.0']
    assert max(abs(float(r['dev_phase_deg'])) for r in lin) < 5.0
    text = capsys.readouterr().out
    assert 'crossover' in text and 'max |sim - closed form|' in text
    assert 'no closed form' in text


@pytest.mark.parametrize(('argv', 'match'), [
    (['--aided-regime', 'pva'], "'pva'"),
    (['--paths', 'imu'], "'imu'"),
    (['--aided-tc', '0'], '--aided-tc 0'),
    (['--freqs', '20'], 'Nyquist'),
])
def test_aided_errors_exit_2_with_message(argv: list[str], match: str,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert main(_AIDED + argv) == 2
    err = capsys.readouterr().err
    assert err.startswith('sweep --aided: error:')
    assert match in err


def test_aided_flag_in_the_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(['--help'])
    assert '--aided' in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(['--aided', '--help'])
    text = capsys.readouterr().out
    assert '--aided-tc' in text and '--aided-regime' in text
