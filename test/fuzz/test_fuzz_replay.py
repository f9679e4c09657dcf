"""Issue 14 replay fuzz suite, CI size: no input may crash, hang, leak output or memory.

A deterministic corpus (``corpus.py``, seed 0) of corrupt and odd variants of six small
valid bags (MCAP directory/file, zstd, lz4, sqlite3, ROS 1); most cases run in this process
(``replay.main``), a few as real ``python -m double_integrator_ros replay`` subprocesses.
The long campaign is ``bench/fuzz_replay.py``.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from corpus import make_corpus
from runner import FAILURES, report, run_inprocess, run_subprocess, warm_up

N_CASES = 50
SUBPROCESS_EVERY = 20           # cases 0, 20, 40 run as real CLI processes
RSS_LIMIT_MB = 300.0


@pytest.fixture(scope='module')
def results(tmp_path_factory: pytest.TempPathFactory) -> list:
    root = tmp_path_factory.mktemp('fuzz')
    cases = make_corpus(root, N_CASES, seed=0)
    warm_up(cases[0], root / 'warm')
    return [run_subprocess(c, root / 'work', 300.0) if not i % SUBPROCESS_EVERY
            else run_inprocess(c, root / 'work', 120.0) for i, c in enumerate(cases)]


def test_corpus_is_deterministic(tmp_path: Path) -> None:
    a = [(c.name, c.mutation) for c in make_corpus(tmp_path / 'a', 25, seed=7)]
    b = [(c.name, c.mutation) for c in make_corpus(tmp_path / 'b', 25, seed=7)]
    assert a == b


def test_valid_bases_replay(results: list) -> None:
    assert [r.status for r in results if r.case.mutation == 'none'] == ['ok'] * 6


def test_no_crash_hang_traceback_partial_output_or_memory_growth(results: list) -> None:
    text, bad = report(results, RSS_LIMIT_MB)
    assert not bad, text
    assert not any(r.traceback for r in results), text
    assert not [r for r in results if r.status in FAILURES], text
    # the corpus does exercise the error paths (not only harmless mutations)
    assert sum(r.status == 'clean' for r in results) >= N_CASES // 3, text
