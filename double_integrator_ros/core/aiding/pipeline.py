"""``AidedPipeline``: the IMU pipeline, then the aided observer, for the node and the replay.

The :class:`~..estimation.pipeline.ImuPipeline` checks each IMU sample, estimates the
attitude, removes gravity and the sensor-frame bias, and detects stillness; the
:class:`~.observer.AidedObserver` then integrates that world acceleration pulled towards
the reference rows. One rule decides when a row is fused, the same live and offline: just
before the first IMU message whose stamp reaches the row's header stamp (the innovation is
then taken at the row's own measurement time, stamp - delay). The node queues rows with
:meth:`AidedPipeline.add` and calls :meth:`process_one` per IMU message; the replay calls
:meth:`process` once: both run the same compiled steps in the same order, so they agree
bit for bit.

Around the observer:

* heading: with an estimated attitude (no absolute yaw), the horizontal input is turned by
  a yaw offset aligned to the GNSS course over ground once the speed exceeds
  ``heading_speed_mps`` (10 consistent rows), then tracked with ``heading_time_constant_s``;
  until then the estimate is not ``aligned``;
* stillness: a velocity row (or the aided velocity) faster than ``moving_speed_mps`` vetoes
  the detector for ``moving_hold_s``; while still, zero-velocity rows are fused;
* restarts of the IMU pipeline (a gap, a time jump, a reset) restart the observer.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..estimation.pipeline import ImuPipeline, PipelineOutput
from ..frames import rotation_matrix
from . import kernels as K
from .config import AidingConfig
from .measurements import Kind, Measurements, SourceId
from .observer import AidedObserver

__all__ = ['VETO_LATCHED', 'AidedOutput', 'AidedPipeline', 'HeadingAligner']

#: the stillness veto of a moving platform, until a reference says it is slow
VETO_LATCHED = np.iinfo(np.int64).max
#: rows in a row before the heading is aligned, and their largest spread, rad
ALIGN_ROWS = 10
ALIGN_SPREAD_RAD = math.radians(10.0)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class HeadingAligner:
    """Yaw offset between the estimated attitude's frame and the world, from GNSS course."""

    def __init__(self, config: AidingConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Not aligned; offset 0."""
        self.psi = 0.0
        self.aligned = False
        self._pending: list[float] = []
        self._last_ns = 0

    def update(self, stamp_ns: int, velocity: npt.NDArray[np.float64],
               rotation: npt.NDArray[np.float64]) -> bool:
        """Take a world velocity row and the body -> frame rotation; True when just aligned."""
        if not (np.isfinite(velocity[0]) and np.isfinite(velocity[1])):
            return False
        speed = math.hypot(velocity[0], velocity[1])
        if speed < self.config.heading_speed_mps:
            self._pending.clear()
            return False
        course = math.atan2(velocity[1], velocity[0])
        body = math.atan2(rotation[1, 0], rotation[0, 0])
        meas = _wrap(course - body)
        if not self.aligned:
            self._pending.append(meas)
            if len(self._pending) < ALIGN_ROWS:
                return False
            ps = np.array(self._pending[-ALIGN_ROWS:])
            mean = math.atan2(np.sin(ps).mean(), np.cos(ps).mean())
            if max(abs(_wrap(p - mean)) for p in ps) > ALIGN_SPREAD_RAD:
                self._pending.pop(0)
                return False
            self.psi = mean
            self.aligned = True
            self._last_ns = stamp_ns
            return True
        dt = max(0.0, (stamp_ns - self._last_ns) * 1e-9)
        self._last_ns = stamp_ns
        self.psi = _wrap(self.psi + _wrap(meas - self.psi)
                         * min(1.0, dt / self.config.heading_time_constant_s))
        return False


@dataclass(frozen=True)
class AidedOutput:
    """Per IMU sample (N): the observer's published values after that sample.

    ``position_m``, ``velocity_mps``, ``accel_mps2`` (x3), ``bias_mps2`` (world-frame
    accelerometer bias) and the variances per world axis; ``valid``: aided and within the
    position-sigma bound; ``aligned``: the heading is known (always with an absolute
    attitude); ``heading_offset_rad``: the yaw turned into the input.
    """

    position_m: npt.NDArray[np.float64]
    velocity_mps: npt.NDArray[np.float64]
    accel_mps2: npt.NDArray[np.float64]
    bias_mps2: npt.NDArray[np.float64]
    position_variance_m2: npt.NDArray[np.float64]
    velocity_variance_m2ps2: npt.NDArray[np.float64]
    bias_variance: npt.NDArray[np.float64]
    valid: npt.NDArray[np.bool_]
    aligned: npt.NDArray[np.bool_]
    heading_offset_rad: npt.NDArray[np.float64]

    @staticmethod
    def from_rows(out: npt.NDArray[np.float64], valid: npt.NDArray[np.bool_],
                  aligned: npt.NDArray[np.bool_], psi: npt.NDArray[np.float64]) -> AidedOutput:
        """From the kernels' ``(N, OUT.SIZE)`` rows."""
        o = K.OUT
        return AidedOutput(out[:, o.P:o.P + 3], out[:, o.V:o.V + 3], out[:, o.A3:o.A3 + 3],
                           out[:, o.B:o.B + 3], out[:, o.PVAR:o.PVAR + 3],
                           out[:, o.VVAR:o.VVAR + 3], out[:, o.BVAR:o.BVAR + 3], valid,
                           aligned, psi)


class AidedPipeline:
    """An :class:`ImuPipeline` feeding an :class:`AidedObserver` and the reference rows."""

    def __init__(self, pipeline: ImuPipeline, config: AidingConfig) -> None:
        self.pipeline = pipeline
        self.config = config
        self.observer = AidedObserver(config, pipeline.config.params)
        self.heading = HeadingAligner(config)
        self._pending: list[tuple[int, int, Measurements]] = []   # (stamp, seq, row)
        self._seq = 0
        self._max_stamp = 0
        self._counts = {'rows_future': 0, 'heading_alignments': 0, 'restarts': 0}

    # --- shared rules --------------------------------------------------------------
    def _absolute_heading(self) -> bool:
        return self.pipeline.mode != 'estimated'

    def _rotation(self) -> npt.NDArray[np.float64]:
        """Body -> world rotation in use now (the attitude turned by the heading offset)."""
        r = rotation_matrix(*self.pipeline.orientation.tolist())
        if self._absolute_heading():
            return r
        c, s = math.cos(self.heading.psi), math.sin(self.heading.psi)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ r

    @property
    def aligned(self) -> bool:
        """The heading is known: an absolute attitude, or aligned to the course."""
        return self._absolute_heading() or self.heading.aligned

    def _fuse(self, rows: Measurements, start: int = 0, stop: int | None = None) -> None:
        """Fuse due rows ``start:stop`` in order (heading, stillness veto, the observer)."""
        obs = self.observer
        absolute = self._absolute_heading()
        t_meas = rows.time_ns
        for k in range(start, len(rows) if stop is None else stop):
            src, kind = int(rows.source[k]), int(rows.kind[k])
            stamp = int(rows.stamp_ns[k])
            value, sigma = rows.value[k], rows.sigma[k]
            att = None
            if kind != Kind.POSITION and not absolute:
                att = rotation_matrix(*self.pipeline.orientation.tolist())
                v = att @ np.nan_to_num(value) if kind == Kind.VELOCITY_BODY else value
                if src in (SourceId.GNSS_VELOCITY, SourceId.ODOMETRY) and self.heading.update(
                        stamp, v, att):
                    self._counts['heading_alignments'] += 1
                    obs.set_heading(self.heading.psi)
                    vw = self._rotation() @ np.nan_to_num(value) \
                        if kind == Kind.VELOCITY_BODY else v
                    obs.reset_horizontal((float(vw[0]), float(vw[1])),
                                         float(np.nanmax(sigma)))
                elif self.heading.aligned:
                    obs.set_heading(self.heading.psi)
            if kind == Kind.VELOCITY_BODY:
                value = self._rotation() @ np.nan_to_num(value)
                # the body axes' sigmas mix: the largest for every world axis
                sigma = np.full(3, float(np.nanmax(sigma)) if np.isfinite(sigma).any()
                                else np.nan)
                kind = Kind.VELOCITY
            obs.fuse_row(int(t_meas[k]), src, kind, value, sigma)
            moving = self._says_moving(kind, value, sigma)
            if moving:
                # latched: until a reference says the platform is slow, an outage included
                # (a smooth cruise looks still to the IMU; a false ZUPT is worse than none)
                self.pipeline.veto_stillness_until(VETO_LATCHED)
            elif moving is not None and self.pipeline.still_veto_until == VETO_LATCHED:
                hold = int(round(self.config.moving_hold_s * 1e9))
                self.pipeline.veto_stillness_until(stamp + hold)

    def _says_moving(self, kind: int, value: npt.NDArray[np.float64],
                     sigma: npt.NDArray[np.float64]) -> bool | None:
        """Whether this row says the platform moves (True), is slow (False), or neither.

        A velocity row (or, for a position row, the valid aided velocity) faster than
        ``moving_speed_mps`` and than 3 sigma of itself moves; one slower than
        ``moving_speed_mps`` with a sigma below it is slow.
        """
        if kind != Kind.POSITION:
            v, s = value, sigma
        else:
            obs = self.observer
            if not obs.valid():
                return None
            o = obs.outputs
            v = o[K.OUT.V:K.OUT.V + 3]
            s = np.sqrt(o[K.OUT.VVAR:K.OUT.VVAR + 3])
        speed2 = sig2 = 0.0
        any_axis = False
        for vi, si in zip(v.tolist(), s.tolist(), strict=True):
            if math.isfinite(vi) and math.isfinite(si):
                speed2 += vi * vi
                sig2 += si * si
                any_axis = True
        if not any_axis:
            return None
        speed, sig = math.sqrt(speed2), math.sqrt(sig2)
        lim = self.config.moving_speed_mps
        if speed >= lim and speed > 3.0 * sig:
            return True
        if speed < lim and sig < lim:
            return False
        return None

    def _flags(self) -> tuple[bool, bool, float]:
        """(valid, aligned, heading offset) now."""
        aligned = self.aligned
        return self.observer.valid() and aligned, aligned, self.heading.psi

    # --- the live node ---------------------------------------------------------------
    def add(self, rows: Measurements) -> int:
        """Queue rows until their IMU message arrives; returns the rows refused as future.

        A row stamped more than ``history_s`` after the newest IMU stamp is refused (a
        clock far ahead), counted as ``rows_future``.
        """
        refused = 0
        for k in range(len(rows)):
            stamp = int(rows.stamp_ns[k])
            if self._max_stamp and stamp - self._max_stamp > self.config.history_s * 1e9:
                refused += 1
                continue
            bisect.insort(self._pending, (stamp, self._seq, rows.select([k])))
            self._seq += 1
        self._counts['rows_future'] += refused
        return refused

    def process_one(self, stamp_ns: int, ax: float, ay: float, az: float,
                    qx: float = 0.0, qy: float = 0.0, qz: float = 0.0, qw: float = 1.0,
                    has_orientation: bool = False, frame_ok: bool = True,
                    wx: float = 0.0, wy: float = 0.0, wz: float = 0.0) -> int:
        """One IMU message (the node): due rows first, then the sample; its status code."""
        if stamp_ns > self._max_stamp:
            self._max_stamp = stamp_ns
        if self._pending and self._pending[0][0] <= self._max_stamp:
            due = []
            while self._pending and self._pending[0][0] <= self._max_stamp:
                due.append(self._pending.pop(0)[2])
            self._fuse(Measurements.concatenate(due))
        pipe = self.pipeline
        st = pipe.process_one(stamp_ns, ax, ay, az, qx, qy, qz, qw, has_orientation, frame_ok,
                              wx, wy, wz)
        if st < 10:
            if pipe.restarted:
                self._restart()
            aw = pipe.accel_world
            self.observer.step(stamp_ns, float(aw[0]), float(aw[1]), float(aw[2]),
                               pipe.still)
        return st

    def _restart(self) -> None:
        self.observer.reset()
        self._counts['restarts'] += 1
        if self.heading.aligned:
            self.observer.set_heading(self.heading.psi)

    def reset(self) -> None:
        """Restart the IMU pipeline and the observer (the reset service); rows dropped."""
        self.pipeline.reset()
        self.observer.reset()
        self.heading.reset()
        self._pending.clear()

    # --- the replay ------------------------------------------------------------------
    def process(self, stamp_ns: npt.NDArray[np.int64], accel_body: npt.NDArray[np.float64],
                orientation_xyzw: npt.NDArray[np.float64] | None,
                has_orientation: npt.NDArray[np.bool_] | None,
                frame_ok: npt.NDArray[np.bool_] | None,
                angular_velocity: npt.NDArray[np.float64] | None,
                rows: Measurements) -> tuple[PipelineOutput, AidedOutput]:
        """Every IMU sample and every row, in the node's order (one call per run)."""
        stamps = np.asarray(stamp_ns, dtype=np.int64)
        n = stamps.shape[0]
        rows = rows.sorted()
        running = np.maximum.accumulate(np.maximum(stamps, 0)) if n else stamps
        due = np.searchsorted(running, rows.stamp_ns, side='left')
        if self._max_stamp:
            due[rows.stamp_ns <= self._max_stamp] = 0
        parts_p: list[PipelineOutput] = []
        parts_a: list[AidedOutput] = []

        def part(a: npt.ArrayLike | None, s: int, e: int) -> npt.ArrayLike | None:
            return None if a is None else np.asarray(a)[s:e]

        def run(s: int, e: int) -> None:
            po = self.pipeline.process(stamps[s:e], np.asarray(accel_body)[s:e],
                                       part(orientation_xyzw, s, e),
                                       part(has_orientation, s, e), part(frame_ok, s, e),
                                       part(angular_velocity, s, e))
            ok = po.has_estimate
            cuts = [0, *(np.flatnonzero(po.reset & ok)).tolist(), e - s]
            outs = []
            for a, b in zip(cuts[:-1], cuts[1:], strict=True):
                if b <= a:
                    continue
                if po.reset[a] and ok[a]:
                    self._restart()
                outs.append(self.observer.step_batch(po.stamp_ns[a:b],
                                                     po.accel_world_mps2[a:b], ok[a:b],
                                                     po.still[a:b]))
            out = np.concatenate(outs) if outs else np.empty((0, K.OUT.SIZE))
            valid, aligned, psi = self._flags()
            m = e - s
            sig_ok = np.sqrt(out[:, K.OUT.PVAR] + out[:, K.OUT.PVAR + 1]) < \
                self.config.valid_position_sigma_m
            parts_p.append(po)
            parts_a.append(AidedOutput.from_rows(
                out, np.full(m, valid) & sig_ok if valid else np.zeros(m, np.bool_),
                np.full(m, aligned), np.full(m, psi)))

        k = 0
        r = 0
        nr = len(rows)
        while r < nr:
            d = int(due[r])
            r2 = r
            while r2 < nr and due[r2] == d:
                r2 += 1
            if d > k:
                run(k, d)
                k = d
            if d < n or n == 0:
                self._max_stamp = max(self._max_stamp, int(running[d]) if d < n else 0)
                self._fuse(rows, r, r2)
            r = r2
        if k < n:
            run(k, n)
        if n:
            self._max_stamp = max(self._max_stamp, int(running[-1]))
        return PipelineOutput.concatenate(parts_p), _concat_a(parts_a)

    def counters(self) -> dict[str, int]:
        """The observer's per-source counts plus rows refused as future, alignments."""
        out = self.observer.counters()
        out.update(self._counts)
        return out


def _concat_a(parts: list[AidedOutput]) -> AidedOutput:
    if len(parts) == 1:
        return parts[0]
    return AidedOutput(*(np.concatenate([getattr(p, f) for p in parts])
                         for f in AidedOutput.__dataclass_fields__))
