"""Velocity and position error covariance since the last zero-velocity update (issue 12).

Per axis, with tau the time since the last zero-velocity update (or calibration), the error
of integrating an accelerometer with white noise of density N ((m/s^2)/sqrt(Hz)) and a
constant bias of standard deviation b_sigma (m/s^2), from a velocity known to sigma_v0 (m/s):

    sigma_v^2(tau) = sigma_v0^2 + N^2 tau + (b_sigma tau)^2                  (m/s)^2
    sigma_p^2(T)   = (sigma_v0 T)^2 + N^2 T^3 / 3 + (b_sigma T^2 / 2)^2       m^2

(v0 T, the integrated random walk and b T^2 / 2 are independent). ``T`` is the time over
which the position has been integrated from a known point (for displacement since a ZUPT,
T = tau). Reset tau at every zero-velocity update. The report of issue 12 measured on the
bags: b_sigma 0.2 m/s^2 uncalibrated (ANSFL: 95 % of naive-integration errors inside 2 sigma),
0.01 m/s^2 after a still calibration (px4), N about 0.01 (m/s^2)/sqrt(Hz) for MEMS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb

from .params import Range, check_range

_JIT = {'cache': True, 'nogil': True, 'error_model': 'numpy'}


#: Accepted ranges [0, hi] of the parameters.
NOISE_RANGES: dict[str, Range] = {'accel_noise_density_mps2_per_sqrt_hz': Range(0.0, 10.0, True),
                                  'bias_sigma_mps2': Range(0.0, 100.0, True),
                                  'velocity_sigma_at_zupt_mps': Range(0.0, 100.0, True)}


@dataclass(frozen=True)
class NoiseModelParams:
    """Parameters of the error model (per axis, the same on every axis)."""

    accel_noise_density_mps2_per_sqrt_hz: float = 0.01
    bias_sigma_mps2: float = 0.2
    velocity_sigma_at_zupt_mps: float = 0.02

    def __post_init__(self) -> None:
        for name, r in NOISE_RANGES.items():
            object.__setattr__(self, name, check_range(name, getattr(self, name), r))

    def velocity_variance(self, tau_s: float) -> float:
        """sigma_v^2 (m/s)^2 at ``tau_s`` after the last zero-velocity update."""
        return velocity_variance(tau_s, self.velocity_sigma_at_zupt_mps,
                                 self.accel_noise_density_mps2_per_sqrt_hz, self.bias_sigma_mps2)

    def position_variance(self, t_s: float) -> float:
        """sigma_p^2 (m^2) of a position integrated for ``t_s`` from a known point."""
        return position_variance(t_s, self.velocity_sigma_at_zupt_mps,
                                 self.accel_noise_density_mps2_per_sqrt_hz, self.bias_sigma_mps2)


@nb.njit(**_JIT)
def velocity_variance(tau_s: float, sigma_v0_mps: float, noise_density: float,
                      bias_sigma_mps2: float) -> float:
    """sigma_v^2 = sigma_v0^2 + N^2 tau + (b_sigma tau)^2, (m/s)^2; tau < 0 counts as 0."""
    tau = max(tau_s, 0.0)
    bt = bias_sigma_mps2 * tau
    return sigma_v0_mps * sigma_v0_mps + noise_density * noise_density * tau + bt * bt


@nb.njit(**_JIT)
def position_variance(t_s: float, sigma_v0_mps: float, noise_density: float,
                      bias_sigma_mps2: float) -> float:
    """sigma_p^2 = (sigma_v0 T)^2 + N^2 T^3 / 3 + (b_sigma T^2 / 2)^2, m^2; T < 0 counts as 0."""
    t = max(t_s, 0.0)
    vt = sigma_v0_mps * t
    bt = 0.5 * bias_sigma_mps2 * t * t
    return vt * vt + noise_density * noise_density * t * t * t / 3.0 + bt * bt
