"""Closed-form linear (alpha = 1) responses of the aided observer, per axis.

The equations are docs/aiding.md's (:mod:`~double_integrator_ros.core.aiding.gains`), with
``tau = eps^4 / k3`` the lag of x3, ``e1 = x1 - p``, ``e2 = x2 - v``; states
``(x1, x2, x3, b)``, inputs ``(a, p, v)`` (acceleration, reference position and velocity):

    x1' = x2 - l1 e1             (l1: position-only regime)
    x2' = x3
    tau x3' = a - b - c1 e1 - c2 e2 - x3
    b' = c0 e1                   (c0v e2 and c2 -> c2v on a velocity-only axis)

Eliminating x3 and b (``X3 = s X2``, ``B = c0 E1 / s``) gives, with the characteristic
polynomials

    pv: D = tau s^4 + s^3 + c2 s^2 + c1 s + c0
    p:  D = tau s^4 + (1 + tau l1) s^3 + l1 s^2 + c1 s + c0
    v:  D = tau s^3 + s^2 + c2v s + c0v

the transfer functions (:meth:`AidedModel.transfer`)

    pv: X1 = [s A + (c1 s + c0) P + c2 s V] / D,            X2 = s X1
    p:  X1 = [s A + (tau l1 s^3 + l1 s^2 + c1 s + c0) P] / D
        X2 = [s (s + l1) A + s (c1 s + c0) P] / D
    v:  X2 = [s A + (c2v s + c0v) V] / D,                    X1 = X2 / s (not observed)

For a consistent reference (``a = s^2 P``, ``v = s P``: the reference is the true motion)
the acceleration path (``s^2 H_a``, a high-pass) and the reference path (``H_p + s H_v``,
a low-pass) add up to ``1 - tau s^n / D`` on x1 (n = 4 in pv and p, 3 in v): the filter is
complementary up to the x3 lag, whose term vanishes with eps^4 (:meth:`AidedModel.path`).
x2 per unit of the true velocity is the same in pv and v; in p it is
``1 - tau s^3 (s + l1) / D``.

A constant accelerometer bias is a constant ``a``: its steady error is ``H_a(0)``; 0 on
x1 in pv and p with the bias state, ``1/c1`` without it; on a velocity-only axis x1 keeps
``1/c0v`` with it and drifts without it (:func:`bias_rejection`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
import scipy.optimize
import scipy.signal

from ...aiding.config import AidingConfig
from ...aiding.gains import ChannelGains, channel_gains
from ...errors import ConfigError, InputError
from ...params import IntegratorParams

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

#: Which references an axis has: position and velocity, position only, velocity only.
REGIMES: tuple[str, ...] = ('pv', 'p', 'v')
#: The state (rows of :meth:`AidedModel.state_space`) and the inputs (its columns).
STATES: tuple[str, ...] = ('x1', 'x2', 'x3', 'b')
INPUTS: tuple[str, ...] = ('a', 'p', 'v')
#: The outputs with closed forms.
OUTPUTS: tuple[str, ...] = ('x1', 'x2')
#: The paths per unit of the true motion (x1 per true position, x2 per true velocity):
#: ``accel`` = s^2 H_a (x1), ``reference`` = H_p + s H_v, ``sum`` = both (consistent).
PATHS: tuple[str, ...] = ('accel', 'reference', 'sum')


def check_regime(regime: str) -> str:
    """Return ``regime`` if it is one of :data:`REGIMES`, else raise ConfigError."""
    if regime not in REGIMES:
        msg = f'regime must be one of {", ".join(REGIMES)}, got {regime!r}'
        raise ConfigError(msg)
    return regime


def _check_name(name: str, allowed: tuple[str, ...], what: str) -> str:
    if name not in allowed:
        msg = f'{what} must be one of {", ".join(allowed)}, got {name!r}'
        raise ConfigError(msg)
    return name


def _trim(p: npt.ArrayLike) -> FloatArray:
    """Drop exactly-zero leading coefficients (keep one)."""
    c = np.atleast_1d(np.asarray(p, dtype=np.float64))
    nz = np.flatnonzero(c != 0.0)
    return c[nz[0]:] if nz.size else np.zeros(1)


def _cancel_s(num: npt.ArrayLike, den: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Cancel the common factors ``s`` (exactly-zero constant coefficients) of num/den."""
    n, d = _trim(num), _trim(den)
    if not np.any(n):
        return np.zeros(1), d
    while n.size > 1 and d.size > 1 and n[-1] == 0.0 and d[-1] == 0.0:
        n, d = n[:-1], d[:-1]
    return n, d


def _tf(num: npt.ArrayLike, den: npt.ArrayLike) -> scipy.signal.TransferFunction:
    """A :class:`scipy.signal.TransferFunction` of num/den with the common s cancelled.

    A zero numerator (an input the regime does not use) is kept as ``[0]`` without scipy's
    badly-conditioned warning.
    """
    n, d = _cancel_s(num, den)
    with warnings.catch_warnings():
        if not np.any(n):
            warnings.simplefilter('ignore', scipy.signal.BadCoefficients)
        return scipy.signal.TransferFunction(n, d)


def _shift(p: npt.ArrayLike, k: int) -> FloatArray:
    """``p(s) s^k``."""
    return np.r_[np.asarray(p, dtype=np.float64), np.zeros(k)]


@dataclass(frozen=True)
class BodeResponse:
    """A frequency response: ``gain_db``, ``phase_deg`` (in (-180, 180]) over ``freq_hz``."""

    name: str
    freq_hz: FloatArray
    gain_db: FloatArray
    phase_deg: FloatArray
    value: ComplexArray       #: the complex response itself (output unit per input unit)


def bode(tf: scipy.signal.TransferFunction, freq_hz: npt.ArrayLike,
         name: str = '') -> BodeResponse:
    """``tf`` at ``s = j 2 pi f`` (f >= 0 Hz, finite) as a :class:`BodeResponse`."""
    f = np.asarray(freq_hz, dtype=np.float64)
    if not np.all(np.isfinite(f)) or np.any(f < 0.0):
        msg = 'frequencies must be finite and >= 0 Hz'
        raise InputError(msg)
    w = 2.0 * np.pi * f.ravel()
    s = 1j * w
    with np.errstate(divide='ignore', invalid='ignore'):
        h = np.polyval(tf.num, s) / np.polyval(tf.den, s)
        h = h.reshape(f.shape)
        g = 20.0 * np.log10(np.abs(h))
    return BodeResponse(name=name, freq_hz=f, gain_db=g, phase_deg=np.degrees(np.angle(h)),
                        value=h)


@dataclass(frozen=True)
class Crossover:
    """Where the acceleration and the reference paths of x1 have equal gain."""

    regime: str
    freq_hz: float                #: the crossover itself
    nominal_freq_hz: float        #: ``1 / (2 pi T)``, the time constant's frequency
    path_gain_db: float           #: the gain of either path there
    accel_phase_deg: float        #: the acceleration path's phase there
    reference_phase_deg: float    #: the reference path's phase there


@dataclass(frozen=True)
class BiasRejection:
    """Steady error per unit of a constant accelerometer bias (``H_a(0)``; inf: drift)."""

    regime: str
    x1_with_bias_state_m_per_mps2: float
    x2_with_bias_state_mps_per_mps2: float
    x1_without_bias_state_m_per_mps2: float
    x2_without_bias_state_mps_per_mps2: float


@dataclass(frozen=True)
class AidedModel:
    """One axis of the linear aided observer in one regime (build with :func:`aided_model`).

    ``bias_state=False``: the same gains with ``c0 = c0v = 0`` (b stays 0, the observer's
    ``max_bias_mps2 = 0``).
    """

    regime: str
    time_constant_s: float
    bias_time_constant_s: float
    tau3_s: float                 #: eps^4 / k3, the lag of x3
    gains: ChannelGains
    bias_state: bool = True

    # --- the gains in use --------------------------------------------------------------
    @property
    def c0(self) -> float:
        """The bias gain on the position error in use (0 without the bias state), 1/s^3."""
        return self.gains.c0 if self.bias_state else 0.0

    @property
    def c0v(self) -> float:
        """The bias gain on the velocity error in use (velocity only), 1/s^2."""
        return self.gains.c0v if self.bias_state else 0.0

    def without_bias_state(self) -> AidedModel:
        """The same model with the bias state removed (``c0 = c0v = 0``)."""
        return replace(self, bias_state=False)

    # --- state space -------------------------------------------------------------------
    def matrices(self) -> tuple[FloatArray, FloatArray]:
        """``(A, B)`` of ``x' = A x + B u``, x = (x1, x2, x3, b), u = (a, p, v)."""
        g, t = self.gains, 1.0 / self.tau3_s
        a = np.zeros((4, 4))
        b = np.zeros((4, 3))
        a[1, 2] = 1.0
        a[2, 2] = a[2, 3] = -t
        b[2, 0] = t
        if self.regime == 'v':
            a[0, 1] = 1.0
            a[2, 1], b[2, 2] = -t * g.c2v, t * g.c2v
            a[3, 1], b[3, 2] = self.c0v, -self.c0v
            return a, b
        if self.regime == 'p':
            a[0, 0], a[0, 1], b[0, 1] = -g.l1, 1.0, g.l1
        else:
            a[0, 1] = 1.0
            a[2, 1], b[2, 2] = -t * g.c2, t * g.c2
        a[2, 0], b[2, 1] = -t * g.c1, t * g.c1
        a[3, 0], b[3, 1] = self.c0, -self.c0
        return a, b

    def state_space(self) -> scipy.signal.StateSpace:
        """The equations as a :class:`scipy.signal.StateSpace` (outputs: all four states)."""
        a, b = self.matrices()
        return scipy.signal.StateSpace(a, b, np.eye(4), np.zeros((4, 3)))

    def poles(self) -> ComplexArray:
        """Eigenvalues of A (rad/s), sorted by magnitude (v: x1's integrator at 0)."""
        r = np.linalg.eigvals(self.matrices()[0]).astype(np.complex128)
        return r[np.argsort(np.abs(r))]

    def slowest_decay_s(self) -> float:
        """``1 / min(-Re p)`` over the decaying poles: the longest transient time constant."""
        r = self.poles()
        scale = float(np.max(np.abs(r)))
        dec = -r.real[r.real < -1e-9 * scale]
        return float(1.0 / dec.min())

    # --- transfer functions ------------------------------------------------------------
    def characteristic(self) -> FloatArray:
        """The polynomial D (highest power first, docstring of the module)."""
        g, t = self.gains, self.tau3_s
        if self.regime == 'pv':
            return np.array([t, 1.0, g.c2, g.c1, self.c0])
        if self.regime == 'p':
            return np.array([t, 1.0 + t * g.l1, g.l1, g.c1, self.c0])
        return np.array([t, 1.0, g.c2v, self.c0v])

    def _numerators(self, output: str) -> tuple[FloatArray, FloatArray, FloatArray,
                                                 FloatArray]:
        """``(N_a, N_p, N_v, Dc)``: output = (N_a A + N_p P + N_v V) / Dc, not cancelled."""
        g, t, d = self.gains, self.tau3_s, self.characteristic()
        zero = np.zeros(1)
        x2 = output == 'x2'
        if self.regime == 'pv':
            k = int(x2)     # X2 = s X1
            return (_shift([1.0, 0.0], k), _shift([g.c1, self.c0], k), _shift([g.c2, 0.0], k),
                    d)
        if self.regime == 'p':
            if x2:
                return (np.array([1.0, g.l1, 0.0]), np.array([g.c1, self.c0, 0.0]), zero, d)
            return (np.array([1.0, 0.0]), np.array([t * g.l1, g.l1, g.c1, self.c0]), zero, d)
        nv = np.array([g.c2v, self.c0v])
        if x2:
            return np.array([1.0, 0.0]), zero, nv, d
        # x1 = x2 / s: over s D (x1's integrator; a's s cancels, v's does not)
        return np.array([1.0, 0.0]), zero, nv, _shift(d, 1)

    def transfer(self, output: str, inp: str) -> scipy.signal.TransferFunction:
        """``H_{inp -> output}`` (output x1 or x2; input a, p or v), common s cancelled."""
        _check_name(output, OUTPUTS, 'output')
        k = INPUTS.index(_check_name(inp, INPUTS, 'input'))
        parts = self._numerators(output)
        return _tf(parts[k], parts[3])

    def path(self, output: str, path: str) -> scipy.signal.TransferFunction:
        """A path per unit of the true motion (x1 per true position, x2 per true velocity).

        ``accel``: ``s^2 H_a`` (x1), the IMU's high-pass; ``reference``: ``H_p + s H_v``,
        the low-pass; ``sum``: both, the response to a consistent reference (``a = s^2 P``,
        ``v = s P``). x2's are divided by s.
        """
        _check_name(output, OUTPUTS, 'output')
        _check_name(path, PATHS, 'path')
        na, np_, nv, dc = self._numerators(output)
        num = np.zeros(1)
        if path in ('accel', 'sum'):
            num = np.polyadd(num, _shift(na, 2))
        if path in ('reference', 'sum'):
            num = np.polyadd(num, np.polyadd(np_, _shift(nv, 1)))
        if output == 'x2':
            dc = _shift(dc, 1)
        return _tf(num, dc)

    def sine_transfer(self, path: str, output: str) -> scipy.signal.TransferFunction:
        """The response to a sweep's input: per unit of a (``accel``) or of p (the others).

        ``accel``: ``H_a``; ``reference``: ``H_p + s H_v`` (v = p'); ``sum``: that plus
        ``s^2 H_a`` (a = p''). Unlike :meth:`path`, x2 is not divided by s.
        """
        if _check_name(path, PATHS, 'path') == 'accel':
            return self.transfer(output, 'a')
        tf = self.path(output, path)
        return _tf(_shift(tf.num, 1), tf.den) if output == 'x2' else tf

    def complementary_error(self, output: str = 'x1') -> scipy.signal.TransferFunction:
        """``1 - sum``: the x3 lag's term, ``tau s^n / D`` on x1 (exactly, coefficientwise)."""
        tf = self.path(output, 'sum')
        num = _trim(np.polysub(tf.den, tf.num))
        return _tf(num, tf.den)

    def crossover(self) -> Crossover:
        """The frequency where x1's acceleration and reference paths have equal gain."""
        acc, ref = self.path('x1', 'accel'), self.path('x1', 'reference')

        def diff(lw: float) -> float:
            s = 1j * math.exp(lw)
            return float(np.log(abs(np.polyval(acc.num, s) / np.polyval(acc.den, s)))
                         - np.log(abs(np.polyval(ref.num, s) / np.polyval(ref.den, s))))

        w0 = 1.0 / self.time_constant_s
        grid = np.log(w0) + np.linspace(-6.0, 6.0, 241)
        vals = np.array([diff(x) for x in grid])
        idx = np.flatnonzero(np.diff(np.sign(vals)) > 0)
        if idx.size == 0:       # pragma: no cover - the paths always cross once
            msg = 'the acceleration and reference paths do not cross'
            raise ConfigError(msg)
        lw = scipy.optimize.brentq(diff, grid[idx[0]], grid[idx[0] + 1], xtol=1e-12)
        f = math.exp(lw) / (2.0 * math.pi)
        ra, rr = bode(acc, f), bode(ref, f)
        return Crossover(regime=self.regime, freq_hz=f,
                         nominal_freq_hz=1.0 / (2.0 * math.pi * self.time_constant_s),
                         path_gain_db=float(ra.gain_db), accel_phase_deg=float(ra.phase_deg),
                         reference_phase_deg=float(rr.phase_deg))


def _static(tf: scipy.signal.TransferFunction) -> float:
    n0, d0 = float(tf.num[-1]), float(tf.den[-1])
    if d0 == 0.0:
        return math.inf if n0 != 0.0 else math.nan
    return n0 / d0


def bias_rejection(model: AidedModel) -> BiasRejection:
    """Steady x1, x2 error per unit of constant bias, with and without the bias state."""
    with_b = replace(model, bias_state=True)
    without = replace(model, bias_state=False)
    return BiasRejection(
        regime=model.regime,
        x1_with_bias_state_m_per_mps2=_static(with_b.transfer('x1', 'a')),
        x2_with_bias_state_mps_per_mps2=_static(with_b.transfer('x2', 'a')),
        x1_without_bias_state_m_per_mps2=_static(without.transfer('x1', 'a')),
        x2_without_bias_state_mps_per_mps2=_static(without.transfer('x2', 'a')))


def aided_model(regime: str = 'pv', time_constant_s: float = 2.5,
                bias_time_constant_s: float | None = 30.0,
                params: IntegratorParams | None = None, *,
                bias_state: bool = True) -> AidedModel:
    """The linear model of one axis: gains of ``channel_gains(T, Tb)``, tau of ``params``.

    ``params``: the integrator's (epsilon, k3 set ``tau = eps^4 / k3``; default
    ``IntegratorParams()``); ``bias_time_constant_s=None``: Tb = T (a triple pole).
    """
    check_regime(regime)
    p = IntegratorParams() if params is None else params
    g = channel_gains(time_constant_s, bias_time_constant_s)
    tb = g.time_constant_s if bias_time_constant_s is None else float(bias_time_constant_s)
    return AidedModel(regime=regime, time_constant_s=g.time_constant_s,
                      bias_time_constant_s=tb, tau3_s=p.epsilon ** 4 / p.k3, gains=g,
                      bias_state=bool(bias_state))


def model_from_config(config: AidingConfig, params: IntegratorParams | None = None,
                      regime: str = 'pv', channel: str = 'h') -> AidedModel:
    """:func:`aided_model` of an :class:`AidingConfig`'s horizontal (h) or vertical (v) axes."""
    _check_name(channel, ('h', 'v'), 'channel')
    t = config.time_constant_h_s if channel == 'h' else config.time_constant_v_s
    return aided_model(regime, t, config.bias_time_constant_s, params)
