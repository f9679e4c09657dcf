"""The aided run against its baselines over GNSS outages (one call for replay and benches).

Rows (each scored by :func:`.outages.score_outages` over the same windows): the aided
observer as configured; naive integration restarted from its state at each outage start;
the same IMU-only integrator estimate aligned to the truth at each outage start (its
displacement over the window); GNSS alone, the last fix held and linearly interpolated;
and a standard loosely coupled linear Kalman filter on the same acceleration and rows
(:mod:`.kalman_baseline`, the observer's noise model and gate).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..aiding.config import AidingConfig
from ..aiding.measurements import Kind, Measurements, SourceId
from .aided_baselines import gnss_held, gnss_interpolated, naive_from_aided
from .kalman_baseline import KalmanBaselineConfig, kalman_baseline
from .outages import OutageScore, OutageWindows, score_outages

__all__ = ['AidedEvaluation', 'evaluate_aided']

#: the row of the observer as configured (the first row)
AIDED_ROW = 'aided observer (as configured)'


@dataclass(frozen=True)
class AidedEvaluation:
    """Every row's :class:`OutageScore` over the same outage windows."""

    spec: str
    windows: int
    complete_windows: int
    dropped_rows: int
    rows: tuple[tuple[str, OutageScore], ...]

    def row(self, name: str) -> OutageScore:
        """The score of the row called ``name``."""
        return dict(self.rows)[name]

    def to_json(self) -> dict[str, Any]:
        """``evaluation.outages`` of metrics.json."""
        return {'spec': self.spec, 'windows': self.windows,
                'complete_windows': self.complete_windows, 'dropped_rows': self.dropped_rows,
                'rows': [{'name': n, 'metrics': s.to_json()} for n, s in self.rows]}


def _turn(v: npt.NDArray[np.float64], psi: npt.NDArray[np.float64] | float
          ) -> npt.NDArray[np.float64]:
    """Horizontal vectors turned by ``psi`` (rad) about the vertical."""
    c, s = np.cos(psi), np.sin(psi)
    return np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]])


def _aligned_at_starts(t_ns: npt.NDArray[np.int64], position: npt.NDArray[np.float64],
                       truth_p: npt.NDArray[np.float64], windows: OutageWindows,
                       psi: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """An unaided estimate moved onto the truth at each window's start (inside windows).

    Its displacement from the start, turned by the heading offset there, plus the truth at
    the start.
    """
    out = np.full_like(position, np.nan)
    for a, b in windows.ns:
        m = (t_ns >= a) & (t_ns < b)
        if not m.any():
            continue
        k0 = int(np.flatnonzero(m)[0])
        out[m] = _turn(position[m] - position[k0], float(psi[k0])) + truth_p[k0]
    return out


def evaluate_aided(t_ns: npt.NDArray[np.int64], accel_world: npt.NDArray[np.float64],
                   aided_position: npt.NDArray[np.float64],
                   aided_velocity: npt.NDArray[np.float64],
                   aided_position_variance: npt.NDArray[np.float64],
                   imu_only_position: npt.NDArray[np.float64] | None,
                   rows: Measurements, windows: OutageWindows, spec: str, dropped: int,
                   truth_position: npt.NDArray[np.float64],
                   truth_velocity: npt.NDArray[np.float64],
                   aiding: AidingConfig,
                   heading_offset_rad: npt.NDArray[np.float64] | None = None
                   ) -> AidedEvaluation:
    """Score the aided estimate and every baseline over ``windows`` (arrays per IMU sample).

    ``rows`` are the reference rows the observer was given (outages already dropped);
    ``accel_world`` the IMU pipeline's world acceleration (NaN where rejected), turned by
    ``heading_offset_rad`` (the observer's alignment of an estimated attitude) before the
    baselines integrate it, as the observer does.
    """
    tp, tv = truth_position, truth_velocity
    psi = np.zeros(len(t_ns)) if heading_offset_rad is None else heading_offset_rad
    acc = _turn(np.where(np.isfinite(accel_world), accel_world, 0.0), psi)
    out: list[tuple[str, OutageScore]] = []
    out.append((AIDED_ROW, score_outages(t_ns, aided_position, aided_velocity, tp, tv, windows,
                                         position_variance_m2=aided_position_variance)))
    naive = naive_from_aided(t_ns, acc, aided_position, aided_velocity, windows)
    out.append(('naive from the last aided state', score_outages(t_ns, *naive, tp, tv,
                                                                 windows)))
    if imu_only_position is not None:
        p = _aligned_at_starts(t_ns, imu_only_position, tp, windows, psi)
        out.append(('IMU-only node (aligned at each outage start)',
                    score_outages(t_ns, p, np.full_like(p, np.nan), tp, tv, windows)))
    fixes = rows.select((rows.source == SourceId.GNSS) & (rows.kind == Kind.POSITION))
    if len(fixes):
        out.append(('GNSS alone, last fix held',
                    score_outages(t_ns, *gnss_held(t_ns, fixes), tp, tv, windows)))
        out.append(('GNSS alone, interpolated',
                    score_outages(t_ns, *gnss_interpolated(t_ns, fixes), tp, tv, windows)))
    kb = kalman_baseline(t_ns, acc, rows, KalmanBaselineConfig.from_aiding(aiding))
    out.append(('Kalman filter (p, v, bias per axis)',
                score_outages(t_ns, *kb.track, tp, tv, windows,
                              position_variance_m2=kb.position_variance_m2)))
    return AidedEvaluation(spec, len(windows), int(np.count_nonzero(windows.complete)),
                           int(dropped), tuple(out))
