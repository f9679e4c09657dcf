"""Velocity and position error covariance since the last zero-velocity update (issue 12).

Per axis (the same on every axis), with tau the time since the last zero-velocity update,
calibration or restart, the error of the integrated accelerometer is modelled as

    sigma_a^2      = b_sigma^2 + (g delta)^2                                  (m/s^2)^2
    sigma_v^2(tau) = sigma_v0^2 + N^2 tau + (sigma_a tau)^2 + (kappa |dv|)^2     (m/s)^2
    sigma_p^2(T)   = (sigma_v0 T)^2 + N^2 T^3 / 3 + (sigma_a T^2 / 2)^2 + (kappa |dp|)^2  m^2

* ``N`` the accelerometer white-noise density ((m/s^2)/sqrt(Hz)): a velocity random walk;
* ``b_sigma`` the accelerometer bias standard deviation (m/s^2), before any accepted bias
  estimate and after one (the calibrated value);
* ``delta`` the attitude (tilt) error (rad): a tilt error of delta turns g into an
  acceleration error of g delta, constant while the attitude error is (what the bias
  calibration absorbs at one attitude and loses when the platform turns), on flights the
  dominant term;
* ``kappa`` the dynamic error (dimensionless): a scale-factor error s or an axis
  misalignment / attitude error m (rad) turns a velocity change dv into an error s dv or
  m x dv, so the error is a fraction of the motion: ``dv`` = integral of a_world dt since
  the update (the velocity change of plain integration, m/s; vibration averages out of it),
  ``dp`` = integral of ``dv`` dt (m);
* ``sigma_v0`` the velocity standard deviation at the reference: ``velocity_sigma_zupt``
  after a zero-velocity update, ``velocity_sigma_initial`` at a start or restart (the
  initial velocity is a guess: the node may start on a moving platform).

(The terms are independent; their variances add.)  ``T`` is the time over which the
position has been integrated from a known point: the position variance is that of the
displacement since the last update (T = tau) plus the accumulated variance of the earlier
segments (a zero-velocity update does not observe the position).  The defaults and the
consistency they give on the bags (fraction of errors inside 2 sigma) are in docs/node.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np
import numpy.typing as npt

from ..params import Range, check_fields

_JIT = {'cache': True, 'nogil': True, 'error_model': 'numpy'}


#: Accepted ranges [0, hi] of the parameters.
NOISE_RANGES: dict[str, Range] = {'accel_noise_density_mps2_per_sqrt_hz': Range(0.0, 10.0, True),
                                  'bias_sigma_mps2': Range(0.0, 100.0, True),
                                  'velocity_sigma_at_zupt_mps': Range(0.0, 100.0, True),
                                  'velocity_sigma_initial_mps': Range(0.0, 1000.0, True),
                                  'tilt_sigma_rad': Range(0.0, math.pi, True),
                                  'dynamic_error_fraction': Range(0.0, 10.0, True)}


@dataclass(frozen=True)
class NoiseModelParams:
    """Parameters of the error model (per axis, the same on every axis; module doc)."""

    accel_noise_density_mps2_per_sqrt_hz: float = 0.01
    bias_sigma_mps2: float = 0.2
    velocity_sigma_at_zupt_mps: float = 0.02
    velocity_sigma_initial_mps: float = 3.0
    tilt_sigma_rad: float = 0.035
    dynamic_error_fraction: float = 0.1

    def __post_init__(self) -> None:
        check_fields(self, NOISE_RANGES)

    def accel_sigma(self, gravity_mps2: float, bias_sigma_mps2: float | None = None) -> float:
        """sigma_a = sqrt(b_sigma^2 + (g delta)^2), m/s^2 (``bias_sigma_mps2``: another b)."""
        b = self.bias_sigma_mps2 if bias_sigma_mps2 is None else bias_sigma_mps2
        return math.hypot(b, gravity_mps2 * self.tilt_sigma_rad)

    def velocity_variance(self, tau_s: float, gravity_mps2: float,
                          accel_integral_mps: float = 0.0, *, initial: bool = False) -> float:
        """sigma_v^2 (m/s)^2 at ``tau_s`` after the last update (``initial``: a start).

        ``accel_integral_mps`` is |dv|, the velocity change since the update.
        """
        sv0 = self.velocity_sigma_initial_mps if initial else self.velocity_sigma_at_zupt_mps
        return velocity_variance(tau_s, sv0, self.accel_noise_density_mps2_per_sqrt_hz,
                                 self.accel_sigma(gravity_mps2),
                                 self.dynamic_error_fraction * accel_integral_mps)

    def position_variance(self, t_s: float, gravity_mps2: float,
                          accel_double_integral_m: float = 0.0, *,
                          initial: bool = False) -> float:
        """sigma_p^2 (m^2) of a position integrated for ``t_s`` from a known point (|dp|)."""
        sv0 = self.velocity_sigma_initial_mps if initial else self.velocity_sigma_at_zupt_mps
        return position_variance(t_s, sv0, self.accel_noise_density_mps2_per_sqrt_hz,
                                 self.accel_sigma(gravity_mps2),
                                 self.dynamic_error_fraction * accel_double_integral_m)


@nb.njit(**_JIT)
def velocity_variance(tau_s: float, sigma_v0_mps: float, noise_density: float,
                      accel_sigma_mps2: float, dynamic_mps: float) -> float:
    """sigma_v^2 = sigma_v0^2 + N^2 tau + (sigma_a tau)^2 + (kappa |dv|)^2, (m/s)^2.

    ``dynamic_mps`` is kappa |dv|; tau < 0 counts as 0.
    """
    tau = max(tau_s, 0.0)
    bt = accel_sigma_mps2 * tau
    return (sigma_v0_mps * sigma_v0_mps + noise_density * noise_density * tau + bt * bt
            + dynamic_mps * dynamic_mps)


@nb.njit(**_JIT)
def position_variance(t_s: float, sigma_v0_mps: float, noise_density: float,
                      accel_sigma_mps2: float, dynamic_m: float) -> float:
    """sigma_p^2 = (sigma_v0 T)^2 + N^2 T^3 / 3 + (sigma_a T^2 / 2)^2 + (kappa |dp|)^2, m^2.

    ``dynamic_m`` is kappa |dp|; T < 0 counts as 0.
    """
    t = max(t_s, 0.0)
    vt = sigma_v0_mps * t
    bt = 0.5 * accel_sigma_mps2 * t * t
    return vt * vt + noise_density * noise_density * t * t * t / 3.0 + bt * bt \
        + dynamic_m * dynamic_m


#: An unknown variance in the odometry covariance (the node's convention, as REP-145's -1).
UNKNOWN_VARIANCE = -1.0


def orientation_covariance(message_cov9: npt.ArrayLike, used_message: npt.ArrayLike,
                           tilt_sigma_rad: float) -> npt.NDArray[np.float64]:
    """The (N, 9) row-major rotation block of the published pose covariance (rad^2).

    * The message's orientation was used: its ``orientation_covariance`` as it is
      (``sensor_msgs/Imu``: rotation about the fixed x, y, z axes), except an all-zero one,
      which ``sensor_msgs/Imu`` defines as "covariance unknown", and one with NaN or Inf:
      -1 on the diagonal.
    * The orientation was estimated (imufusion AHRS, no covariance of its own): roll and
      pitch (rotation about x, y) ``tilt_sigma_rad^2``, the tilt error the acceleration
      error model assumes; heading -1 (unknown: without a magnetometer it starts at 0 and
      drifts with the gyroscope).

    Off-diagonal entries are 0 except in a passed-through message covariance.
    """
    cov = np.asarray(message_cov9, dtype=np.float64).reshape(-1, 9)
    used = np.broadcast_to(np.asarray(used_message, dtype=np.bool_), cov.shape[:1])
    out = np.zeros_like(cov)
    # all zero: "unknown" (sensor_msgs/Imu); NaN / Inf: not a covariance, also unknown
    unknown = ~np.any(cov != 0.0, axis=1) | ~np.all(np.isfinite(cov), axis=1)
    out[used & ~unknown] = cov[used & ~unknown]
    tilt = tilt_sigma_rad * tilt_sigma_rad
    for k in (0, 4, 8):                  # the diagonal of the 3 x 3 block
        out[used & unknown, k] = UNKNOWN_VARIANCE
    est = ~used
    out[est, 0] = tilt
    out[est, 4] = tilt
    out[est, 8] = UNKNOWN_VARIANCE
    return out
