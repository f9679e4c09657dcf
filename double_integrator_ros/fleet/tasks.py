"""The independent tasks of ``tune-bags``, the per-process bag cache, and the task store.

A task is one bag (``probe``: decode it, report its kind or why it cannot be used) or one
bag x one point (``score``: :func:`.bagdata.score`).  :func:`run_task` runs in any worker
process (a local process pool or a Dask worker) and never raises: a failure is a record
with ``ok: false`` and the reason.  Each process keeps the last :data:`CACHE_SIZE` decoded
bags, so a worker decodes a bag once and reuses it for every point.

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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .bagdata import PreparedBag, at_rest, load_bag, score

#: Decoded bags kept per worker process.
CACHE_SIZE = 8
#: Test hook: when set to a path that does not exist yet, the first score task creates it
#: and kills its own process (a worker dying mid-run; the task must be retried elsewhere).
CRASH_MARKER_ENV = 'TUNE_BAGS_CRASH_MARKER'
_CACHE: OrderedDict[tuple[str, str | None, str | None], PreparedBag] = OrderedDict()


@dataclass(frozen=True)
class Task:
    """One unit of work: probe a bag, or score one point on it."""

    kind: str                                   #: 'probe' or 'score'
    bag: str
    imu_topic: str | None = None
    gt_topic: str | None = None
    pid: str = ''
    values: Mapping[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> str:
        """Stable key of the task (what the store and the schedulers know it by)."""
        return task_key(self.kind, self.bag, self.imu_topic, self.gt_topic, self.pid)


def task_key(kind: str, bag: str, imu_topic: str | None, gt_topic: str | None,
             pid: str) -> str:
    """``kind-<hash>`` of everything that determines the task's result."""
    text = json.dumps([kind, bag, imu_topic, gt_topic, pid])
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


def _maybe_crash() -> None:
    marker = os.environ.get(CRASH_MARKER_ENV)
    if marker and not os.path.exists(marker):
        Path(marker).write_text(f'{os.getpid()}\n', encoding='utf-8')
        os._exit(17)


def run_task(task: Task) -> dict[str, Any]:
    """Run one task; the result record (never raises for a bad bag or setting)."""
    t0 = time.perf_counter()
    rec: dict[str, Any] = {'key': task.key, 'kind': task.kind, 'bag': task.bag,
                           'point': task.pid or None}
    try:
        prepared = cached_bag(task.bag, task.imu_topic, task.gt_topic)
        if task.kind == 'probe':
            rec['summary'] = {**prepared.summary(), 'at_rest': at_rest(prepared)}
        else:
            _maybe_crash()
            rec['metrics'] = score(prepared, task.values)
        rec['ok'] = True
    except Exception as err:  # noqa: BLE001 - a task reports, the run goes on
        rec['ok'] = False
        rec['error'] = f'{type(err).__name__}: {err}'
    rec['elapsed_s'] = time.perf_counter() - t0
    return rec


def failed_record(task: Task, reason: str) -> dict[str, Any]:
    """The record of a task that could not be run at all (e.g. its worker kept dying)."""
    return {'key': task.key, 'kind': task.kind, 'bag': task.bag, 'point': task.pid or None,
            'ok': False, 'error': reason, 'elapsed_s': 0.0}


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
