"""Throughput of ``tune-bags`` (not a test; run by hand): bag x point/s, ratio vs a replay loop.

    .venv/bin/python bench/tune_bags.py [BAG ...] [--replay-sample K] [--cli-sample K]

Default bags: the two bundled ANSFL flights.  Grid: 27 points (epsilon {0.2, 0.3, 0.5} x
alpha3 {0.3, 0.5, 1} x k2 {0.1, 0.2, 0.5}).  Figures (wall-clock, one run each, on a fresh
output directory; the machine may be shared: the load average is printed with each figure,
and only ratios of the same run compare):

* the ``tune-bags`` CLI (a process of its own: start-up, imports, the worker processes,
  probes, the reference point, outputs) with 1 and with 2 local worker processes at its
  default horizons (5 s and 10 s, the objectives'), and with 1 worker at ``--horizons
  5,10,20`` (every metric ``replay`` reports): bags x points per second and the scaling
  1 -> 2 workers, of the wall clock and of the task phase (``run.elapsed_s``);
* baseline 1, what issue 13 describes: the ``replay`` CLI as a process per bag and point
  (``python -m double_integrator_ros replay BAG --param ... --grid-... --no-plots
  --no-csv``: start-up, imports, numba cache load, decoding, pipeline, evaluation, output
  bag), timed on ``--cli-sample`` points per bag (default 2) and extrapolated per task;
* baseline 2, the least work a replay loop can do: ``cli.replay.main`` in this process
  (imports and numba caches loaded once), timed on ``--replay-sample`` points per bag
  (default 3);
* the ratios: baseline seconds per bag x point / tune-bags (1 worker) seconds per bag x
  point.  Both replays use every core for their batched windows (numba's threads), a
  tune-bags worker one: the 1-worker ratios are conservative.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from double_integrator_ros.cli import replay
from double_integrator_ros.fleet.bagdata import load_bag, score
from double_integrator_ros.fleet.outputs import TUNING_JSON

REPO = Path(__file__).resolve().parents[1]
DEFAULT_BAGS = [REPO / 'bags/ansfl_quadrotor/horizontal_path11',
                REPO / 'bags/ansfl_quadrotor/vertical_path22']
GRID = {'epsilon': (0.2, 0.3, 0.5), 'alpha3': (0.3, 0.5, 1.0), 'k2': (0.1, 0.2, 0.5)}
ALL_HORIZONS = (5.0, 10.0, 20.0)


def _load() -> str:
    return '/'.join(f'{x:.2f}' for x in os.getloadavg())


def _replay_args(bag: Path, eps: float, a3: float, k2: float, out: Path) -> list[str]:
    return [str(bag), '--out', str(out), '--force', '--no-plots', '--no-csv', '--no-progress',
            '--param', f'epsilon={eps}', '--param', f'alpha3={a3}', '--param', f'k2={k2}',
            '--grid-epsilon', str(eps), '--grid-alpha3', str(a3), '--grid-k2', str(k2)]


def _in_process(bag: Path, point: tuple[float, float, float], tmp: Path) -> None:
    with contextlib.redirect_stdout(io.StringIO()):
        rc = replay.main(_replay_args(bag, *point, tmp / 'replay'))
    assert rc == 0


def _subprocess(bag: Path, point: tuple[float, float, float], tmp: Path) -> None:
    cmd = [sys.executable, '-m', 'double_integrator_ros', 'replay',
           *_replay_args(bag, *point, tmp / 'replay_cli')]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, cwd=REPO)


Replay = Callable[[Path, tuple[float, float, float], Path], None]


def _seconds_per_task(run: Replay, bags: list[Path], k: int, tmp: Path) -> float:
    points = list(itertools.product(*GRID.values()))[:k]
    run(bags[0], points[0], tmp)                 # warm-up (the output bag's encoders, disk)
    n = 0
    t0 = time.perf_counter()
    for bag in bags:
        for point in points:
            run(bag, point, tmp)
            n += 1
    return (time.perf_counter() - t0) / n


def _tune_seconds(bags: list[Path], workers: int, out: Path,
                  horizons: tuple[float, ...] | None) -> tuple[float, int, float]:
    """Wall time of the ``tune-bags`` CLI (a process of its own, as a user runs it), its
    number of tasks and its task phase (``tuning.json`` -> ``run.elapsed_s``: the tasks
    on the workers, without the start-up and the outputs)."""
    cmd = [sys.executable, '-m', 'double_integrator_ros', 'tune-bags', *map(str, bags),
           '--out', str(out), '--workers', str(workers), '--fresh', '--no-plots',
           '--no-progress', *(f'--grid={k}={",".join(map(str, v))}' for k, v in GRID.items())]
    if horizons is not None:
        cmd += ['--horizons', ','.join(f'{h:g}' for h in horizons)]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, cwd=REPO)
    wall = time.perf_counter() - t0
    data = json.loads((out / TUNING_JSON).read_text(encoding='utf-8'))
    return wall, len(data['bags']) * len(data['points']), float(data['run']['elapsed_s'])


def main() -> None:
    """Run the benchmark and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('bags', nargs='*', type=Path, default=DEFAULT_BAGS)
    ap.add_argument('--replay-sample', type=int, default=3, metavar='K')
    ap.add_argument('--cli-sample', type=int, default=2, metavar='K')
    args = ap.parse_args()
    lines = [f'load average at start (1/5/15 min): {_load()}']
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        # warm-up (numba caches, imports) outside the timings
        score(load_bag(args.bags[0]), {})
        per_cli = _seconds_per_task(_subprocess, args.bags, args.cli_sample, tmp)
        lines.append(f'  [load {_load()}] after the CLI replays')
        per_replay = _seconds_per_task(_in_process, args.bags, args.replay_sample, tmp)
        lines.append(f'  [load {_load()}] after the in-process replays')
        runs = {}
        for label, w, hs in (('default horizons 5,10', 1, None),
                             ('default horizons 5,10', 2, None),
                             ('--horizons 5,10,20', 1, ALL_HORIZONS)):
            runs[(label, w)] = _tune_seconds(args.bags, w, tmp / f'tune{w}{hs}', hs)
            lines.append(f'  [load {_load()}] after tune-bags {label}, {w} worker(s)')
    n = runs[('default horizons 5,10', 1)][1]
    print(f'{len(args.bags)} bags x {n // len(args.bags)} points = {n} bag x point tasks '
          f'({os.cpu_count()} cores)')
    print(f'baseline 1, replay CLI as a process per bag x point (sampled {args.cli_sample} '
          f'points/bag): {per_cli:.2f} s per bag x point -> {n * per_cli:.0f} s for the grid')
    print(f'baseline 2, replay in-process (cli.replay.main, sampled {args.replay_sample} '
          f'points/bag): {per_replay:.2f} s per bag x point -> {n * per_replay:.0f} s')
    for (label, w), (wall, _, tasks) in runs.items():
        print(f'tune-bags, {label}, {w} local worker(s): {wall:.1f} s (task phase '
              f'{tasks:.1f} s), {n / wall:.2f} bag x point/s; ratio vs baseline 1: '
              f'{per_cli * n / wall:.1f}x, vs baseline 2: {per_replay * n / wall:.1f}x')
    one, two = runs[('default horizons 5,10', 1)], runs[('default horizons 5,10', 2)]
    print(f'scaling 1 -> 2 workers: {one[0] / two[0]:.2f}x wall clock, {one[2] / two[2]:.2f}x '
          f'task phase (the serial start-up of a small run weighs on the first)')
    print('\n'.join(lines))


if __name__ == '__main__':
    main()
