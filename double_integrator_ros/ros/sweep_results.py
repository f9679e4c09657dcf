"""The files of a finished :mod:`.sweep_node` run, written into its ``output_dir``.

``sweep.csv`` (the offline sweep's columns), ``records.npy`` (the recorded states),
``samples.csv`` (one row of counts per frequency), the PNGs of the offline sweep (optional)
and ``summary.json``; the node gathers what goes in, this module only writes it.
"""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from ..csvio import write_rows, write_sweep_csv


def write_sweep_results(out: str, result: Any, records: np.ndarray,
                        stats: list[dict[str, Any]], summary: dict[str, Any],
                        plot: bool) -> None:
    """Write the sweep's files into ``out`` (made if missing); OSError if one fails."""
    os.makedirs(out, exist_ok=True)
    write_sweep_csv(result, os.path.join(out, 'sweep.csv'))
    np.save(os.path.join(out, 'records.npy'), records)
    write_rows(os.path.join(out, 'samples.csv'), list(stats[0]) if stats else ['freq_hz'],
               stats)
    if plot:
        plot_sweep(result, out)
    with open(os.path.join(out, 'summary.json'), 'w', encoding='utf-8') as fh:
        json.dump(summary, fh, indent=2, default=str)


def plot_sweep(result: Any, out: str) -> None:
    """The offline sweep's PNGs: bode.png, bode_relative.png, quality.png."""
    from ..plots.bode import plot_bode, plot_quality
    plot_bode(result, os.path.join(out, 'bode.png'))
    plot_bode(result, os.path.join(out, 'bode_relative.png'), relative=True)
    plot_quality(result, os.path.join(out, 'quality.png'))
