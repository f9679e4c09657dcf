"""``tune_bags(inputs, out, options) -> TuneReport``: the whole cross-validated tuning.

1. find the bags (:mod:`.discover`) and the points (:mod:`.space`, plus the paper's
   reference point);
2. probe every bag once (kind, topics; a bag that fails is listed and skipped);
3. score bags x points (every pair, or the survivors of successive halving per fold; with
   ``outages`` the aided pipeline over GNSS outages, :mod:`.bagdata`);
4. choose per fold on the training bags, score on the held-out ones (:mod:`.validation`);
   choose once more on every bag: that setting becomes the parameter file;
5. write DIR (:mod:`.outputs`).

Every finished task is in ``DIR/tasks.jsonl`` as it arrives; rerunning into the same DIR
computes only the tasks missing there.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..core.errors import ConfigError, InputError
from .discover import find_bags
from .executors import make_executor
from .objective import DEFAULT_OBJECTIVE, get_objective
from .space import Point, SearchSpace, build_points, paper_point, point_id
from .tasks import Task, TaskStore, task_key
from .validation import Fold, choose, held_out_rows, make_folds

ALL = '__all__'
#: Dead-reckoning horizons of a run without ``horizons_s`` (s): those of the objectives.
TUNE_HORIZONS_S: tuple[float, ...] = (5.0, 10.0)
_DR_METRIC = re.compile(r'metric:(?:[a-z]+\.)?dr([0-9.]+(?:e[+-]?[0-9]+)?)_')


def default_horizons(objective: str) -> tuple[float, ...]:
    """The horizons scored without ``--horizons``: 5 and 10 s, and H of ``metric:drH_...``.

    5 s and 10 s are what the built-in objectives use.  ``replay`` also reports 20 s by
    default; tune-bags leaves it out unless asked (``--horizons 5,10,20``): a 20 s window
    integrates twice the samples of a 10 s one, and the windows of every setting are most
    of the time of a task (``bench/tune_bags.py``: 1.5x faster without 20 s).  The metrics of
    the horizons computed are the same bits either way.
    """
    hs = list(TUNE_HORIZONS_S)
    m = _DR_METRIC.match(objective)
    if m and float(m.group(1)) not in hs:
        hs.append(float(m.group(1)))
    return tuple(sorted(hs))


def check_horizons(horizons_s: Sequence[float]) -> tuple[float, ...]:
    """Distinct horizons (s), each finite and > 0, sorted (one task key per set)."""
    out: list[float] = []
    for h in horizons_s:
        v = float(h)
        if not (math.isfinite(v) and v > 0.0):
            msg = f'--horizons must be finite numbers > 0 s, got {h!r}'
            raise ConfigError(msg)
        if v not in out:
            out.append(v)
    if not out:
        msg = f'--horizons needs at least one horizon, got {list(horizons_s)!r}'
        raise ConfigError(msg)
    return tuple(sorted(out))


@dataclass(frozen=True)
class TuneOptions:
    """Everything ``tune-bags`` can be told (the CLI maps its flags onto this)."""

    grid: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    ranges: Mapping[str, tuple[float, float, bool]] = field(default_factory=dict)
    random: int = 0
    seed: int = 0
    halving: int = 0                  #: successive halving with this eta (0: off)
    base: Mapping[str, Any] = field(default_factory=dict)
    validation: str = 'loo'
    folds: int = 5
    group_by: str = 'parent'
    objective: str = DEFAULT_OBJECTIVE
    horizons_s: Sequence[float] | None = None  #: None: default_horizons(objective)
    #: ``DURATION:PERIOD[:START]`` (replay's ``--outages``): score the aided run over them
    outages: str | None = None
    #: ``RATE:SIGMA_H:SIGMA_V:DELAY[:SEED]`` (replay's ``--simulate-gnss``)
    simulate_gnss: str | None = None
    imu_topic: str | None = None
    gt_topic: str | None = None
    workers: int | None = None
    chunk: int = 0                    #: points per task (0: about 2 tasks per worker)
    scheduler: str | None = None
    scheduler_timeout_s: float = 10.0
    progress: bool = True
    plots: bool = True
    resume: bool = True               #: reuse DIR/tasks.jsonl (False: start afresh)
    command: str | None = None        #: the command line, quoted in report.md


@dataclass
class TuneReport:
    """What :func:`tune_bags` did and found (also written to ``DIR/tuning.json``)."""

    out: Path
    objective: str
    bags: dict[str, dict[str, Any]]            #: usable bags: summary by bag id
    failed_bags: dict[str, str]                #: bag id -> reason
    points: list[Point]
    skipped_points: list[dict[str, Any]]
    reference: Point
    results: dict[tuple[str, str], dict[str, float]]
    failed_tasks: list[dict[str, Any]]
    folds: list[Fold]
    fold_choice: dict[str, str | None]
    fold_objective: dict[str, dict[str, float]]
    held_out: list[dict[str, Any]]
    chosen: Point | None
    overall: dict[str, float]                  #: objective of every point on every bag
    executor: str = ''
    tasks_total: int = 0
    tasks_computed: int = 0
    elapsed_s: float = 0.0
    problems: list[str] = field(default_factory=list)
    halving_rounds: dict[str, list[list[str]]] = field(default_factory=dict)
    horizons_s: tuple[float, ...] = ()        #: dead-reckoning horizons scored (s)
    #: with ``outages``: bags without outage scores (no truth, no complete outage window;
    #: left out of the outage objectives) -> why
    no_outage_bags: dict[str, str] = field(default_factory=dict)


class _Runner:
    """Runs tasks not yet in the store, with one progress bar over the whole run."""

    def __init__(self, store: TaskStore, executor: Any, progress: bool) -> None:
        self.store = store
        self.executor = executor
        self.progress = progress
        self.computed = 0
        self.keys: set[str] = set()

    @property
    def total(self) -> int:
        """Distinct tasks the run needed (finished before or now)."""
        return len(self.keys)

    def run(self, tasks: Sequence[Task], desc: str) -> None:
        todo = [t for t in tasks if not all(k in self.store for k in t.keys)]
        for t in tasks:
            self.keys.update(t.keys)
        if not todo:
            return
        bar = None
        if self.progress:
            from tqdm import tqdm

            bar = tqdm(total=sum(len(t.keys) for t in todo), desc=desc, unit='task',
                       dynamic_ncols=True)

        def on_result(recs: list[dict[str, Any]]) -> None:
            for rec in recs:
                self.store.add(rec)
            self.computed += len(recs)
            if bar is not None:
                bar.update(len(recs))
        try:
            self.executor.run(todo, on_result)
        finally:
            if bar is not None:
                bar.close()


def _chunked(pairs: Sequence[tuple[str, Point]], store: TaskStore, opt: TuneOptions,
             slots: int, sizes: Mapping[str, int], horizons: tuple[float, ...]) -> list[Task]:
    """Score tasks for the (bag, point) pairs not in the store: per bag, chunks of points.

    ``opt.chunk`` points per task, or (0) enough chunks per bag for about two tasks per
    worker slot over all bags; a chunk's points are scored in one batched run on a worker
    that decodes the bag once.  The tasks of the largest bags (``sizes``: IMU messages)
    come first, so that the last tasks to start are the short ones.
    """
    n_bags = len(sizes)
    todo: dict[str, dict[str, Point]] = {}
    for b, p in pairs:
        if _score_key(opt, b, p.pid, horizons) not in store:
            todo.setdefault(b, {})[p.pid] = p
    per_bag = max(1, math.ceil(2 * slots / max(1, n_bags)))
    tasks = []
    for b in sorted(todo, key=lambda b: -sizes.get(b, 0)):
        plist = list(todo[b].values())
        size = opt.chunk or max(1, math.ceil(len(plist) / per_bag))
        for i in range(0, len(plist), size):
            chunk = tuple((p.pid, dict(p.values)) for p in plist[i:i + size])
            tasks.append(Task('score', b, opt.imu_topic, opt.gt_topic, chunk, horizons,
                              opt.outages or None, opt.simulate_gnss or None))
    return tasks


def _score_key(opt: TuneOptions, bag: str, pid: str, horizons: tuple[float, ...]) -> str:
    return task_key('score', bag, opt.imu_topic, opt.gt_topic, pid, horizons,
                    (opt.outages or None, opt.simulate_gnss or None))


def check_aiding(opt: TuneOptions, objective: Any, points: Sequence[Point]) -> None:
    """``--outages`` / ``--simulate-gnss`` well formed, and what the objective needs.

    Raises ConfigError for a malformed spec, an outage objective without ``--outages``,
    or ``--outages`` with neither ``--simulate-gnss`` nor an aiding topic in any point
    (replay refuses that too).
    """
    from ..core.evaluation.outages import OutageSpec
    from ..core.evaluation.simulated_gnss import GnssSimSpec
    from ..settings import validate

    if opt.outages:
        OutageSpec.parse(opt.outages)
    if opt.simulate_gnss:
        GnssSimSpec.parse(opt.simulate_gnss)
    if objective.needs_outages and not opt.outages:
        msg = (f'--objective {objective.name} scores GNSS outages: give --outages '
               f'DURATION:PERIOD[:START] (and --simulate-gnss or an aiding topic)')
        raise ConfigError(msg)
    if opt.outages and not opt.simulate_gnss and not any(
            validate(p.values).aiding.enabled for p in points):
        msg = (f'--outages {opt.outages!r} needs aiding: set gnss_topic (or another aiding '
               f'topic) with --param, or --simulate-gnss')
        raise ConfigError(msg)


def _without_outages(opt: TuneOptions, res: Mapping[tuple[str, str], Mapping[str, float]],
                     bags: Mapping[str, Mapping[str, Any]]) -> dict[str, str]:
    """Bags without outage scores (no truth, or no complete outage window), and why."""
    from .bagdata import OUTAGE_WINDOWS

    if not opt.outages:
        return {}
    out = {}
    for b, info in bags.items():
        wins = [m.get(OUTAGE_WINDOWS, math.nan) for (bb, _), m in res.items() if bb == b]
        if info.get('kind') == 'no_truth':
            out[b] = 'no ground truth to score the outages against'
        elif wins and not any(math.isfinite(w) and w > 0 for w in wins):
            out[b] = (f"no complete outage window ({opt.outages}) in its "
                      f"{float(info.get('duration_s', math.nan)):.1f} s")
    return out


def _halving(runner: _Runner, units: dict[str, list[str]], points: list[Point], eta: int,
             score_tasks: Any, results: Any, rest: Mapping[str, bool],
             objective: Any, extra: Sequence[tuple[str, Point]] = ()
             ) -> dict[str, list[list[str]]]:
    """Successive halving per unit (fold or all bags): survivors on more and more bags."""
    survivors = {u: [p.pid for p in points] for u in units}
    rounds: dict[str, list[list[str]]] = {u: [] for u in units}
    n_rounds = max(1, math.ceil(math.log(max(len(points), 2), eta)))
    by_id = {p.pid: p for p in points}
    for r in range(n_rounds + 1):
        needed: list[tuple[str, Point]] = list(extra) if r == 0 else []
        for u, bags in units.items():
            n_bags = len(bags) if r == n_rounds else max(
                1, math.ceil(len(bags) / eta ** (n_rounds - r)))
            rounds[u].append(list(survivors[u]))
            needed += [(b, by_id[pid]) for b in bags[:n_bags] for pid in survivors[u]]
        runner.run(score_tasks(needed), f'halving {r + 1}/{n_rounds + 1}')
        if r == n_rounds:
            break
        res = results()
        for u, bags in units.items():
            n_bags = max(1, math.ceil(len(bags) / eta ** (n_rounds - r)))
            _, vals = choose(objective, res, survivors[u], bags[:n_bags], rest)
            keep = max(1, math.ceil(len(survivors[u]) / eta))
            order = sorted(survivors[u], key=lambda pid: (
                not math.isfinite(vals[pid]), vals[pid] if math.isfinite(vals[pid]) else 0.0,
                survivors[u].index(pid)))
            survivors[u] = order[:keep]
    return rounds


def tune_bags(inputs: Sequence[str | Path], out: str | Path,
              options: TuneOptions | None = None) -> TuneReport:
    """Cross-validated tuning of integrator_node's parameters over many bags.

    Raises
    ------
    ConfigError
        Unknown parameter, empty grid, no valid point, bad validation settings, scheduler
        unreachable.
    InputError
        No bags found, or no usable bag.
    """
    from .outputs import write_outputs

    opt = options or TuneOptions()
    t_start = time.perf_counter()
    objective = get_objective(opt.objective)
    horizons = check_horizons(default_horizons(opt.objective) if opt.horizons_s is None
                              else opt.horizons_s)
    space = SearchSpace(grid={k: tuple(v) for k, v in opt.grid.items()}, ranges=opt.ranges,
                        base=dict(opt.base), random=opt.random, seed=opt.seed)
    points, skipped = build_points(space)
    check_aiding(opt, objective, points)
    ref = paper_point(opt.base)
    ref = Point(point_id(ref.values), ref.values, ref.label, ref.searched)
    if opt.halving and opt.halving < 2:
        msg = f'--halving (eta) must be >= 2, got {opt.halving!r}'
        raise ConfigError(msg)
    bag_paths, problems = find_bags(inputs)
    bag_ids = [str(p) for p in bag_paths]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if not opt.resume:
        (out / TaskStore.FILENAME).unlink(missing_ok=True)
    store = TaskStore(out)
    executor = make_executor(opt.scheduler, opt.workers, opt.scheduler_timeout_s)
    try:
        runner = _Runner(store, executor, opt.progress)
        probes = {b: Task('probe', b, opt.imu_topic, opt.gt_topic) for b in bag_ids}
        runner.run(list(probes.values()), 'bags')
        bags: dict[str, dict[str, Any]] = {}
        failed: dict[str, str] = {}
        for b, t in probes.items():
            rec = store.records[t.key]
            if rec['ok']:
                bags[b] = rec['summary']
            else:
                failed[b] = rec['error']
        usable = [b for b in bag_ids if b in bags]
        if not usable:
            msg = f'none of the {len(bag_ids)} bags could be used; first: ' \
                  f'{next(iter(failed.items()))[0]}: {next(iter(failed.values()))}'
            raise InputError(msg)
        rest = {b: bool(bags[b]['at_rest']) for b in usable}
        sizes = {b: int(bags[b].get('imu_messages', 0)) for b in usable}
        folds = make_folds(usable, opt.validation, opt.folds, opt.group_by)

        def score_tasks(pairs: Sequence[tuple[str, Point]]) -> list[Task]:
            return _chunked(pairs, store, opt, executor.slots, sizes, horizons)

        def results() -> dict[tuple[str, str], dict[str, float]]:
            res = {}
            for b in usable:
                for p in [*points, ref]:
                    rec = store.records.get(_score_key(opt, b, p.pid, horizons))
                    if rec is not None and rec['ok']:
                        res[(b, p.pid)] = rec['metrics']
            return res

        ref_pairs = [(b, ref) for b in usable]        # scored with the first batch
        rounds: dict[str, list[list[str]]] = {}
        if opt.halving:
            units = {f.name: list(f.train) for f in folds}
            units[ALL] = list(usable)
            rounds = _halving(runner, units, points, opt.halving, score_tasks, results,
                              rest, objective, ref_pairs)
            candidates = {u: r[-1] for u, r in rounds.items()}
        else:
            runner.run(score_tasks([(b, p) for b in usable for p in [*points, ref]]),
                       'bags x points')
            candidates = {u: [p.pid for p in points] for u in [*(f.name for f in folds), ALL]}
        res = results()
        fold_choice: dict[str, str | None] = {}
        fold_obj: dict[str, dict[str, float]] = {}
        for f in folds:
            fold_choice[f.name], fold_obj[f.name] = choose(objective, res, candidates[f.name],
                                                           f.train, rest)
        best, overall = choose(objective, res, candidates[ALL], usable, rest)
        by_id = {p.pid: p for p in points}
        failed_tasks = [r for r in store.records.values()
                        if r['kind'] == 'score' and not r['ok'] and r['bag'] in bags]
        report = TuneReport(
            out=out, objective=objective.name, bags={b: bags[b] for b in usable},
            failed_bags=failed, points=points, skipped_points=skipped, reference=ref,
            results=res, failed_tasks=sorted(failed_tasks, key=lambda r: r['key']),
            folds=folds, fold_choice=fold_choice, fold_objective=fold_obj,
            held_out=held_out_rows(objective, res, folds, fold_choice, ref.pid, rest),
            chosen=by_id.get(best) if best else None, overall=overall,
            executor=executor.describe(), tasks_total=runner.total,
            tasks_computed=runner.computed, problems=problems, halving_rounds=rounds,
            horizons_s=horizons, no_outage_bags=_without_outages(opt, res, bags))
    finally:
        executor.close()
    report.elapsed_s = time.perf_counter() - t_start
    write_outputs(report, objective, opt, opt.command)
    return report
