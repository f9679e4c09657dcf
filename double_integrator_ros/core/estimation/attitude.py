"""Attitude of an IMU that publishes no orientation, with x-io's imufusion AHRS (issue 12).

imufusion (C with Python bindings) runs a complementary filter on gyroscope and accelerometer
(no magnetometer here: heading is the integral of the gyro and starts at 0). Settings found
on the foot-mounted bags: gain 0.5, acceleration rejection 10 deg, rejection timeout 5 s,
gyroscope range 2000 deg/s. The filter starts from the roll and pitch of the first
accelerometer sample and skips imufusion's start-up ramp (during which it would not follow
the gyroscope for 3 s, longer than a walk takes to start).

imufusion compares each accelerometer sample with the attitude of the previous sample, so
while the tilt changes at a rate w the estimate settles up to |w| dt ahead of the truth (with
time constant 1 / gain); about the vertical, and at rest, it is exact (float32).

Frames: imufusion's quaternion is (w, x, y, z), body -> earth, in its NWU (x north, y west,
z up) or NED convention. The package's is (x, y, z, w), body -> world, ENU or NED
(:mod:`.frames`). ENU is NWU turned by +90 deg about z (v_enu = Rz(90) v_nwu); the filter is
started at a heading of -90 deg in NWU so that the output starts at heading 0 in either frame
(body x along world x).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import imufusion
import numpy as np

from ..errors import ConfigError, InputError
from ..frames import WORLD_FRAMES
from ..params import Range, check_range

_DEG = 180.0 / math.pi
_H = math.sqrt(0.5)  # cos and sin of 45 deg: Rz(+-90 deg) as a quaternion
Quat = tuple[float, float, float, float]
#: Accepted ranges: (lo, hi, lo included, unit).
ATTITUDE_RANGES: dict[str, Range] = {
    'gain': Range(0.0, 10.0), 'acceleration_rejection_deg': Range(0.0, 90.0, True, 'deg'),
    'rejection_timeout_s': Range(0.0, 600.0, False, 's'),
    'gyroscope_range_deg_s': Range(0.0, 100_000.0, False, 'deg/s'),
    'gravity_mps2': Range(9.7, 9.9, False, 'm/s^2'),
    'sample_rate_hz': Range(0.0, 100_000.0, False, 'Hz')}


def _tilt_wxyz(ax: float, ay: float, az: float, up_z: float) -> Quat:
    """Shortest-arc (w, x, y, z) turning the measured specific force onto (0, 0, up_z)."""
    n = math.sqrt(ax * ax + ay * ay + az * az)
    ux, uy, uz = ax / n, ay / n, az / n
    # axis u x t with t = (0, 0, up_z); angle between u and t
    cx, cy = uy * up_z, -ux * up_z
    s = math.hypot(cx, cy)
    if s < 1e-12:
        return (1.0, 0.0, 0.0, 0.0) if uz * up_z > 0.0 else (0.0, 1.0, 0.0, 0.0)
    half = 0.5 * math.atan2(s, uz * up_z)
    k = math.sin(half) / s
    return (math.cos(half), cx * k, cy * k, 0.0)


class AttitudeEstimator:
    """Streaming attitude from gyroscope (rad/s) and accelerometer (m/s^2, specific force).

    Parameters
    ----------
    world_frame
        ``'enu'`` or ``'ned'``: the frame of the returned quaternions.
    gain
        imufusion's filter gain (dimensionless, > 0): weight of the accelerometer.
    acceleration_rejection_deg
        Samples whose accelerometer disagrees with the estimated gravity by more than this
        are not used for the correction (0 turns rejection off), degrees.
    rejection_timeout_s
        After this long of rejected samples the filter re-initialises on the accelerometer.
    gyroscope_range_deg_s
        Gyroscope saturation (deg/s); imufusion re-initialises when it is exceeded.
    sample_rate_hz
        Nominal rate for imufusion's sample-counted timeouts; ``None`` takes 1 / the first
        sample interval.
    gravity_mps2
        Standard gravity used to express the accelerometer in g.
    """

    def __init__(self, world_frame: str = 'enu', gain: float = 0.5,
                 acceleration_rejection_deg: float = 10.0, rejection_timeout_s: float = 5.0,
                 gyroscope_range_deg_s: float = 2000.0, sample_rate_hz: float | None = None,
                 gravity_mps2: float = 9.80665) -> None:
        if world_frame not in WORLD_FRAMES:
            msg = f'world_frame must be one of {", ".join(WORLD_FRAMES)}, got {world_frame!r}'
            raise ConfigError(msg)
        values = {'gain': gain, 'acceleration_rejection_deg': acceleration_rejection_deg,
                  'rejection_timeout_s': rejection_timeout_s,
                  'gyroscope_range_deg_s': gyroscope_range_deg_s, 'gravity_mps2': gravity_mps2}
        if sample_rate_hz is not None:
            values['sample_rate_hz'] = sample_rate_hz
        for name, value in values.items():
            check_range(name, value, ATTITUDE_RANGES[name])
        self.world_frame = world_frame
        self.gain = float(gain)
        self.acceleration_rejection_deg = float(acceleration_rejection_deg)
        self.rejection_timeout_s = float(rejection_timeout_s)
        self.gyroscope_range_deg_s = float(gyroscope_range_deg_s)
        self.sample_rate_hz = None if sample_rate_hz is None else float(sample_rate_hz)
        self._inv_g = 1.0 / float(gravity_mps2)
        self._enu = world_frame == 'enu'
        self.reset()

    def reset(self) -> None:
        """Forget the attitude; the next sample starts the filter afresh."""
        self._ahrs: imufusion.Ahrs | None = None
        self._first: tuple[float, float, float] | None = None
        self._dt = math.nan

    @property
    def started(self) -> bool:
        """True once the filter runs (from the second sample after a reset on)."""
        return self._ahrs is not None

    def _start(self, dt_s: float) -> imufusion.Ahrs:
        rate = self.sample_rate_hz or 1.0 / dt_s
        settings = imufusion.AhrsSettings(
            sample_rate=rate,
            convention=imufusion.CONVENTION_NWU if self._enu else imufusion.CONVENTION_NED,
            gain=self.gain, gyroscope_range=self.gyroscope_range_deg_s,
            acceleration_rejection=self.acceleration_rejection_deg, magnetic_rejection=0.0,
            rejection_timeout=self.rejection_timeout_s)
        ahrs = imufusion.Ahrs()
        ahrs.set_settings(settings)
        ahrs.set_quaternion(self._initial_wxyz(*self._first))  # type: ignore[misc]
        ahrs.skip_startup()
        self._ahrs = ahrs
        self._update = ahrs.update_no_magnetometer
        self._get_quaternion = ahrs.get_quaternion
        return ahrs

    def _initial_wxyz(self, ax: float, ay: float, az: float) -> Quat:
        """Filter-frame start: tilt from the accelerometer, heading 0 in the output frame."""
        w, x, y, z = _tilt_wxyz(ax, ay, az, 1.0 if self._enu else -1.0)
        if not self._enu:
            return (w, x, y, z)
        # Rz(-90 deg) (x) tilt, so that Rz(+90 deg) (x) q in _output gives the tilt back
        return (_H * (w + z), _H * (x + y), _H * (y - x), _H * (z - w))

    def _output(self, w: float, x: float, y: float, z: float) -> Quat:
        """Filter quaternion (w, x, y, z) -> package quaternion (x, y, z, w) in the world."""
        if not self._enu:
            return (x, y, z, w)
        # Rz(+90 deg) (x) q_nwu: body -> ENU
        return (_H * (x - y), _H * (y + x), _H * (z + w), _H * (w - z))

    def update(self, dt_s: float, gyro_rad_s: Sequence[float] | np.ndarray,
               accel_mps2: Sequence[float] | np.ndarray) -> Quat:
        """Advance by one sample; return the attitude (qx, qy, qz, qw), body -> world.

        ``dt_s`` is the time since the previous sample (ignored for the first one after a
        reset, which sets roll and pitch from ``accel_mps2`` and returns them). Python floats
        are fastest; numpy rows are converted with ``tolist()``.
        """
        if isinstance(gyro_rad_s, np.ndarray):
            gyro_rad_s = gyro_rad_s.tolist()
        if isinstance(accel_mps2, np.ndarray):
            accel_mps2 = accel_mps2.tolist()
        gx, gy, gz = gyro_rad_s
        ax, ay, az = accel_mps2
        if not math.isfinite(gx + gy + gz + ax + ay + az) or not ax * ax + ay * ay + az * az > 0:
            msg = (f'gyro and accel must be finite, accel non-zero, got {gyro_rad_s!r}, '
                   f'{accel_mps2!r}')
            raise InputError(msg)
        return self.update_scalars(dt_s, gx, gy, gz, ax, ay, az)

    def update_scalars(self, dt_s: float, gx: float, gy: float, gz: float, ax: float,
                       ay: float, az: float) -> Quat:
        """:meth:`update` on Python floats the caller has checked (finite, accel non-zero).

        The per-message path of the pipeline, whose compiled checks come first.
        """
        if dt_s != self._dt:
            if self._ahrs is None and self._first is None:
                self._first = (float(ax), float(ay), float(az))
                return self._output(*self._initial_wxyz(ax, ay, az))
            if not dt_s > 0.0:
                msg = f'dt_s must be > 0 s, got {dt_s!r}'
                raise InputError(msg)
            ahrs = self._ahrs or self._start(dt_s)
            ahrs.set_sample_period(dt_s)
            self._dt = dt_s
        g = self._inv_g
        self._update((gx * _DEG, gy * _DEG, gz * _DEG), (ax * g, ay * g, az * g))
        w, x, y, z = self._get_quaternion().tolist()
        if self._enu:  # Rz(+90 deg) (x) q_nwu: body -> ENU, as _output
            return (_H * (x - y), _H * (y + x), _H * (z + w), _H * (w - z))
        return (x, y, z, w)
