"""Geodesy of the aiding inputs: WGS-84 local tangent plane, ENU/NED, pressure altitude.

* :class:`LocalTangentPlane`: geodetic latitude, longitude, ellipsoidal height -> local
  East-North-Up or North-East-Down (REP-103) about a datum, exact on the WGS-84 ellipsoid
  (pymap3d: geodetic -> ECEF -> ENU), vectorised;
* :func:`enu_to_world`, :func:`enu_variance_to_world`: the axis swap ENU -> NED
  (x = North, y = East, z = -Up) of vectors and of per-axis variances;
* :func:`pressure_altitude_m`, :func:`pressure_altitude_slope_m_per_pa`: the ICAO standard
  atmosphere's height of a static pressure, h = 44330.77 (1 - (p / 101325)^0.190263) m.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pymap3d

from ..errors import ConfigError, InputError
from ..frames import WORLD_FRAMES

__all__ = ['ISA_P0_PA', 'WGS84', 'LocalTangentPlane', 'enu_to_world', 'enu_variance_to_world',
           'pressure_altitude_m', 'pressure_altitude_slope_m_per_pa']

#: The WGS-84 ellipsoid (GNSS heights are above it, not above mean sea level).
WGS84 = pymap3d.Ellipsoid.from_name('wgs84')
#: ICAO standard atmosphere: sea-level pressure (Pa), T0 / L (m) and R L / g (1).
ISA_P0_PA = 101325.0
_ISA_H_M = 44330.77
_ISA_EXP = 0.190263
#: ENU -> NED: x_ned = y_enu (North), y_ned = x_enu (East), z_ned = -z_enu (Down).
_NED_AXES = [1, 0, 2]
_NED_SIGN = np.array([1.0, 1.0, -1.0])


def _check_frame(world_frame: str) -> None:
    if world_frame not in WORLD_FRAMES:
        msg = f'world_frame must be one of {", ".join(WORLD_FRAMES)}, got {world_frame!r}'
        raise ConfigError(msg)


def enu_to_world(v_enu: npt.ArrayLike, world_frame: str) -> np.ndarray:
    """``(N, 3)`` East-North-Up vectors in the world frame (``enu`` as is, ``ned`` swapped)."""
    _check_frame(world_frame)
    v = np.asarray(v_enu, dtype=np.float64).reshape(-1, 3)
    return v.copy() if world_frame == 'enu' else v[:, _NED_AXES] * _NED_SIGN


def enu_variance_to_world(var_enu: npt.ArrayLike, world_frame: str) -> np.ndarray:
    """``(N, 3)`` per-axis variances (or sigmas) of ENU axes on the world frame's axes."""
    _check_frame(world_frame)
    v = np.asarray(var_enu, dtype=np.float64).reshape(-1, 3)
    return v.copy() if world_frame == 'enu' else v[:, _NED_AXES]


class LocalTangentPlane:
    """The local tangent plane of the WGS-84 ellipsoid at a datum, ENU or NED axes.

    Parameters
    ----------
    latitude_deg, longitude_deg
        Geodetic latitude in [-90, 90] and longitude in [-180, 180] of the datum, deg.
    altitude_m
        Ellipsoidal height of the datum, m (NavSatFix altitude is above the ellipsoid).
    world_frame
        ``'enu'`` (x East, y North, z Up) or ``'ned'`` (x North, y East, z Down).

    Raises
    ------
    ConfigError
        A datum value out of range or not finite, or an unknown world frame.
    """

    def __init__(self, latitude_deg: float, longitude_deg: float, altitude_m: float,
                 world_frame: str = 'enu') -> None:
        _check_frame(world_frame)
        datum = (float(latitude_deg), float(longitude_deg), float(altitude_m))
        lat, lon, alt = datum
        if not (all(map(math.isfinite, datum)) and abs(lat) <= 90.0 and abs(lon) <= 180.0
                and -1e4 <= alt <= 1e6):
            msg = (f'GNSS datum must be finite [latitude in [-90, 90] deg, longitude in '
                   f'[-180, 180] deg, altitude in [-1e4, 1e6] m], got {list(datum)!r}')
            raise ConfigError(msg)
        self.datum = datum
        self.world_frame = world_frame

    def __repr__(self) -> str:
        return f'LocalTangentPlane({self.datum!r}, world_frame={self.world_frame!r})'

    def to_world(self, latitude_deg: npt.ArrayLike, longitude_deg: npt.ArrayLike,
                 altitude_m: npt.ArrayLike) -> np.ndarray:
        """``(N, 3)`` positions (m) in the plane's world frame of N geodetic points.

        Raises
        ------
        InputError
            The three arrays do not have one shape.
        """
        lat, lon, alt = (np.atleast_1d(np.asarray(a, dtype=np.float64))
                         for a in (latitude_deg, longitude_deg, altitude_m))
        if not lat.shape == lon.shape == alt.shape or lat.ndim != 1:
            msg = (f'latitude, longitude and altitude must be 1-D of one length, got shapes '
                   f'{lat.shape}, {lon.shape}, {alt.shape}')
            raise InputError(msg)
        e, n, u = pymap3d.geodetic2enu(lat, lon, alt, *self.datum, ell=WGS84, deg=True)
        enu = np.stack([np.asarray(e), np.asarray(n), np.asarray(u)], axis=-1).reshape(-1, 3)
        return enu_to_world(enu, self.world_frame)


def pressure_altitude_m(pressure_pa: npt.ArrayLike) -> np.ndarray:
    """ICAO standard-atmosphere height (m) of static pressures (Pa), 0 at 101325 Pa."""
    p = np.asarray(pressure_pa, dtype=np.float64)
    return _ISA_H_M * (1.0 - (p / ISA_P0_PA) ** _ISA_EXP)


def pressure_altitude_slope_m_per_pa(pressure_pa: npt.ArrayLike) -> np.ndarray:
    """dh/dp (m/Pa, negative) of :func:`pressure_altitude_m`: ~-0.083 m/Pa at sea level."""
    p = np.asarray(pressure_pa, dtype=np.float64)
    return -_ISA_H_M * _ISA_EXP / ISA_P0_PA * (p / ISA_P0_PA) ** (_ISA_EXP - 1.0)
