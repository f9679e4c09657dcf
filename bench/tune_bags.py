"""Throughput of ``tune-bags`` (not a test; run by hand): tasks/s, ratio vs a replay loop.

    .venv/bin/python bench/tune_bags.py [BAG ...] [--replay-sample K]

Default bags: the two bundled ANSFL flights.  Grid: 27 points (epsilon {0.2, 0.3, 0.5} x
alpha3 {0.3, 0.5, 1} x k2 {0.1, 0.2, 0.5}).  Figures (wall-clock, one run each, on a fresh
output directory; the machine is shared, so compare ratios of the same run):

* ``tune-bags`` with 1 and with 2 local worker processes: bags x points per second (the
  probe and reference tasks included in the time) and the scaling 1 -> 2 workers;
* the baseline: ``replay`` (the CLI, in-process ``cli.replay.main``) once per bag and point,
  with ``--no-plots --no-csv`` and its grid shrunk to that point (the least work a replay
  loop can do); timed on K points per bag (default 3) and extrapolated per task;
* the ratio: replay seconds per bag x point / tune-bags (1 worker) seconds per bag x point.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import tempfile
import time
from pathlib import Path

from double_integrator_ros.cli import replay
from double_integrator_ros.fleet import TuneOptions, tune_bags
from double_integrator_ros.fleet.bagdata import load_bag, score

REPO = Path(__file__).resolve().parents[1]
DEFAULT_BAGS = [REPO / 'bags/ansfl_quadrotor/horizontal_path11',
                REPO / 'bags/ansfl_quadrotor/vertical_path22']
GRID = {'epsilon': (0.2, 0.3, 0.5), 'alpha3': (0.3, 0.5, 1.0), 'k2': (0.1, 0.2, 0.5)}


def _replay_seconds_per_task(bags: list[Path], k: int, tmp: Path) -> float:
    points = list(itertools.product(*GRID.values()))[:k]
    n = 0
    _replay(bags[0], *points[0], tmp)            # warm-up (the output bag's encoders)
    t0 = time.perf_counter()
    for bag in bags:
        for eps, a3, k2 in points:
            _replay(bag, eps, a3, k2, tmp)
            n += 1
    return (time.perf_counter() - t0) / n


def _replay(bag: Path, eps: float, a3: float, k2: float, tmp: Path) -> None:
    with contextlib.redirect_stdout(io.StringIO()):
        rc = replay.main([str(bag), '--out', str(tmp / 'replay'), '--force', '--no-plots',
                          '--no-csv', '--no-progress', '--param', f'epsilon={eps}',
                          '--param', f'alpha3={a3}', '--param', f'k2={k2}',
                          '--grid-epsilon', str(eps), '--grid-alpha3', str(a3),
                          '--grid-k2', str(k2)])
    assert rc == 0


def _tune_seconds(bags: list[Path], workers: int, out: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    rep = tune_bags(bags, out, TuneOptions(grid=GRID, workers=workers, progress=False,
                                           plots=False, resume=False))
    return time.perf_counter() - t0, len(rep.bags) * len(rep.points)


def main() -> None:
    """Run the benchmark and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('bags', nargs='*', type=Path, default=DEFAULT_BAGS)
    ap.add_argument('--replay-sample', type=int, default=3, metavar='K')
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        # warm-up (numba caches, imports) outside the timings
        score(load_bag(args.bags[0]), {})
        per_replay = _replay_seconds_per_task(args.bags, args.replay_sample, tmp)
        wall = {}
        for w in (1, 2):
            wall[w], n = _tune_seconds(args.bags, w, tmp / f'tune{w}')
    print(f'{len(args.bags)} bags x {n // len(args.bags)} points = {n} bag x point tasks')
    print(f'replay loop (CLI in-process, sampled {args.replay_sample} points/bag): '
          f'{per_replay:.2f} s per bag x point -> {n * per_replay:.0f} s for the grid')
    for w in (1, 2):
        print(f'tune-bags, {w} local worker(s): {wall[w]:.1f} s, {n / wall[w]:.2f} '
              f'bag x point/s')
    print(f'ratio vs replay loop (1 worker): {per_replay * n / wall[1]:.1f}x')
    print(f'scaling 1 -> 2 workers: {wall[1] / wall[2]:.2f}x')


if __name__ == '__main__':
    main()
