"""CSV writing of result rows: the sweep CSV round trip, floats exact, errors named."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from double_integrator_ros.core import InputError, IntegratorParams
from double_integrator_ros.core.analysis.analytic import SIGNALS
from double_integrator_ros.core.analysis.sweep import CSV_COLUMNS, run_sweep
from double_integrator_ros.csvio import write_rows, write_sweep_csv


def test_sweep_csv_round_trip(tmp_path: Path) -> None:
    res = run_sweep([IntegratorParams.from_R(5, alpha3=1.0), IntegratorParams.from_R(3)],
                    [1.0, 2.0], [1.0, 4.0], n_samples=4000)
    path = tmp_path / 'sweep.csv'
    write_sweep_csv(res, path)
    with path.open(newline='') as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames or ()) == CSV_COLUMNS
        rows = list(reader)
    want = res.to_rows()
    assert len(rows) == len(want) == 2 * 2 * 2 * 3
    for row, ref in zip(rows, want, strict=True):
        assert row['signal'] == ref['signal'] in SIGNALS
        assert row['start'] == ref['start'] and int(row['n_fit']) == ref['n_fit']
        for k, v in ref.items():
            if isinstance(v, float):
                got = float(row[k])
                assert got == v or (math.isnan(got) and math.isnan(v)), k


def test_rows_keep_floats_exact_and_name_a_bad_path(tmp_path: Path) -> None:
    path = tmp_path / 'rows.csv'
    write_rows(path, ['a', 'b'], [{'a': 0.1 + 0.2, 'b': 'x'}, {'a': 3, 'b': math.nan}])
    assert path.read_bytes() == b'a,b\r\n0.30000000000000004,x\r\n3,nan\r\n'
    with pytest.raises(InputError, match=r"cannot write CSV '.*/missing/rows\.csv'"):
        write_rows(tmp_path / 'missing' / 'rows.csv', ['a'], [])
