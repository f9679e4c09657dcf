"""Reference measurements for the aided observer: one typed batch for every source.

Every aiding message (a GNSS fix, a GNSS velocity, a barometer height, an odometry or pose
message) becomes one or more rows of a :class:`Measurements` batch, already in the world
frame of the pipeline (``enu`` or ``ned``, REP-103) and in SI units; the conversions
(geodetic to the local tangent plane, pressure to height) live in :mod:`.sources`. The
live node builds a one-row batch per message, the replay one batch per bag: both feed the
same :class:`~.observer.AidedObserver`.

Time: ``stamp_ns`` is the message's header stamp; the measurement was taken at
``stamp_ns - delay`` (``time_ns``), the source's configured delay (a driver that stamps on
reception). The observer fuses a row at the first IMU sample whose stamp is at or after
``stamp_ns`` (when the message is due), with the innovation taken against the state at
``time_ns`` (the IMU-rate history).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from ..errors import InputError

__all__ = ['Kind', 'Measurements', 'SourceId', 'UNMEASURED_SIGMA']


class SourceId(IntEnum):
    """Which configured input a row came from (counters and diagnostics are per source)."""

    GNSS = 0            #: sensor_msgs/NavSatFix -> world position
    GNSS_VELOCITY = 1   #: geometry_msgs/TwistWithCovarianceStamped -> world velocity
    BARO = 2            #: sensor_msgs/FluidPressure -> height (vertical position)
    ODOMETRY = 3        #: nav_msgs/Odometry -> position and/or body-frame velocity
    POSE = 4            #: geometry_msgs/PoseWithCovarianceStamped -> position
    ZUPT = 5            #: zero-velocity pseudo-measurement from the stillness detector


class Kind(IntEnum):
    """What a row measures (per axis; a NaN value or sigma leaves that axis unmeasured)."""

    POSITION = 0        #: world-frame position, m
    VELOCITY = 1        #: world-frame velocity, m/s
    VELOCITY_BODY = 2   #: body-frame velocity, m/s (rotated to the world at fusion time)


#: A standard deviation at or above this (m or m/s) marks an axis as not measured (the
#: convention of the shared bags and of many drivers: variance 1e6 = unknown).
UNMEASURED_SIGMA = 100.0


@dataclass(frozen=True)
class Measurements:
    """N reference rows, in time order of ``stamp_ns`` once :meth:`sorted`.

    Attributes
    ----------
    stamp_ns
        ``(N,)`` int64 header stamps, ns.
    delay_ns
        ``(N,)`` int64 delay of the measurement behind its stamp (the source's parameter),
        ns; ``time_ns = stamp_ns - delay_ns``.
    source
        ``(N,)`` int8 :class:`SourceId` codes.
    kind
        ``(N,)`` int8 :class:`Kind` codes.
    value
        ``(N, 3)`` float64 per world axis (body axis for ``VELOCITY_BODY``); NaN where not
        measured.
    sigma
        ``(N, 3)`` float64 standard deviation per axis, same units; NaN where not measured.
    """

    stamp_ns: npt.NDArray[np.int64]
    delay_ns: npt.NDArray[np.int64]
    source: npt.NDArray[np.int8]
    kind: npt.NDArray[np.int8]
    value: npt.NDArray[np.float64]
    sigma: npt.NDArray[np.float64]

    def __post_init__(self) -> None:
        """Coerce to contiguous arrays and check the shapes (InputError naming the field)."""
        n = np.asarray(self.stamp_ns).shape[0] if np.ndim(self.stamp_ns) == 1 else -1
        if n < 0:
            msg = f'stamp_ns must be 1-D, got shape {np.shape(self.stamp_ns)}'
            raise InputError(msg)
        for name, dtype, shape in (('stamp_ns', np.int64, (n,)), ('delay_ns', np.int64, (n,)),
                                   ('source', np.int8, (n,)), ('kind', np.int8, (n,)),
                                   ('value', np.float64, (n, 3)),
                                   ('sigma', np.float64, (n, 3))):
            arr = np.ascontiguousarray(getattr(self, name), dtype=dtype)
            if arr.shape != shape:
                msg = f'Measurements.{name} must have shape {shape}, got {arr.shape}'
                raise InputError(msg)
            object.__setattr__(self, name, arr)
        bad = ~np.isfinite(self.value) | ~(self.sigma > 0.0) | (self.sigma >= UNMEASURED_SIGMA)
        if bad.any():   # one rule: an axis is measured only with a finite value and sigma
            value = self.value.copy()
            sigma = self.sigma.copy()
            value[bad] = np.nan
            sigma[bad] = np.nan
            object.__setattr__(self, 'value', value)
            object.__setattr__(self, 'sigma', sigma)

    @classmethod
    def empty(cls) -> Measurements:
        """No rows."""
        z = np.zeros(0, dtype=np.int64)
        return cls(z, z, z.astype(np.int8), z.astype(np.int8), np.zeros((0, 3)),
                   np.zeros((0, 3)))

    @classmethod
    def rows(cls, stamp_ns: npt.ArrayLike, source: SourceId, kind: Kind,
             value: npt.ArrayLike, sigma: npt.ArrayLike, delay_s: float = 0.0) -> Measurements:
        """Rows of one source and kind; ``sigma`` broadcasts to ``(N, 3)``."""
        st = np.atleast_1d(np.asarray(stamp_ns, dtype=np.int64))
        n = st.shape[0]
        val = np.asarray(value, dtype=np.float64).reshape(n, 3)
        sig = np.broadcast_to(np.asarray(sigma, dtype=np.float64), (n, 3))
        d = np.full(n, int(round(delay_s * 1e9)), dtype=np.int64)
        return cls(st, d, np.full(n, int(source), np.int8), np.full(n, int(kind), np.int8),
                   val, sig)

    def __len__(self) -> int:
        """Number of rows."""
        return int(self.stamp_ns.shape[0])

    @property
    def time_ns(self) -> npt.NDArray[np.int64]:
        """When each row was measured: ``stamp_ns - delay_ns``."""
        return self.stamp_ns - self.delay_ns

    @property
    def measured(self) -> npt.NDArray[np.bool_]:
        """``(N, 3)``: which axes each row measures."""
        return np.isfinite(self.sigma)

    def select(self, mask: npt.ArrayLike) -> Measurements:
        """The rows where ``mask`` is True (a bool array) or the given indices."""
        m = np.asarray(mask)
        return Measurements(self.stamp_ns[m], self.delay_ns[m], self.source[m], self.kind[m],
                            self.value[m], self.sigma[m])

    def sorted(self) -> Measurements:
        """Rows in order of ``stamp_ns`` (stable: equal stamps keep their order)."""
        return self.select(np.argsort(self.stamp_ns, kind='stable'))

    def of_source(self, source: SourceId) -> Measurements:
        """The rows of one source."""
        return self.select(self.source == int(source))

    @staticmethod
    def concatenate(parts: Iterable[Measurements]) -> Measurements:
        """All rows of ``parts``, in order (call :meth:`sorted` for time order)."""
        ps = list(parts)
        if not ps:
            return Measurements.empty()
        return Measurements(*(np.concatenate([getattr(p, f) for p in ps])
                              for f in ('stamp_ns', 'delay_ns', 'source', 'kind', 'value',
                                        'sigma')))
