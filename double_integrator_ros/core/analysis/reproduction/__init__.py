"""Reproduction of the paper's figures: the paper's procedure against the converged answer.

:mod:`.frequency` (Figs. 1-2: Euler + ``paper`` fit vs the periodic orbit of eq. 1, the
``orbit`` estimator), :mod:`.time_domain` (Figs. 3-6: Euler at h = 1 ms vs a step-halved
implicit run) and :mod:`.summary` (the written findings, every number taken from the
results); :mod:`.report` renders the docs page of a whole run.  Plotting is in
:mod:`double_integrator_ros.plots`; the command line in ``cli/figures.py``.
"""

from .frequency import (
    CONVERGED_COLUMNS,
    FIG1_SETS,
    FIG2_AMPS,
    GOAL_DB,
    GOAL_DEG,
    KEY_FREQS_HZ,
    PAPER_H_S,
    PAPER_SAMPLES,
    PASS_BAND_HZ,
    VISIBLE_DB,
    VISIBLE_DEG,
    ChatterRow,
    ColumnDiff,
    DiscreteVsEq12,
    FigureComparison,
    FreqPlan,
    OrbitEvidence,
    UnstableCurve,
    compare_figure,
    converged_sweep,
    fig1_params,
    fig2_params,
    freq_plan,
    orbit_evidence,
)
from .report import TUNE_EXAMPLE, RadauRow, refined_sweeps, render_reproduction_doc
from .summary import FiguresRun, render_summary
from .time_domain import (
    MAX_HALVINGS,
    TIME_FIGURES,
    VISIBLE_FRACTION,
    Converged,
    RmsWindow,
    TimeComparison,
    compare_time,
    converge_time,
)

__all__ = [
    'CONVERGED_COLUMNS',
    'FIG1_SETS', 'FIG2_AMPS', 'GOAL_DB', 'GOAL_DEG', 'KEY_FREQS_HZ', 'MAX_HALVINGS',
    'PAPER_H_S', 'PAPER_SAMPLES', 'PASS_BAND_HZ', 'TIME_FIGURES', 'TUNE_EXAMPLE',
    'VISIBLE_DB', 'VISIBLE_DEG', 'VISIBLE_FRACTION', 'ChatterRow', 'ColumnDiff', 'Converged',
    'DiscreteVsEq12', 'FigureComparison', 'FiguresRun', 'FreqPlan', 'OrbitEvidence',
    'RadauRow', 'RmsWindow',
    'TimeComparison', 'UnstableCurve', 'compare_figure', 'compare_time', 'converge_time',
    'converged_sweep', 'fig1_params', 'fig2_params', 'freq_plan', 'orbit_evidence',
    'refined_sweeps', 'render_reproduction_doc', 'render_summary',
]
