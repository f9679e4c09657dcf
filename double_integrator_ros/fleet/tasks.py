"""The independent tasks of ``tune-bags``, the per-process bag cache, and the task store.

A task is one bag (``probe``: decode it, report its kind or why it cannot be used) or one
bag x a chunk of points (``score``: :func:`.bagdata.score_many`, one record per bag x point,
the same numbers as one point at a time; with ``outages`` / ``simulate_gnss`` the aided
run and its outage metrics, part of the record's key).  :func:`run_task` runs in any
worker process (a local process pool or a Dask worker) and never raises: a failure is a
record with ``ok: false`` and the reason.  Each process keeps the last
:data:`CACHE_SIZE` decoded bags, so a worker decodes a bag once and reuses it for every
point.

:class:`TaskStore` is ``DIR/tasks.jsonl``: one JSON line per finished task, appended as it
arrives, keyed by :func:`task_key`; a rerun in the same DIR skips the keys already there (a
truncated last line, from an interrupted write, is ignored and its task recomputed).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from collections import OrderedDict
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .bagdata import HORIZONS_S, PreparedBag, at_rest, load_bag, score_many

#: Decoded bags kept per worker process.
CACHE_SIZE = 8
#: Test hook: when set to a path that does not exist yet, the first score task creates it
#: and kills its own process (a worker dying mid-run; the task must be retried elsewhere).
CRASH_MARKER_ENV = 'TUNE_BAGS_CRASH_MARKER'
_CACHE: OrderedDict[tuple[str, str | None, str | None], PreparedBag] = OrderedDict()


@dataclass(frozen=True)
class Task:
    """One unit of work: probe a bag, or score a chunk of points on it (one record each)."""

    kind: str                                   #: 'probe' or 'score'
    bag: str
    imu_topic: str | None = None
    gt_topic: str | None = None
    points: tuple[tuple[str, Mapping[str, Any]], ...] = ()   #: (point id, values)
    horizons_s: tuple[float, ...] = HORIZONS_S  #: dead-reckoning horizons of a score task
    outages: str | None = None                  #: ``--outages`` of a score task
    simulate_gnss: str | None = None            #: ``--simulate-gnss`` of a score task

    def record_key(self, pid: str = '') -> str:
        """Key of the record of point ``pid`` (of the probe: ``pid=''``)."""
        if self.kind != 'score':
            return task_key(self.kind, self.bag, self.imu_topic, self.gt_topic, pid)
        return task_key(self.kind, self.bag, self.imu_topic, self.gt_topic, pid,
                        self.horizons_s, (self.outages, self.simulate_gnss))

    @property
    def keys(self) -> list[str]:
        """Keys of the records this task produces."""
        if self.kind == 'probe':
            return [self.record_key()]
        return [self.record_key(pid) for pid, _ in self.points]

    @property
    def key(self) -> str:
        """Key of the task itself (what the schedulers know it by)."""
        keys = self.keys
        if len(keys) == 1:
            return keys[0]
        return f'{self.kind}-' + hashlib.sha1('|'.join(keys).encode()).hexdigest()[:20]


def task_key(kind: str, bag: str, imu_topic: str | None, gt_topic: str | None,
             pid: str, horizons_s: tuple[float, ...] = (),
             aiding: tuple[str | None, str | None] = (None, None)) -> str:
    """``kind-<hash>`` of everything that determines a record.

    A score's: its horizons too, and ``aiding`` = ``(outages, simulate_gnss)`` when either
    is set (without them the key is that of a run before those options existed).
    """
    fields: list[Any] = [kind, bag, imu_topic, gt_topic, pid]
    if horizons_s:
        fields.append([float(h) for h in horizons_s])
    if any(aiding):
        fields.append({'outages': aiding[0] or None, 'simulate_gnss': aiding[1] or None})
    text = json.dumps(fields)
    return f'{kind}-{hashlib.sha1(text.encode("utf-8")).hexdigest()[:20]}'


def cached_bag(bag: str, imu_topic: str | None, gt_topic: str | None) -> PreparedBag:
    """The decoded bag, from this process's cache or freshly loaded."""
    k = (bag, imu_topic, gt_topic)
    if k in _CACHE:
        _CACHE.move_to_end(k)
        return _CACHE[k]
    prepared = load_bag(bag, imu_topic, gt_topic)
    _CACHE[k] = prepared
    while len(_CACHE) > CACHE_SIZE:
        _CACHE.popitem(last=False)
    return prepared


def one_thread() -> None:
    """Worker set-up: numba kernels on one thread (the processes are the parallelism)."""
    import numba

    numba.set_num_threads(1)


def _maybe_crash() -> None:
    marker = os.environ.get(CRASH_MARKER_ENV)
    if marker and not os.path.exists(marker):
        Path(marker).write_text(f'{os.getpid()}\n', encoding='utf-8')
        os._exit(17)


def _error(err: BaseException) -> str:
    return f'{type(err).__name__}: {err}'


def run_task(task: Task) -> list[dict[str, Any]]:
    """Run one task; its records (never raises for a bad bag or setting)."""
    t0 = time.perf_counter()
    pids = [pid for pid, _ in task.points] if task.kind == 'score' else ['']
    recs = [{'key': task.record_key(pid), 'kind': task.kind, 'bag': task.bag,
             'point': pid or None, 'ok': True} for pid in pids]
    try:
        prepared = cached_bag(task.bag, task.imu_topic, task.gt_topic)
    except Exception as err:  # noqa: BLE001 - a task reports, the run goes on
        for r in recs:
            r.update(ok=False, error=_error(err))
        prepared = None
    if prepared is not None and task.kind == 'probe':
        recs[0]['summary'] = {**prepared.summary(), 'at_rest': at_rest(prepared)}
    elif prepared is not None:
        _maybe_crash()
        values = [v for _, v in task.points]
        aid = (task.outages, task.simulate_gnss)
        try:
            metrics = score_many(prepared, values, task.horizons_s, *aid)
        except Exception:  # noqa: BLE001 - one bad setting: score them one by one
            metrics = []
            for v in values:
                try:
                    metrics.append(score_many(prepared, [v], task.horizons_s, *aid)[0])
                except Exception as err:  # noqa: BLE001
                    metrics.append(_error(err))
        for r, m in zip(recs, metrics, strict=True):
            if isinstance(m, str):
                r.update(ok=False, error=m)
            else:
                r['metrics'] = m
    dt = (time.perf_counter() - t0) / len(recs)
    for r in recs:
        r['elapsed_s'] = dt
    return recs


def failed_records(task: Task, reason: str) -> list[dict[str, Any]]:
    """The records of a task that could not be run at all (e.g. its worker kept dying)."""
    pids = [pid for pid, _ in task.points] if task.kind == 'score' else ['']
    return [{'key': task.record_key(pid), 'kind': task.kind, 'bag': task.bag,
             'point': pid or None, 'ok': False, 'error': reason, 'elapsed_s': 0.0}
            for pid in pids]


def json_safe(obj: Any) -> Any:
    """``obj`` with non-finite floats as None (JSON null), tuples as lists."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def _from_json(rec: dict[str, Any]) -> dict[str, Any]:
    if 'metrics' in rec:
        rec['metrics'] = {k: (math.nan if v is None else float(v))
                          for k, v in rec['metrics'].items()}
    return rec


class TaskStore:
    """``DIR/tasks.jsonl``: finished tasks by key, appended one line at a time."""

    FILENAME = 'tasks.jsonl'

    def __init__(self, directory: Path) -> None:
        self.path = Path(directory) / self.FILENAME
        self.records: dict[str, dict[str, Any]] = {}
        if self.path.exists():
            self._repair()
            for rec in self._read():
                self.records[rec['key']] = rec

    def _repair(self) -> None:
        """Cut a last line an interruption left unfinished (so appends start a new line)."""
        data = self.path.read_bytes()
        if data and not data.endswith(b'\n'):
            with self.path.open('r+b') as fh:
                fh.truncate(data.rfind(b'\n') + 1)

    def _read(self) -> Iterator[dict[str, Any]]:
        with self.path.open(encoding='utf-8') as fh:
            for line in fh:
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    continue          # a line cut by an interruption: redo that task
                if isinstance(rec, dict) and 'key' in rec and line.endswith('\n'):
                    yield _from_json(rec)

    def __contains__(self, key: object) -> bool:
        """True when the task ``key`` has finished (successfully or not)."""
        return key in self.records

    def add(self, rec: dict[str, Any]) -> None:
        """Store a finished task (appended and flushed at once)."""
        self.records[rec['key']] = rec
        with self.path.open('a', encoding='utf-8') as fh:
            fh.write(json.dumps(json_safe(rec), sort_keys=True) + '\n')
            fh.flush()
