from __future__ import annotations

import csv
import json

from double_integrator_ros.cli import tune as cli


def test_tune_writes_report(tmp_path, capsys):
    rc = cli.main(['--band', '0.5', '5', '--noise', '50', '--alpha3-grid', '1',
                   '--R-grid', '3,4,5', '--out', str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    assert 'feasible: alpha3 = 1, R = 4' in out
    rep = json.loads((tmp_path / 'tune.json').read_text())
    assert rep['feasible'] is True
    assert rep['predicted']['inband_max_gain_error_db'] <= rep['spec']['gain_tol_db']
    assert rep['predicted']['inband_max_phase_error_deg'] <= rep['spec']['phase_tol_deg']
    with open(tmp_path / 'tune_candidates.csv') as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r['R']) for r in rows] == [3.0, 4.0, 5.0]
    assert (tmp_path / 'tune_bode.png').read_bytes()[:4] == b'\x89PNG'


def test_infeasible_exit_1_and_bad_band_exit_2(capsys):
    assert cli.main(['--band', '0.005', '1', '--noise', '20', '--alpha3-grid', '1',
                     '--gain-tol', '0.1', '--phase-tol', '1']) == 1
    assert 'NOT feasible' in capsys.readouterr().out
    assert cli.main(['--band', '5', '0.5', '--noise', '50']) == 2
    assert 'f_lo_hz < f_hi_hz' in capsys.readouterr().err
