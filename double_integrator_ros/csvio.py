"""CSV files of result rows (sweep results, per-frequency statistics): floats stored exactly.

Used by the front ends (``cli``) and the sweep node (``ros``); the core only produces the
rows (:meth:`~double_integrator_ros.core.analysis.sweep.SweepResult.to_rows`).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from .core.analysis.sweep import CSV_COLUMNS, SweepResult
from .core.errors import InputError


def write_rows(path: str | os.PathLike[str], columns: Sequence[str],
               rows: Iterable[Mapping[str, Any]]) -> None:
    """Write dict rows as CSV with the header ``columns``; floats as ``repr`` (round trip).

    Raises
    ------
    InputError
        If the file cannot be written (the message names it).
    """
    try:
        with open(path, 'w', newline='', encoding='utf-8') as fh:
            wr = csv.DictWriter(fh, fieldnames=list(columns))
            wr.writeheader()
            for row in rows:
                wr.writerow({k: (repr(v) if isinstance(v, float) else v)
                             for k, v in row.items()})
    except OSError as err:
        msg = f'cannot write CSV {os.fspath(path)!r}: {err}'
        raise InputError(msg) from err


def write_sweep_csv(result: SweepResult, path: str | os.PathLike[str]) -> None:
    """The sweep CSV: :meth:`SweepResult.to_rows` under the header :data:`CSV_COLUMNS`."""
    write_rows(path, CSV_COLUMNS, result.to_rows())
