"""What a sweep runs: the frequency grid, the options, and every lane's start and settling.

``parse_freq_grid`` reads a grid spec; :class:`SweepOptions` holds (and checks) the settings
of a sweep; :class:`LanePlan` lays out its lanes - one per (parameter set, amplitude,
frequency) - with their start states and the samples discarded before the fit.  The
offline sweep (:func:`~double_integrator_ros.core.analysis.sweep.run.run_sweep`) and the sweep node
(:mod:`double_integrator_ros.core.analysis.sweep_plan`) both build their lanes here, so the start
choice, the start states and the settle default exist once.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ...errors import ConfigError
from ...params import IntegratorParams, check_max_step, check_method, params_table
from .. import analytic
from .fit import check_estimator, check_harmonics

FloatArray = npt.NDArray[np.float64]

#: Start states accepted by :class:`SweepOptions` (``None`` there selects the default).
STARTS: tuple[str, ...] = ('zero', 'periodic', 'ideal')

_NUM = r'[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?'
_RANGE = re.compile(rf'^\s*({_NUM})\s*:\s*({_NUM})\s*:\s*({_NUM})\s*$')


def parse_freq_grid(spec: str | float | Iterable[float]) -> FloatArray:
    """Parse a frequency grid in Hz.

    Parameters
    ----------
    spec
        ``'start:step:stop'`` (MATLAB colon notation, inclusive of ``stop`` when it is hit
        within rounding: ``'0.1:0.5:100'`` gives 0.1, 0.6, ..., 99.6, 200 points), a comma
        list ``'1,2,5'``, one number, or a sequence of numbers.

    Returns
    -------
    ndarray
        1-D float64 array of frequencies in Hz, each finite and > 0.

    Raises
    ------
    ConfigError
        For an unparsable spec, a zero or negative step, an empty range, or a frequency
        that is not finite and > 0 (the message names the spec).
    """
    if isinstance(spec, str):
        text = spec.strip()
        m = _RANGE.match(text)
        if m:
            start, step, stop = (float(g) for g in m.groups())
            if not step > 0.0:
                msg = f'frequency grid step must be > 0, got {step!r} in {spec!r}'
                raise ConfigError(msg)
            if stop < start:
                msg = f'frequency grid stop < start gives an empty grid: {spec!r}'
                raise ConfigError(msg)
            n = int(math.floor((stop - start) / step * (1.0 + 1e-12) + 1e-9)) + 1
            freqs = start + step * np.arange(n)
        else:
            parts = [p for p in re.split(r'[,\s]+', text) if p]
            if not parts:
                msg = f'frequency grid is empty: {spec!r}'
                raise ConfigError(msg)
            try:
                freqs = np.array([float(p) for p in parts])
            except ValueError as err:
                msg = (f"frequency grid must be 'start:step:stop' or a comma list of numbers,"
                       f' got {spec!r}')
                raise ConfigError(msg) from err
    else:
        try:
            freqs = np.atleast_1d(np.asarray(spec, dtype=np.float64))
        except (TypeError, ValueError) as err:
            msg = f'frequency grid must be numbers, got {spec!r}'
            raise ConfigError(msg) from err
        if freqs.ndim != 1 or freqs.size == 0:
            msg = f'frequency grid must be a non-empty 1-D sequence, got {spec!r}'
            raise ConfigError(msg)
    bad = ~(np.isfinite(freqs) & (freqs > 0.0))
    if np.any(bad):
        msg = f'frequencies must be finite and > 0 Hz, got {float(freqs[bad][0])!r} in {spec!r}'
        raise ConfigError(msg)
    return np.ascontiguousarray(freqs, dtype=np.float64)


@dataclass(frozen=True)
class SweepOptions:
    """Settings of a sweep (checked on construction).

    Attributes
    ----------
    dt_s, n_samples
        Sample period (s) and samples per frequency; input ``a_k = A sin(2 pi f k dt)``,
        ``k = 0..n_samples-1``.
    method, max_step
        Discretisation and longest substep (s) of the kernels.
    estimator, harmonics, trend
        See :func:`~double_integrator_ros.core.analysis.sweep.fit.fit_sine`.
    start
        ``'zero'``, ``'periodic'`` (exact periodic steady state of the discretisation,
        linear sets only) or ``'ideal'`` (zero-mean ideal integrals ``(0, -A/w, 0)``).
        ``None``: ``'zero'`` for ``paper``; for ``steady`` ``'periodic'`` on linear sets
        and ``'ideal'`` on nonlinear ones (:func:`resolve_start`).
    settle_fraction
        Fraction of the record discarded before a ``steady`` fit.  ``None``: 0 for a
        periodic start, 1/2 otherwise.
    max_chunk_mb
        Memory bound of one chunk of simulated lanes (input + states), MB.
    progress
        Called with the number of lanes finished after every chunk (the CLI draws a
        progress bar with it); ``None``: nothing is reported.
    """

    dt_s: float = 1e-3
    n_samples: int = 50000
    method: str = 'implicit'
    max_step: float = 1e-3
    estimator: str = 'steady'
    harmonics: int = 5
    trend: bool = False
    start: str | None = None
    settle_fraction: float | None = None
    max_chunk_mb: float = 256.0
    progress: Callable[[int], None] | None = None

    def __post_init__(self) -> None:
        check_estimator(self.estimator)
        object.__setattr__(self, 'harmonics', check_harmonics(self.harmonics))
        object.__setattr__(self, 'max_step', check_max_step(self.max_step))
        dt = float(self.dt_s)
        if not (math.isfinite(dt) and dt > 0.0):
            msg = f'dt_s must be finite and > 0 s, got {self.dt_s!r}'
            raise ConfigError(msg)
        object.__setattr__(self, 'dt_s', dt)
        n = self.n_samples
        if isinstance(n, bool) or int(n) != n or n < 16:
            msg = f'n_samples must be an integer >= 16, got {n!r}'
            raise ConfigError(msg)
        object.__setattr__(self, 'n_samples', int(n))
        if self.start is not None and self.start not in STARTS:
            msg = f'start must be one of {", ".join(STARTS)}, got {self.start!r}'
            raise ConfigError(msg)
        if self.settle_fraction is not None:
            sf = float(self.settle_fraction)
            if not (math.isfinite(sf) and 0.0 <= sf < 1.0):
                msg = f'settle_fraction must be in [0, 1), got {self.settle_fraction!r}'
                raise ConfigError(msg)


def resolve_start(params: IntegratorParams, estimator: str, start: str | None) -> str:
    """The start state of a parameter set: ``start``, or the default for the estimator."""
    check_estimator(estimator)
    s = start or ('zero' if estimator == 'paper' else
                  ('periodic' if params.is_linear else 'ideal'))
    if s not in STARTS:
        msg = f'start must be one of {", ".join(STARTS)}, got {start!r}'
        raise ConfigError(msg)
    if s == 'periodic' and not params.is_linear:
        msg = (f"start 'periodic' needs a linear parameter set (alpha3 = 1), "
               f'got alpha3={params.alpha3!r}')
        raise ConfigError(msg)
    return s


def settle_samples(start: str, options: SweepOptions) -> int:
    """Samples discarded before the fit of a lane that began from ``start``."""
    if options.estimator == 'paper':
        return 0
    sf = options.settle_fraction
    if sf is None:
        sf = 0.0 if start == 'periodic' else 0.5
    return int(round(float(sf) * options.n_samples))


def _as_params(params_list: IntegratorParams | Sequence[IntegratorParams]
               ) -> tuple[IntegratorParams, ...]:
    plist = (params_list,) if isinstance(params_list, IntegratorParams) else tuple(params_list)
    if not plist:
        msg = 'run_sweep needs at least one parameter set, got none'
        raise ConfigError(msg)
    for p in plist:
        if not isinstance(p, IntegratorParams):
            msg = f'parameter sets must be IntegratorParams, got {p!r}'
            raise ConfigError(msg)
    return plist


def _positive_list(name: str, values: npt.ArrayLike) -> FloatArray:
    arr = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr) & (arr > 0.0)):
        msg = f'{name} must be a non-empty list of finite values > 0, got {values!r}'
        raise ConfigError(msg)
    return arr


@dataclass(frozen=True)
class LanePlan:
    """The lanes of a sweep: one per (parameter set, amplitude, frequency), in that order.

    Build it with :meth:`build`.  Per-lane arrays have length ``L = P * A * F``.

    Attributes
    ----------
    params, amplitudes, freq_hz, options
        The swept parameter sets (P), amplitudes (A), frequencies (F, Hz) and settings.
    start
        The start state of each parameter set (:func:`resolve_start`).
    method_code
        The kernels' code of ``options.method``.
    lane_param, lane_amp, lane_freq
        Parameter-set index, amplitude and frequency of each lane.
    x0
        ``(L, 3)`` start state ``[x1, x2, x3]`` of each lane.
    settle
        ``(L,)`` samples discarded before each lane's fit (:func:`settle_samples`).
    """

    params: tuple[IntegratorParams, ...]
    amplitudes: FloatArray
    freq_hz: FloatArray
    options: SweepOptions
    start: tuple[str, ...]
    method_code: int
    lane_param: npt.NDArray[np.int64] = field(repr=False)
    lane_amp: FloatArray = field(repr=False)
    lane_freq: FloatArray = field(repr=False)
    x0: FloatArray = field(repr=False)
    settle: npt.NDArray[np.int64] = field(repr=False)

    @classmethod
    def build(cls, params_list: IntegratorParams | Sequence[IntegratorParams],
              amplitudes: npt.ArrayLike, freqs_hz: str | npt.ArrayLike,
              options: SweepOptions) -> LanePlan:
        """Check the inputs and lay out the lanes, their start states and settling."""
        plist = _as_params(params_list)
        amps = _positive_list('amplitudes', amplitudes)
        freqs = parse_freq_grid(freqs_hz)
        code = check_method(options.method, plist)
        starts = tuple(resolve_start(p, options.estimator, options.start) for p in plist)
        n_p, n_a, n_f = len(plist), amps.size, freqs.size
        lane_p = np.repeat(np.arange(n_p, dtype=np.int64), n_a * n_f)
        lane_a = np.tile(np.repeat(amps, n_f), n_p)
        lane_f = np.tile(freqs, n_p * n_a)
        x0 = np.zeros((lane_p.size, 3))
        settle = np.zeros(lane_p.size, dtype=np.int64)
        for ip, p in enumerate(plist):
            sel = lane_p == ip
            if starts[ip] == 'periodic':
                x0[sel] = analytic.periodic_state(p, lane_f[sel], lane_a[sel], options.dt_s,
                                                  options.method, options.max_step)
            elif starts[ip] == 'ideal':
                x0[sel, 1] = -lane_a[sel] / (2.0 * np.pi * lane_f[sel])
            settle[sel] = settle_samples(starts[ip], options)
        return cls(params=plist, amplitudes=amps, freq_hz=freqs, options=options,
                   start=starts, method_code=int(code), lane_param=lane_p, lane_amp=lane_a,
                   lane_freq=lane_f, x0=x0, settle=settle)

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(P, A, F)``."""
        return (len(self.params), int(self.amplitudes.size), int(self.freq_hz.size))

    @property
    def n_lanes(self) -> int:
        """Number of lanes ``P * A * F``."""
        return int(self.lane_param.size)

    @property
    def times_s(self) -> FloatArray:
        """``t_k = k dt_s`` (s), the time axis of every lane."""
        return np.arange(self.options.n_samples, dtype=np.float64) * self.options.dt_s

    @property
    def table(self) -> FloatArray:
        """The kernels' parameter table of ``params``."""
        return params_table(list(self.params))
