"""``tune-bags --outages``: the aided observer tuned leave-one-bag-out on the shipped flights.

The two shipped ANSFL flights (55 s and 35 s) with GNSS simulated from their RTK truth
and ``--outages 10:20:15`` (two and one complete 10 s outages), plus one 12 s synthetic bag
that is too short for a complete outage (left out of the outage scores, not an error);
a 2-point grid over the horizontal time constant.  The outage metrics of a setting are the
bits ``replay`` reports for it with the same flags.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from double_integrator_ros.fleet.outputs import RUN_KEY

REPO = Path(__file__).resolve().parents[2]
FLIGHTS = REPO / 'bags' / 'ansfl_quadrotor'
PATH11 = FLIGHTS / 'horizontal_path11'
SIM = '5:1.0:2.0:0.1:1'
OUTAGES = '10:20:15'
ARGS = ['--simulate-gnss', SIM, '--outages', OUTAGES, '--param', 'gnss_delay=0.1',
        '--objective', 'outage', '--grid', 'aiding_time_constant_h=1,2.5',
        '--workers', '0', '--no-progress', '--no-plots']


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


@pytest.fixture(scope='module')
def aided_run(fleet_bags: dict[str, Path], tmp_path_factory: pytest.TempPathFactory
              ) -> tuple[Path, dict[str, Any]]:
    """The CLI run on the flights and the short bag: (DIR, tuning.json)."""
    from double_integrator_ros.cli.tune_bags import main

    out = tmp_path_factory.mktemp('tune_aided') / 'tune'
    assert main([str(FLIGHTS), str(fleet_bags['fly1']), '--out', str(out), *ARGS]) == 0
    return out, json.loads((out / 'tuning.json').read_text(encoding='utf-8'))


def test_held_out_table_has_the_outage_scores(aided_run: tuple[Path, dict[str, Any]],
                                              fleet_bags: dict[str, Path]) -> None:
    out, data = aided_run
    flights = sorted(str(p) for p in FLIGHTS.iterdir() if (p / 'metadata.yaml').is_file())
    assert data['objective']['name'] == 'outage'
    assert data['options']['outages'] == OUTAGES and data['options']['simulate_gnss'] == SIM
    held = {r['bag']: r for r in data['held_out']}
    assert set(held) == {*flights, str(fleet_bags['fly1'])}
    for b in flights:
        r = held[b]
        m = data['results'][b][r['chosen']]
        ratio = m['outage.aided.end_drift_h_median_m'] / m['outage.naive.end_drift_h_median_m']
        assert m['outage.windows'] >= 1
        assert r['score'] == r['goal'] == pytest.approx(ratio / 0.5)
        assert r['naive'] == pytest.approx(2.0)     # naive from aided, by definition
        ref = data['results'][b][data['reference']['id']]   # the baselines: the paper point's
        assert r['kalman'] == pytest.approx(ref['outage.kalman.end_drift_h_median_m']
                                            / ref['outage.naive.end_drift_h_median_m'] / 0.5)
        assert {'outage.aided.aided_position_h_rms_m', 'outage.aided.position_2sigma_overall',
                'outage.kalman.end_drift_h_median_m', 'dr5_position_median_m'} <= set(m)
    # the short bag: no complete window, NaN outage scores, reported
    short = str(fleet_bags['fly1'])
    assert held[short]['score'] is None and held[short]['goal'] is None
    assert 'no complete outage window' in data['no_outage_bags'][short]
    assert list(data['no_outage_bags']) == [short]
    m = next(iter(data['results'][short].values()))
    assert m['outage.windows'] == 0 and m['outage.aided.end_drift_h_median_m'] is None
    assert m['dr5_position_median_m'] is not None        # its other metrics are there
    report = (out / 'report.md').read_text(encoding='utf-8')
    assert ('| bag | kind | fold choice | held-out | goal | paper | naive from aided | '
            'Kalman filter |') in report
    assert 'the outage goal met held out on' in report
    assert 'Left out of the outage scores' in report and short in report
    assert data['choice']['searched']['aiding_time_constant_h'] in (1.0, 2.5)


def test_outage_scores_equal_replay(aided_run: tuple[Path, dict[str, Any]],
                                    tmp_path: Path) -> None:
    """Each grid point's outage metrics on horizontal_path11 are the bits replay reports."""
    from double_integrator_ros.fleet.bagdata import OUTAGE_FIELDS, OUTAGE_ROWS
    from double_integrator_ros.replay import EvaluationOptions, ReplayOptions, replay_bag

    _, data = aided_run
    res = data['results'][str(PATH11)]
    for i, p in enumerate(data['points']):
        mine = res[p['id']]
        rep = replay_bag(PATH11, tmp_path / f'rp{i}', p['values'], ReplayOptions(
            plots=False, csv=False, outages=OUTAGES, simulate_gnss=SIM,
            evaluation=EvaluationOptions(horizons_s=(5.0, 10.0))))
        assert rep.outages is not None and rep.outages.complete_windows == mine['outage.windows']
        rows = dict(rep.outages.rows)
        assert set(rows) == set(OUTAGE_ROWS)
        for name, short in OUTAGE_ROWS.items():
            two = rows[name].position_2sigma_fraction_outages_overall
            expect = {**{f: float(getattr(rows[name], f)) for f in OUTAGE_FIELDS},
                      'position_2sigma_overall': math.nan if two is None else two}
            for f, want in expect.items():
                got = mine[f'outage.{short}.{f}']
                assert _same(want, math.nan if got is None else got), (name, f, want, got)
        assert mine['outage.aided.position_2sigma_overall'] is not None
        # the dead-reckoning metrics are the aided replay's node row too
        node = {r.estimator.name: r.metrics for r in rep.evaluation.evaluation.rows}[
            'node (as configured)']
        assert mine['dr5_position_median_m'] == node['dr5_position_median_m']
        assert mine['full_position_rms_m'] == node['full_position_rms_m']


def test_resume_and_other_objective_reuse_the_tasks(aided_run: tuple[Path, dict[str, Any]],
                                                    fleet_bags: dict[str, Path],
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    from double_integrator_ros.cli.tune_bags import main

    out, data = aided_run
    argv = [str(FLIGHTS), str(fleet_bags['fly1']), '--out', str(out), *ARGS]
    capsys.readouterr()
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert ' 0 of ' in printed and 'left out of the outage scores' in printed
    again = json.loads((out / 'tuning.json').read_text(encoding='utf-8'))
    again.pop(RUN_KEY)
    assert again == {k: v for k, v in data.items() if k != RUN_KEY}
    assert main([*argv, '--objective', 'outage_mean']) == 0
    assert ' 0 of ' in capsys.readouterr().out     # the same tasks, another objective


def test_tasks_without_outages_keep_their_keys() -> None:
    from double_integrator_ros.fleet.tasks import Task, task_key

    plain = Task('score', 'b', None, None, (('p', {}),), (5.0, 10.0))
    aided = Task('score', 'b', None, None, (('p', {}),), (5.0, 10.0), OUTAGES, SIM)
    assert plain.keys == [task_key('score', 'b', None, None, 'p', (5.0, 10.0))]
    assert aided.keys != plain.keys
    assert Task('probe', 'b', outages=OUTAGES).keys == Task('probe', 'b').keys
