"""``tune-bags`` end to end on three small bags: outputs, local vs Dask, retry, resume, errors.

Every run here is 3 bags x 2 grid points (+ the paper's reference point): ~10 tasks of a
fraction of a second each.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from double_integrator_ros.fleet import TuneOptions, tune_bags
from double_integrator_ros.fleet.outputs import RUN_KEY
from double_integrator_ros.fleet.tasks import CRASH_MARKER_ENV, TaskStore

GRID = {'epsilon': (0.2, 0.3)}


def _opts(**kw: Any) -> TuneOptions:
    return TuneOptions(**{'grid': GRID, 'progress': False, 'plots': False, 'workers': 2, **kw})


def _tuning(out: Path) -> dict[str, Any]:
    data = json.loads((out / 'tuning.json').read_text(encoding='utf-8'))
    data.pop(RUN_KEY)          # times, executor, tasks recomputed
    return data


def _inputs(fleet_bags: dict[str, Path]) -> list[Path]:
    return [fleet_bags['root']]


def test_outputs(fleet_bags: dict[str, Path], warm: None, tmp_path: Path) -> None:
    from double_integrator_ros.cli import replay
    from double_integrator_ros.settings import load_params_yaml

    out = tmp_path / 'tune'
    rep = tune_bags(_inputs(fleet_bags), out, _opts(plots=True))
    assert len(rep.bags) == 3 and not rep.failed_bags
    assert {b['kind'] for b in rep.bags.values()} == {'moving', 'stationary'}
    assert len(rep.held_out) == 3 and rep.chosen is not None
    data = _tuning(out)
    # every point, every bag, every metric (and the reference point)
    assert all(len(v) == 3 for v in data['results'].values())
    fly = data['results'][str(fleet_bags['fly1'])]
    assert {'dr5_position_median_m', 'naive.dr5_position_median_m',
            'highpass.dr10_position_median_m'} <= set(next(iter(fly.values())))
    rest = data['results'][str(fleet_bags['rest'])]
    assert 'naive.rest_velocity_rms_mps' in next(iter(rest.values()))
    assert len(data['folds']) == 3 and data['choice']['id'] == rep.chosen.pid
    assert data['options']['horizons_s'] == [5.0, 10.0] and 'dr20_windows' not in fly[
        rep.chosen.pid]
    assert '| bag | kind | fold choice | held-out | goal | paper | naive | high-pass |' in (
        out / 'report.md').read_text(encoding='utf-8')
    assert (out / 'score_per_bag.png').is_file() and (out / 'objective_vs_epsilon.png').is_file()
    params = out / 'params.yaml'
    assert load_params_yaml(params)['epsilon'] == rep.chosen.values['epsilon']
    assert '# epsilon = 1/R of eq. 1' in params.read_text(encoding='utf-8')
    rc = replay.main([str(fleet_bags['fly1']), '--out', str(tmp_path / 'rp'), '--params-file',
                      str(params), '--no-plots', '--no-csv', '--no-progress'])
    assert rc == 0


def test_local_and_dask_give_the_same_tuning(fleet_bags: dict[str, Path], warm: None,
                                              tmp_path: Path) -> None:
    from distributed import LocalCluster

    tune_bags(_inputs(fleet_bags), tmp_path / 'local', _opts())
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        rep = tune_bags(_inputs(fleet_bags), tmp_path / 'dask',
                        _opts(scheduler=cluster.scheduler_address))
    assert rep.executor.startswith('dask')
    assert _tuning(tmp_path / 'local') == _tuning(tmp_path / 'dask')


def test_dead_worker_is_retried(fleet_bags: dict[str, Path], warm: None, tmp_path: Path,
                                monkeypatch: pytest.MonkeyPatch) -> None:
    marker = tmp_path / 'crashed'
    monkeypatch.setenv(CRASH_MARKER_ENV, str(marker))
    rep = tune_bags(_inputs(fleet_bags), tmp_path / 'crash', _opts())
    assert marker.exists()                       # a worker did die mid-run
    assert not rep.failed_tasks
    monkeypatch.delenv(CRASH_MARKER_ENV)
    tune_bags(_inputs(fleet_bags), tmp_path / 'clean', _opts())
    assert _tuning(tmp_path / 'crash') == _tuning(tmp_path / 'clean')


def test_resume_recomputes_only_missing_tasks(fleet_bags: dict[str, Path], warm: None,
                                              tmp_path: Path) -> None:
    out = tmp_path / 'tune'
    first = tune_bags(_inputs(fleet_bags), out, _opts(workers=0))
    assert first.tasks_computed == first.tasks_total == 3 + 3 * 3
    store = out / TaskStore.FILENAME
    lines = store.read_text(encoding='utf-8').splitlines(keepends=True)
    # drop the last 3 tasks and cut the one before in the middle of its line
    store.write_text(''.join(lines[:-4]) + lines[-4][:20], encoding='utf-8')
    before = _tuning(out)
    again = tune_bags(_inputs(fleet_bags), out, _opts(workers=0))
    assert again.tasks_computed == 4
    assert _tuning(out) == before
    assert tune_bags(_inputs(fleet_bags), out, _opts(workers=0)).tasks_computed == 0
    # other horizons are other records: the score tasks are redone, the probes are not
    wide = tune_bags(_inputs(fleet_bags), out, _opts(workers=0, horizons_s=(5, 10, 20)))
    assert wide.tasks_computed == 3 * 3
    assert _tuning(out)['options']['horizons_s'] == [5.0, 10.0, 20.0]
    fly = next(iter(_tuning(out)['results'][str(fleet_bags['fly1'])].values()))
    assert 'dr20_windows' in fly and 'highpass.dr20_windows' in fly


def test_bad_bag_is_listed_and_skipped(fleet_bags: dict[str, Path], warm: None,
                                       tmp_path: Path) -> None:
    bad = tmp_path / 'broken.mcap'
    bad.write_bytes(b'not an mcap file at all')
    rep = tune_bags([fleet_bags['fly1'], fleet_bags['rest'], bad], tmp_path / 'tune',
                    _opts(workers=0))
    assert list(rep.failed_bags) == [str(bad)]
    assert 'BagError' in rep.failed_bags[str(bad)]
    assert len(rep.bags) == 2


@pytest.mark.parametrize(('argv', 'expect'), [
    (['--grid', 'epsilom=0.1,0.2'], "unknown parameter 'epsilom' in --grid"),
    ([], 'empty grid'),
    (['--grid', 'k1=0'], 'no valid grid point'),
    (['--grid', 'epsilon=0.2', '--scheduler', 'tcp://127.0.0.1:9', '--scheduler-timeout', '2'],
     "--scheduler 'tcp://127.0.0.1:9' unreachable"),
    (['--grid', 'epsilon=0.2', '--objective', 'outage'], '--objective outage scores GNSS outages'),
    (['--grid', 'epsilon=0.2', '--outages', '10:20'], "--outages '10:20' needs aiding"),
    (['--grid', 'epsilon=0.2', '--outages', '10:5', '--simulate-gnss', '5:1:2:0.1'],
     "outage spec '10:5'"),
    (['--grid', 'epsilon=0.2', '--outages', '10:20', '--simulate-gnss', '5:1'], '5:1'),
])
def test_cli_errors(fleet_bags: dict[str, Path], tmp_path: Path,
                    capsys: pytest.CaptureFixture[str], argv: list[str], expect: str) -> None:
    from double_integrator_ros.cli.tune_bags import main

    rc = main([str(fleet_bags['root']), '--out', str(tmp_path / 'o'), '--no-progress', *argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and expect in err, err


def test_cli_no_bags(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from double_integrator_ros.cli.tune_bags import main

    (tmp_path / 'empty').mkdir()
    rc = main([str(tmp_path / 'empty'), '--out', str(tmp_path / 'o'), '--grid', 'epsilon=0.2'])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and 'no bags found' in err and str(tmp_path / 'empty') in err


def test_successive_halving_and_random_search(fleet_bags: dict[str, Path], warm: None,
                                              tmp_path: Path) -> None:
    rep = tune_bags(_inputs(fleet_bags), tmp_path / 'halving',
                    _opts(grid={'epsilon': (0.1, 0.2, 0.3, 0.5)}, halving=2, workers=0))
    assert rep.chosen is not None
    assert all([len(r) for r in rounds] == [4, 2, 1] for rounds in rep.halving_rounds.values())
    assert rep.tasks_total < 3 + 3 * 5          # fewer than probes + every bag x point
    rnd = tune_bags(_inputs(fleet_bags), tmp_path / 'random',
                    _opts(grid={}, ranges={'epsilon': (0.1, 0.5, False)}, random=3, seed=1,
                          validation='group', group_by='parent', workers=0))
    assert len(rnd.points) == 3 and [f.name for f in rnd.folds] == ['board', 'quad']
