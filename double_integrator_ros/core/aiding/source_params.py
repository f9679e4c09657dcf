"""The parameters of each aiding source (frozen, validated): sigmas, delay, axes, datum.

The node's parameter table (``settings/aiding.py``) builds them; the converters of
:mod:`.sources` take them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .geodesy import LocalTangentPlane
from .measurements import UNMEASURED_SIGMA

__all__ = ['AXES', 'MAX_DELAY_S', 'ODOMETRY_USES', 'BaroParams', 'GnssFixParams',
           'GnssVelocityParams', 'OdometryParams', 'PoseParams', 'axes_mask']

#: The ``*_axes`` choices: which world (or, for body velocity, body) axes a source measures.
AXES: tuple[str, ...] = ('xyz', 'xy', 'z', 'x', 'y', 'xz', 'yz')
#: ``OdometryParams.use``: position rows, body-velocity rows, or both.
ODOMETRY_USES: tuple[str, ...] = ('position', 'velocity', 'both')
#: Longest accepted source delay, s (``AidingConfig.history_s`` is at most 10 s too).
MAX_DELAY_S = 10.0


def axes_mask(axes: str) -> np.ndarray:
    """``(3,)`` bool: the axes named in ``axes`` (one of :data:`AXES`)."""
    if axes not in AXES:
        msg = f'axes must be one of {", ".join(AXES)}, got {axes!r}'
        raise ConfigError(msg)
    return np.array([c in axes for c in 'xyz'])


def _check(owner: str, sigmas: dict[str, float], delay_s: float, axes: str | None) -> None:
    """Range checks of a source's parameters (ConfigError naming field and value)."""
    for name, v in sigmas.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                0.0 < v < UNMEASURED_SIGMA):
            msg = f'{owner}.{name} must be in (0, {UNMEASURED_SIGMA:g}), got {v!r}'
            raise ConfigError(msg)
    if isinstance(delay_s, bool) or not isinstance(delay_s, (int, float)) or not (
            0.0 <= delay_s <= MAX_DELAY_S):
        msg = f'{owner}.delay_s must be in [0, {MAX_DELAY_S:g}] s, got {delay_s!r}'
        raise ConfigError(msg)
    if axes is not None and axes not in AXES:
        msg = f'{owner}.axes must be one of {", ".join(AXES)}, got {axes!r}'
        raise ConfigError(msg)


@dataclass(frozen=True)
class GnssFixParams:
    """GNSS fix: fallback sigmas (m), delay (s), axes, datum [lat deg, lon deg, alt m] or None.

    ``datum`` None: the first good fix of the run (or a datum the caller gives, e.g. a bag's).
    """

    sigma_h_m: float = 1.5
    sigma_v_m: float = 3.0
    delay_s: float = 0.0
    axes: str = 'xyz'
    datum: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        """Range checks; the datum through :class:`LocalTangentPlane`."""
        _check('GnssFixParams', {'sigma_h_m': self.sigma_h_m, 'sigma_v_m': self.sigma_v_m},
               self.delay_s, self.axes)
        if self.datum is not None:
            if len(self.datum) != 3:
                msg = f'GnssFixParams.datum must be [lat, lon, alt] or None, got {self.datum!r}'
                raise ConfigError(msg)
            object.__setattr__(self, 'datum', LocalTangentPlane(*self.datum).datum)


@dataclass(frozen=True)
class GnssVelocityParams:
    """GNSS velocity: sigma where the covariance is zero (m/s), delay (s), axes."""

    sigma_mps: float = 0.2
    delay_s: float = 0.0
    axes: str = 'xyz'

    def __post_init__(self) -> None:
        """Range checks."""
        _check('GnssVelocityParams', {'sigma_mps': self.sigma_mps}, self.delay_s, self.axes)


@dataclass(frozen=True)
class BaroParams:
    """Barometer: height sigma where the variance is zero (m), delay (s)."""

    sigma_m: float = 0.5
    delay_s: float = 0.0

    def __post_init__(self) -> None:
        """Range checks."""
        _check('BaroParams', {'sigma_m': self.sigma_m}, self.delay_s, None)


@dataclass(frozen=True)
class OdometryParams:
    """Odometry: which rows (``use``), fallback sigmas (m, m/s), delay (s), axes."""

    use: str = 'velocity'
    sigma_position_m: float = 0.5
    sigma_velocity_mps: float = 0.1
    delay_s: float = 0.0
    axes: str = 'xyz'

    def __post_init__(self) -> None:
        """Range checks."""
        if self.use not in ODOMETRY_USES:
            msg = f'OdometryParams.use must be one of {", ".join(ODOMETRY_USES)}, got {self.use!r}'
            raise ConfigError(msg)
        _check('OdometryParams', {'sigma_position_m': self.sigma_position_m,
                                  'sigma_velocity_mps': self.sigma_velocity_mps},
               self.delay_s, self.axes)


@dataclass(frozen=True)
class PoseParams:
    """Pose (PoseWithCovarianceStamped): fallback position sigma (m), delay (s), axes."""

    sigma_m: float = 0.1
    delay_s: float = 0.0
    axes: str = 'xyz'

    def __post_init__(self) -> None:
        """Range checks."""
        _check('PoseParams', {'sigma_m': self.sigma_m}, self.delay_s, self.axes)
