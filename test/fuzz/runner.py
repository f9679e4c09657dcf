"""Run ``replay`` on fuzz cases and classify the outcome (issue 14's replay fuzz suite).

Outcomes: ``ok`` (exit 0, output complete), ``clean`` (exit 2, one ``replay: error:`` line),
``crash`` (a traceback or another exit code), ``hang`` (timeout), ``partial`` (an output or
a hidden temporary directory left behind after an error).  ``rss_mb`` is the peak resident
memory of the replay (a subprocess: its own peak from ``wait4``; in-process: the growth of
this process's peak), so memory growth over the valid inputs is visible.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import resource
import signal
import subprocess
import sys
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from corpus import REPLAY_ARGS, Case

REPO = Path(__file__).resolve().parents[2]
FAILURES = ('crash', 'hang', 'partial')


@dataclass(frozen=True)
class Result:
    """Outcome of one case."""

    case: Case
    status: str                 # ok | clean | crash | hang | partial
    returncode: int | None
    message: str                # last stderr line (or the traceback's last line)
    seconds: float
    rss_mb: float
    traceback: bool
    mode: str = 'inprocess'     # or 'subprocess' (rss_mb: the child's own peak)


def _classify(case: Case, rc: int | None, err: str, out: Path, seconds: float, rss_mb: float,
              hung: bool) -> Result:
    lines = [x for x in err.splitlines() if x.strip()]
    tb = 'Traceback (most recent call last)' in err
    left = sorted(p.name for p in out.parent.iterdir() if p.name.startswith('.'))
    if hung:
        status = 'hang'
    elif tb or rc not in (0, 2):
        status = 'crash'
    elif rc == 2 and (out.exists() or left):
        status = 'partial'
    elif rc == 0 and (left or not (out / 'metrics.json').is_file()):
        status = 'partial'
    elif rc == 2 and not (len(lines) == 1 and lines[0].startswith('replay: error: ')):
        status = 'crash'
    else:
        status = 'ok' if rc == 0 else 'clean'
    return Result(case, status, rc, lines[-1] if lines else '', seconds, rss_mb, tb)


def run_subprocess(case: Case, work: Path, timeout_s: float = 120.0) -> Result:
    """``python -m double_integrator_ros replay CASE --out DIR`` in a child process."""
    parent = work / f'out_{case.name}'
    parent.mkdir(parents=True)
    out = parent / 'out'
    env = {**os.environ, 'PYTHONPATH': str(REPO)}
    t0 = time.perf_counter()
    with open(parent.with_suffix('.stderr'), 'w+b') as errf:
        proc = subprocess.Popen([sys.executable, '-m', 'double_integrator_ros', 'replay',
                                 str(case.path), '--out', str(out), *REPLAY_ARGS],
                                stdout=subprocess.DEVNULL, stderr=errf, env=env)
        hung = False
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() - t0 > timeout_s:
                proc.kill()
                pid, status, usage = os.wait4(proc.pid, 0)
                hung = True
                break
            time.sleep(0.02)
        proc.returncode = os.waitstatus_to_exitcode(status)
        errf.seek(0)
        err = errf.read().decode('utf-8', 'replace')
    r = _classify(case, None if hung else proc.returncode, err, out,
                  time.perf_counter() - t0, usage.ru_maxrss / 1024, hung)
    return dataclasses.replace(r, mode='subprocess')


class _Timeout(BaseException):
    pass


def _alarm(signum: int, frame: object) -> None:
    raise _Timeout


def run_inprocess(case: Case, work: Path, timeout_s: float = 60.0) -> Result:
    """``replay.main([...])`` in this process (fast; a timeout by SIGALRM, main thread)."""
    from double_integrator_ros.cli import replay

    parent = work / f'out_{case.name}'
    parent.mkdir(parents=True)
    out = parent / 'out'
    err = io.StringIO()
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout_s)
    t0 = time.perf_counter()
    rc: int | None = None
    hung = False
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = replay.main([str(case.path), '--out', str(out), *REPLAY_ARGS])
    except _Timeout:
        hung = True
    except SystemExit as exc:     # argparse
        rc = exc.code if isinstance(exc.code, int) else 1
    except BaseException:  # noqa: BLE001 - a crash is what the fuzz suite looks for
        err.write(traceback.format_exc())
        rc = 1
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return _classify(case, rc, err.getvalue(), out, time.perf_counter() - t0,
                     (rss1 - rss0) / 1024, hung)


def warm_up(case: Case, work: Path) -> None:
    """One in-process replay of a valid case, not counted: imports and compiled code are
    loaded once, so the in-process peak-RSS growth of later cases is theirs."""
    r = run_inprocess(case, work)
    if r.status != 'ok':
        msg = f'the warm-up case {case.name} does not replay: {r.message}'
        raise RuntimeError(msg)


def report(results: Sequence[Result], rss_limit_mb: float) -> tuple[str, list[Result]]:
    """The campaign's report text and the failing results (incl. memory growth)."""
    by = {k: [r for r in results if r.status == k] for k in ('ok', 'clean', *FAILURES)}
    # memory growth per mode: a child's own peak RSS against the valid inputs' children,
    # the in-process growth of the peak against the valid inputs' growth
    refs: dict[str, float] = {}
    for mode in ('subprocess', 'inprocess'):
        rss = sorted(r.rss_mb for r in results if r.mode == mode and r.case.mutation == 'none')
        rss = rss or sorted(r.rss_mb for r in results if r.mode == mode) or [0.0]
        refs[mode] = rss[len(rss) // 2]
    grown = [r for r in results if r.rss_mb - refs[r.mode] > rss_limit_mb]
    ref = refs['subprocess']
    worst = max(results, key=lambda r: r.rss_mb)
    slow = max(results, key=lambda r: r.seconds)
    lines = [f'cases: {len(results)}',
             f'  ok (replayed):      {len(by["ok"])}',
             f'  clean errors:       {len(by["clean"])}',
             f'  crashes:            {len(by["crash"])}',
             f'  hangs:              {len(by["hang"])}',
             f'  tracebacks:         {sum(r.traceback for r in results)}',
             f'  partial outputs:    {len(by["partial"])}',
             f'  memory growth:      {len(grown)} cases > {rss_limit_mb:g} MB over the valid '
             f'inputs\' peak RSS (subprocess {ref:.0f} MB, in-process growth '
             f'{refs["inprocess"]:.0f} MB); largest {worst.rss_mb:.0f} MB ({worst.mode}, '
             f'{worst.case.name})',
             f'  peak RSS:           subprocesses max '
             f'{max([r.rss_mb for r in results if r.mode == "subprocess"], default=0):.0f} MB,'
             f' in-process growth max '
             f'{max([r.rss_mb for r in results if r.mode == "inprocess"], default=0):.0f} MB',
             f'  slowest case:       {slow.seconds:.1f} s ({slow.case.name})']
    bad = [r for r in results if r.status in FAILURES] + grown
    for r in bad:
        lines.append(f'FAIL {r.status:<8} {r.case.name} [{r.case.mutation}] rc={r.returncode} '
                     f'rss={r.rss_mb:.0f}MB: {r.message[:200]}')
    kinds: dict[str, int] = {}
    for r in by['clean']:
        key = r.message.split(':')[2].strip() if r.message.count(':') > 2 else r.message
        kinds[key] = kinds.get(key, 0) + 1
    lines.append('clean errors by class: ' + ', '.join(f'{k} {v}' for k, v in
                                                      sorted(kinds.items())))
    return '\n'.join(lines), bad
