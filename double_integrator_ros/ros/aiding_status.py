"""The aided navigation's ``DiagnosticStatus`` ("<node>: aided navigation").

Level and text follow the window since the previous status (:func:`.diagnostics.
aided_level_and_text`); the key/values are the published estimate (the observer's position,
velocity, their sigmas, the world-frame accelerometer bias and its sigma), the heading
(offset, aligned), and per configured source the messages received, refused per class and
queued, and the observer's rows per outcome (accepted, initialised, reset, rejected, late,
empty: ``AidedPipeline.counters()``), with the zero-velocity rows and the stillness vetoes.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from ..core.aiding.kernels import FuseStatus
from ..core.aiding.observer import OUT
from ..core.aiding.pipeline import AidedPipeline
from ..settings import IntegratorSettings
from .aiding_input import REFUSALS, AidingInput
from .diagnostics import AidedWindow, aided_level_and_text

#: Observer outcomes of a row that moved the estimate (a reference was fused).
_FUSED = ('accepted', 'initialised', 'reset')
_OUTCOMES = tuple(f.name.lower() for f in FuseStatus)
_LABEL = {k: label for k, label, _ in REFUSALS}


def _xyz(values: list[float], fmt: str = '.6g') -> str:
    return ', '.join(f'{v:{fmt}}' for v in values)


def horizontal_position_sources(cfg: IntegratorSettings) -> tuple[str, ...]:
    """The configured sources whose rows measure the horizontal position (x or y)."""
    a = cfg.aiding
    axes = {'gnss': a.gnss.axes, 'pose': a.pose.axes,
            'odometry': a.odometry.axes if a.odometry.use != 'velocity' else ''}
    return tuple(s for s in a.topics.enabled if set(axes.get(s, '')) & {'x', 'y'})


class AidedStatus:
    """Window bookkeeping and the key/values of the aided estimate's status."""

    def __init__(self, aided: AidedPipeline, aiding: AidingInput,
                 cfg: IntegratorSettings) -> None:
        self._aided = aided
        self._aiding = aiding
        self._position_sources = horizontal_position_sources(cfg)
        self._period_start = time.monotonic()
        self._counts_at_period = aided.counters()
        self._refused_at_period = self._refused()
        self._fused_total = 0
        self._mark_ns: int | None = None    # IMU stamp when a reference was last fused

    def _refused(self) -> dict[tuple[str, str], int]:
        return {(name, k): n for name, c in self._aiding.counts.items()
                for k, n in c.refused.items()}

    def status(self, node_name: str, cfg: IntegratorSettings) -> DiagnosticStatus:
        """The status for the period since the previous call (which it starts anew)."""
        aided = self._aided
        obs = aided.observer
        now = time.monotonic()
        elapsed = max(now - self._period_start, 1e-9)
        counts = aided.counters()
        refused = self._refused()
        names = self._aiding.enabled
        delta = {k: v - self._counts_at_period.get(k, 0) for k, v in counts.items()}
        window_refused = tuple(
            (n - self._refused_at_period.get(key, 0), key[0], _LABEL[key[1]])
            for key, n in refused.items() if n > self._refused_at_period.get(key, 0))
        fused = sum(counts[f'{s}_{o}'] for s in self._position_sources for o in _FUSED)
        stamp = obs.last_stamp_ns
        if stamp is not None and fused > self._fused_total:
            self._mark_ns = stamp
        self._fused_total = fused
        start = self._aiding.start_ns
        mark = self._mark_ns if self._mark_ns is not None and (
            start is None or self._mark_ns >= start) else start
        o = obs.outputs.tolist()
        pvar, vvar = o[OUT.PVAR:OUT.PVAR + 3], o[OUT.VVAR:OUT.VVAR + 3]
        sigma_h = math.sqrt(pvar[0] + pvar[1])
        window = AidedWindow(
            elapsed, window_refused,
            tuple((delta[f'{s}_rejected'], s) for s in names if delta[f'{s}_rejected']),
            tuple((delta[f'{s}_late'], s) for s in names if delta[f'{s}_late']),
            started=stamp is not None, aligned=aided.aligned, valid=obs.valid(),
            no_reference_s=0.0 if stamp is None or mark is None else (stamp - mark) * 1e-9,
            position_source=bool(self._position_sources), position_sigma_m=sigma_h,
            heading_speed_mps=aided.config.heading_speed_mps)
        level, text = aided_level_and_text(window)
        topics = cfg.aiding.topics.as_dict()
        pipe_counts = aided.pipeline.counters()
        values: list[tuple[str, str]] = [
            ('sources', ', '.join(f'{s}={topics[s]}' for s in names)),
            ('estimate valid', str(window.valid)),
            ('aligned', str(window.aligned)),
            ('heading offset [deg]', f'{math.degrees(aided.heading.psi):.6g}'),
            ('heading alignments', str(counts['heading_alignments'])),
            ('no position reference for [s]', f'{window.no_reference_s:.3f}'),
            ('position [m]', _xyz(o[OUT.P:OUT.P + 3])),
            ('velocity [m/s]', _xyz(o[OUT.V:OUT.V + 3])),
            ('position sigma [m]', _xyz([math.sqrt(v) for v in pvar], '.4g')),
            ('velocity sigma [m/s]', _xyz([math.sqrt(v) for v in vvar], '.4g')),
            ('horizontal position sigma [m]', f'{sigma_h:.4g}'),
            ('bias estimate (world frame) [m/s^2]', _xyz(o[OUT.B:OUT.B + 3], '.5g')),
            ('bias sigma (world frame) [m/s^2]',
             _xyz([math.sqrt(v) for v in o[OUT.BVAR:OUT.BVAR + 3]], '.4g')),
            ('still vetoed', str(pipe_counts['still_vetoed'])),
            ('zero velocity rows accepted', str(counts['zupt_accepted'])),
            ('zero velocity rows rejected', str(counts['zupt_rejected'])),
            ('rows ahead of the IMU', str(counts['rows_future'])),
            ('observer restarts', str(counts['restarts'])),
        ]
        for s in names:
            c = self._aiding.counts[s]
            values += [(f'{s}: messages received', str(c.received)),
                       (f'{s}: messages queued', str(c.queued)),
                       (f'{s}: messages lost (middleware)', str(c.lost))]
            values += [(f'{s}: refused: {k}', str(n)) for k, n in c.refused.items()]
            values += [(f'{s}: rows {o_}', str(counts[f'{s}_{o_}'])) for o_ in _OUTCOMES]
        self._period_start = now
        self._counts_at_period = counts
        self._refused_at_period = refused
        return DiagnosticStatus(level=level, name=f'{node_name}: aided navigation',
                                message=text, hardware_id=cfg.pipeline.imu_frame or 'imu',
                                values=[KeyValue(key=k, value=v) for k, v in values])
