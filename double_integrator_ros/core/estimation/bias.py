"""Sensor-frame accelerometer bias from still runs, with refusal of unusable runs (issue 12).

Over a still run (the :mod:`.stillness` detector's output), the residual between the
measured specific force and what a still IMU in attitude q would measure,

    r = a - R(q)^T f_rest,    f_rest = (0, 0, +g) in ENU, (0, 0, -g) in NED   (m/s^2),

is averaged in the sensor frame, so the estimate stays right when the platform rotates
later. Once the run lasts ``min_still_s`` its mean becomes the bias estimate b, subtracted
from the specific force before rotation (a_world = R (a - b) + g_vec); it is kept until a
later run replaces it. A start-up calibration is the same mechanism at the first still run.

A run whose mean exceeds ``max_bias_mps2``, or whose residual standard deviation on some axis
exceeds ``max_std_mps2`` (motion during calibration, a platform swaying or vibrating on a
table, a wrong attitude), is refused with a named status: the refusal holds for the rest of
the run, the estimate that the same run gave before it was found inconsistent is withdrawn,
and the estimate from before the run stays in use. The refusal's reason and value (the
decisive |mean| or std) stay in the state for the diagnostics (:func:`describe_refusal`).

The kernel works on a flat float64 state whose layout is :data:`BIAS_FIELDS`;
:func:`estimate_bias` is the batch form and gives the same bits as the per-sample calls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np
import numpy.typing as npt

from ..arrays import as_vectors
from ..errors import InputError
from ..params import Range, check_fields, finite_float
from .stillness import TIME_TOL_S, field_offsets

FloatArray = npt.NDArray[np.float64]
_JIT = {'cache': True, 'nogil': True, 'error_model': 'numpy'}

#: State layout: parameters, the current run's Welford mean / M2 per axis, the estimate.
BIAS_FIELDS: tuple[tuple[str, int], ...] = (
    ('min_still_s', 1), ('max_bias', 1), ('max_std', 1), ('rest_z', 1),
    ('count', 1), ('elapsed', 1), ('mean', 3), ('m2', 3), ('bias', 3), ('have', 1),
    ('status', 1),
    # the estimate before the current run (restored when the run is refused), whether the
    # current run is refused, and the last refusal: status code and decisive value (m/s^2)
    ('prev_bias', 3), ('prev_have', 1), ('run_refused', 1), ('refusal', 1),
    ('refusal_value', 1),
)
BIAS_OFFSETS = field_offsets(BIAS_FIELDS)
(B_MIN_STILL_S, B_MAX_BIAS, B_MAX_STD, B_REST_Z, B_COUNT, B_ELAPSED, B_MEAN, B_M2, B_BIAS,
 B_HAVE, B_STATUS, B_PREV_BIAS, B_PREV_HAVE, B_RUN_REFUSED, B_REFUSAL, B_REFUSAL_VALUE) = (
    BIAS_OFFSETS[n] for n, _ in BIAS_FIELDS)
B_SIZE = BIAS_OFFSETS['size']

#: Status codes (the state's 'status' field after each update).
BIAS_NONE = 0           # no estimate accepted yet: the bias output is zero
BIAS_ACCEPTED = 1       # the current still run's mean was accepted at this sample
BIAS_HELD = 2           # an earlier run's estimate is in use (not still, or run too short)
BIAS_REFUSED_LARGE = 3  # current run refused: |mean residual| > max_bias_mps2
BIAS_REFUSED_NOISY = 4  # current run refused: residual std on some axis > max_std_mps2
BIAS_STATUS_NAMES: dict[int, str] = {
    BIAS_NONE: 'none', BIAS_ACCEPTED: 'accepted', BIAS_HELD: 'held',
    BIAS_REFUSED_LARGE: 'refused: bias too large', BIAS_REFUSED_NOISY: 'refused: not still'}
#: What a refusal compared, and the node parameter of its bound (:func:`describe_refusal`).
REFUSAL_TESTS: dict[int, tuple[str, str]] = {
    BIAS_REFUSED_LARGE: ('|mean residual|', 'bias_max'),
    BIAS_REFUSED_NOISY: ('residual std on some axis', 'bias_max_std')}


#: Accepted ranges: (lo, hi, lo included, unit).
BIAS_RANGES: dict[str, Range] = {
    'min_still_s': Range(0.0, 60.0, True, 's'), 'max_bias_mps2': Range(0.0, 5.0, False, 'm/s^2'),
    'max_std_mps2': Range(0.0, 2.0, False, 'm/s^2')}


@dataclass(frozen=True)
class BiasParams:
    """Bias estimation from still runs: minimum run length and refusal bounds."""

    min_still_s: float = 0.05
    max_bias_mps2: float = 1.0
    max_std_mps2: float = 0.5

    def __post_init__(self) -> None:
        check_fields(self, BIAS_RANGES)


def describe_refusal(status: int, value: float, params: BiasParams) -> str:
    """One line for a refusal: reason, the decisive value and the bound it exceeded."""
    what, name = REFUSAL_TESTS[status]
    limit = params.max_bias_mps2 if status == BIAS_REFUSED_LARGE else params.max_std_mps2
    return (f'{BIAS_STATUS_NAMES[status]} ({what} {value:.3g} m/s^2 > {name} '
            f'{limit:.3g} m/s^2)')


def new_bias_state(params: BiasParams, rest_z_mps2: float) -> FloatArray:
    """A reset state; ``rest_z_mps2`` is f_rest's world z: +g in ENU, -g in NED (m/s^2)."""
    state = np.zeros(B_SIZE)
    state[B_MIN_STILL_S], state[B_MAX_BIAS], state[B_MAX_STD] = (
        params.min_still_s, params.max_bias_mps2, params.max_std_mps2)
    state[B_REST_Z] = finite_float('rest_z_mps2', rest_z_mps2)
    return state


@nb.njit(**_JIT)
def bias_reset(state: FloatArray) -> None:
    """Forget every estimate (status ``BIAS_NONE``, bias 0); parameters stay."""
    for i in range(B_COUNT, B_SIZE):
        state[i] = 0.0


@nb.njit(inline='always', **_JIT)
def _welford(state: FloatArray, axis: int, r: float, n: float) -> float:
    """Add r to the axis' running mean / M2; return the axis' sample variance."""
    mean = state[B_MEAN + axis]
    d = r - mean
    mean += d / n
    state[B_M2 + axis] += d * (r - mean)
    state[B_MEAN + axis] = mean
    return state[B_M2 + axis] / (n - 1.0) if n > 1.0 else 0.0


@nb.njit(**_JIT)
def bias_update(state: FloatArray, still: bool, dt_s: float, qx: float, qy: float, qz: float,
                qw: float, ax: float, ay: float, az: float) -> int:
    """Feed one sample: detector output, dt since the last sample (s), attitude q.

    q is the body -> world quaternion (x, y, z, w), a the specific force (m/s^2). Returns the
    status code; the estimate to subtract (sensor frame, m/s^2) is
    ``state[B_BIAS:B_BIAS + 3]``. A refused run stays refused to its end (once it has been
    seen not to be still, its later samples cannot make it so).
    """
    if not still:
        status = BIAS_HELD if state[B_HAVE] > 0.0 else BIAS_NONE
        state[B_COUNT], state[B_ELAPSED], state[B_STATUS] = 0.0, 0.0, status
        return status
    if state[B_COUNT] == 0.0:
        for i in range(B_MEAN, B_MEAN + 6):  # mean and m2 of the new run
            state[i] = 0.0
        for i in range(3):
            state[B_PREV_BIAS + i] = state[B_BIAS + i]
        state[B_PREV_HAVE], state[B_RUN_REFUSED] = state[B_HAVE], 0.0
    status = BIAS_HELD if state[B_HAVE] > 0.0 else BIAS_NONE
    c = state[B_REST_Z]
    n = state[B_COUNT] + 1.0
    if n > 1.0:
        state[B_ELAPSED] += dt_s
    state[B_COUNT] = n
    # R^T (0, 0, c) is c times the third row of R(q)
    v0 = _welford(state, 0, ax - c * 2.0 * (qx * qz - qy * qw), n)
    v1 = _welford(state, 1, ay - c * 2.0 * (qy * qz + qx * qw), n)
    v2 = _welford(state, 2, az - c * (1.0 - 2.0 * (qx * qx + qy * qy)), n)
    m0, m1, m2 = state[B_MEAN], state[B_MEAN + 1], state[B_MEAN + 2]
    if state[B_RUN_REFUSED] > 0.0:
        status = int(state[B_REFUSAL])
    elif state[B_ELAPSED] >= state[B_MIN_STILL_S] - TIME_TOL_S:
        size = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        spread = math.sqrt(max(v0, v1, v2))
        if not size <= state[B_MAX_BIAS]:
            status = BIAS_REFUSED_LARGE
            state[B_REFUSAL_VALUE] = size
        elif not spread <= state[B_MAX_STD]:
            status = BIAS_REFUSED_NOISY
            state[B_REFUSAL_VALUE] = spread
        if status == BIAS_REFUSED_LARGE or status == BIAS_REFUSED_NOISY:
            # withdraw what this run gave before: the estimate from before it stays
            state[B_RUN_REFUSED], state[B_REFUSAL] = 1.0, float(status)
            for i in range(3):
                state[B_BIAS + i] = state[B_PREV_BIAS + i]
            state[B_HAVE] = state[B_PREV_HAVE]
        else:
            status = BIAS_ACCEPTED
            state[B_BIAS], state[B_BIAS + 1], state[B_BIAS + 2] = m0, m1, m2
            state[B_HAVE] = 1.0
    state[B_STATUS] = status
    return status


@nb.njit(**_JIT)
def _bias_loop(state: FloatArray, still: npt.NDArray[np.bool_], dt_s: FloatArray,
               q: FloatArray, accel: FloatArray, bias: FloatArray,
               status: npt.NDArray[np.int64]) -> None:
    for k in range(dt_s.shape[0]):
        status[k] = bias_update(state, still[k], dt_s[k], q[k, 0], q[k, 1], q[k, 2], q[k, 3],
                                accel[k, 0], accel[k, 1], accel[k, 2])
        bias[k, 0], bias[k, 1], bias[k, 2] = (
            state[B_BIAS], state[B_BIAS + 1], state[B_BIAS + 2])


def estimate_bias(still: npt.ArrayLike, dt_s: npt.ArrayLike, quat_xyzw: npt.ArrayLike,
                  accel_mps2: npt.ArrayLike, rest_z_mps2: float,
                  params: BiasParams | None = None) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """Batch form: the bias in use after each sample (N, 3) m/s^2 and the status codes (N,)."""
    st = np.ascontiguousarray(still, dtype=np.bool_)
    dt = np.ascontiguousarray(dt_s, dtype=np.float64)
    q = np.ascontiguousarray(quat_xyzw, dtype=np.float64)
    if st.ndim != 1 or dt.shape != st.shape or q.shape != (st.shape[0], 4):
        msg = (f'still, dt_s and quat_xyzw must have shapes (N,), (N,), (N, 4), got '
               f'{st.shape}, {dt.shape}, {q.shape}')
        raise InputError(msg)
    acc = as_vectors('accel_mps2', accel_mps2, st.shape[0])
    state = new_bias_state(params or BiasParams(), rest_z_mps2)
    bias = np.empty((st.shape[0], 3))
    status = np.empty(st.shape[0], dtype=np.int64)
    _bias_loop(state, st, dt, q, acc, bias, status)
    return bias, status
