"""Long fuzz campaign over replay inputs (issue 14); prints the report.

``python bench/fuzz_replay.py --cases 400 --seed 1`` generates the corpus of
``test/fuzz/corpus.py`` (truncations, flipped and zeroed bytes, bad metadata.yaml, wrong
message types, corrupt zstd/lz4 chunks, sqlite3 and ROS 1 variants), runs ``replay`` on
every case - in this process, and every ``--subprocess-every``-th case (all with
``--subprocess-every 1``) as ``python -m double_integrator_ros replay`` with a timeout - and
prints: cases, crashes, hangs, tracebacks, partial outputs, memory growth.  Exit code 1 when
any case failed.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test' / 'fuzz'))

from corpus import make_corpus  # noqa: E402
from runner import report, run_inprocess, run_subprocess, warm_up  # noqa: E402


def main() -> int:
    """Run the campaign; returns the exit code."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--cases', type=int, default=400)
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--timeout', type=float, default=120.0, help='per case, s')
    p.add_argument('--subprocess-every', type=int, default=10,
                   help='run every k-th case as a real CLI subprocess (1: all)')
    p.add_argument('--rss-limit-mb', type=float, default=300.0,
                   help='peak RSS over the valid inputs that counts as memory growth')
    p.add_argument('--work', type=Path, default=None, help='keep the corpus here')
    a = p.parse_args()
    with tempfile.TemporaryDirectory(prefix='fuzz_replay_') as tmp:
        root = a.work or Path(tmp)
        t0 = time.perf_counter()
        cases = make_corpus(root, a.cases, a.seed)
        t1 = time.perf_counter()
        warm_up(cases[0], root / 'warm')
        results = []
        for i, c in enumerate(cases):
            run = run_subprocess if not i % a.subprocess_every else run_inprocess
            results.append(run(c, root / 'work', a.timeout))
        text, bad = report(results, a.rss_limit_mb)
        n_sub = len(range(0, len(cases), a.subprocess_every))
        print(f'seed {a.seed}: corpus {t1 - t0:.1f} s, run {time.perf_counter() - t1:.1f} s '
              f'({n_sub} cases as subprocesses)')
        print(text)
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
