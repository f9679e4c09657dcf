"""Frames and gravity: quaternion rotation (x, y, z, w), REP-103 ENU/NED, REP-145.

Conventions
-----------
* Quaternions are ``(x, y, z, w)`` as in ``geometry_msgs/Quaternion``. The IMU orientation
  q rotates body (sensor) vectors into the world frame: ``v_world = R(q) v_body``
  (``sensor_msgs/Imu``; the same q that ``nav_msgs/Odometry.pose`` carries).
* REP-145: ``linear_acceleration`` is the specific force f = a - g including gravity (an
  IMU at rest reads +9.81 m/s^2 "up"); ``orientation_covariance[0] == -1`` means the
  message has no orientation.
* REP-103: in ENU (z up) gravity is ``(0, 0, -g)``, in NED (z down) ``(0, 0, +g)``. The
  world acceleration is ``a = R(q) f + g_vec``.

The scalar functions are numba-compiled for the pipeline kernel; the vectorised numpy
functions use the same formula in the same order of operations.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
import numpy.typing as npt

from .compiled import JIT
from .errors import ConfigError, InputError

FloatArray = npt.NDArray[np.float64]

WORLD_FRAMES: tuple[str, ...] = ('enu', 'ned')
#: ``orientation_covariance[0]`` of a message without orientation (REP-145).
NO_ORIENTATION_COVARIANCE = -1.0
#: Largest accepted deviation of an orientation quaternion's norm from 1.
QUAT_NORM_TOL = 1e-2



def gravity_vector(world_frame: str, gravity_mps2: float = 9.80665) -> FloatArray:
    """Gravity acceleration g_vec in the world frame (m/s^2): ENU (0,0,-g), NED (0,0,+g)."""
    return np.array([0.0, 0.0, gravity_sign(world_frame) * float(gravity_mps2)])


def gravity_sign(world_frame: str) -> float:
    """Sign of the z component of gravity in ``world_frame``: -1 for ENU, +1 for NED."""
    if world_frame == 'enu':
        return -1.0
    if world_frame == 'ned':
        return 1.0
    msg = f'world_frame must be one of {", ".join(WORLD_FRAMES)}, got {world_frame!r}'
    raise ConfigError(msg)


def specific_force_at_rest(world_frame: str, gravity_mps2: float = 9.80665) -> FloatArray:
    """What a still IMU measures, expressed in the world frame: f = -g_vec (m/s^2)."""
    return -gravity_vector(world_frame, gravity_mps2)


def has_orientation(orientation_covariance0: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """REP-145: True where ``orientation_covariance[0] != -1`` (orientation present)."""
    return np.asarray(orientation_covariance0, dtype=np.float64) != NO_ORIENTATION_COVARIANCE


@nb.njit(inline='always', **JIT)
def rotate_scalar(qx: float, qy: float, qz: float, qw: float,
                  vx: float, vy: float, vz: float,
                  out: np.ndarray) -> None:
    """Rotate: out = R(q) v for a unit quaternion (x, y, z, w): v + 2w (u x v) + 2 u x (u x v)."""
    tx = 2.0 * (qy * vz - qz * vy)
    ty = 2.0 * (qz * vx - qx * vz)
    tz = 2.0 * (qx * vy - qy * vx)
    out[0] = vx + qw * tx + (qy * tz - qz * ty)
    out[1] = vy + qw * ty + (qz * tx - qx * tz)
    out[2] = vz + qw * tz + (qx * ty - qy * tx)


def _as_quat(q: npt.ArrayLike) -> FloatArray:
    arr = np.asarray(q, dtype=np.float64)
    if arr.shape[-1:] != (4,):
        msg = f'quaternions must have 4 components (x, y, z, w) last, got shape {arr.shape}'
        raise InputError(msg)
    norm = np.sqrt(np.sum(arr * arr, axis=-1, keepdims=True))
    if not np.all(np.isfinite(norm)) or np.any(np.abs(norm - 1.0) > QUAT_NORM_TOL):
        bad = np.flatnonzero(~(np.abs(norm - 1.0) <= QUAT_NORM_TOL))
        flat = arr.reshape(-1, 4)
        msg = (f'quaternions must be unit length (x, y, z, w) within {QUAT_NORM_TOL}, got '
               f'{flat[int(bad[0])]!r}')
        raise InputError(msg)
    return arr / norm


def rotate(q_xyzw: npt.ArrayLike, v: npt.ArrayLike, *, inverse: bool = False) -> FloatArray:
    """Rotate vectors by quaternions (broadcast over leading axes): R(q) v.

    Parameters
    ----------
    q_xyzw
        ``(..., 4)`` quaternions (x, y, z, w), normalised here (norm within
        :data:`QUAT_NORM_TOL` of 1, else :class:`InputError`).
    v
        ``(..., 3)`` vectors.
    inverse
        Apply R(q)^T instead (world -> body).
    """
    q = _as_quat(q_xyzw)
    vec = np.asarray(v, dtype=np.float64)
    if vec.shape[-1:] != (3,):
        msg = f'vectors must have 3 components last, got shape {vec.shape}'
        raise InputError(msg)
    qx, qy, qz, qw = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    if inverse:
        qx, qy, qz = -qx, -qy, -qz
    vx, vy, vz = vec[..., 0], vec[..., 1], vec[..., 2]
    tx = 2.0 * (qy * vz - qz * vy)
    ty = 2.0 * (qz * vx - qx * vz)
    tz = 2.0 * (qx * vy - qy * vx)
    return np.stack([vx + qw * tx + (qy * tz - qz * ty),
                     vy + qw * ty + (qz * tx - qx * tz),
                     vz + qw * tz + (qx * ty - qy * tx)], axis=-1)


def world_acceleration(q_xyzw: npt.ArrayLike, specific_force_body: npt.ArrayLike,
                       world_frame: str = 'enu', gravity_mps2: float = 9.80665) -> FloatArray:
    """World-frame acceleration a = R(q) f + g_vec (gravity removed), m/s^2."""
    return rotate(q_xyzw, specific_force_body) + gravity_vector(world_frame, gravity_mps2)


def quat_from_axis_angle(axis: npt.ArrayLike, angle_rad: float) -> FloatArray:
    """Unit quaternion (x, y, z, w) of a rotation by ``angle_rad`` about ``axis``."""
    ax = np.asarray(axis, dtype=np.float64)
    n = float(np.linalg.norm(ax))
    if not n > 0.0:
        msg = f'rotation axis must be non-zero, got {axis!r}'
        raise InputError(msg)
    s = math.sin(0.5 * angle_rad) / n
    return np.array([ax[0] * s, ax[1] * s, ax[2] * s, math.cos(0.5 * angle_rad)])


def rotation_matrix(qx: float, qy: float, qz: float, qw: float) -> FloatArray:
    """The 3x3 rotation of the unit quaternion (x, y, z, w): body -> world, as :func:`rotate`."""
    return np.array([
        [1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qz * qw), 2.0 * (qx * qz + qy * qw)],
        [2.0 * (qx * qy + qz * qw), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qx * qw)],
        [2.0 * (qx * qz - qy * qw), 2.0 * (qy * qz + qx * qw), 1.0 - 2.0 * (qx * qx + qy * qy)]])
