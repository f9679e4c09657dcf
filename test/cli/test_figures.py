from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from double_integrator_ros.cli import figures as cli
from double_integrator_ros.core import IntegratorParams
from double_integrator_ros.core.analysis import analytic
from double_integrator_ros.core.analysis.signals import chatter_prediction
from double_integrator_ros.core.analysis.sweep import CSV_COLUMNS

EXPECTED = ['fig1.png', 'fig1_paper.csv', 'fig1_converged.csv', 'fig1_convergence.png',
            'fig2.png', 'fig2_paper.csv', 'fig2_converged.csv', 'fig2_convergence.png',
            'fig3.png', 'fig4.png', 'fig4_halving.png', 'fig5.png', 'fig6.png',
            'fig6_halving.png', 'summary.md', 'summary.json']


#: One Radau row in bench/orbit.py's cache format (values made up: only the plumbing is tested).
RADAU = [{'key': [0.5, 5.0, 10.1], 'gain_db': [-36.0, -16.0, 0.0],
          'phase_deg': [-179.0, -89.0, 1.0], 'floquet': 0.99, 'newton': 2, 'seconds': 1.0},
         {'key': [0.5, 5.0, 99.6], 'error': 'did not converge', 'seconds': 1.0}]


@pytest.fixture(scope='module')
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('figs')
    radau = out / 'radau.json'
    radau.write_text(json.dumps(RADAU))
    assert cli.main(['--out', str(out), '--quick', '--doc', str(out / 'doc.md'),
                     '--radau-json', str(radau)]) == 0
    return out


def test_quick_produces_all_files(quick_run):
    for name in EXPECTED:
        assert (quick_run / name).stat().st_size > 0, name
    for name in EXPECTED:
        if name.endswith('.png'):
            assert (quick_run / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_paper_csv_is_a_sweep_csv(quick_run):
    with open(quick_run / 'fig1_paper.csv') as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0].keys()) == CSV_COLUMNS
    # 9 parameter sets x 1 amplitude x 4 frequencies x 3 signals
    assert len(rows) == 9 * 4 * 3
    assert {r['method'] for r in rows} == {'euler'}
    assert {r['estimator'] for r in rows} == {'paper'}
    with open(quick_run / 'fig2_paper.csv') as fh:
        amps = {float(r['amplitude']) for r in csv.DictReader(fh)}
    assert amps == {5.0, 1.0, 0.5}


def test_summary_numbers_are_consistent(quick_run):
    s = json.loads((quick_run / 'summary.json').read_text())
    assert s['quick'] is True
    f1 = s['frequency']['fig1']
    # the converged linear curves agree with the analytic eq. 12 (independent check) to
    # the orbit estimator's refinement tolerance, in the quick run as in the full one
    orbit = f1['orbit']
    assert f1['converged_vs_eq12']['gain_db'] < orbit['tol_db']
    assert f1['converged_vs_eq12']['phase_deg'] < orbit['tol_deg']
    for fig in s['frequency'].values():
        ev = fig['evidence']
        assert fig['converged'] and ev['n_not_converged'] == 0
        assert ev['check_max_db'] < orbit['tol_db'] and ev['check_max_deg'] < orbit['tol_deg']
    for c in f1['chatter']:
        p = IntegratorParams.from_R(c['R'], alpha3=c['alpha3'])
        assert c['predicted'] == pytest.approx(chatter_prediction(p, 1e-3))
    # where the 2-cycle dominates the input's own change per step, it is the predicted one
    big = [c for c in f1['chatter'] if c['predicted'] > 0.05]
    assert big
    for c in big:
        assert c['measured'] == pytest.approx(c['predicted'], rel=0.1)
    t = s['time']
    nl, lin = t['alpha3=0.3'], t['alpha3=1']
    assert nl['converged'] and lin['converged']
    # Euler chatters, the converged run does not
    assert nl['chatter_converged'] < 1e-3 * nl['chatter_predicted']
    # the linear case: Euler at h = 1 ms and the converged run agree closely
    for k in ('x1', 'x2', 'x3'):
        a = lin['rms_late']['paper'][k]
        b = lin['rms_late']['converged'][k]
        assert abs(a - b) < 0.01 * b
    md = (quick_run / 'summary.md').read_text()
    assert 'QUICK' in md
    for head in ('Figs. 1-2', 'Figs. 3-6', 'Euler chattering', 'Fit window',
                 'Sampling near 100 Hz'):
        assert head in md
    assert f"{nl['chatter_predicted']:.3g}" in md
    # the slow mode's decay time from the poles and the record of this (quick) run
    slow = analytic.slow_mode(IntegratorParams.from_R(5.0, k1=0.1, k2=0.1, k3=1.0, alpha3=1.0))
    assert (f"about {slow.wn_hz:.1g} Hz, decay time {slow.time_constant_s:.3g} s at R = 5, "
            f"longer than the {f1['paper_samples'] * 1e-3:g} s record") in md


def test_converged_csv_columns(quick_run):
    with open(quick_run / 'fig1_converged.csv') as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 9 * 4 * 3
    lin = [r for r in rows if float(r['alpha3']) == 1.0]
    g = np.array([float(r['gain_db']) for r in lin])
    e = np.array([float(r['eq12_gain_db']) for r in lin])
    assert np.all(np.isfinite(e))
    assert np.max(np.abs(g - e)) < 1e-3
    nl = [r for r in rows if float(r['alpha3']) != 1.0]
    assert all(r['eq12_gain_db'] == 'nan' for r in nl)
    assert {r['method'] for r in rows} == {'implicit-orbit'}
    assert {r['estimator'] for r in rows} == {'orbit'}
    assert all(int(r['samples_per_period']) >= 32 for r in rows)
    assert all(np.isfinite(float(r['floquet_max'])) for r in rows)
    assert max(abs(float(r['check_db'])) for r in rows) < 1e-3


def test_doc_page_is_the_run(quick_run):
    doc = (quick_run / 'doc.md').read_text()
    s = json.loads((quick_run / 'summary.json').read_text())
    # the command that regenerates it, at the top
    head = doc.split('```', 2)[1]
    assert f"figures --out {quick_run} --quick --doc {quick_run / 'doc.md'}" in head
    assert '--radau-json' in head and 'QUICK run' in doc
    ev = s['frequency']['fig1']['evidence']
    assert f"{ev['samples_per_period_max']}" in doc
    assert 'independent orbit' in doc and 'at 1 points within' in doc
    for head in ('## What "truth" means in Section IV', '## Two columns for every figure',
                 '#### fig1', '#### fig2', '### Figs. 3-6', '## Tuning (`tune`)',
                 '## Cost of this run'):
        assert head in doc, head
    assert 'feasible: alpha3 = ' in doc      # the tuning example's own lines
    assert "a refinement ten times tighter on another step sequence" in doc
    assert s['cpu_seconds'] > 0


def test_doc_needs_every_figure(tmp_path, capsys):
    assert cli.main(['--out', str(tmp_path), '--only', 'freq', '--doc',
                     str(tmp_path / 'd.md')]) == 2
    assert '--doc needs every figure' in capsys.readouterr().err


def test_unwritable_out_is_an_error(tmp_path, capsys):
    f = tmp_path / 'file'
    f.write_text('x')
    assert cli.main(['--out', str(f / 'sub')]) == 2
    assert 'cannot create' in capsys.readouterr().err
