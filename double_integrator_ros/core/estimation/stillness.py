"""Causal windowed stillness detector for zero-velocity updates (issue 12).

Detector: a window of ``window_s`` ending at the current sample holds the samples whose
interval (t_k - dt_k, t_k] lies inside it, i.e. floor(window_s / dt) samples at a steady rate
(12 at 120 Hz, 20 at 204.8 Hz for 0.1 s); stamps quantised to microseconds do not change the
count. The platform is still when the window is full (a sample has aged out of it since the
last reset or gap, and it holds at least ``min_samples``) and

    std(|a|) < accel_std_max_mps2,  mean(|w|) < gyro_mean_max_rad_s,
    | mean(|a|) - g | < gravity_tol_mps2,  mean(|R(q) a + g_vec|) < world_accel_max_mps2.

a is the raw specific force (sensor frame), w the angular rate, q the orientation the
pipeline uses for the sample (the message's or the AHRS estimate) and g_vec gravity in the
world frame (:mod:`.frames`): the last test is on the gravity-removed world acceleration, so
a sustained horizontal acceleration, which barely changes |a| (1 m/s^2 sideways changes |a|
by 0.05 m/s^2), is not taken for rest. The detector sees the raw measurement, never the bias
estimate, so that an estimate can never vouch for the stillness it was estimated from.

``margin = max(std/accel_std_max, mean|w|/gyro_mean_max, |mean|a| - g|/gravity_tol,
mean|a_world|/world_accel_max)``: a full window is still exactly when ``margin < 1``. The
defaults are justified by the margins measured on real bags (``bench/stillness.py``, table
in ``docs/node.md``): with ``window_s = 0.1`` the smallest margin on the shipped ANSFL
flights is 3.060 (never still; 2.185 without the world test), the world test alone 1.798.

Each update is O(1): a ring buffer of (time, |a|, |w|, |a_world|) with a Welford running
mean and sum of squared deviations of |a| (added and removed sample by sample, so no
catastrophic cancellation of a sum of squares) and running sums of |w| and |a_world|; all are
recomputed exactly from the ring every ``capacity`` updates, so round-off cannot build up
(amortised O(1)).

The sensor-frame bias estimator that uses the detector's output is :mod:`.bias`.

The kernels are numba functions on flat float64 state arrays (layouts below), callable from
other compiled kernels; :func:`detect_still` is the batch form over arrays and gives the same
bits as the per-sample calls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np
import numpy.typing as npt

from ..arrays import as_vectors
from ..errors import ConfigError, InputError
from ..frames import gravity_sign, rotate_scalar
from ..params import Range, check_fields

FloatArray = npt.NDArray[np.float64]

_JIT = {'cache': True, 'nogil': True, 'error_model': 'numpy'}
#: Samples within this of the window edge count as on it (ns stamp quantisation, round-off).
TIME_TOL_S = 1e-6


def field_offsets(fields: tuple[tuple[str, int], ...]) -> dict[str, int]:
    """Offsets of consecutive named fields ``(name, size)`` in a flat array, plus ``'size'``."""
    out: dict[str, int] = {}
    pos = 0
    for name, size in fields:
        out[name] = pos
        pos += size
    out['size'] = pos
    return out


#: Detector state: parameters, running statistics, last outputs; the ring follows at 'ring'.
DETECTOR_FIELDS: tuple[tuple[str, int], ...] = (
    ('window_s', 1), ('accel_std_max', 1), ('gyro_mean_max', 1), ('gravity_tol', 1),
    ('world_max', 1), ('gravity', 1), ('gz', 1), ('min_samples', 1), ('capacity', 1),
    ('count', 1), ('head', 1), ('t', 1), ('covered', 1), ('since_refresh', 1),
    ('mean_a', 1), ('m2_a', 1), ('sum_w', 1), ('sum_e', 1),
    ('still', 1), ('std_a', 1), ('mean_w', 1), ('mean_e', 1), ('margin', 1), ('overflow', 1),
    ('aw', 3), ('ring', 0),
)
DETECTOR_OFFSETS = field_offsets(DETECTOR_FIELDS)
(D_WINDOW_S, D_ACCEL_STD_MAX, D_GYRO_MEAN_MAX, D_GRAVITY_TOL, D_WORLD_MAX, D_GRAVITY, D_GZ,
 D_MIN_SAMPLES, D_CAPACITY, D_COUNT, D_HEAD, D_T, D_COVERED, D_SINCE_REFRESH, D_MEAN_A,
 D_M2_A, D_SUM_W, D_SUM_E, D_STILL, D_STD_A, D_MEAN_W, D_MEAN_E, D_MARGIN, D_OVERFLOW, D_AW,
 D_RING) = (DETECTOR_OFFSETS[n] for n, _ in DETECTOR_FIELDS)
#: Values per ring slot: start of the sample's interval t_k - dt_k (s since reset), |a|, |w|,
#: |a_world| (gravity removed).
RING_STRIDE = 4


#: Accepted ranges (lo, hi], units: wider thresholds would let flight windows through
#: (their smallest 0.1 s std(|a|) on the ANSFL flights is 0.66 m/s^2, their smallest 0.1 s
#: mean |a_world| 1.08 m/s^2).
STILLNESS_RANGES: dict[str, Range] = {
    'window_s': Range(0.001, 10.0, False, 's'),
    'accel_std_max_mps2': Range(0.0, 1.0, False, 'm/s^2'),
    'gyro_mean_max_rad_s': Range(0.0, 2.0, False, 'rad/s'),
    'gravity_tol_mps2': Range(0.0, 2.0, False, 'm/s^2'),
    'world_accel_max_mps2': Range(0.0, 2.0, False, 'm/s^2'),
    'gravity_mps2': Range(9.7, 9.9, False, 'm/s^2'),
    'max_rate_hz': Range(0.0, 100_000.0, False, 'Hz')}


@dataclass(frozen=True)
class StillnessParams:
    """Detector window and thresholds (defaults: the flight-safe choice of issue 12)."""

    window_s: float = 0.1
    accel_std_max_mps2: float = 0.3
    gyro_mean_max_rad_s: float = 0.75
    gravity_tol_mps2: float = 0.5
    #: Mean |gravity-removed world acceleration| bound: above every stance window of the
    #: gaitmap foot bags with imufusion orientation (max 0.85, 99th percentile 0.72), below
    #: every window of the ANSFL flights (min 1.08).
    world_accel_max_mps2: float = 0.6
    gravity_mps2: float = 9.80665
    min_samples: int = 5
    #: Sizes the ring. Faster input overflows it: the detector then sets 'overflow' and
    #: stays not-still until reset (a shorter window would fire in flight).
    max_rate_hz: float = 4000.0

    def __post_init__(self) -> None:
        check_fields(self, STILLNESS_RANGES)
        ms = self.min_samples
        if isinstance(ms, bool) or not isinstance(ms, int | np.integer) or ms < 2:
            msg = f'min_samples must be an integer >= 2, got {ms!r}'
            raise ConfigError(msg)
        if self.capacity < ms:
            msg = (f'window_s * max_rate_hz must hold min_samples ({ms}) samples, got '
                   f'{self.window_s!r} s * {self.max_rate_hz!r} Hz')
            raise ConfigError(msg)

    @property
    def capacity(self) -> int:
        """Ring slots: the samples of one window at ``max_rate_hz``."""
        return int(math.ceil(self.window_s * self.max_rate_hz)) + 1


def new_detector_state(params: StillnessParams, world_frame: str = 'enu',
                       gravity_mps2: float | None = None) -> FloatArray:
    """A reset detector state array for ``params``.

    ``world_frame`` ('enu' or 'ned') and ``gravity_mps2`` (default ``params.gravity_mps2``;
    the pipeline passes its own, whose range is wider) define the gravity that the world
    test removes and the norm test compares with.
    """
    p = params
    g = p.gravity_mps2 if gravity_mps2 is None else float(gravity_mps2)
    state = np.zeros(D_RING + RING_STRIDE * p.capacity)
    state[D_WINDOW_S], state[D_ACCEL_STD_MAX], state[D_GYRO_MEAN_MAX] = (
        p.window_s, p.accel_std_max_mps2, p.gyro_mean_max_rad_s)
    state[D_GRAVITY_TOL], state[D_WORLD_MAX] = p.gravity_tol_mps2, p.world_accel_max_mps2
    state[D_GRAVITY], state[D_GZ] = g, gravity_sign(world_frame) * g
    state[D_MIN_SAMPLES], state[D_CAPACITY] = p.min_samples, p.capacity
    detector_reset(state)
    return state


@nb.njit(**_JIT)
def detector_reset(state: FloatArray) -> None:
    """Empty the window (after a reset, a gap or a bad sample); parameters stay."""
    for i in range(D_COUNT, D_RING):
        state[i] = 0.0
    state[D_STD_A], state[D_MEAN_W], state[D_MEAN_E], state[D_MARGIN] = (
        np.nan, np.nan, np.nan, np.nan)


@nb.njit(**_JIT)
def _refresh(state: FloatArray) -> None:
    """Exact two-pass statistics of the window from the ring."""
    cap, n, head = int(state[D_CAPACITY]), int(state[D_COUNT]), int(state[D_HEAD])
    s = 0.0
    sw = 0.0
    se = 0.0
    for k in range(n):
        j = D_RING + RING_STRIDE * ((head + k) % cap)
        s += state[j + 1]
        sw += state[j + 2]
        se += state[j + 3]
    mean = s / n if n > 0 else 0.0
    m2 = 0.0
    for k in range(n):
        d = state[D_RING + RING_STRIDE * ((head + k) % cap) + 1] - mean
        m2 += d * d
    state[D_MEAN_A], state[D_M2_A], state[D_SUM_W], state[D_SUM_E] = mean, m2, sw, se
    state[D_SINCE_REFRESH] = 0.0


@nb.njit(**_JIT)
def _drop_oldest(state: FloatArray) -> None:
    cap, n, head = int(state[D_CAPACITY]), int(state[D_COUNT]), int(state[D_HEAD])
    j = D_RING + RING_STRIDE * head
    x = state[j + 1]
    state[D_SUM_W] -= state[j + 2]
    state[D_SUM_E] -= state[j + 3]
    if n <= 1:
        state[D_MEAN_A], state[D_M2_A] = 0.0, 0.0
    else:
        mean = state[D_MEAN_A]
        new_mean = mean - (x - mean) / (n - 1)
        state[D_M2_A] = max(state[D_M2_A] - (x - mean) * (x - new_mean), 0.0)
        state[D_MEAN_A] = new_mean
    state[D_COUNT], state[D_HEAD] = n - 1, (head + 1) % cap


@nb.njit(**_JIT)
def detector_update(state: FloatArray, dt_s: float, ax: float, ay: float, az: float,
                    wx: float, wy: float, wz: float, qx: float, qy: float, qz: float,
                    qw: float) -> bool:
    """Add one sample (a, w in the sensor frame; q body -> world; ``dt_s`` since the last).

    a is the specific force (m/s^2), w the angular rate (rad/s), q the unit orientation
    (x, y, z, w) the pipeline uses for the sample.

    Returns whether the platform is still now; ``std_a``, ``mean_w``, ``mean_e`` (the mean
    |gravity-removed world acceleration|), ``margin`` (NaN until the window is full) and
    ``aw`` (this sample's R(q) a + g_vec) are left in the state. A non-finite sample or
    ``dt_s`` (or a negative ``dt_s``) empties the window, as does a gap of ``window_s`` or
    more.
    """
    an = math.sqrt(ax * ax + ay * ay + az * az)
    wn = math.sqrt(wx * wx + wy * wy + wz * wz)
    aw = state[D_AW:D_AW + 3]
    rotate_scalar(qx, qy, qz, qw, ax, ay, az, aw)
    aw[2] = aw[2] + state[D_GZ]
    en = math.sqrt(aw[0] * aw[0] + aw[1] * aw[1] + aw[2] * aw[2])
    window = state[D_WINDOW_S]
    if not (math.isfinite(an) and math.isfinite(wn) and math.isfinite(en) and dt_s >= 0.0
            and math.isfinite(dt_s)):
        detector_reset(state)
        return False
    if state[D_COUNT] == 0.0 or dt_s >= window - TIME_TOL_S:
        detector_reset(state)
        t = 0.0
        t_begin = 0.0
    else:
        t = state[D_T] + dt_s
        t_begin = state[D_T]
    edge = t - window - TIME_TOL_S
    cap = int(state[D_CAPACITY])
    while state[D_COUNT] > 0.0 and state[D_RING + RING_STRIDE * int(state[D_HEAD])] < edge:
        _drop_oldest(state)
        state[D_COVERED] = 1.0
    if state[D_COUNT] >= cap:  # faster than max_rate_hz: the window would be too short
        _drop_oldest(state)
        state[D_OVERFLOW] = 1.0
    n = int(state[D_COUNT]) + 1
    j = D_RING + RING_STRIDE * ((int(state[D_HEAD]) + n - 1) % cap)
    state[j], state[j + 1], state[j + 2], state[j + 3] = t_begin, an, wn, en
    mean = state[D_MEAN_A]
    d = an - mean
    mean += d / n
    state[D_M2_A] += d * (an - mean)
    state[D_MEAN_A], state[D_SUM_W], state[D_SUM_E], state[D_COUNT], state[D_T] = (
        mean, state[D_SUM_W] + wn, state[D_SUM_E] + en, float(n), t)
    state[D_SINCE_REFRESH] += 1.0
    if state[D_SINCE_REFRESH] >= cap:
        _refresh(state)
    full = state[D_COVERED] > 0.0 and n >= state[D_MIN_SAMPLES] and state[D_OVERFLOW] == 0.0
    if not full:
        state[D_STILL], state[D_STD_A], state[D_MEAN_W], state[D_MEAN_E], state[D_MARGIN] = (
            0.0, np.nan, np.nan, np.nan, np.nan)
        return False
    std_a = math.sqrt(state[D_M2_A] / (n - 1))
    mean_w = state[D_SUM_W] / n
    mean_e = max(state[D_SUM_E], 0.0) / n
    margin = max(std_a / state[D_ACCEL_STD_MAX], mean_w / state[D_GYRO_MEAN_MAX],
                 abs(state[D_MEAN_A] - state[D_GRAVITY]) / state[D_GRAVITY_TOL],
                 mean_e / state[D_WORLD_MAX])
    still = margin < 1.0
    state[D_STILL], state[D_STD_A], state[D_MEAN_W], state[D_MEAN_E], state[D_MARGIN] = (
        1.0 if still else 0.0, std_a, mean_w, mean_e, margin)
    return still


class StillnessResult(NamedTuple):
    """Per-sample outputs of :func:`detect_still` (NaN where the window was not full)."""

    still: npt.NDArray[np.bool_]
    accel_norm_std_mps2: FloatArray
    gyro_norm_mean_rad_s: FloatArray
    margin: FloatArray
    #: mean |a| over the window (the norm test compares it with gravity)
    accel_norm_mean_mps2: FloatArray
    #: mean |R(q) a + g_vec| over the window (the world test)
    world_accel_mean_mps2: FloatArray


@nb.njit(**_JIT)
def _detect_loop(state: FloatArray, dt_s: FloatArray, accel: FloatArray, gyro: FloatArray,
                 quat: FloatArray, still: npt.NDArray[np.bool_], out: FloatArray) -> None:
    for k in range(dt_s.shape[0]):
        still[k] = detector_update(state, dt_s[k], accel[k, 0], accel[k, 1], accel[k, 2],
                                   gyro[k, 0], gyro[k, 1], gyro[k, 2], quat[k, 0], quat[k, 1],
                                   quat[k, 2], quat[k, 3])
        out[k, 0], out[k, 1], out[k, 2] = state[D_STD_A], state[D_MEAN_W], state[D_MARGIN]
        out[k, 3] = np.nan if np.isnan(state[D_MARGIN]) else state[D_MEAN_A]
        out[k, 4] = state[D_MEAN_E]


def detect_still(dt_s: npt.ArrayLike, accel_mps2: npt.ArrayLike, gyro_rad_s: npt.ArrayLike,
                 params: StillnessParams | None = None, quat_xyzw: npt.ArrayLike | None = None,
                 world_frame: str = 'enu', gravity_mps2: float | None = None
                 ) -> StillnessResult:
    """Batch detector: the same bits as :func:`detector_update` on each sample in turn.

    ``dt_s[k]`` is the time from sample k-1 to sample k (``dt_s[0]`` is not used), as the
    streaming caller passes it; ``accel_mps2`` and ``gyro_rad_s`` are ``(N, 3)``;
    ``quat_xyzw`` ``(N, 4)`` unit body -> world orientations in ``world_frame`` (None: the
    identity, sensor axes = world axes); ``gravity_mps2`` as in :func:`new_detector_state`.
    """
    dt = np.ascontiguousarray(dt_s, dtype=np.float64)
    if dt.ndim != 1:
        msg = f'dt_s must be one-dimensional, got shape {dt.shape}'
        raise InputError(msg)
    acc = as_vectors('accel_mps2', accel_mps2, dt.shape[0])
    gyr = as_vectors('gyro_rad_s', gyro_rad_s, dt.shape[0])
    if quat_xyzw is None:
        q = np.zeros((dt.shape[0], 4))
        q[:, 3] = 1.0
    else:
        q = np.ascontiguousarray(quat_xyzw, dtype=np.float64)
        if q.shape != (dt.shape[0], 4):
            msg = f'quat_xyzw must have shape ({dt.shape[0]}, 4), got {q.shape}'
            raise InputError(msg)
    state = new_detector_state(params or StillnessParams(), world_frame, gravity_mps2)
    still = np.zeros(dt.shape[0], dtype=np.bool_)
    out = np.empty((dt.shape[0], 5))
    _detect_loop(state, dt, acc, gyr, q, still, out)
    return StillnessResult(still, out[:, 0], out[:, 1], out[:, 2], out[:, 3], out[:, 4])
