"""An independent periodic orbit of eq. 1: shooting on scipy's Radau, for checking the kernels.

Nothing here uses the package's integrator: the right-hand side of eq. 1 is written out
in plain Python, the period map is ``scipy.integrate.solve_ivp(method='Radau')`` at
``rtol`` on the exact sine input, Newton's matrix comes from finite differences of that
map, and the first harmonic is the sine/cosine integral over one period carried as six
extra states of the same solve.  It is slow (seconds per frequency) and stalls on the
``|e|^0.3`` law (Radau's step control does not cope with its infinite slope at e = 0),
so it is a test and benchmark reference for ``alpha3 >= 0.5`` and the linear set, not an
estimator: :func:`~.orbit.orbit_sweep` is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_ivp

from ...errors import IntegratorError
from ...params import IntegratorParams
from .. import analytic

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RadauOrbit:
    """The orbit found by :func:`radau_orbit`.

    Attributes
    ----------
    harmonic
        ``(3,)`` complex first harmonic of x1, x2, x3 relative to the input (``X/A``).
    x0
        ``(3,)`` the orbit's state at ``t = 0``.
    newton_steps
        Newton steps taken; ``last_step`` is the last one's size relative to the ideal
        state sizes ``(A/w^2, A/w, A)``.
    floquet_max
        Largest modulus of the eigenvalues of the finite-difference monodromy matrix.
    nfev
        Right-hand-side evaluations of all the solves.
    """

    harmonic: npt.NDArray[np.complex128]
    x0: FloatArray
    newton_steps: int
    last_step: float
    floquet_max: float
    nfev: int

    @property
    def gain_db(self) -> FloatArray:
        """Gain of x1, x2, x3 (dB)."""
        return np.asarray(20.0 * np.log10(np.abs(self.harmonic)), dtype=np.float64)

    @property
    def phase_deg(self) -> FloatArray:
        """Phase of x1, x2, x3 relative to the input (deg)."""
        return np.asarray(np.degrees(np.angle(self.harmonic)), dtype=np.float64)


class _Eq1:
    """Eq. 1 driven by ``A sin(w t)``, its Jacobian, and the period's quadrature states."""

    def __init__(self, p: IntegratorParams, freq_hz: float, amplitude: float) -> None:
        self.eps, self.k1, self.k2, self.k3 = p.epsilon, p.k1, p.k2, p.k3
        self.a1, self.a2, self.a3 = p.alpha1, p.alpha2, p.alpha3
        self.e4 = p.epsilon ** 4
        self.w = 2.0 * math.pi * freq_hz
        self.amp = amplitude
        self.size = (self.eps * amplitude / self.w ** 2,
                     self.eps * self.eps * amplitude / self.w, amplitude)

    @staticmethod
    def _phi(z: float, a: float) -> float:
        return math.copysign(abs(z) ** a, z) if z != 0.0 else 0.0

    def _slope(self, z: float, a: float, size: float) -> float:
        # the slope a |z|^(a-1) is infinite at z = 0; Radau only uses the Jacobian in its
        # Newton iterations, and an astronomic entry there wrecks them: |z| is floored at
        # 1e-15 of the term's size (1e-9 or 1e-300 made the solves 3x slower)
        return a * max(abs(z), 1e-15 * size) ** (a - 1.0)

    def rhs(self, t: float, y: FloatArray) -> FloatArray:
        x1, x2, x3 = y[0], y[1], y[2]
        e = x3 - self.amp * math.sin(self.w * t)
        d3 = -(self.k1 * self._phi(self.eps * x1, self.a1)
               + self.k2 * self._phi(self.eps * self.eps * x2, self.a2)
               + self.k3 * self._phi(e, self.a3)) / self.e4
        out = [x2, x3, d3]
        if y.size > 3:
            s, c = math.sin(self.w * t), math.cos(self.w * t)
            out += [x1 * s, x2 * s, x3 * s, x1 * c, x2 * c, x3 * c]
        return np.array(out)

    def jac(self, t: float, y: FloatArray) -> FloatArray:
        n = y.size
        j = np.zeros((n, n))
        e = y[2] - self.amp * math.sin(self.w * t)
        j[0, 1] = j[1, 2] = 1.0
        sz = self.size
        j[2, 0] = -self.k1 * self.eps * self._slope(self.eps * y[0], self.a1, sz[0]) / self.e4
        j[2, 1] = -(self.k2 * self.eps * self.eps
                    * self._slope(self.eps * self.eps * y[1], self.a2, sz[1]) / self.e4)
        j[2, 2] = -self.k3 * self._slope(e, self.a3, sz[2]) / self.e4
        if n > 3:
            s, c = math.sin(self.w * t), math.cos(self.w * t)
            for i in range(3):
                j[3 + i, i] = s
                j[6 + i, i] = c
        return j


def _period(eq: _Eq1, x0: FloatArray, rtol: float, scale: FloatArray,
            quadrature: bool) -> tuple[FloatArray, FloatArray, int]:
    """One period of Radau from x0: end state, the 6 quadrature states (or empty), nfev."""
    period_s = 2.0 * math.pi / eq.w
    y0 = np.array(x0, dtype=np.float64)
    atol = 1e-12 * scale
    if quadrature:
        y0 = np.r_[y0, np.zeros(6)]
        atol = np.r_[atol, 1e-12 * scale * period_s, 1e-12 * scale * period_s]
    sol = solve_ivp(eq.rhs, (0.0, period_s), y0, method='Radau', rtol=rtol, atol=atol,
                    jac=eq.jac)
    end = sol.y[:, -1]
    if not sol.success or not np.all(np.abs(end[:3]) < 1e6 * scale):
        msg = f'Radau failed over one period at {eq.w / (2 * math.pi)!r} Hz: {sol.message}'
        raise IntegratorError(msg)
    return end[:3], end[3:], int(sol.nfev)


def radau_orbit(params: IntegratorParams, freq_hz: float, amplitude: float = 1.0, *,
                rtol: float = 1e-8, x_start: npt.ArrayLike | None = None,
                tol: float = 1e-8, max_newton: int = 30, fd_step: float = 1e-3,
                stall_tol: float = 1e-5) -> RadauOrbit:
    """The periodic orbit of eq. 1 for ``a = A sin(2 pi f t)`` by Newton on Radau's map.

    Parameters
    ----------
    params, freq_hz, amplitude
        The parameter set, frequency (Hz) and amplitude of the sine.
    rtol
        Radau's relative tolerance (absolute: 1e-12 of the ideal state sizes).
    x_start
        Newton's start (default: the periodic state of eq. 12, the closed form of the
        linear set with the same eps and k).
    tol, stall_tol
        Newton stops when a step is below ``tol`` of the ideal state sizes; after
        ``max_newton`` steps it accepts a last step below ``stall_tol`` (the noise of
        Radau's map, amplified by Newton's matrix near a multiplier of 1, can keep the
        steps above ``tol``; ``last_step`` reports it).  A start that far off the orbit
        moves the harmonic by about that fraction: 1e-5 is 1e-4 dB.
    max_newton, fd_step
        Most Newton steps; finite-difference step of the monodromy matrix (relative to
        the ideal sizes; it is recomputed at the first three steps, then kept).

    Raises
    ------
    IntegratorError
        When a solve fails or Newton does not reach ``tol``.
    """
    eq = _Eq1(params, float(freq_hz), float(amplitude))
    scale = np.array([amplitude / eq.w ** 2, amplitude / eq.w, amplitude])
    if x_start is None:
        lin = IntegratorParams(epsilon=params.epsilon, k1=params.k1, k2=params.k2,
                               k3=params.k3, alpha3=1.0)
        x = amplitude * np.imag(analytic.continuous_response(lin, float(freq_hz)))
    else:
        x = np.array(x_start, dtype=np.float64)
    nfev = 0
    mono = np.eye(3)
    last = math.inf
    steps = 0
    for steps in range(1, max_newton + 1):
        end, _, n = _period(eq, x, rtol, scale, False)
        nfev += n
        if steps <= 3:
            for i in range(3):
                dx = np.zeros(3)
                dx[i] = fd_step * scale[i]
                e_i, _, n = _period(eq, x + dx, rtol, scale, False)
                nfev += n
                mono[:, i] = (e_i - end) / dx[i]
        step = np.linalg.solve(np.eye(3) - mono, end - x)
        x = x + step
        last = float(np.max(np.abs(step) / scale))
        if last < tol:
            break
    else:
        if last >= stall_tol:
            msg = (f'Radau shooting did not converge at {freq_hz!r} Hz in {max_newton} '
                   f'steps (last step {last:.3g} of the state size)')
            raise IntegratorError(msg)
    _, quad, n = _period(eq, x, rtol, scale, True)
    period_s = 2.0 * math.pi / eq.w
    harmonic = (2.0 / period_s) * (quad[:3] + 1j * quad[3:]) / amplitude
    return RadauOrbit(harmonic=harmonic, x0=x, newton_steps=steps, last_step=last,
                      floquet_max=float(np.max(np.abs(np.linalg.eigvals(mono)))),
                      nfev=nfev + n)
