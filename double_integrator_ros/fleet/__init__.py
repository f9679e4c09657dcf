"""Tuning across many bags (``tune-bags``): bags x points as independent tasks, cross-validated.

Modules, one job each: :mod:`.discover` (find bags), :mod:`.bagdata` (the one adapter to the
replay pipeline: load a bag, score a setting), :mod:`.space` (grid / random points),
:mod:`.objective`, :mod:`.validation` (folds, choice, held-out scores), :mod:`.tasks` (tasks,
worker cache, resumable store), :mod:`.executors` (local processes or Dask), :mod:`.run`
(:func:`tune_bags`) and :mod:`.outputs` (``tuning.json``, ``report.md``, parameter file).
"""

from __future__ import annotations

from .run import TuneOptions, TuneReport, tune_bags

__all__ = ['TuneOptions', 'TuneReport', 'tune_bags']
