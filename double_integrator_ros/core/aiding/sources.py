"""Aiding messages -> :class:`~.measurements.Measurements` rows (ROS-free, node and replay).

One converter per source; each takes one decoded message or a batch of them (any object
with the fields named below: the ``msgcodec`` message tuples and batches have exactly these
names), so the live node and the replay convert with the same code and get the same rows.

=================  ===========================  ==========================================
source             message fields read          rows
=================  ===========================  ==========================================
GNSS fix           stamp_ns, status,            POSITION in the world frame about the datum
                   latitude_deg, longitude_deg, (status < 0: dropped); sigma from the ENU
                   altitude_m,                  ``position_covariance`` diagonal when
                   position_covariance,         ``position_covariance_type`` > 0, else the
                   position_covariance_type     parameters (sigma_h, sigma_h, sigma_v)
GNSS velocity      stamp_ns,                    VELOCITY (ENU -> world); sigma from the
                   linear_velocity_mps,         covariance diagonal, a zero variance -> the
                   twist_covariance             parameter
barometer          stamp_ns, fluid_pressure_pa, POSITION z only: standard-atmosphere height
                   variance_pa2                 above the first sample; sigma |dh/dp| sqrt(var)
                                                or the parameter (variance 0)
odometry           stamp_ns, position_m,        POSITION (world = the odometry's frame) and/or
                   pose_covariance,             VELOCITY_BODY (child frame), per ``use``
                   linear_velocity_mps,
                   twist_covariance
pose               stamp_ns, position_m,        POSITION (world = the pose's frame)
                   pose_covariance
=================  ===========================  ==========================================

Per-axis variance rule of every covariance: a finite variance > 0 gives sigma = sqrt(var)
(>= :data:`~.measurements.UNMEASURED_SIGMA` ** 2: not measured), 0 means unknown and takes
the source's parameter sigma, a negative or NaN variance leaves the axis unmeasured.  The
``axes`` parameter then keeps only the listed axes.  Off-diagonal terms are not used (the
observer fuses axis by axis).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..frames import WORLD_FRAMES
from .geodesy import (
    LocalTangentPlane,
    enu_to_world,
    enu_variance_to_world,
    pressure_altitude_m,
    pressure_altitude_slope_m_per_pa,
)
from .measurements import UNMEASURED_SIGMA, Kind, Measurements, SourceId
from .source_params import (
    AXES,
    MAX_DELAY_S,
    ODOMETRY_USES,
    BaroParams,
    GnssFixParams,
    GnssVelocityParams,
    OdometryParams,
    PoseParams,
    axes_mask,
)

__all__ = ['AXES', 'MAX_DELAY_S', 'ODOMETRY_USES', 'BaroConverter', 'BaroParams', 'Converted',
           'GnssFixConverter', 'GnssFixParams', 'GnssVelocityConverter', 'GnssVelocityParams',
           'OdometryConverter', 'OdometryParams', 'PoseConverter', 'PoseParams',
           'SOURCE_NAMES', 'SourceBatches', 'SourceConverters', 'axes_mask']

_DIAG3 = [0, 4, 8]          # diagonal of a row-major 3x3
_DIAG6_LIN = [0, 7, 14]     # first three diagonal entries of a row-major 6x6


class Converted(NamedTuple):
    """The rows of one conversion and which input messages gave at least one of them."""

    rows: Measurements
    used: np.ndarray                   # (N,) bool per input message

    @property
    def dropped(self) -> int:
        """Input messages that gave no row (no fix, not finite, nothing measured)."""
        return int((~self.used).sum())


def _sigmas(var: np.ndarray, default: npt.ArrayLike) -> np.ndarray:
    """The per-axis variance rule of the module docstring: ``(N, 3)`` sigmas."""
    with np.errstate(invalid='ignore'):
        sig = np.where(var > 0.0, np.sqrt(np.where(var > 0.0, var, 1.0)), np.nan)
    return np.where(var == 0.0, np.broadcast_to(default, var.shape), sig)


def _rows(n: int, fields: object, name: str, width: int) -> np.ndarray:
    """``(n, width)`` float64 of one message field (a message's tuple or a batch's array)."""
    value = getattr(fields, name)
    if value is None:       # a batch type without this covariance: unknown (zeros)
        return np.zeros((n, width))
    return np.asarray(value, dtype=np.float64).reshape(n, width)


def _stamps(msg: object) -> np.ndarray:
    return np.atleast_1d(np.asarray(msg.stamp_ns, dtype=np.int64))   # type: ignore[attr-defined]


def _finish(stamp: np.ndarray, used: np.ndarray, source: SourceId, kind: Kind,
            value: np.ndarray, sigma: np.ndarray, mask: np.ndarray, delay_s: float
            ) -> tuple[Measurements, np.ndarray]:
    """Rows of the ``used`` messages with the axes mask; messages with no measured axis go."""
    sigma = np.where(mask, sigma, np.nan)
    ok = used & (np.isfinite(value) & np.isfinite(sigma) & (sigma < UNMEASURED_SIGMA)).any(1)
    return (Measurements.rows(stamp[ok], source, kind, value[ok], sigma[ok], delay_s), ok)


class GnssFixSource(Protocol):
    """What :meth:`GnssFixConverter.convert` reads (``msgcodec`` NavSatFixMsg / Batch)."""

    @property
    def stamp_ns(self) -> npt.ArrayLike: ...  # noqa: D102
    @property
    def status(self) -> npt.ArrayLike: ...  # noqa: D102
    @property
    def latitude_deg(self) -> npt.ArrayLike: ...  # noqa: D102
    @property
    def longitude_deg(self) -> npt.ArrayLike: ...  # noqa: D102
    @property
    def altitude_m(self) -> npt.ArrayLike: ...  # noqa: D102
    @property
    def position_covariance(self) -> npt.ArrayLike: ...  # noqa: D102
    @property
    def position_covariance_type(self) -> npt.ArrayLike: ...  # noqa: D102


class GnssFixConverter:
    """NavSatFix -> world-frame POSITION rows about a datum that it keeps for the run.

    Parameters
    ----------
    params
        Sigmas, delay, axes and the configured datum.
    world_frame
        ``'enu'`` or ``'ned'`` (the pipeline's).
    datum
        Used when ``params.datum`` is None (e.g. the bag's ``gnss_datum_*`` custom data);
        with neither, the first good fix becomes the datum (its position is 0).
    """

    source = SourceId.GNSS

    def __init__(self, params: GnssFixParams, world_frame: str = 'enu',
                 datum: tuple[float, float, float] | None = None) -> None:
        if world_frame not in WORLD_FRAMES:
            msg = f'world_frame must be one of {", ".join(WORLD_FRAMES)}, got {world_frame!r}'
            raise ConfigError(msg)
        self.params = params
        self.world_frame = world_frame
        d = params.datum if params.datum is not None else datum
        self._plane = None if d is None else LocalTangentPlane(*d, world_frame)
        self._sigma_enu = np.array([params.sigma_h_m, params.sigma_h_m, params.sigma_v_m])
        self._mask = axes_mask(params.axes)

    @property
    def plane(self) -> LocalTangentPlane | None:
        """The local tangent plane in use; None until a datum is known."""
        return self._plane

    @property
    def datum(self) -> tuple[float, float, float] | None:
        """(latitude deg, longitude deg, ellipsoidal altitude m), or None before the first fix."""
        return None if self._plane is None else self._plane.datum

    def convert(self, fix: GnssFixSource) -> Converted:
        """Rows of one NavSatFix or a batch; a first good fix sets the datum if none is set."""
        st = _stamps(fix)
        n = st.shape[0]
        status = np.asarray(fix.status).reshape(n)
        lat, lon, alt = (np.asarray(a, dtype=np.float64).reshape(n) for a in (
            fix.latitude_deg, fix.longitude_deg, fix.altitude_m))
        good = ((status >= 0) & np.isfinite(lat) & np.isfinite(lon) & np.isfinite(alt)
                & (np.abs(lat) <= 90.0) & (np.abs(lon) <= 180.0))
        if not good.any():
            return Converted(Measurements.empty(), good)
        if self._plane is None:
            k = int(np.argmax(good))
            self._plane = LocalTangentPlane(lat[k], lon[k], alt[k], self.world_frame)
        pos = np.full((n, 3), np.nan)
        pos[good] = self._plane.to_world(lat[good], lon[good], alt[good])
        var = _rows(n, fix, 'position_covariance', 9)[:, _DIAG3]
        known = np.asarray(fix.position_covariance_type).reshape(n) > 0
        sig_enu = _sigmas(np.where(known[:, None], var, 0.0), self._sigma_enu)
        sigma = enu_variance_to_world(sig_enu, self.world_frame)
        rows, used = _finish(st, good, self.source, Kind.POSITION, pos, sigma, self._mask,
                             self.params.delay_s)
        return Converted(rows, used)


class TwistSource(Protocol):
    """What :class:`GnssVelocityConverter` reads (``msgcodec`` TwistCovMsg / TwistBatch)."""

    @property
    def stamp_ns(self) -> npt.ArrayLike: ...  # noqa: D102
    @property
    def linear_velocity_mps(self) -> npt.ArrayLike: ...  # noqa: D102
    @property
    def twist_covariance(self) -> npt.ArrayLike | None: ...  # noqa: D102


class GnssVelocityConverter:
    """TwistWithCovarianceStamped (local ENU, ``frame_id: enu``) -> world VELOCITY rows."""

    source = SourceId.GNSS_VELOCITY

    def __init__(self, params: GnssVelocityParams, world_frame: str = 'enu') -> None:
        self.params = params
        self.world_frame = world_frame
        enu_to_world(np.zeros(3), world_frame)       # checks the frame
        self._mask = axes_mask(params.axes)

    def convert(self, twist: TwistSource) -> Converted:
        """Rows of one message or a batch."""
        st = _stamps(twist)
        n = st.shape[0]
        v = enu_to_world(_rows(n, twist, 'linear_velocity_mps', 3), self.world_frame)
        var = _rows(n, twist, 'twist_covariance', 36)[:, _DIAG6_LIN]
        sigma = enu_variance_to_world(_sigmas(var, self.params.sigma_mps), self.world_frame)
        rows, used = _finish(st, np.ones(n, bool), self.source, Kind.VELOCITY, v, sigma,
                             self._mask, self.params.delay_s)
        return Converted(rows, used)


class PressureSource(Protocol):
    """What :class:`BaroConverter` reads (``msgcodec`` FluidPressureMsg / Batch)."""

    @property
    def stamp_ns(self) -> npt.ArrayLike: ...  # noqa: D102
    @property
    def fluid_pressure_pa(self) -> npt.ArrayLike: ...  # noqa: D102
    @property
    def variance_pa2(self) -> npt.ArrayLike: ...  # noqa: D102


class BaroConverter:
    """FluidPressure -> z-only POSITION rows: height above the run's first sample.

    The height is the ICAO standard atmosphere's, h(p) - h(p_first) (a relative height: its
    offset to the world frame's z is the observer's to estimate); z = +h in ENU, -h in NED.
    """

    source = SourceId.BARO

    def __init__(self, params: BaroParams, world_frame: str = 'enu') -> None:
        self.params = params
        self.world_frame = world_frame
        self._sign = enu_to_world([0.0, 0.0, 1.0], world_frame)[0, 2]
        self._h0: float | None = None
        self.reference_pa: float | None = None

    def convert(self, baro: PressureSource) -> Converted:
        """Rows of one message or a batch; a first valid pressure becomes the reference."""
        st = _stamps(baro)
        n = st.shape[0]
        p = np.asarray(baro.fluid_pressure_pa, dtype=np.float64).reshape(n)
        var = np.asarray(baro.variance_pa2, dtype=np.float64).reshape(n)
        good = np.isfinite(p) & (p > 0.0)
        if not good.any():
            return Converted(Measurements.empty(), good)
        if self._h0 is None:
            self.reference_pa = float(p[int(np.argmax(good))])
            self._h0 = float(pressure_altitude_m(self.reference_pa))
        with np.errstate(invalid='ignore'):
            h = pressure_altitude_m(p) - self._h0
            slope = np.abs(pressure_altitude_slope_m_per_pa(p))
        value = np.full((n, 3), np.nan)
        value[:, 2] = self._sign * h
        sigma = np.full((n, 3), np.nan)
        var_h = np.where(var > 0.0, var * slope * slope, var)      # 0 and < 0 keep meaning
        sigma[:, 2] = _sigmas(var_h[:, None], self.params.sigma_m)[:, 0]
        rows, used = _finish(st, good, self.source, Kind.POSITION, value, sigma,
                             np.ones(3, bool), self.params.delay_s)
        return Converted(rows, used)


class OdometrySource(Protocol):
    """What :class:`OdometryConverter` reads (``msgcodec`` OdometryMsg / PoseBatch)."""

    @property
    def stamp_ns(self) -> npt.ArrayLike: ...  # noqa: D102
    @property
    def position_m(self) -> npt.ArrayLike: ...  # noqa: D102
    @property
    def pose_covariance(self) -> npt.ArrayLike | None: ...  # noqa: D102
    @property
    def linear_velocity_mps(self) -> npt.ArrayLike | None: ...  # noqa: D102
    @property
    def twist_covariance(self) -> npt.ArrayLike | None: ...  # noqa: D102


def _position_rows(msg: object, source: SourceId, sigma_m: float, mask: np.ndarray,
                   delay_s: float) -> tuple[Measurements, np.ndarray]:
    st = _stamps(msg)
    n = st.shape[0]
    pos = _rows(n, msg, 'position_m', 3)
    sigma = _sigmas(_rows(n, msg, 'pose_covariance', 36)[:, _DIAG6_LIN], sigma_m)
    return _finish(st, np.ones(n, bool), source, Kind.POSITION, pos, sigma, mask, delay_s)


class OdometryConverter:
    """Odometry -> POSITION rows (its frame taken as the world frame) and/or VELOCITY_BODY.

    ``pose.pose.position`` is used as is (the odometry's ``frame_id`` must be the pipeline's
    world frame, same axes convention); ``twist.twist.linear`` is in ``child_frame_id``,
    taken as the IMU's body frame (no lever arm).
    """

    source = SourceId.ODOMETRY

    def __init__(self, params: OdometryParams) -> None:
        self.params = params
        self._mask = axes_mask(params.axes)

    def convert(self, odom: OdometrySource) -> Converted:
        """Rows of one message or a batch (position rows first, then velocity rows)."""
        p = self.params
        parts: list[Measurements] = []
        used = np.zeros(_stamps(odom).shape[0], bool)
        if p.use in ('position', 'both'):
            rows, ok = _position_rows(odom, self.source, p.sigma_position_m, self._mask,
                                      p.delay_s)
            parts.append(rows)
            used |= ok
        if p.use in ('velocity', 'both') and odom.linear_velocity_mps is not None:
            st = _stamps(odom)
            n = st.shape[0]
            var = _rows(n, odom, 'twist_covariance', 36)[:, _DIAG6_LIN]
            rows, ok = _finish(st, np.ones(n, bool), self.source, Kind.VELOCITY_BODY,
                               _rows(n, odom, 'linear_velocity_mps', 3),
                               _sigmas(var, p.sigma_velocity_mps), self._mask, p.delay_s)
            parts.append(rows)
            used |= ok
        return Converted(Measurements.concatenate(parts), used)


class PoseSource(Protocol):
    """What :class:`PoseConverter` reads (``msgcodec`` PoseCovMsg / PoseBatch)."""

    @property
    def stamp_ns(self) -> npt.ArrayLike: ...  # noqa: D102
    @property
    def position_m(self) -> npt.ArrayLike: ...  # noqa: D102
    @property
    def pose_covariance(self) -> npt.ArrayLike | None: ...  # noqa: D102


class PoseConverter:
    """PoseWithCovarianceStamped -> POSITION rows (its frame taken as the world frame)."""

    source = SourceId.POSE

    def __init__(self, params: PoseParams) -> None:
        self.params = params
        self._mask = axes_mask(params.axes)

    def convert(self, pose: PoseSource) -> Converted:
        """Rows of one message or a batch."""
        p = self.params
        rows, used = _position_rows(pose, self.source, p.sigma_m, self._mask, p.delay_s)
        return Converted(rows, used)


class SourceBatches(Protocol):
    """Decoded messages per source, None where a source is off (``bag.AidingBatches``)."""

    @property
    def gnss(self) -> GnssFixSource | None: ...  # noqa: D102
    @property
    def gnss_velocity(self) -> TwistSource | None: ...  # noqa: D102
    @property
    def baro(self) -> PressureSource | None: ...  # noqa: D102
    @property
    def odometry(self) -> OdometrySource | None: ...  # noqa: D102
    @property
    def pose(self) -> PoseSource | None: ...  # noqa: D102


#: The source names of :class:`SourceConverters` and :class:`SourceBatches`, in order.
SOURCE_NAMES: tuple[str, ...] = ('gnss', 'gnss_velocity', 'baro', 'odometry', 'pose')


@dataclass
class SourceConverters:
    """The stateful converters of one run (None = source off); node and replay share it."""

    gnss: GnssFixConverter | None = None
    gnss_velocity: GnssVelocityConverter | None = None
    baro: BaroConverter | None = None
    odometry: OdometryConverter | None = None
    pose: PoseConverter | None = None

    def convert(self, batches: SourceBatches) -> tuple[Measurements, dict[SourceId, int]]:
        """Every enabled source's rows in stamp order, and the dropped messages per source."""
        parts: list[Measurements] = []
        dropped: dict[SourceId, int] = {}
        for name in SOURCE_NAMES:
            conv = getattr(self, name)
            batch = getattr(batches, name, None)
            if conv is None or batch is None or not _stamps(batch).shape[0]:
                continue
            out = conv.convert(batch)
            parts.append(out.rows)
            dropped[conv.source] = out.dropped
        return Measurements.concatenate(parts).sorted(), dropped
