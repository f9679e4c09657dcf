"""The aided observer's gains from a crossover time constant (derivation: docs/aiding.md).

Per world axis the observer is eq. 1 with its leak terms pulled towards a reference
(``e1 = x1 - p_ref``, ``e2 = x2 - v_ref``) plus an accelerometer-bias state ``b``:

    x1' = x2 - l1 e1                      (l1 only when the axis has no velocity reference)
    x2' = x3
    eps^4 x3' = -k1 eps e1 - k2 eps^2 e2 - k3 (x3 - (a - b))
    b' = c0 e1                            (c0v e2 on an axis with a velocity reference only)

x3 follows ``a - b - c1 e1 - c2 e2`` with the fast pole k3/eps^4, where ``c1 = k1 eps / k3``
and ``c2 = k2 eps^2 / k3``. With the reference exact, the errors then obey

* position and velocity: ``s^3 + c2 s^2 + c1 s + c0``,
* position only:          ``s^3 + l1 s^2 + c1 s + c0``,
* velocity only:          ``s^2 + c2v s + c0v`` (the position is not observed),

and a triple (double) pole at -1/T, as ArduPilot's third-order complementary filter had
(k = 3/T, 3/T^2, 1/T^3), gives every gain from the one time constant T.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..params import IntegratorParams

__all__ = ['ChannelGains', 'channel_gains', 'paper_k']


@dataclass(frozen=True)
class ChannelGains:
    """Gains of one channel (per axis), SI units (1/s, 1/s^2, 1/s^3)."""

    time_constant_s: float
    l1: float     #: position injection into x1 (position-only axes), 1/s
    c1: float     #: x2' from the position error, 1/s^2 (= k1 eps / k3)
    c2: float     #: x2' from the velocity error, 1/s (= k2 eps^2 / k3)
    c0: float     #: bias from the position error, 1/s^3
    c2v: float    #: x2' from the velocity error on a velocity-only axis, 1/s
    c0v: float    #: bias from the velocity error on a velocity-only axis, 1/s^2

    def as_row(self) -> np.ndarray:
        """``[l1, c1, c2, c0, c2v, c0v]`` (the kernels' order)."""
        return np.array([self.l1, self.c1, self.c2, self.c0, self.c2v, self.c0v])


def channel_gains(time_constant_s: float) -> ChannelGains:
    """Gains for a triple pole at -1/T (double pole on velocity-only axes)."""
    t = float(time_constant_s)
    if not t > 0.0:
        msg = f'aiding time constant must be > 0 s, got {time_constant_s!r}'
        raise ConfigError(msg)
    w = 1.0 / t
    return ChannelGains(t, l1=3.0 * w, c1=3.0 * w * w, c2=3.0 * w, c0=w ** 3,
                        c2v=2.0 * w, c0v=w * w)


def paper_k(gains: ChannelGains, params: IntegratorParams) -> tuple[float, float]:
    """The paper's (k1, k2) for these gains at the integrator's epsilon and k3."""
    eps, k3 = params.epsilon, params.k3
    return gains.c1 * k3 / eps, gains.c2 * k3 / (eps * eps)
