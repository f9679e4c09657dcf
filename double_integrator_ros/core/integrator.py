"""Streaming and batch front ends of the double integrator (same kernels, same numbers).

* :class:`DoubleIntegrator` - a small stateful object for live use: ``step(stamp_s, accel)``
  advances one sample on any number of axes.
* :func:`simulate` - a pure batch function over whole arrays, vectorised over any batch
  shape of the input and over many parameter sets at once (parallel over lanes).

State layout: ``x[..., 0] = x1`` (double integral, position), ``x[..., 1] = x2`` (single
integral, velocity), ``x[..., 2] = x3`` (tracked input, acceleration).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from . import kernels
from .errors import ConfigError, InputError
from .params import MC, PARAM_ROW, IntegratorParams, check_max_step, check_method, params_table

FloatArray = npt.NDArray[np.float64]
DEFAULT_MAX_STEP_S = 1e-3
_H = kernels.STREAM   # the streaming buffer's header


def _as_state(x0: npt.ArrayLike | None, shape: tuple[int, ...]) -> FloatArray:
    if x0 is None:
        return np.zeros(shape + (3,))
    arr = np.asarray(x0, dtype=np.float64)
    try:
        arr = np.broadcast_to(arr, shape + (3,))
    except ValueError as err:
        msg = f'x0 must broadcast to shape {shape + (3,)} (x1, x2, x3 last), got {arr.shape}'
        raise InputError(msg) from err
    if not np.all(np.isfinite(arr)):
        msg = f'x0 must be finite, got {np.asarray(x0)!r}'
        raise InputError(msg)
    return np.array(arr, dtype=np.float64)


def sample_intervals(t_s: npt.ArrayLike) -> FloatArray:
    """Validated sample intervals ``dt[k] = t[k] - t[k-1]`` (``dt[0] = 0``) in seconds."""
    t = np.asarray(t_s, dtype=np.float64)
    if t.ndim != 1 or t.size < 1:
        msg = f't_s must be a 1-D array of sample times, got shape {t.shape}'
        raise InputError(msg)
    if not np.all(np.isfinite(t)):
        bad = int(np.flatnonzero(~np.isfinite(t))[0])
        msg = f't_s must be finite, got t_s[{bad}]={t[bad]!r}'
        raise InputError(msg)
    dts = np.zeros_like(t)
    dts[1:] = np.diff(t)
    if np.any(dts[1:] <= 0.0):
        bad = int(np.flatnonzero(dts[1:] <= 0.0)[0]) + 1
        msg = (f't_s must be strictly increasing, got t_s[{bad - 1}]={t[bad - 1]!r} '
               f'then t_s[{bad}]={t[bad]!r}')
        raise InputError(msg)
    return dts


@dataclass(frozen=True)
class Trajectory:
    """Batch result: states at every input sample (shape ``batch + (N,)`` each)."""

    t_s: FloatArray
    x1: FloatArray
    x2: FloatArray
    x3: FloatArray

    @property
    def position(self) -> FloatArray:
        """x1, the double integral (m for an acceleration input in m/s^2)."""
        return self.x1

    @property
    def velocity(self) -> FloatArray:
        """x2, the single integral (m/s)."""
        return self.x2

    @property
    def acceleration(self) -> FloatArray:
        """x3, the tracked input (m/s^2)."""
        return self.x3


def simulate(params: IntegratorParams | Sequence[IntegratorParams], t_s: npt.ArrayLike,
             accel: npt.ArrayLike, *, method: str = 'implicit',
             max_step: float = DEFAULT_MAX_STEP_S,
             x0: npt.ArrayLike | None = None, per_set: bool = False) -> Trajectory:
    """Integrate an input sampled at times ``t_s`` (batch; pure function).

    Parameters
    ----------
    params
        One parameter set, or a sequence of P sets: then the leading axis of the result is
        the parameter set (shape ``(P,) + batch + (N,)``).
    t_s
        ``(N,)`` strictly increasing sample times in seconds (unequal steps allowed).
    accel
        Input samples, shape ``batch + (N,)`` (time last, any batch shape), applied to
        every parameter set; with ``per_set=True`` each of the P sets has its own input
        along a leading axis (shape ``(P,) + batch + (N,)``).
    per_set
        Whether ``accel`` has the leading parameter-set axis (never guessed from shapes).
    method, max_step
        Discretisation (``implicit``, ``euler``, ``exact``) and the longest substep in s.
    x0
        Initial state at ``t_s[0]``, broadcast to ``batch + (3,)`` (default zeros).
    """
    single = isinstance(params, IntegratorParams)
    plist = [params] if single else list(params)
    table = params_table(plist)
    code = check_method(method, plist)
    h = check_max_step(max_step)
    dts = sample_intervals(t_s)
    if code != MC.EXACT and dts.shape[0] > 1:
        k = int(np.argmax(dts))
        kernels.checked_substeps(float(dts[k]), h, f't_s[{k}] - t_s[{k - 1}]')
    a = np.asarray(accel, dtype=np.float64)
    n = dts.shape[0]
    if a.ndim < 1 or a.shape[-1] != n:
        msg = f'accel must have the time axis last with {n} samples, got shape {a.shape}'
        raise InputError(msg)
    if not np.all(np.isfinite(a)):
        idx = np.unravel_index(int(np.flatnonzero(~np.isfinite(a))[0]), a.shape)
        msg = f'accel must be finite, got accel[{idx}]={a[idx]!r}'
        raise InputError(msg)
    if per_set and single:
        msg = 'per_set=True needs a sequence of parameter sets, got one IntegratorParams'
        raise ConfigError(msg)
    if single:
        batch = a.shape[:-1]
    elif per_set:
        if a.ndim < 2 or a.shape[0] != len(plist):
            msg = (f'per_set=True needs accel with a leading axis of {len(plist)} '
                   f'parameter sets, got shape {a.shape}')
            raise InputError(msg)
        batch = a.shape[1:-1]
    else:
        batch = a.shape[:-1]
        a = np.broadcast_to(a, (len(plist),) + a.shape)
    full = (len(plist),) + batch if not single else batch
    lanes_a = np.ascontiguousarray(a.reshape(-1, n))
    n_lanes = lanes_a.shape[0]
    per_set = max(1, n_lanes // len(plist))
    lane_param = np.repeat(np.arange(len(plist), dtype=np.int64), per_set)
    x0_full = _as_state(x0, batch)
    x0_lanes = np.ascontiguousarray(np.broadcast_to(x0_full, full + (3,)).reshape(-1, 3))
    out = np.empty((n_lanes, n, 3))
    kernels.run_lanes(table, lane_param, dts, lanes_a, x0_lanes, code, h, out)
    out = out.reshape(full + (n, 3))
    t = np.asarray(t_s, dtype=np.float64)
    return Trajectory(t_s=t, x1=out[..., 0], x2=out[..., 1], x3=out[..., 2])


class DoubleIntegrator:
    """Streaming double integrator on ``n_axes`` independent axes sharing one parameter set.

    ``step(stamp_s, accel)`` takes one sample per call; the first call only records the
    sample (the state is ``x0`` at that time).  Gives bit-identical numbers to
    :func:`simulate` for the same samples.  The whole state lives in one float64 buffer so
    that a step is a single compiled call (about a microsecond for three axes).
    """

    def __init__(self, params: IntegratorParams | None = None, n_axes: int = 3, *,
                 method: str = 'implicit', max_step: float = DEFAULT_MAX_STEP_S,
                 x0: npt.ArrayLike | None = None) -> None:
        if isinstance(n_axes, bool) or int(n_axes) != n_axes or n_axes < 1:
            msg = f'n_axes must be a positive integer, got {n_axes!r}'
            raise ConfigError(msg)
        self._n = n = int(n_axes)
        hdr = kernels.STREAM_HEADER
        self._buf = np.zeros(hdr + 4 * n)
        self._buf[_H.N_AXES] = n
        self._buf[_H.MAX_STEP] = DEFAULT_MAX_STEP_S
        self._prow = np.zeros(n, dtype=np.int64)      # implicit_lanes scratch, reused
        self._scratch = kernels.work_array(n)
        self._xview = self._buf[hdr:hdr + 3 * n].reshape(n, 3)
        self._readonly = self._xview.view()
        self._readonly.flags.writeable = False
        self._x0 = _as_state(x0, (n,))
        self._xview[:] = self._x0
        self.method = method
        self.configure(params or IntegratorParams(), method=method, max_step=max_step)

    def configure(self, params: IntegratorParams, *, method: str | None = None,
                  max_step: float | None = None) -> None:
        """Change parameters, discretisation or max_step; the state is kept."""
        method = self.method if method is None else method
        code = check_method(method, params)
        h = self.max_step if max_step is None else check_max_step(max_step)
        self.params = params
        self.method = method
        b = self._buf
        b[_H.METHOD] = code
        b[_H.MAX_STEP] = h
        b[_H.PARAMS:_H.PARAMS + PARAM_ROW.SIZE] = params.as_row()
        b[_H.EXACT + kernels.EXACT.DT] = 0.0        # the exact method's matrices: stale
        b[_H.EXACT + kernels.EXACT.VALID] = 0.0

    @property
    def max_step(self) -> float:
        """Longest substep in seconds."""
        return float(self._buf[_H.MAX_STEP])

    @property
    def n_axes(self) -> int:
        """Number of independent axes."""
        return self._n

    @property
    def state(self) -> FloatArray:
        """Copy of the state, shape ``(n_axes, 3)``: columns x1, x2, x3."""
        return self._xview.copy()

    @property
    def stamp_s(self) -> float | None:
        """Time of the last sample taken, or None before the first."""
        return float(self._buf[_H.T_PREV]) if self._buf[_H.HAS_PREV] else None

    def reset(self, x0: npt.ArrayLike | None = None) -> None:
        """Forget the time base and restart from ``x0`` (default: the constructor's x0)."""
        if x0 is not None:
            self._x0 = _as_state(x0, (self._n,))
        self._xview[:] = self._x0
        self._buf[_H.HAS_PREV] = 0.0

    def step(self, stamp_s: float, accel: npt.ArrayLike) -> FloatArray:
        """Take the sample ``accel`` (shape ``(n_axes,)``, m/s^2) at ``stamp_s`` (s).

        Returns a read-only view of the state ``(n_axes, 3)`` (copy it to keep it).  Raises
        :class:`InputError` for a non-finite sample or a stamp that does not increase; the
        state is then unchanged.
        """
        a = accel if type(accel) is np.ndarray and accel.dtype == np.float64 \
            else np.asarray(accel, dtype=np.float64)
        if a.shape != (self._n,):
            msg = f'accel must have shape ({self._n},), got {a.shape}'
            raise InputError(msg)
        status = kernels.stream_step(self._buf, a, float(stamp_s), self._prow, self._scratch)
        if status:
            last = float(self._buf[_H.T_PREV])
            if status == kernels.StepStatus.NONFINITE:
                msg = f'sample must be finite, got stamp_s={stamp_s!r}, accel={a!r}'
            elif status == kernels.StepStatus.NOT_INCREASING:
                msg = f'stamp_s must increase, got {stamp_s!r} after {last!r}'
            else:   # TOO_MANY_SUBSTEPS: checked_substeps raises, naming the numbers
                kernels.checked_substeps(float(stamp_s) - last, self.max_step,
                                         f'the interval from stamp_s={last!r} to {stamp_s!r}')
                msg = f'the interval to stamp_s={stamp_s!r} needs too many substeps'
            raise InputError(msg)
        return self._readonly
