"""What a replay did: :class:`ReplayReport` and its ``metrics.json`` form."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..core.evaluation.aided import AidedEvaluation
from .evaluation import ReplayEvaluation


@dataclass(frozen=True)
class ReplayReport:
    """The result of :func:`~double_integrator_ros.replay.replay_bag`.

    :meth:`to_json` is the content of ``metrics.json``; the evaluation (None without
    ground truth) keeps the full result objects for callers that want more.
    """

    bag: Path
    out: Path
    imu_topic: str
    gt_topic: str | None
    imu_messages: int
    imu_frame_id: str
    t0_ns: int
    node_parameters: dict[str, Any]
    counters: dict[str, int]        #: the pipeline's counters (``pipeline_counters``)
    notes: tuple[str, ...]
    evaluation: ReplayEvaluation | None
    ground_truth_frame_id: str
    ground_truth_messages: int
    elapsed_s: float
    #: partial directories of dead replays removed before this run (not in metrics.json)
    removed_partials: tuple[Path, ...] = ()
    #: ``metrics.json`` -> ``aiding`` (None: no reference configured)
    aiding: dict[str, Any] | None = None
    #: the aided run against its baselines over the outages (None: no --outages)
    outages: AidedEvaluation | None = None

    def to_json(self) -> dict[str, Any]:
        """The ``metrics.json`` dict (JSON types only; see :func:`dumps`)."""
        report: dict[str, Any] = {
            'input': {'bag': str(self.bag), 'imu_topic': self.imu_topic,
                      'gt_topic': self.gt_topic, 'imu_messages': self.imu_messages,
                      'imu_frame_id': self.imu_frame_id, 't0_ns': self.t0_ns},
            'node_parameters': dict(self.node_parameters),
            'pipeline_counters': self.counters, 'notes': list(self.notes)}
        if self.evaluation is not None:
            ev = self.evaluation
            report['evaluation'] = ev.evaluation.to_json()
            report['evaluation']['grid_skipped'] = list(ev.grid_skipped)
            if ev.trajectory is not None:
                report['evaluation']['trajectory'] = ev.trajectory.to_json()
            if ev.consistency is not None:
                report['evaluation']['consistency'] = ev.consistency.to_json()
            if ev.samples.rejected or ev.samples.restarts:
                # only then: the outputs of clean bags stay as they were
                report['evaluation']['samples'] = ev.samples.to_json()
            if self.outages is not None:
                report['evaluation']['outages'] = self.outages.to_json()
            report['ground_truth'] = {'frame_id': self.ground_truth_frame_id,
                                      'messages': self.ground_truth_messages}
        if self.aiding is not None:
            report['aiding'] = self.aiding
        report['elapsed_s'] = self.elapsed_s
        return report


def dumps(report: dict[str, Any]) -> str:
    """``metrics.json`` text of a :meth:`ReplayReport.to_json` dict."""
    return json.dumps(report, indent=1, default=_json_default) + '\n'


def _json_default(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, (tuple, set)):
        return list(obj)
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return str(obj)
