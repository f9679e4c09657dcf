"""The aided observer's configuration (ROS-free, validated here).

The gains come from one crossover time constant per channel (horizontal x/y, vertical z):
the error dynamics of position, velocity and bias get a triple pole at -1/T, as
ArduPilot's third-order complementary filter (AP_InertialNav) did; :mod:`.gains` derives
the paper's k1, k2 (and the bias and position-injection gains) from T, epsilon and k3.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from ..errors import ConfigError
from ..params import Range, check_fields

__all__ = ['AIDING_RANGES', 'AidingConfig']

#: (lo, hi) of every real field; lo is excluded except for the fields where 0 means off.
_RANGES = {
    'time_constant_h_s': (0.05, 1000.0), 'time_constant_v_s': (0.05, 1000.0),
    'bias_time_constant_s': (0.05, 1e5), 'gate_sigma': (1.0, 1e6),
    'reset_after_s': (0.0, 1e6), 'timeout_s': (0.01, 1e6),
    'valid_position_sigma_m': (1e-3, 1e9), 'moving_speed_mps': (0.0, 1e3),
    'moving_hold_s': (0.0, 1e3), 'zupt_sigma_mps': (1e-6, 10.0),
    'zupt_period_s': (1e-3, 10.0), 'accel_noise_density': (0.0, 10.0),
    'bias_random_walk': (0.0, 10.0), 'bias_sigma_initial_mps2': (0.0, 100.0),
    'max_bias_mps2': (0.0, 100.0), 'history_s': (0.0, 10.0),
    'heading_speed_mps': (0.0, 1e3), 'heading_time_constant_s': (0.01, 1e6)}
#: The fields whose lower bound is accepted (0 means off).
_CLOSED = frozenset({'reset_after_s', 'moving_speed_mps', 'moving_hold_s',
                     'accel_noise_density', 'bias_random_walk', 'bias_sigma_initial_mps2',
                     'max_bias_mps2', 'history_s', 'heading_speed_mps'})
#: The accepted range of every real field but ``alpha`` (the parameter table's bounds too).
AIDING_RANGES: Mapping[str, Range] = MappingProxyType(
    {name: Range(lo, hi, name in _CLOSED) for name, (lo, hi) in _RANGES.items()})


@dataclass(frozen=True)
class AidingConfig:
    """How the observer pulls the integrator towards the references.

    Attributes
    ----------
    time_constant_h_s, time_constant_v_s
        Crossover time constant T of the horizontal (x, y) and vertical (z) channels, s:
        the reference path and the IMU path cross at about 3/(2 pi T) Hz (3.06/T rad/s
        for the triple pole; docs/aiding_frequency.md): below it the estimate follows the
        reference, above it the IMU.
    bias_time_constant_s
        Time constant of the accelerometer-bias state, s (slower than the crossover: the
        bias must not absorb short unmodelled accelerations an outage would integrate).
    alpha
        Exponent of the innovation power law (eq. 3 with alpha3 = ``alpha``: the position
        term uses alpha1 = alpha/(3 - 2 alpha), the velocity term alpha2 = alpha/(2 -
        alpha), on the innovation normalised by its sigma). 1: the linear observer; < 1
        pulls harder on small and softer on large innovations (a soft outlier rejection).
    gate_sigma
        Innovation gate in sigmas (chi-square with the row's measured axes as degrees of
        freedom, at the two-sided probability of ``gate_sigma`` for one axis).
    reset_after_s
        A source whose rows have all been rejected for this long (and that still gives
        rows) resets the state of its axes to its measurement (glitch recovery).
    timeout_s
        A source without an accepted row for this long stops pulling (an outage); the
        observer continues on the IMU with the bias learned while aided.
    valid_position_sigma_m
        The estimate is valid (aided) while the horizontal position sigma stays below this.
    moving_speed_mps
        A velocity reference faster than this vetoes the stillness detector's
        zero-velocity updates for ``moving_hold_s``.
    moving_hold_s
        How long a velocity row above ``moving_speed_mps`` vetoes stillness, s.
    zupt_sigma_mps
        Velocity sigma of the zero-velocity pseudo-measurement while still, m/s.
    zupt_period_s
        Interval of those pseudo-measurements while still, s.
    accel_noise_density, bias_random_walk
        The covariance model: white acceleration noise (m/s^2/sqrt(Hz)) and the world-frame
        bias random walk (m/s^2/sqrt(s)).
    bias_sigma_initial_mps2
        Initial sigma of the bias state, m/s^2.
    max_bias_mps2
        The bias state is clamped to this magnitude per axis, m/s^2.
    history_s
        How far back a late measurement can still be fused at its stamp, s.
    heading_speed_mps
        Without an absolute heading (an estimated attitude), the yaw is aligned to the GNSS
        course over ground once the horizontal speed exceeds this, m/s.
    heading_time_constant_s
        Time constant of the course-over-ground heading correction, s.
    """

    time_constant_h_s: float = 2.5
    time_constant_v_s: float = 2.5
    bias_time_constant_s: float = 10.0
    alpha: float = 1.0
    gate_sigma: float = 5.0
    reset_after_s: float = 3.0
    timeout_s: float = 1.0
    valid_position_sigma_m: float = 10.0
    moving_speed_mps: float = 0.5
    moving_hold_s: float = 1.0
    zupt_sigma_mps: float = 0.02
    zupt_period_s: float = 0.1
    accel_noise_density: float = 0.01
    bias_random_walk: float = 0.03
    bias_sigma_initial_mps2: float = 0.2
    max_bias_mps2: float = 2.0
    history_s: float = 1.0
    heading_speed_mps: float = 3.0
    heading_time_constant_s: float = 5.0

    def __post_init__(self) -> None:
        """Range checks (ConfigError naming the field and the value)."""
        check_fields(self, AIDING_RANGES)
        a = self.alpha
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not (
                math.isfinite(a) and 0.0 < a <= 1.0):
            msg = f'aiding alpha must be in (0, 1], got {a!r}'
            raise ConfigError(msg)
