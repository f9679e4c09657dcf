"""Sine-sum signals and the paper's Section IV time-domain scenario, with exact truths.

A :class:`SineSum` is ``a(t) = sum_i A_i sin(w_i t + phi_i)`` (amplitudes in the input's unit,
e.g. m/s^2; ``w_i`` in rad/s; phases in rad).  Its first and second integrals have closed
forms, which give the truths the integrators are compared against.

What "truth" means
------------------
The paper (Section IV) takes the reference ``a03(t) = -0.1 * 3.14^2 sin(3.14 t)`` and calls
``a02(t) = 0.1 * 3.14 cos(3.14 t)`` and ``a01(t) = 0.1 sin(3.14 t)`` its onefold and double
integrals.  These are the **zero-mean (periodic) antiderivatives** of ``a03``, not the
integrals from 0: ``int_0^t a03 = 0.314 (cos(3.14 t) - 1)`` and
``int_0^t int_0^s a03 = 0.1 sin(3.14 t) - 0.314 t`` (a ramp).  The double integrators are
band-pass filters (the ``k1``, ``k2`` terms of eqs. 1 and 5 pull ``x1`` and ``x2`` towards
zero mean), so from any initial state they converge to the zero-mean antiderivatives;
the initial state only sets a transient.  The paper starts from ``x(0) = (0, 1, 0)``,
while ``a02(0) = 0.314`` and ``a01(0) = 0``: ``x2`` starts 0.686 m/s off its truth, and the
error then decays with the integrator's slow mode (hundreds of seconds in the linear case,
see :func:`slow_mode_time_constant_s`).  This module therefore reports the zero-mean
antiderivatives of the *noise-free reference* as ``true_x1, true_x2`` and the reference itself
as ``true_x3`` (:meth:`SineSum.antiderivative`); the integrals from a given start
(:meth:`SineSum.integral_from`) are available for the other reading.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError, InputError
from ..integrator import simulate
from ..params import IntegratorParams, finite_float
from . import analytic

FloatArray = npt.NDArray[np.float64]

#: The paper's value of pi in Section IV (it writes 3.14, not pi).
PAPER_PI = 3.14


@dataclass(frozen=True)
class Sine:
    """One component ``amplitude * sin(omega_rad_s * t + phase_rad)``."""

    amplitude: float
    omega_rad_s: float
    phase_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ('amplitude', 'omega_rad_s', 'phase_rad'):
            object.__setattr__(self, name, finite_float(name, getattr(self, name)))
        if not self.omega_rad_s > 0.0:
            msg = (f'omega_rad_s must be > 0 rad/s (a constant has no zero-mean integral), '
                   f'got omega_rad_s={self.omega_rad_s!r}')
            raise ConfigError(msg)

    @property
    def freq_hz(self) -> float:
        """Frequency in Hz."""
        return self.omega_rad_s / (2.0 * math.pi)


@dataclass(frozen=True)
class SineSum:
    """A finite sum of sines; ``SineSum(())`` is the zero signal."""

    components: tuple[Sine, ...] = ()

    def __post_init__(self) -> None:
        comps = tuple(self.components)
        for c in comps:
            if not isinstance(c, Sine):
                msg = f'components must be Sine objects, got {c!r}'
                raise ConfigError(msg)
        object.__setattr__(self, 'components', comps)

    @classmethod
    def sine(cls, amplitude: float, omega_rad_s: float, phase_rad: float = 0.0) -> SineSum:
        """One sine ``amplitude sin(omega t + phase)``."""
        return cls((Sine(amplitude, omega_rad_s, phase_rad),))

    def __add__(self, other: SineSum) -> SineSum:
        """Sum of two sine sums."""
        return SineSum(self.components + other.components)

    def antiderivative(self, t_s: npt.ArrayLike, order: int = 0) -> FloatArray:
        """The signal (``order=0``) or its zero-mean ``order``-fold antiderivative at ``t_s``.

        For ``A sin(w t + p)``: order 1 gives ``-A/w cos(w t + p)``, order 2
        ``-A/w^2 sin(w t + p)`` (units: input unit times s^order).
        """
        if order not in (0, 1, 2):
            msg = f'order must be 0, 1 or 2, got order={order!r}'
            raise ConfigError(msg)
        t = np.asarray(t_s, dtype=np.float64)
        out = np.zeros(t.shape)
        for c in self.components:
            ph = c.omega_rad_s * t + c.phase_rad
            if order == 0:
                out += c.amplitude * np.sin(ph)
            elif order == 1:
                out -= c.amplitude / c.omega_rad_s * np.cos(ph)
            else:
                out -= c.amplitude / c.omega_rad_s ** 2 * np.sin(ph)
        return out

    def __call__(self, t_s: npt.ArrayLike) -> FloatArray:
        """The signal value at ``t_s`` (s)."""
        return self.antiderivative(t_s, 0)

    def integral_from(self, t_s: npt.ArrayLike, t0_s: float = 0.0,
                      order: int = 1) -> FloatArray:
        """``order``-fold integral from ``t0_s`` with zero initial values (1 or 2).

        ``int_t0^t a`` and ``int_t0^t int_t0^s a``: they differ from the zero-mean
        antiderivatives by a constant (order 1) and by a constant plus a ramp (order 2).
        """
        if order not in (1, 2):
            msg = f'order must be 1 or 2, got order={order!r}'
            raise ConfigError(msg)
        t = np.asarray(t_s, dtype=np.float64)
        t0 = finite_float('t0_s', t0_s)
        f1 = self.antiderivative(t, 1) - float(self.antiderivative(t0, 1))
        if order == 1:
            return f1
        return (self.antiderivative(t, 2) - float(self.antiderivative(t0, 2))
                - float(self.antiderivative(t0, 1)) * (t - t0))

    def max_abs_derivative(self) -> float:
        """Upper bound of ``|da/dt|`` (sum of ``|A_i| w_i``), in input unit per s."""
        return float(sum(abs(c.amplitude) * c.omega_rad_s for c in self.components))

    def rms(self) -> float:
        """Long-run RMS of the signal, exact for distinct frequencies."""
        by_w: dict[float, complex] = {}
        for c in self.components:
            by_w[c.omega_rad_s] = (by_w.get(c.omega_rad_s, 0j)
                                   + c.amplitude * complex(math.cos(c.phase_rad),
                                                           math.sin(c.phase_rad)))
        return math.sqrt(sum(abs(z) ** 2 for z in by_w.values()) / 2.0)


def paper_reference() -> SineSum:
    """Section IV reference ``a03(t) = -0.1 * 3.14^2 sin(3.14 t)`` (m/s^2)."""
    return SineSum.sine(-0.1 * PAPER_PI ** 2, PAPER_PI)


def paper_noise() -> SineSum:
    """Section IV noise ``0.1 sin 10t + 0.1 cos 10t + 0.05 sin 50t + 0.05 cos 50t``."""
    half = 0.5 * math.pi
    return SineSum((Sine(0.1, 10.0), Sine(0.1, 10.0, half),
                    Sine(0.05, 50.0), Sine(0.05, 50.0, half)))


#: The paper's initial state (x1, x2, x3) of Section IV.
PAPER_X0: tuple[float, float, float] = (0.0, 1.0, 0.0)


@dataclass(frozen=True)
class Scenario:
    """A time-domain scenario: input ``reference + noise`` sampled every ``dt_s``.

    ``truth()`` gives the zero-mean integrals of ``reference`` (see the module docstring).
    """

    params: IntegratorParams = field(default_factory=lambda: IntegratorParams.from_R(5.0))
    reference: SineSum = field(default_factory=paper_reference)
    noise: SineSum = field(default_factory=paper_noise)
    x0: tuple[float, float, float] = PAPER_X0
    duration_s: float = 20.0
    dt_s: float = 1e-3

    def __post_init__(self) -> None:
        d = finite_float('duration_s', self.duration_s)
        h = finite_float('dt_s', self.dt_s)
        if not h > 0.0:
            msg = f'dt_s must be > 0 s, got dt_s={self.dt_s!r}'
            raise ConfigError(msg)
        if not d >= h:
            msg = f'duration_s must be >= dt_s={h!r} s, got duration_s={self.duration_s!r}'
            raise ConfigError(msg)
        x0 = tuple(finite_float(f'x0[{i}]', v) for i, v in enumerate(self.x0))
        if len(x0) != 3:
            msg = f'x0 must have 3 entries (x1, x2, x3), got {self.x0!r}'
            raise ConfigError(msg)
        object.__setattr__(self, 'duration_s', d)
        object.__setattr__(self, 'dt_s', h)
        object.__setattr__(self, 'x0', x0)

    @property
    def n_samples(self) -> int:
        """Number of samples ``round(duration / dt) + 1`` (t = 0 included)."""
        return int(round(self.duration_s / self.dt_s)) + 1

    def time(self) -> FloatArray:
        """Sample times ``k dt`` in s, ``k = 0 .. n_samples - 1``."""
        return np.arange(self.n_samples, dtype=np.float64) * self.dt_s

    def signal(self, t_s: npt.ArrayLike | None = None) -> FloatArray:
        """The integrator input ``a = reference + noise`` at ``t_s`` (default :meth:`time`)."""
        t = self.time() if t_s is None else np.asarray(t_s, dtype=np.float64)
        return self.reference(t) + self.noise(t)

    def truth(self, t_s: npt.ArrayLike | None = None) -> tuple[FloatArray, FloatArray,
                                                                  FloatArray]:
        """``(true_x1, true_x2, true_x3)``: zero-mean integrals of the reference, and it."""
        t = self.time() if t_s is None else np.asarray(t_s, dtype=np.float64)
        r = self.reference
        return r.antiderivative(t, 2), r.antiderivative(t, 1), r.antiderivative(t, 0)

    def with_(self, **changes: object) -> Scenario:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)  # type: ignore[arg-type]


def paper_scenario(alpha3: float = 0.3, duration_s: float = 20.0, *, dt_s: float = 1e-3,
                   noise: bool = True, R: float = 5.0,  # noqa: N803
                   k: Sequence[float] = (0.1, 0.1, 1.0)) -> Scenario:
    """The paper's Section IV scenario (Figs. 3, 4: alpha3 = 0.3; Figs. 5, 6: alpha3 = 1).

    R = 5, k = (0.1, 0.1, 1), x(0) = (0, 1, 0), input ``a03 + delta`` (``noise=False``
    drops ``delta``), 20 s or 2000 s at h = 0.001 s.
    """
    if len(k) != 3:
        msg = f'k must have 3 entries (k1, k2, k3), got {k!r}'
        raise ConfigError(msg)
    p = IntegratorParams.from_R(R, k1=k[0], k2=k[1], k3=k[2], alpha3=alpha3)
    return Scenario(params=p, noise=paper_noise() if noise else SineSum(),
                    duration_s=duration_s, dt_s=dt_s)


def slow_mode_time_constant_s(params: IntegratorParams) -> float:
    """Decay time (s) of the slowest mode of the linear integrator with these eps and k.

    The slow pole pair of eq. 12's denominator ``eps^4 s^3 + k3 s^2 + k2 eps^2 s + k1 eps``
    (:func:`analytic.slow_mode`); for a nonlinear set it is the linear case's value, an
    indication only.
    """
    lin = IntegratorParams(epsilon=params.epsilon, k1=params.k1, k2=params.k2,
                           k3=params.k3, alpha3=1.0)
    return analytic.slow_mode(lin).time_constant_s


def rms_windows(t_s: npt.ArrayLike, err: npt.ArrayLike,
                windows: Sequence[tuple[float, float]]) -> list[float]:
    """RMS of ``err`` over each ``[start, stop]`` window of ``t_s`` (both in s, inclusive).

    Raises :class:`InputError` for a window with no samples.
    """
    t = np.asarray(t_s, dtype=np.float64)
    e = np.asarray(err, dtype=np.float64)
    if e.shape[-1] != t.shape[0]:
        msg = f'err must have {t.shape[0]} samples on its last axis, got shape {e.shape}'
        raise InputError(msg)
    out = []
    for lo, hi in windows:
        sel = (t >= lo) & (t <= hi)
        if not np.any(sel):
            msg = (f'RMS window [{lo!r}, {hi!r}] s contains no sample '
                   f'(data span [{t[0]!r}, {t[-1]!r}] s)')
            raise InputError(msg)
        out.append(float(np.sqrt(np.mean(e[..., sel] ** 2))))
    return out


def chatter_prediction(params: IntegratorParams, h_s: float) -> float:
    """Explicit-Euler 2-cycle amplitude of ``x3 - a`` for alpha3 < 1 (input units).

    Near ``x3 = a`` the Euler map of the fast coordinate is ``e' = e - c |e|^a3 sgn e`` with
    ``c = h k3 / eps^4``; its 2-cycle ``e -> -e`` has ``2|e| = c |e|^a3``, so
    ``|e| = (h k3 / (2 eps^4))^(1 / (1 - a3))``.  Zero for the linear case (no 2-cycle
    below the stability limit ``h < 2 eps^4 / k3``).
    """
    h = finite_float('h_s', h_s)
    if not h > 0.0:
        msg = f'h_s must be > 0 s, got h_s={h_s!r}'
        raise ConfigError(msg)
    if params.is_linear:
        return 0.0
    c = h * params.k3 / (2.0 * params.epsilon ** 4)
    return float(c ** (1.0 / (1.0 - params.alpha3)))


@dataclass(frozen=True)
class ScenarioRun:
    """A simulated scenario: input, states and truths at every sample (SI units)."""

    scenario: Scenario
    method: str
    max_step_s: float
    t_s: FloatArray
    a: FloatArray
    x1: FloatArray
    x2: FloatArray
    x3: FloatArray
    true_x1: FloatArray
    true_x2: FloatArray
    true_x3: FloatArray

    def errors(self) -> dict[str, FloatArray]:
        """Estimation errors ``x_i - true_x_i`` by state name."""
        return {'x1': self.x1 - self.true_x1, 'x2': self.x2 - self.true_x2,
                'x3': self.x3 - self.true_x3}

    def until(self, t_stop_s: float) -> ScenarioRun:
        """The same run truncated to ``t <= t_stop_s`` (e.g. the paper's first 20 s)."""
        n = int(np.searchsorted(self.t_s, t_stop_s, side='right'))
        if n < 1:
            msg = f't_stop_s={t_stop_s!r} is before the first sample {self.t_s[0]!r} s'
            raise InputError(msg)
        cut = {k: getattr(self, k)[:n] for k in ('t_s', 'a', 'x1', 'x2', 'x3', 'true_x1',
                                                 'true_x2', 'true_x3')}
        sc = replace(self.scenario, duration_s=float(self.t_s[n - 1] - self.t_s[0]))
        return replace(self, scenario=sc, **cut)

    def rms(self, windows: Sequence[tuple[float, float]]) -> dict[str, list[float]]:
        """RMS error of each state over each ``[start, stop]`` window (s)."""
        return {k: rms_windows(self.t_s, e, windows) for k, e in self.errors().items()}


def run_scenario(scenario: Scenario, *, method: str = 'implicit',
                 max_step: float | None = None) -> ScenarioRun:
    """Simulate ``scenario`` with :func:`core.simulate` (``max_step`` default: ``dt_s``)."""
    h = scenario.dt_s if max_step is None else max_step
    t = scenario.time()
    a = scenario.signal(t)
    tr = simulate(scenario.params, t, a, method=method, max_step=h, x0=scenario.x0)
    tx1, tx2, tx3 = scenario.truth(t)
    return ScenarioRun(scenario=scenario, method=method, max_step_s=float(h), t_s=t, a=a,
                       x1=tr.x1, x2=tr.x2, x3=tr.x3, true_x1=tx1, true_x2=tx2, true_x3=tx3)


def chatter_amplitude(t_s: npt.ArrayLike, x3: npt.ArrayLike, a: npt.ArrayLike,
                      window: tuple[float, float]) -> float:
    """Measured sample-to-sample chattering of ``x3 - a``: median half step |e[k+1] - e[k]|/2.

    A clean 2-cycle ``e -> -e`` of amplitude E gives E; a smooth error gives about
    ``|de/dt| h / 2``, i.e. almost zero.
    """
    t = np.asarray(t_s, dtype=np.float64)
    e = np.asarray(x3, dtype=np.float64) - np.asarray(a, dtype=np.float64)
    sel = (t >= window[0]) & (t <= window[1])
    if np.count_nonzero(sel) < 3:
        msg = f'chatter window {window!r} s holds fewer than 3 samples'
        raise InputError(msg)
    return float(np.median(np.abs(np.diff(e[sel]))) / 2.0)
