"""Sample schedule, lockstep bookkeeping and fits of the end-to-end (ROS) sweep; ROS-free.

The sweep node (:mod:`double_integrator_ros.ros.sweep_node`) sends, for every frequency of
a grid, ``n_samples`` synthetic IMU samples to a running ``integrator_node`` and records the
node's outputs.  Everything that is not ROS lives here, so that it is tested without ROS
and so that the offline reference uses the very same numbers:

``SweepPlan``
    The schedule: stamps ``stamp_k = start_ns(i) + k dt_ns`` (integer nanoseconds), the
    input ``a_k = A sin(2 pi f t_k)`` on ``t_k = k dt_s`` with ``dt_s = dt_ns * 1e-9`` -
    the same float the node computes from two stamps, and the same expression
    :func:`~double_integrator_ros.core.analysis.sweep.run_sweep` evaluates - and the specific force
    an IMU with identity orientation reports for it (REP-145: gravity reaction added).
``SampleTracker``
    Lockstep / realtime bookkeeping of one frequency: what was sent, which output arrived
    on which topic, the window in flight, lost, late, duplicate and stray messages.
``SweepPlan.lanes``
    The lanes of the schedule (:class:`~double_integrator_ros.core.analysis.sweep.LanePlan`): start
    choice, start states and settling exactly as ``run_sweep`` sets them up; the node fits
    its records of them with :func:`~double_integrator_ros.core.analysis.sweep.fit_records`, the
    fits of ``run_sweep`` (same estimators, same windows, same transient columns, same CSV).
``offline_records`` / ``offline_sweep``
    The offline computation of the very same samples: one batched
    :func:`~double_integrator_ros.core.kernels.run_lanes` call (``between='reset'``: one lane
    per frequency from the start state; ``'settle'``: one lane through the whole schedule,
    the state carried over from frequency to frequency, as the node does without resets),
    and :func:`run_sweep` with the equivalent arguments (``between='reset'`` only).

Exactness
---------
After ``integrator/reset`` the node restarts at the next sample with its initial state
(output 0 = x0) and then advances every axis with ``dt = (stamp_k - stamp_{k-1}) * 1e-9``
through :func:`~double_integrator_ros.core.kernels.advance` - the kernel ``run_lanes``
calls - with the previous and the new world acceleration.  With identity orientation the
rotation is exact, so on a horizontal axis (``x``, ``y``) the node integrates exactly
``a_k``, and the end-to-end result is bit-identical to ``run_sweep(..., dt_s=dt_ns*1e-9)``.
On the vertical axis ``z`` the node computes ``(a_k + g) - g``, which differs from ``a_k``
by float rounding (at most one ulp of g, 1.8e-15 m/s^2); the result then agrees to that
rounding, not bit for bit (:attr:`SweepPlan.seen_accel` is what the node sees).

End-to-end ``steady`` estimate: the node cannot start from the periodic steady state of
the offline sweep unless its ``initial_*`` parameters are set to it; with ``start='zero'``
(after a reset) the steady estimate discards ``settle_fraction`` of each record (default
1/2) and fits whole periods of the rest - exactly ``run_sweep(estimator='steady',
start='zero', settle_fraction=...)``.  With ``start='ideal'`` / ``'periodic'`` the node's
initial state is set to the offline start state before each reset, and the result equals
``run_sweep``'s default ``steady`` sweep.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import kernels
from ..errors import ConfigError
from ..frames import WORLD_FRAMES, gravity_vector
from ..params import IntegratorParams, check_max_step, check_method, params_table
from .sweep import LanePlan, SweepOptions, SweepResult, parse_freq_grid, run_sweep

FloatArray = npt.NDArray[np.float64]

#: World axes a sweep can excite.
AXES: tuple[str, ...] = ('x', 'y', 'z')
#: What happens between two frequencies.
BETWEEN: tuple[str, ...] = ('reset', 'settle')
#: First stamp of a schedule (s > 0: the node rejects zero stamps).
DEFAULT_T0_NS = 1_000_000_000


def _check_int(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        msg = f'{name} must be an integer >= {low}, got {value!r}'
        raise ConfigError(msg)
    return int(value)


@dataclass(frozen=True)
class SweepPlan:
    """Sample schedule of an end-to-end sweep (one amplitude, a grid of frequencies).

    Parameters
    ----------
    freq_hz
        Frequencies (Hz), any spec :func:`parse_freq_grid` takes.
    amplitude
        Sine amplitude A (m/s^2, > 0).
    dt_ns
        Sample period (integer ns, >= 1).
    n_samples
        Samples per frequency (>= 16, as :func:`run_sweep`).
    axis
        World axis of the sine: ``x``, ``y`` or ``z``.
    world_frame, gravity_mps2
        The node's ``world_frame`` (``enu``/``ned``) and ``gravity`` (m/s^2): the specific
        force carries the gravity reaction the node removes.
    between
        ``reset`` (the node is reset before each frequency) or ``settle`` (no reset; the
        stamps run on continuously and the state carries over).
    t0_ns
        Stamp of the first sample (ns, > 0).
    """

    freq_hz: FloatArray
    amplitude: float
    dt_ns: int
    n_samples: int
    axis: str = 'x'
    world_frame: str = 'enu'
    gravity_mps2: float = 9.80665
    between: str = 'reset'
    t0_ns: int = DEFAULT_T0_NS
    _t: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, 'freq_hz', parse_freq_grid(self.freq_hz))
        amp = float(self.amplitude)
        if not (math.isfinite(amp) and amp > 0.0):
            msg = f'amplitude must be finite and > 0 m/s^2, got {self.amplitude!r}'
            raise ConfigError(msg)
        object.__setattr__(self, 'amplitude', amp)
        object.__setattr__(self, 'dt_ns', _check_int('dt_ns', self.dt_ns, 1))
        object.__setattr__(self, 'n_samples', _check_int('n_samples', self.n_samples, 16))
        object.__setattr__(self, 't0_ns', _check_int('t0_ns', self.t0_ns, 1))
        if self.axis not in AXES:
            msg = f'axis must be one of {", ".join(AXES)}, got {self.axis!r}'
            raise ConfigError(msg)
        if self.world_frame not in WORLD_FRAMES:
            msg = f'world_frame must be one of {", ".join(WORLD_FRAMES)}, got {self.world_frame!r}'
            raise ConfigError(msg)
        g = float(self.gravity_mps2)
        if not (math.isfinite(g) and g > 0.0):
            msg = f'gravity_mps2 must be finite and > 0, got {self.gravity_mps2!r}'
            raise ConfigError(msg)
        object.__setattr__(self, 'gravity_mps2', g)
        if self.between not in BETWEEN:
            msg = f'between must be one of {", ".join(BETWEEN)}, got {self.between!r}'
            raise ConfigError(msg)
        nyq = 0.5 / self.dt_s
        if np.any(self.freq_hz >= nyq):
            msg = (f'frequency {self.freq_hz[self.freq_hz >= nyq][0]!r} Hz is at or above the '
                   f'Nyquist frequency {nyq!r} Hz of dt_ns={self.dt_ns!r}')
            warnings.warn(msg, RuntimeWarning, stacklevel=3)
        # the float grid of run_sweep: t = arange(n) * dt
        object.__setattr__(self, '_t', np.arange(self.n_samples, dtype=np.float64) * self.dt_s)

    # --- lanes -----------------------------------------------------------------------
    def options(self, options: SweepOptions | None = None, **fields: Any) -> SweepOptions:
        """Sweep settings for this schedule: ``options`` / ``fields`` with its dt and N.

        ``dt_s = dt_ns * 1e-9`` and ``n_samples`` are the plan's (do not pass them).
        """
        return dataclasses.replace(options or SweepOptions(), **fields, dt_s=self.dt_s,
                                   n_samples=self.n_samples)

    def lanes(self, params: IntegratorParams, options: SweepOptions | None = None,
              **fields: Any) -> LanePlan:
        """The lanes (one per frequency) of ``params`` on this schedule.

        Start states, settling and fits exactly as :func:`run_sweep` sets them up.
        """
        return LanePlan.build(params, [self.amplitude], self.freq_hz,
                              self.options(options, **fields))

    # --- schedule --------------------------------------------------------------------
    @property
    def dt_s(self) -> float:
        """Sample period in s, computed as the node does from two stamps: ``dt_ns * 1e-9``."""
        return self.dt_ns * 1e-9

    @property
    def n_freqs(self) -> int:
        """Number of frequencies F."""
        return int(self.freq_hz.size)

    @property
    def axis_index(self) -> int:
        """0, 1, 2 for x, y, z."""
        return AXES.index(self.axis)

    @property
    def times_s(self) -> FloatArray:
        """``t_k = k dt_s`` (s), the time axis of every record (shared, do not modify)."""
        return self._t

    def start_ns(self, i: int) -> int:
        """Stamp of the first sample of frequency i (ns); consecutive frequencies abut."""
        return self.t0_ns + i * self.n_samples * self.dt_ns

    def stamps_ns(self, i: int) -> npt.NDArray[np.int64]:
        """Stamps of frequency i (int64 ns)."""
        return self.start_ns(i) + np.arange(self.n_samples, dtype=np.int64) * self.dt_ns

    def index_of(self, i: int, stamp_ns: int) -> int:
        """Sample index of ``stamp_ns`` within frequency i, or -1 if it is not one of them."""
        k, r = divmod(stamp_ns - self.start_ns(i), self.dt_ns)
        return int(k) if r == 0 and 0 <= k < self.n_samples else -1

    def accel(self, i: int) -> FloatArray:
        """World acceleration of frequency i, ``A sin(2 pi f t_k)`` (m/s^2), shape (N,)."""
        w = 2.0 * np.pi * self.freq_hz[i]
        return self.amplitude * np.sin(w * self._t)

    def specific_force(self, i: int) -> FloatArray:
        """What an IMU with identity orientation reports, ``f = a - g_vec`` (N, 3), m/s^2.

        ENU: ``f_z = a_z + g``; NED: ``f_z = a_z - g`` (REP-145: a still IMU reads the
        gravity reaction).
        """
        f = np.zeros((self.n_samples, 3))
        f[:, self.axis_index] = self.accel(i)
        f -= gravity_vector(self.world_frame, self.gravity_mps2)[None, :]
        return f

    def seen_accel(self, i: int) -> FloatArray:
        """The world acceleration the node computes back from :meth:`specific_force`.

        Same operations as the pipeline (identity rotation is exact, then ``+ g_z``):
        equal to :meth:`accel` on ``x``/``y``; on ``z`` within float rounding of it.
        """
        f = self.specific_force(i)
        return f[:, self.axis_index] + gravity_vector(self.world_frame, self.gravity_mps2)[
            self.axis_index]


# ---------------------------------------------------------------------------------------
# bookkeeping of one frequency
# ---------------------------------------------------------------------------------------
class SampleTracker:
    """Which samples of one frequency were sent and which outputs came back.

    Parameters
    ----------
    n_samples
        Samples of the frequency.
    n_topics
        Output topics that must all arrive for a sample to be complete.
    window
        Largest number of samples in flight (sent, not complete) in lockstep pacing.
    """

    def __init__(self, n_samples: int, n_topics: int, window: int) -> None:
        self.n = _check_int('n_samples', n_samples, 1)
        self.n_topics = _check_int('n_topics', n_topics, 1)
        self.window = _check_int('window', window, 1)
        self.sent = 0
        self.got = np.zeros((self.n, self.n_topics), dtype=np.bool_)
        self.sent_ns = np.zeros(self.n, dtype=np.int64)     # clock of the caller
        self.done_ns = np.zeros(self.n, dtype=np.int64)     # when its last output came
        self._count = np.zeros(self.n, dtype=np.int64)
        self._last_idx = np.full(self.n_topics, -1, dtype=np.int64)
        self.done_prefix = 0      # samples 0..done_prefix-1 all complete
        self.complete = 0
        self.duplicates = 0
        self.out_of_order = 0
        self.stray = 0

    def can_send(self) -> bool:
        """Lockstep: whether the next sample may be sent (window not full, samples left)."""
        return self.sent < self.n and self.sent - self.done_prefix < self.window

    def mark_sent(self, now_ns: int) -> int:
        """Record that the next sample was sent at ``now_ns``; return its index."""
        if self.sent >= self.n:
            msg = f'all {self.n} samples were already sent'
            raise ConfigError(msg)
        self.sent_ns[self.sent] = now_ns
        self.sent += 1
        return self.sent - 1

    def receive(self, topic: int, idx: int, now_ns: int) -> bool:
        """Record an output of sample ``idx`` on ``topic`` at ``now_ns``.

        Returns True if it completed a sample.

        ``idx = -1`` (not a sample of this frequency) or a sample not sent yet counts as
        stray; a second copy as duplicate; an index below the last one seen on the same
        topic as out of order (late).
        """
        if idx < 0 or idx >= self.sent:
            self.stray += 1
            return False
        if self.got[idx, topic]:
            self.duplicates += 1
            return False
        if idx < self._last_idx[topic]:
            self.out_of_order += 1
        else:
            self._last_idx[topic] = idx
        self.got[idx, topic] = True
        self._count[idx] += 1
        if self._count[idx] < self.n_topics:
            return False
        self.complete += 1
        self.done_ns[idx] = now_ns
        while self.done_prefix < self.n and self._count[self.done_prefix] == self.n_topics:
            self.done_prefix += 1
        return True

    @property
    def finished(self) -> bool:
        """Every sample sent and every output received."""
        return self.complete == self.n

    @property
    def lost(self) -> int:
        """Samples sent whose outputs did not all arrive (so far)."""
        return self.sent - self.complete

    def problems(self, record_finite: bool) -> list[str]:
        """Why the record of this frequency must not be fitted (empty: it may be).

        A lost or unsent sample, a duplicate output (a second source: the record may mix
        two nodes), or a non-finite output.
        """
        out = []
        if not self.finished:
            out.append(f'{self.lost} lost, {self.n - self.sent} unsent samples')
        if self.duplicates:
            out.append(f'{self.duplicates} duplicate outputs')
        if not record_finite:
            out.append('non-finite outputs')
        return out

    def timing(self, wall_s: float) -> dict[str, float]:
        """Rate (complete samples per s of ``wall_s``) and latency statistics (ms).

        The latency of a complete sample is its last output's time minus its send time.
        """
        done = self._count == self.n_topics
        lat = (self.done_ns[done] - self.sent_ns[done]) * 1e-6
        return {'wall_s': wall_s, 'rate_hz': self.complete / wall_s if wall_s > 0 else math.nan,
                'latency_median_ms': float(np.median(lat)) if lat.size else math.nan,
                'latency_p99_ms': float(np.percentile(lat, 99)) if lat.size else math.nan,
                'latency_max_ms': float(lat.max()) if lat.size else math.nan}

    def summary(self) -> dict[str, int]:
        """Counts for the report: sent, complete, lost, out_of_order, duplicates, stray."""
        return {'sent': self.sent, 'complete': self.complete, 'lost': self.lost,
                'unsent': self.n - self.sent, 'out_of_order': self.out_of_order,
                'duplicates': self.duplicates, 'stray': self.stray}


# ---------------------------------------------------------------------------------------
# lanes, offline records
# ---------------------------------------------------------------------------------------
def offline_records(params: IntegratorParams, plan: SweepPlan, *, method: str = 'implicit',
                    max_step: float = 1e-3, x0: npt.ArrayLike | None = None,
                    seen: bool = True) -> FloatArray:
    """States ``[x1, x2, x3]`` of the excited axis the node must publish, (F, N, 3).

    ``between='reset'``: frequency i starts from ``x0[i]`` (default zeros).  ``'settle'``:
    one run through every frequency in order from ``x0[0]``, the state carried over.
    ``seen=True`` integrates :meth:`SweepPlan.seen_accel` (what the node computes; equal to
    the sine on x/y), ``False`` the exact sine.
    """
    code = check_method(method, params)
    h = check_max_step(max_step)
    f, n = plan.n_freqs, plan.n_samples
    start = np.zeros((f, 3)) if x0 is None else np.asarray(x0, dtype=np.float64)
    if start.shape != (f, 3):
        msg = f'x0 must have shape ({f}, 3), got {start.shape}'
        raise ConfigError(msg)
    a = np.stack([plan.seen_accel(i) if seen else plan.accel(i) for i in range(f)])
    table = params_table(params)
    if plan.between == 'reset':
        out = np.empty((f, n, 3))
        kernels.run_lanes(table, np.zeros(f, dtype=np.int64), np.full(n, plan.dt_s),
                          np.ascontiguousarray(a), np.ascontiguousarray(start), code, h, out)
        return out
    out = np.empty((1, f * n, 3))
    kernels.run_lanes(table, np.zeros(1, dtype=np.int64), np.full(f * n, plan.dt_s),
                      np.ascontiguousarray(a.reshape(1, f * n)),
                      np.ascontiguousarray(start[:1]), code, h, out)
    return out.reshape(f, n, 3)


def offline_sweep(params: IntegratorParams, plan: SweepPlan,
                  options: SweepOptions | None = None, **fields: Any) -> SweepResult:
    """The offline :func:`run_sweep` call that an end-to-end sweep of ``plan`` reproduces.

    Only for ``between='reset'`` (every frequency from its own start state); the sample
    period is ``plan.dt_s = dt_ns * 1e-9`` (:meth:`SweepPlan.options`).
    """
    if plan.between != 'reset':
        msg = (f"run_sweep has no carried-over state: offline_sweep needs between='reset', "
               f'got {plan.between!r}; use offline_records + fit_records')
        raise ConfigError(msg)
    return run_sweep(params, [plan.amplitude], plan.freq_hz, plan.options(options, **fields))
