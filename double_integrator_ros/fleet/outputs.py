"""What ``tune-bags`` writes into DIR: tuning.json, report.md, the parameter file, plots.

* ``params.yaml``: the setting chosen on every bag, as a commented ROS 2 parameter file
  (``integrator_node: ros__parameters:``, rendered by the table's ``render_yaml``; loadable
  by ``--params-file`` of the node and of ``replay``);
* ``tuning.json``: options, bags (and the ones that failed), every point (and the skipped
  ones), every metric of every bag x point, per-bag objective scores, the folds with their
  training objective and choice, the held-out table and the final choice; everything that
  depends on the machine or the run (times, executor, tasks recomputed) is under ``run``;
* ``report.md``: the objective, the held-out table and the choice;
* ``score_per_bag.png``, ``objective_vs_<param>.png``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from ..settings import INTEGRATOR_PARAMS
from .objective import OBJECTIVES, Objective
from .tasks import json_safe

PARAMS_FILE = 'params.yaml'
TUNING_JSON = 'tuning.json'
REPORT_MD = 'report.md'
#: Keys of tuning.json that depend on the machine or the run, not on the data.
RUN_KEY = 'run'


def _mean(vals: list[float]) -> float:
    vals = [v for v in vals if math.isfinite(v)]
    return sum(vals) / len(vals) if vals else math.nan


def tuning_json(report: Any, objective: Objective, options: Any) -> dict[str, Any]:
    """The body of ``tuning.json`` (JSON-able; NaN as null)."""
    pts = [*report.points] + ([] if report.reference.pid in {p.pid for p in report.points}
                              else [report.reference])
    results: dict[str, dict[str, Any]] = {}
    scores: dict[str, dict[str, float]] = {}
    for b, info in report.bags.items():
        results[b] = {p.pid: report.results[(b, p.pid)] for p in pts
                      if (b, p.pid) in report.results}
        scores[b] = {pid: objective.score_bag(m, bool(info['at_rest']))
                     for pid, m in results[b].items()}
    held = report.held_out
    bases = [k for k, _ in objective.baselines]
    summary = {k: _mean([r[k] for r in held]) for k in ('score', 'goal', 'paper', *bases)}
    chosen = report.chosen
    return json_safe({
        'tool': 'tune-bags',
        'objective': {'name': objective.name, 'description': objective.description,
                      'per_bag': objective.per_bag, 'goal_name': objective.goal_name,
                      'goal': objective.goal_text,
                      'baselines': [list(b) for b in objective.baselines]},
        'options': {'validation': options.validation, 'folds': options.folds,
                    'group_by': options.group_by, 'halving': options.halving,
                    'random': options.random, 'seed': options.seed,
                    'grid': {k: list(v) for k, v in options.grid.items()},
                    'ranges': {k: list(v) for k, v in options.ranges.items()},
                    'base': dict(options.base), 'imu_topic': options.imu_topic,
                    'gt_topic': options.gt_topic, 'horizons_s': list(report.horizons_s),
                    'outages': options.outages, 'simulate_gnss': options.simulate_gnss},
        'bags': report.bags, 'failed_bags': report.failed_bags, 'problems': report.problems,
        'no_outage_bags': report.no_outage_bags,
        'points': [p.to_json() for p in report.points],
        'skipped_points': report.skipped_points, 'reference': report.reference.to_json(),
        'results': results, 'scores': scores,
        'folds': [{**f.to_json(), 'chosen': report.fold_choice[f.name],
                   'train_objective': report.fold_objective[f.name]} for f in report.folds],
        'halving_rounds': report.halving_rounds,
        'held_out': held, 'held_out_mean': summary,
        'overall_objective': report.overall,
        'choice': None if chosen is None else {
            **chosen.to_json(), 'objective_all_bags': report.overall[chosen.pid]},
        'failed_tasks': [{k: v for k, v in r.items() if k != 'elapsed_s'}
                         for r in report.failed_tasks],
        RUN_KEY: {'elapsed_s': report.elapsed_s, 'executor': report.executor,
                  'tasks_total': report.tasks_total, 'tasks_computed': report.tasks_computed},
    })


def _f(v: Any) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return '-'
    return f'{v:.3g}'


def _baselines(obj: dict[str, Any]) -> list[tuple[str, str]]:
    """(key, title) of the baseline columns (naive, high-pass for a run without them)."""
    pairs = obj.get('baselines') or [['naive', 'naive'], ['highpass', 'high-pass']]
    return [(str(k), str(t)) for k, t in pairs]


def _goal_summary(rows: list[dict[str, Any]], goal_name: str) -> list[str]:
    """The held-out counts: better than naive, the goal met, per regime."""
    out = []
    for rest, name in ((False, 'Moving bags'), (True, 'Bags at rest')):
        sel = [r for r in rows if bool(r['at_rest']) == rest and r.get('goal') is not None]
        if not sel:
            continue
        met = sum(1 for r in sel if r['goal'] <= 1.0)
        text = f'{name}: {goal_name} met held out on {met} of {len(sel)}'
        if not rest:
            better = sum(1 for r in sel if r['score'] is not None and r['naive'] is not None
                         and r['score'] < r['naive'])
            text += f', better than naive (held-out score below naive\'s) on {better}'
        out += ['', text + '.']
    return out


def report_md(data: dict[str, Any], command: str | None = None) -> str:
    """``report.md`` from the body of ``tuning.json``."""
    labels = {p['id']: p['label'] for p in data['points']}
    labels[data['reference']['id']] = 'paper'
    obj = data['objective']
    lines = ['# tune-bags report', '']
    if command:
        lines += ['```', command, '```', '']
    goal = obj.get('goal') or OBJECTIVES['worst'].goal_text
    lines += [f"**Objective** `{obj['name']}` (smaller is better): {obj['description']}.",
              '', f"Per-bag score: {obj['per_bag']}. Column *goal*: {goal}.", '']
    opts = data['options']
    if opts.get('outages'):
        gnss = (f"GNSS simulated from the truth (`--simulate-gnss {opts['simulate_gnss']}`)"
                if opts.get('simulate_gnss') else "the bags' aiding topics")
        lines += [f"**Aided** over outages `--outages {opts['outages']}` with {gnss}.", '']
    lines += [
              f"**Validation** `{data['options']['validation']}`: the setting of each fold is "
              'chosen on its training bags and scored on its held-out bag(s) below.', '']
    choice = data['choice']
    if choice:
        lines += [f"**Chosen on all bags**: `{choice['label']}` (id {choice['id']}, "
                  f"objective {_f(choice['objective_all_bags'])}); parameter file "
                  f'`{PARAMS_FILE}`.', '']
    else:
        lines += ['**No setting could be chosen** (no finite objective).', '']
    bases = _baselines(obj)
    lines += ['## Held-out scores', '',
              '| bag | kind | fold choice | held-out | goal | paper | '
              + ' | '.join(t for _, t in bases) + ' |',
              '|---|---|---|---:|---:|---:|' + '---:|' * len(bases)]
    for r in data['held_out']:
        kind = data['bags'][r['bag']]['kind']
        lines.append(f"| {r['bag']} | {kind} | {labels.get(r['chosen'], '-')} | "
                     f"{_f(r['score'])} | {_f(r.get('goal'))} | {_f(r['paper'])} | "
                     + ' | '.join(_f(r.get(k)) for k, _ in bases) + ' |')
    m = data['held_out_mean']
    lines.append(f"| **mean** | | | {_f(m['score'])} | {_f(m.get('goal'))} | {_f(m['paper'])} "
                 '| ' + ' | '.join(_f(m.get(k)) for k, _ in bases) + ' |')
    lines += _goal_summary(data['held_out'], obj.get('goal_name', "issue 12's goal"))
    if data.get('no_outage_bags'):
        lines += ['', 'Left out of the outage scores:', '']
        lines += [f'* `{b}`: {why}' for b, why in data['no_outage_bags'].items()]
    lines += ['', '## Bags', '', '| bag | kind | IMU msgs | duration [s] |', '|---|---|---:|---:|']
    for b, info in data['bags'].items():
        lines.append(f"| {b} | {info['kind']} | {info['imu_messages']} | "
                     f"{_f(info['duration_s'])} |")
    if data['failed_bags']:
        lines += ['', 'Skipped bags:', '']
        lines += [f'* `{b}`: {why}' for b, why in data['failed_bags'].items()]
    if data['skipped_points']:
        lines += ['', f"Skipped grid points ({len(data['skipped_points'])}):", '']
        lines += [f"* `{s['values']}`: {s['reason']}" for s in data['skipped_points'][:20]]
    if data['failed_tasks']:
        lines += ['', f"Failed tasks ({len(data['failed_tasks'])}):", '']
        lines += [f"* `{t['bag']}` x {t['point']}: {t['error']}" for t in data['failed_tasks']]
    lines += ['', '## Objective of every point on all bags', '', '| point | objective |',
              '|---|---:|']
    for pid, v in sorted(data['overall_objective'].items(),
                         key=lambda kv: (kv[1] is None, kv[1] or 0.0)):
        lines.append(f'| {labels.get(pid, pid)} | {_f(v)} |')
    return '\n'.join(lines) + '\n'


def write_outputs(report: Any, objective: Objective, options: Any,
                  command: str | None = None) -> dict[str, Path]:
    """Write every output file into ``report.out``; their paths by name."""
    out = Path(report.out)
    data = tuning_json(report, objective, options)
    paths = {'tuning': out / TUNING_JSON, 'report': out / REPORT_MD}
    paths['tuning'].write_text(json.dumps(data, indent=1, sort_keys=True) + '\n',
                               encoding='utf-8')
    paths['report'].write_text(report_md(data, command), encoding='utf-8')
    if report.chosen is not None:
        head = (f"# tune-bags: chosen on {len(report.bags)} bags by objective "
                f"{objective.name!r}: {report.chosen.label}\n")
        paths['params'] = out / PARAMS_FILE
        paths['params'].write_text(head + INTEGRATOR_PARAMS.render_yaml(report.chosen.values),
                                   encoding='utf-8')
    if options.plots:
        from ..plots import tune_bags as plots

        paths.update(plots.write_all(data, out))
    return paths
