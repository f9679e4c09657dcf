"""Analytic frequency responses of the linear double integrator (paper eqs. 5, 8-12).

The linear integrator (eq. 5, ``alpha3 = 1``) is ``x' = A x + B a`` with

    A = [[0, 1, 0], [0, 0, 1], [-k1 eps/eps^4, -k2 eps^2/eps^4, -k3/eps^4]],
    B = [0, 0, k3/eps^4].

Laplace-transforming (eq. 8) and eliminating ``X1 = X3/s^2``, ``X2 = X3/s`` (eq. 9) gives
eq. 12 (re-derived here, the paper's eqs. 10-11 are the same algebra):

    X_j(s)/A(s) = s^(j-1) k3 / (eps^4 s^3 + k3 s^2 + k2 eps^2 s + k1 eps),   j = 1, 2, 3.

The denominator divided by eps^4 is ``s^3 + (k3/eps^4) s^2 + (k2/eps^2) s + k1/eps^3``: a
fast real pole near ``-k3/eps^4`` and a slow, lightly damped pair with
``wn^2 ~ k1 eps / k3`` and ``2 zeta wn ~ k2 eps^2 / k3`` (about 0.14 rad/s and zeta 0.014
at eps = 0.2, k = (0.1, 0.1, 1)).  Below the slow pair the integrator is not an integrator
(``X1/A -> k3/(k1 eps)`` at DC); between it and ``k3/eps^4`` it is close to 1/s, 1/s^2.

Discrete-time responses reproduce :mod:`double_integrator_ros.core.kernels` exactly (same
substep count, same input hold), so a simulated sine matches them to rounding error.  With
``n`` substeps of ``h = dt/n`` per sample interval the one-sample map is

    x[k+1] = Phi x[k] + G0 a[k] + G1 a[k+1]

* ``euler``: ``F = I + h A``, ``Phi = F^n``, ``G0 = sum_i F^i h B``, ``G1 = 0`` (input held
  at the older sample).
* ``implicit``: ``M = (I - h A)^-1``; substep ``j`` (1..n) takes the input interpolated to
  its end, ``a0 + (j/n)(a1 - a0)``: ``Phi = M^n``,
  ``G0 = sum_j M^(n-j+1) h B (1 - j/n)``, ``G1 = sum_j M^(n-j+1) h B j/n``.
* ``exact``: ``Phi = expm(A dt)``, ``G0 = int_0^dt expm(A s) ds B``, ``G1 = 0`` (ZOH).

and the response to ``a[k] = z^k`` (``z = exp(j w dt)``) is
``H(z) = (z I - Phi)^-1 (G0 + z G1)``, whose components are x1, x2, x3.

All responses are complex arrays of shape ``freq.shape + (3,)``, last axis (x1, x2, x3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.signal

from .. import kernels
from ..errors import ConfigError, InputError
from ..params import IntegratorParams, check_max_step, check_method

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

#: Order of the state (and of the last axis of every response): x1, x2, x3.
SIGNALS: tuple[str, ...] = ('x1', 'x2', 'x3')


def _linear(params: IntegratorParams) -> IntegratorParams:
    if not isinstance(params, IntegratorParams):
        msg = f'params must be an IntegratorParams, got {type(params).__name__}'
        raise ConfigError(msg)
    if not params.is_linear:
        msg = ('the analytic response exists for the linear integrator (eq. 5) only, '
               f'got alpha3={params.alpha3!r}')
        raise ConfigError(msg)
    return params


def _freqs(freq_hz: npt.ArrayLike) -> FloatArray:
    f = np.asarray(freq_hz, dtype=np.float64)
    if not np.all(np.isfinite(f)) or np.any(f < 0.0):
        bad = float(f[~(np.isfinite(f) & (f >= 0.0))].ravel()[0])
        msg = f'frequencies must be finite and >= 0 Hz, got {bad!r}'
        raise InputError(msg)
    return f


def state_space(params: IntegratorParams) -> tuple[FloatArray, FloatArray]:
    """(A, B) of the linear integrator, eq. 5: ``x' = A x + B a`` (A 3x3 in 1/s, B (3,))."""
    p = _linear(params)
    e4 = p.epsilon ** 4
    a = np.array([[0.0, 1.0, 0.0],
                  [0.0, 0.0, 1.0],
                  [-p.k1 * p.epsilon / e4, -p.k2 * p.epsilon ** 2 / e4, -p.k3 / e4]])
    b = np.array([0.0, 0.0, p.k3 / e4])
    return a, b


def denominator(params: IntegratorParams) -> FloatArray:
    """Coefficients of eq. 12's denominator, highest power first.

    ``[eps^4, k3, k2 eps^2, k1 eps]`` for ``eps^4 s^3 + k3 s^2 + k2 eps^2 s + k1 eps``.
    """
    p = _linear(params)
    return np.array([p.epsilon ** 4, p.k3, p.k2 * p.epsilon ** 2, p.k1 * p.epsilon])


def continuous_response(params: IntegratorParams, freq_hz: npt.ArrayLike) -> ComplexArray:
    """Eq. 12 at ``s = j 2 pi f``: ``X_j/A = s^(j-1) k3 / D(s)``, shape ``f.shape + (3,)``."""
    p = _linear(params)
    f = _freqs(freq_hz)
    w = (2.0 * np.pi * f).ravel()
    den = denominator(p)
    hs = [scipy.signal.freqs(np.r_[p.k3, np.zeros(j)], den, worN=w)[1] for j in range(3)]
    return np.stack(hs, axis=-1).reshape(f.shape + (3,))


def ideal_response(freq_hz: npt.ArrayLike) -> ComplexArray:
    """The ideal operators ``1/s^2, 1/s, 1`` at ``s = j 2 pi f`` (f > 0), last axis x1..x3."""
    f = _freqs(freq_hz)
    if np.any(f <= 0.0):
        bad = float(f[f <= 0.0].ravel()[0])
        msg = f'the ideal integrators 1/s, 1/s^2 need f > 0 Hz, got {bad!r}'
        raise InputError(msg)
    s = 2j * np.pi * f
    return np.stack([1.0 / (s * s), 1.0 / s, np.ones_like(s)], axis=-1)


def substeps(dt_s: float, max_step: float) -> int:
    """Number of substeps the kernels take over one sample interval (same formula)."""
    return kernels.checked_substeps(float(dt_s), float(max_step))


def discrete_matrices(params: IntegratorParams, dt_s: float, method: str = 'implicit',
                      max_step: float = 1e-3) -> tuple[FloatArray, FloatArray, FloatArray]:
    """One-sample map ``x[k+1] = Phi x[k] + G0 a[k] + G1 a[k+1]`` of a discretisation.

    Parameters
    ----------
    params
        A linear parameter set (``alpha3 = 1``).
    dt_s
        Sample interval in s (> 0).
    method, max_step
        Discretisation name and longest substep in s, as given to the kernels.

    Returns
    -------
    (Phi, G0, G1)
        ``Phi`` 3x3, ``G0`` and ``G1`` (3,) (dimensionless per unit of input).
    """
    p = _linear(params)
    check_method(method, p)
    h_max = check_max_step(max_step)
    dt = float(dt_s)
    if not (math.isfinite(dt) and dt > 0.0):
        msg = f'dt_s must be a finite sample interval > 0 s, got {dt_s!r}'
        raise ConfigError(msg)
    a, b = state_space(p)
    eye = np.eye(3)
    if method == 'exact':
        phi, g0 = scipy.signal.cont2discrete((a, b[:, None], np.eye(3), np.zeros((3, 1))),
                                             dt, method='zoh')[:2]
        return phi, np.ascontiguousarray(g0[:, 0]), np.zeros(3)
    n = substeps(dt, h_max)
    h = dt / n
    g0 = np.zeros(3)
    g1 = np.zeros(3)
    if method == 'euler':
        f = eye + h * a
        phi = eye.copy()
        for _ in range(n):
            g0 = f @ g0 + h * b
            phi = f @ phi
        return phi, g0, g1
    mi = np.linalg.inv(eye - h * a)
    phi = eye.copy()
    for j in range(1, n + 1):
        w = j / n
        g0 = mi @ (g0 + h * b * (1.0 - w))
        g1 = mi @ (g1 + h * b * w)
        phi = mi @ phi
    return phi, g0, g1


def discrete_response(params: IntegratorParams, freq_hz: npt.ArrayLike, dt_s: float,
                      method: str = 'implicit', max_step: float = 1e-3) -> ComplexArray:
    """Response ``H(z) = (zI - Phi)^-1 (G0 + z G1)`` of a discretisation at ``z = e^{j w dt}``.

    The steady-state response of the simulated state at sample k to ``a[k] = z^k``;
    shape ``f.shape + (3,)`` (x1, x2, x3).
    """
    f = _freqs(freq_hz)
    phi, g0, g1 = discrete_matrices(params, dt_s, method, max_step)
    z = np.exp(2j * np.pi * f * float(dt_s))
    mat = z[..., None, None] * np.eye(3) - phi
    rhs = g0 + z[..., None] * g1
    return np.linalg.solve(mat, rhs[..., None])[..., 0]


def periodic_state(params: IntegratorParams, freq_hz: npt.ArrayLike,
                   amplitude: npt.ArrayLike, dt_s: float, method: str = 'implicit',
                   max_step: float = 1e-3, t0_s: float = 0.0) -> FloatArray:
    """State at ``t0_s`` of the exact periodic steady state for ``a(t) = A sin(2 pi f t)``.

    Starting a simulation sampled at ``t0_s + k dt_s`` from this state gives a response with
    no transient at all (shape ``broadcast(f, A) + (3,)``).
    """
    f = _freqs(freq_hz)
    amp = np.asarray(amplitude, dtype=np.float64)
    hz = discrete_response(params, f, dt_s, method, max_step)
    rot = np.exp(2j * np.pi * f * float(t0_s))[..., None]
    return np.asarray(amp[..., None] * np.imag(hz * rot), dtype=np.float64)


def sine_response(params: IntegratorParams, t_s: npt.ArrayLike, freq_hz: float,
                  amplitude: float, dt_s: float | None = None, method: str | None = 'implicit',
                  max_step: float = 1e-3) -> FloatArray:
    """Steady-state states at times ``t_s`` for ``a(t) = A sin(2 pi f t)``, shape (N, 3).

    ``method=None`` gives the continuous-time response (eq. 12); otherwise the discrete one
    of the discretisation at sample interval ``dt_s`` (t_s must then be on that grid).
    """
    t = np.asarray(t_s, dtype=np.float64)
    if method is None:
        hz = continuous_response(params, freq_hz)
    else:
        if dt_s is None:
            msg = 'dt_s is needed for a discrete-time response, got None'
            raise ConfigError(msg)
        hz = discrete_response(params, freq_hz, dt_s, method, max_step)
    ph = np.exp(2j * np.pi * float(freq_hz) * t)[:, None]
    return np.asarray(float(amplitude) * np.imag(hz[None, :] * ph), dtype=np.float64)


def gain_phase(h: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Gain in dB and phase in degrees in (-180, 180] of a complex response."""
    z = np.asarray(h, dtype=np.complex128)
    with np.errstate(divide='ignore'):
        g = 20.0 * np.log10(np.abs(z))
    return g, np.degrees(np.angle(z))


def poles(params: IntegratorParams) -> ComplexArray:
    """The three poles (rad/s) of eq. 12, i.e. of the linear integrator, sorted by |s|."""
    r = np.roots(denominator(params)).astype(np.complex128)
    return r[np.argsort(np.abs(r))]


@dataclass(frozen=True)
class Mode:
    """A pole pair (or real pole) of the linear integrator."""

    wn_rad_s: float
    zeta: float
    time_constant_s: float

    @property
    def wn_hz(self) -> float:
        """Natural frequency in Hz."""
        return self.wn_rad_s / (2.0 * math.pi)


def slow_mode(params: IntegratorParams) -> Mode:
    """The slowest mode: natural frequency, damping and decay time ``1/(zeta wn)`` in s."""
    r = poles(params)
    s = r[0]
    wn = float(abs(s))
    zeta = float(-s.real / wn) if wn > 0.0 else 1.0
    return Mode(wn_rad_s=wn, zeta=zeta, time_constant_s=1.0 / float(-s.real))
