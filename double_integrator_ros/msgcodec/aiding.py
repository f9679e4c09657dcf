"""Bulk decoders of the aiding messages: GNSS fix and velocity, barometer.

``sensor_msgs/msg/NavSatFix`` (:class:`NavSatFixBatch`),
``geometry_msgs/msg/TwistWithCovarianceStamped`` (:class:`TwistBatch`) and
``sensor_msgs/msg/FluidPressure`` (:class:`FluidPressureBatch`); odometry and
``PoseWithCovarianceStamped`` come as :class:`~.truth.PoseBatch` (:mod:`.truth`).  The
one-message forms are in :mod:`.single`; both have the same field names, which are the ones
:mod:`double_integrator_ros.core.aiding.sources` reads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bulk import Messages, bulk_decode
from .cdr import (
    FLUID_PRESSURE_DOUBLES,
    FLUID_PRESSURE_TYPE,
    NAVSATFIX_DOUBLES,
    NAVSATFIX_HEAD,
    NAVSATFIX_TAIL,
    NAVSATFIX_TYPE,
    TWIST_COV_DOUBLES,
    TWIST_COV_STAMPED_TYPE,
)


@dataclass(frozen=True, eq=False)
class NavSatFixBatch:
    """Samples of ``sensor_msgs/msg/NavSatFix`` (index = message order).

    ``position_covariance`` is row-major ENU (m^2) as NavSatFix defines it, meaningful when
    ``position_covariance_type`` > 0 (0 = unknown).
    """

    stamp_ns: np.ndarray                 # (N,) int64 ns
    status: np.ndarray                   # (N,) int8: -1 no fix, 0 fix, 1 SBAS, 2 GBAS
    service: np.ndarray                  # (N,) uint16 bits: GPS 1, GLONASS 2, COMPASS 4, ...
    latitude_deg: np.ndarray             # (N,)
    longitude_deg: np.ndarray            # (N,)
    altitude_m: np.ndarray               # (N,) above the WGS-84 ellipsoid
    position_covariance: np.ndarray      # (N, 9) m^2, ENU, row-major
    position_covariance_type: np.ndarray  # (N,) uint8: 0 unknown, 1 approx, 2 diag, 3 known
    frame_id: str
    frame_ids: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])


@dataclass(frozen=True, eq=False)
class TwistBatch:
    """Samples of ``geometry_msgs/msg/TwistWithCovarianceStamped`` (in ``frame_id``)."""

    stamp_ns: np.ndarray                 # (N,) int64 ns
    linear_velocity_mps: np.ndarray      # (N, 3) m/s
    angular_velocity_rad_s: np.ndarray   # (N, 3) rad/s
    twist_covariance: np.ndarray         # (N, 36) row-major (vx vy vz wx wy wz)
    frame_id: str
    frame_ids: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])


@dataclass(frozen=True, eq=False)
class FluidPressureBatch:
    """Samples of ``sensor_msgs/msg/FluidPressure`` (variance 0 = unknown)."""

    stamp_ns: np.ndarray                 # (N,) int64 ns
    fluid_pressure_pa: np.ndarray        # (N,) Pa
    variance_pa2: np.ndarray             # (N,) Pa^2
    frame_id: str
    frame_ids: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])


def decode_navsatfix_many(bufs: Messages) -> NavSatFixBatch:
    """Decode many CDR ``sensor_msgs/msg/NavSatFix`` (InputError if one is malformed)."""
    fields = {'lat': (0, 1), 'lon': (1, 1), 'alt': (2, 1), 'cov': (3, 9)}
    b = bulk_decode(bufs, NAVSATFIX_TYPE, NAVSATFIX_DOUBLES, fields,
                    small=(NAVSATFIX_HEAD, NAVSATFIX_TAIL))
    v = b.values
    return NavSatFixBatch(b.stamp_ns, v['status'], v['service'], v['lat'], v['lon'], v['alt'],
                          v['cov'], v['position_covariance_type'], b.first_frame, b.frame_ids)


def decode_twist_cov_stamped_many(bufs: Messages) -> TwistBatch:
    """Decode many CDR ``geometry_msgs/msg/TwistWithCovarianceStamped``."""
    fields = {'v': (0, 3), 'w': (3, 3), 'cov': (6, 36)}
    b = bulk_decode(bufs, TWIST_COV_STAMPED_TYPE, TWIST_COV_DOUBLES, fields)
    v = b.values
    return TwistBatch(b.stamp_ns, v['v'], v['w'], v['cov'], b.first_frame, b.frame_ids)


def decode_fluid_pressure_many(bufs: Messages) -> FluidPressureBatch:
    """Decode many CDR ``sensor_msgs/msg/FluidPressure``."""
    b = bulk_decode(bufs, FLUID_PRESSURE_TYPE, FLUID_PRESSURE_DOUBLES,
                    {'p': (0, 1), 'var': (1, 1)})
    return FluidPressureBatch(b.stamp_ns, b.values['p'], b.values['var'], b.first_frame,
                              b.frame_ids)
