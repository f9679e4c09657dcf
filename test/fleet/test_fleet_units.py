"""Unit tests of the fleet tuning's pure parts: discovery, search space, objective, folds."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from double_integrator_ros.core.errors import ConfigError, InputError
from double_integrator_ros.fleet.discover import find_bags
from double_integrator_ros.fleet.objective import (
    DEFAULT_OBJECTIVE,
    OBJECTIVES,
    dr_ratio,
    get_objective,
    moving_goal_score,
    outage_goal_score,
    outage_ratio,
    rest_goal_score,
    rest_score,
)
from double_integrator_ros.fleet.space import (
    SearchSpace,
    build_points,
    paper_point,
    parse_grid_axis,
    parse_range,
)
from double_integrator_ros.fleet.validation import choose, make_folds


def test_find_bags_mixed_inputs(fleet_bags: dict[str, Path], tmp_path: Path) -> None:
    junk = tmp_path / 'notes.txt'
    junk.write_text('x')
    bags, problems = find_bags([fleet_bags['root'], fleet_bags['fly1'] / 'fly1.mcap',
                                tmp_path / 'missing', junk])
    names = sorted(Path(b).name for b in bags)
    assert names == ['fly1', 'fly2.bag', 'rest.mcap']     # the folder's .mcap: same bag
    assert any('does not exist' in p for p in problems)
    assert any('not a bag' in p for p in problems)


def test_find_bags_none(tmp_path: Path) -> None:
    with pytest.raises(InputError, match='no bags found'):
        find_bags([tmp_path])


def test_grid_any_table_parameter_and_invalid_points_skipped() -> None:
    name, vals = parse_grid_axis('max_gap=0.5,1')
    assert name == 'max_gap' and vals == (0.5, 1)
    # eq. 4: k2 > eps^(3 alpha3) k1 / k3 fails for k2 = 1e-3 at eps = 0.5, k1 = 1
    space = SearchSpace(grid={'epsilon': (0.5,), 'k1': (1.0,), 'k2': (1e-3, 1.0),
                              'max_gap': (0.5, 1)})
    points, skipped = build_points(space)
    assert len(points) == 2 and len(skipped) == 2
    assert 'k2' in skipped[0]['reason']
    assert {p.values['max_gap'] for p in points} == {0.5, 1.0}


def test_grid_errors() -> None:
    with pytest.raises(ConfigError, match="unknown parameter 'epsilom' in --grid"):
        parse_grid_axis('epsilom=0.1')
    with pytest.raises(ConfigError, match='empty grid'):
        build_points(SearchSpace())
    with pytest.raises(ConfigError, match='has no values'):
        parse_grid_axis('epsilon=')
    with pytest.raises(ConfigError, match='no valid grid point'):
        build_points(SearchSpace(grid={'k1': (0.0,)}))     # k1 > 0 is required


def test_random_points_are_seeded() -> None:
    rng = {'epsilon': parse_range('epsilon=0.1:0.5')[1:], 'k1': parse_range('k1=1e-4:1:log')[1:]}
    a, _ = build_points(SearchSpace(ranges=rng, random=5, seed=3))
    b, _ = build_points(SearchSpace(ranges=rng, random=5, seed=3))
    c, _ = build_points(SearchSpace(ranges=rng, random=5, seed=4))
    assert [p.values for p in a] == [p.values for p in b] != [p.values for p in c]
    assert all(1e-4 <= p.values['k1'] <= 1 for p in a)


def test_paper_point_is_the_core_default() -> None:
    p = paper_point()
    assert p.values['epsilon'] == 0.2 and p.values['alpha3'] == 0.3


def test_objective_definitions() -> None:
    m = {'dr5_position_median_m': 1.0, 'naive.dr5_position_median_m': 2.0,
         'dr10_position_median_m': 3.0, 'naive.dr10_position_median_m': 3.0}
    assert dr_ratio(m, (5.0, 10.0)) == pytest.approx(0.75)
    r = {'rest_velocity_rms_mps': 0.05, 'rest_position_drift_m': 0.3}
    assert rest_score(r) == pytest.approx(2.0)
    comb = OBJECTIVES['combined']
    # mean of the regime means: moving (0.75, 1.25) -> 1, rest 2 -> 1.5
    agg = comb.aggregate([(0.75, False), (1.25, False), (2.0, True)])
    assert agg == pytest.approx(1.5)
    assert math.isnan(OBJECTIVES['moving'].score_bag(r, True))
    assert get_objective('metric:band_velocity_rms_mps').score_bag(
        {'band_velocity_rms_mps': 0.2}, False) == 0.2
    with pytest.raises(ConfigError, match="unknown objective 'best'"):
        get_objective('best')


def _moving(dr5: float, dr10: float) -> dict[str, float]:
    """Metrics of a moving bag whose DR errors are ``dr5``, ``dr10`` x naive's (naive 2 m)."""
    return {'dr5_position_median_m': 2.0 * dr5, 'naive.dr5_position_median_m': 2.0,
            'dr10_position_median_m': 2.0 * dr10, 'naive.dr10_position_median_m': 2.0}


def test_worst_objective_scores_bags_against_the_goals() -> None:
    # moving: the worse horizon over 1.05 (the flight goal); rest: the worse of v / 0.05, d / 0.1
    assert moving_goal_score(_moving(0.9, 1.1)) == pytest.approx(1.1 / 1.05)
    assert moving_goal_score(_moving(1.05, 0.5)) == pytest.approx(1.0)
    assert math.isnan(moving_goal_score({'dr5_position_median_m': 1.0}))
    r = {'rest_velocity_rms_mps': 0.01, 'rest_position_drift_m': 0.3}
    assert rest_goal_score(r) == pytest.approx(3.0)
    assert rest_score(r) == pytest.approx(1.6)
    worst = OBJECTIVES['worst']
    assert worst.score_bag(r, True) == pytest.approx(3.0)
    assert worst.score_bag(_moving(1.0, 0.95), False) == pytest.approx(1.0 / 1.05)
    assert worst.aggregate([(0.5, False), (1.2, True), (0.9, False), (math.nan, False)]) == 1.2
    assert math.isnan(worst.aggregate([(math.nan, True)]))
    assert DEFAULT_OBJECTIVE in OBJECTIVES


def test_worst_and_combined_choose_differently() -> None:
    """A mean hides one failing bag; the worst-bag objective does not."""
    bags = ['f/a', 'f/b', 'f/c', 'r/rest']
    rest = {b: b == 'r/rest' for b in bags}
    still = {'rest_velocity_rms_mps': 0.005, 'rest_position_drift_m': 0.004}
    per_bag = {   # DR ratios (5 s, 10 s) vs naive per moving bag
        'spiky': [(0.8, 0.8), (0.8, 0.8), (1.1, 1.2)],    # mean 0.88, fails on f/c
        'even': [(1.0, 1.0), (0.99, 1.0), (1.0, 1.01)],   # mean 1.00, meets 1.05 everywhere
    }
    res = {}
    for pid, ratios in per_bag.items():
        for b, (r5, r10) in zip(bags[:3], ratios, strict=True):
            res[(b, pid)] = _moving(r5, r10)
        res[('r/rest', pid)] = still
    pids = list(per_bag)
    assert choose(OBJECTIVES['combined'], res, pids, bags, rest)[0] == 'spiky'
    best, vals = choose(OBJECTIVES['worst'], res, pids, bags, rest)
    assert best == 'even'
    assert vals['spiky'] == pytest.approx(1.2 / 1.05)
    assert vals['even'] == pytest.approx(1.01 / 1.05)


def test_worst_ties_are_broken_by_combined() -> None:
    bags = ['f/a', 'f/b']
    rest = dict.fromkeys(bags, False)
    # equal worst bag (1.0 on f/a), the second point better on f/b: combined orders them
    res = {('f/a', 'first'): _moving(1.0, 1.0), ('f/b', 'first'): _moving(0.9, 0.9),
           ('f/a', 'second'): _moving(1.0, 1.0), ('f/b', 'second'): _moving(0.7, 0.7)}
    assert choose(OBJECTIVES['worst'], res, ['first', 'second'], bags, rest)[0] == 'second'
    # without a tie-break objective equal values keep the grid order
    assert choose(OBJECTIVES['dr5'], {k: _moving(1.0, 1.0) for k in res}, ['first', 'second'],
                  bags, rest)[0] == 'first'


def _outage(aided: float, naive: float, kalman: float = math.nan) -> dict[str, float]:
    """Outage metrics of a bag: median end-of-outage horizontal drifts (m)."""
    return {'outage.aided.end_drift_h_median_m': aided,
            'outage.naive.end_drift_h_median_m': naive,
            'outage.kalman.end_drift_h_median_m': kalman, 'outage.windows': 2.0}


def test_outage_objective_scores_bags_against_half_of_naive() -> None:
    m = _outage(1.0, 4.0, 3.0)
    assert outage_ratio(m) == pytest.approx(0.25)
    assert outage_goal_score(m) == pytest.approx(0.5)         # (1 / 4) / 0.5
    assert outage_goal_score(_outage(2.0, 4.0)) == pytest.approx(1.0)   # the goal just met
    out = OBJECTIVES['outage']
    assert out.needs_outages and out.worst and out.tie_break == 'outage_mean'
    assert out.score_bag(m, False) == pytest.approx(0.5)
    assert out.score_bag(m, True) == pytest.approx(0.5)       # any bag with outage scores
    # baselines in the same units: naive from aided is 2 by definition, the Kalman filter
    assert [k for k, _ in out.baselines] == ['naive', 'kalman']
    assert out.score_bag(m, False, 'naive.') == pytest.approx(2.0)
    assert out.score_bag(m, False, 'kalman.') == pytest.approx(1.5)
    # the goal column is the outage goal, not issue 12's DR goal
    assert out.goal_bag(m, False) == pytest.approx(0.5)
    assert math.isnan(OBJECTIVES['worst'].goal_bag(m, False))
    # a bag without a complete window (NaN drifts) or without metrics is left out
    short = {**_outage(math.nan, math.nan), 'outage.windows': 0.0}
    assert math.isnan(out.score_bag(short, False)) and math.isnan(out.score_bag({}, False))
    assert math.isnan(outage_ratio(_outage(1.0, 0.0)))
    assert OBJECTIVES['outage_mean'].score_bag(m, False) == pytest.approx(0.25)
    with pytest.raises(ConfigError, match='unknown objective'):
        get_objective('outages')


def test_outage_objective_takes_the_worst_bag_ties_by_the_mean_ratio() -> None:
    bags = ['f/a', 'f/b', 'f/c', 'f/short']
    rest = dict.fromkeys(bags, False)
    short = {**_outage(math.nan, math.nan), 'outage.windows': 0.0}
    per_bag = {   # aided / naive ratios per bag
        'spiky': (0.2, 0.2, 0.9),      # mean 0.43, worst 0.9 -> J = 1.8
        'even': (0.45, 0.5, 0.55),     # mean 0.50, worst 0.55 -> J = 1.1
        'even_better': (0.3, 0.5, 0.55),   # the same worst bag, better mean
    }
    res = {}
    for pid, ratios in per_bag.items():
        for b, r in zip(bags[:3], ratios, strict=True):
            res[(b, pid)] = _outage(4.0 * r, 4.0)
        res[('f/short', pid)] = short
    pids = list(per_bag)
    best, vals = choose(OBJECTIVES['outage'], res, pids, bags, rest)
    assert best == 'even_better'                   # tie at J = 1.1, smaller mean ratio
    assert vals['spiky'] == pytest.approx(1.8) and vals['even'] == pytest.approx(1.1)
    assert choose(OBJECTIVES['outage_mean'], res, pids, bags, rest)[0] == 'spiky'
    # the held-out rows: goal = the outage goal, the short bag NaN (not an error)
    from double_integrator_ros.fleet.validation import held_out_rows

    folds = make_folds(bags)
    chosen = {f.name: 'even' for f in folds}
    rows = held_out_rows(OBJECTIVES['outage'], res, folds, chosen, 'even', rest)
    by_bag = {r['bag']: r for r in rows}
    assert by_bag['f/c']['goal'] == by_bag['f/c']['score'] == pytest.approx(1.1)
    assert by_bag['f/c']['naive'] == pytest.approx(2.0) and 'highpass' not in by_bag['f/c']
    assert math.isnan(by_bag['f/short']['score']) and math.isnan(by_bag['f/short']['goal'])


def test_outage_metrics_without_a_window_have_the_same_keys() -> None:
    from double_integrator_ros.core.evaluation.aided import AidedEvaluation
    from double_integrator_ros.core.evaluation.outages import OutageScore
    from double_integrator_ros.fleet.bagdata import OUTAGE_ROWS, OUTAGE_WINDOWS, outage_metrics

    none = outage_metrics(None)
    assert none[OUTAGE_WINDOWS] == 0.0
    assert all(math.isnan(v) for k, v in none.items() if k != OUTAGE_WINDOWS)
    sc = OutageScore(1.5, 2.0, 0.5, 0.7, 2, (1.0, 2.0), (0.4, 0.6), 0.3, 0.4, 0.1, 100,
                     (0.9, 1.0, 0.8))
    ev = AidedEvaluation('10:20:15', 3, 2, 50, tuple((n, sc) for n in OUTAGE_ROWS))
    got = outage_metrics(ev)
    assert got.keys() == none.keys()
    assert got[OUTAGE_WINDOWS] == 2.0 and got['outage.dropped_rows'] == 50.0
    assert got['outage.kalman.end_drift_h_median_m'] == 1.5
    assert got['outage.aided.position_2sigma_overall'] == pytest.approx(0.9)


def test_folds_and_choice() -> None:
    bags = ['a/x', 'a/y', 'b/z']
    loo = make_folds(bags)
    assert [f.test for f in loo] == [('a/x',), ('a/y',), ('b/z',)]
    assert loo[0].train == ('a/y', 'b/z')
    kf = make_folds(bags, 'kfold', 2)
    assert [f.test for f in kf] == [('a/x', 'b/z'), ('a/y',)]
    grp = make_folds(bags, 'group', group_by='parent')
    assert [f.test for f in grp] == [('a/x', 'a/y'), ('b/z',)]
    with pytest.raises(ConfigError, match='at least 2 usable bags'):
        make_folds(['a/x'])
    res = {(b, p): {'dr5_position_median_m': v, 'naive.dr5_position_median_m': 1.0}
           for b in bags for p, v in (('p1', 0.9), ('p2', 0.8))}
    best, vals = choose(OBJECTIVES['dr5'], res, ['p1', 'p2'], bags, dict.fromkeys(bags, False))
    assert best == 'p2' and vals['p1'] == pytest.approx(0.9)


def test_batched_scores_equal_one_at_a_time(fleet_bags: dict[str, Path]) -> None:
    from double_integrator_ros.fleet.bagdata import load_bag, score, score_many

    bag = load_bag(fleet_bags['fly1'])
    settings = [{'epsilon': 0.2}, {'epsilon': 0.3, 'alpha3': 1.0}, {'k2': 0.5}]
    batched = score_many(bag, settings)
    for values, many in zip(settings, batched, strict=True):
        one = score(bag, values)
        assert one.keys() == many.keys()
        assert all(one[k] == many[k] or (math.isnan(one[k]) and math.isnan(many[k]))
                   for k in one)
    assert load_bag(fleet_bags['rest']).kind == 'stationary'


@pytest.mark.parametrize('horizons', [(5.0, 10.0, 20.0), (5.0, 10.0)])
def test_scores_equal_replay_metrics(fleet_bags: dict[str, Path], tmp_path: Path,
                                     horizons: tuple[float, ...]) -> None:
    """A setting's tune-bags metrics are the bits replay reports for it (node, baselines)."""
    from double_integrator_ros.core.evaluation.baselines import DEFAULT_HIGHPASS_HZ
    from double_integrator_ros.fleet.bagdata import load_bag, score_many
    from double_integrator_ros.replay import EvaluationOptions, ReplayOptions, replay_bag

    bag = load_bag(fleet_bags['fly1'])
    settings = [{'epsilon': 0.3, 'alpha3': 0.5}, {'epsilon': 0.2, 'alpha3': 1.0, 'k2': 0.5}]
    scores = score_many(bag, settings, horizons)
    for i, (values, mine) in enumerate(zip(settings, scores, strict=True)):
        rep = replay_bag(fleet_bags['fly1'], tmp_path / f'rp{i}', values, ReplayOptions(
            plots=False, csv=False, evaluation=EvaluationOptions(horizons_s=horizons)))
        rows = {r.estimator.name: r.metrics for r in rep.evaluation.evaluation.rows}
        expect = {**rows['node (as configured)'],
                  **{f'naive.{k}': v for k, v in rows['naive'].items()},
                  **{f'highpass.{k}': v
                     for k, v in rows[f'high-pass {DEFAULT_HIGHPASS_HZ:g} Hz'].items()}}
        assert {'dr5_position_median_m', f'dr{horizons[-1]:g}_windows'} <= set(expect)
        assert set(expect) <= set(mine)
        assert not [k for k, v in expect.items()
                    if not (v == mine[k] or (math.isnan(v) and math.isnan(mine[k])))]


def test_default_horizons() -> None:
    from double_integrator_ros.fleet.run import check_horizons, default_horizons

    assert default_horizons('combined') == default_horizons('dr5') == (5.0, 10.0)
    assert default_horizons('metric:dr20_position_median_m') == (5.0, 10.0, 20.0)
    assert default_horizons('metric:naive.dr2.5_velocity_p90_mps') == (2.5, 5.0, 10.0)
    assert check_horizons([10, 5, 10.0]) == (5.0, 10.0)
    for bad in ([], [0.0], [math.inf]):
        with pytest.raises(ConfigError):
            check_horizons(bad)


def test_fleet_layering() -> None:
    """fleet/ never imports ros/ or cli/; only fleet/bagdata.py touches the replay."""
    import ast

    root = Path(__file__).resolve().parents[2] / 'double_integrator_ros' / 'fleet'
    for path in sorted(root.glob('*.py')):
        tree = ast.parse(path.read_text(encoding='utf-8'))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                mod = ('.' * node.level) + (node.module or '')
                assert not mod.startswith(('..ros', 'double_integrator_ros.ros', '..cli',
                                           'double_integrator_ros.cli')), (path, mod)
                if mod.startswith(('..replay', 'double_integrator_ros.replay')):
                    assert path.name == 'bagdata.py', (path, mod)
