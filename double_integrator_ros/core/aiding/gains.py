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

and a double pole at -1/T with the bias pole at -1/Tb gives every gain from two time
constants; Tb = T is ArduPilot's third-order complementary filter (k = 3/T, 3/T^2, 1/T^3,
a triple pole).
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


def channel_gains(time_constant_s: float, bias_time_constant_s: float | None = None
                  ) -> ChannelGains:
    """Gains for a double pole at -1/T and the bias pole at -1/Tb (Tb = T: a triple pole).

    ``(s + w)^2 (s + wb) = s^3 + (2w + wb) s^2 + (w^2 + 2 w wb) s + w^2 wb``; on a
    velocity-only axis ``(s + w)(s + wb)``. A bias pole slower than the position loop keeps
    the bias from absorbing short unmodelled accelerations (tilt, vibration) that an outage
    would then integrate twice.
    """
    t = float(time_constant_s)
    tb = t if bias_time_constant_s is None else float(bias_time_constant_s)
    if not (t > 0.0 and tb > 0.0):
        msg = (f'aiding time constants must be > 0 s, got {time_constant_s!r} and '
               f'{bias_time_constant_s!r}')
        raise ConfigError(msg)
    w, wb = 1.0 / t, 1.0 / tb
    return ChannelGains(t, l1=2.0 * w + wb, c1=w * w + 2.0 * w * wb, c2=2.0 * w + wb,
                        c0=w * w * wb, c2v=w + wb, c0v=w * wb)


def paper_k(gains: ChannelGains, params: IntegratorParams) -> tuple[float, float]:
    """The paper's (k1, k2) for these gains at the integrator's epsilon and k3."""
    eps, k3 = params.epsilon, params.k3
    return gains.c1 * k3 / eps, gains.c2 * k3 / (eps * eps)
