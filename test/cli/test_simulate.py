from __future__ import annotations

import json

import numpy as np
import pytest

from double_integrator_ros.cli import simulate as cli
from double_integrator_ros.core.analysis.signals import paper_noise


def _load(path):
    with open(path) as f:
        header = f.readline().strip().split(',')
    return header, np.loadtxt(path, delimiter=',', skiprows=1)


def test_default_paper_scenario_files(tmp_path):
    assert cli.main(['--out', str(tmp_path), '--duration', '5', '--window', '1:5']) == 0
    header, data = _load(tmp_path / 'simulate.csv')
    assert tuple(header) == cli.CSV_COLUMNS
    assert data.shape == (5001, 8)
    t, a, x1, x2, x3, t1, t2, t3 = data.T
    np.testing.assert_allclose(t[:3], [0.0, 0.001, 0.002])
    np.testing.assert_allclose(x1[0], 0.0)
    np.testing.assert_allclose(x2[0], 1.0)  # the paper's x(0) = (0, 1, 0)
    np.testing.assert_allclose(t3, -0.1 * 3.14 ** 2 * np.sin(3.14 * t), atol=1e-9)
    np.testing.assert_allclose(t2, 0.314 * np.cos(3.14 * t), atol=1e-9)
    np.testing.assert_allclose(t1, 0.1 * np.sin(3.14 * t), atol=1e-9)
    np.testing.assert_allclose(a - t3, paper_noise()(t), atol=1e-9)
    # alpha3 = 0.3: x3 follows the noisy input within the invariant band of
    # test_signals (3.7e-3 for this scenario), so its error to a03 is the noise
    late = t >= 1.0
    assert np.max(np.abs(x3 - a)[late]) < 3.7e-3
    rep = json.loads((tmp_path / 'simulate_rms.json').read_text())
    w = rep['windows'][0]
    assert (w['start_s'], w['stop_s']) == (1.0, 5.0)
    assert w['rms_x3_m_s2'] == pytest.approx(np.sqrt(np.mean((x3 - t3)[late] ** 2)), rel=1e-6)
    assert w['rms_x3_m_s2'] == pytest.approx(paper_noise().rms(), rel=0.03)
    assert (tmp_path / 'simulate.png').stat().st_size > 10000


def test_custom_sine_linear_no_noise(tmp_path):
    # a 1 Hz sine of amplitude 0.5, linear integrator, started on the truth so that the slow
    # mode is not excited: after the fast transient x3 - a is the eq. 12 steady-state error
    # |H3(j w) - 1| * 0.5 (about 5e-3: the eps^4 s / k3 lag); max_step 1e-5 s makes backward
    # Euler's own lag (w h / 2 = 3e-5 rad) negligible
    w = 2 * np.pi
    s = 1j * w
    e = 0.2
    h3 = s ** 2 / (e ** 4 * s ** 3 + s ** 2 + 0.1 * e ** 2 * s + 0.1 * e)
    want = abs(h3 - 1) * 0.5
    args = ['--out', str(tmp_path), '--prefix', 'c', '--duration', '4', '--alpha3', '1',
            '--sine', f'0.5,{w!r}', '--no-noise', '--x0', '0', f'{-0.5 / w!r}', '0',
            '--max-step', '1e-5', '--no-plot', '--csv-every', '10']
    assert cli.main(args) == 0
    header, data = _load(tmp_path / 'c.csv')
    assert data.shape == (401, 8)
    t, a, x1, x2, x3, t1, t2, t3 = data.T
    np.testing.assert_allclose(a, 0.5 * np.sin(w * t), atol=1e-9)
    np.testing.assert_allclose(t2, -0.5 / w * np.cos(w * t), atol=1e-9)
    late = t > 0.5
    assert np.max(np.abs(x3 - a)[late]) == pytest.approx(want, rel=0.05)
    assert not (tmp_path / 'c.png').exists()


@pytest.mark.parametrize('args, match', [
    (['--R', '0.5'], 'R = 1/epsilon must be > 1'),
    (['--alpha3', '1.5'], 'alpha3 must be in'),
    (['--dt', '0'], 'dt_s must be > 0'),
    (['--window', '30:40'], 'contains no sample'),
    (['--method', 'exact'], "method 'exact'"),
])
def test_bad_values_exit_2_with_message(tmp_path, capsys, args, match):
    assert cli.main(['--out', str(tmp_path), '--duration', '1', '--no-plot'] + args) == 2
    assert match in capsys.readouterr().err


def test_bad_sine_is_a_usage_error(capsys):
    with pytest.raises(SystemExit):
        cli.main(['--sine', '1,-3'])
    assert 'omega_rad_s must be > 0' in capsys.readouterr().err
