"""ROS-free CDR codec for the few message types the package reads and writes.

The wire format is the one rmw_fastrtps / rclpy use for ROS 2 (XCDR1, "plain CDR"):

* a 4-byte encapsulation header ``00 01 00 00`` (little-endian CDR; ``00 00`` is big-endian),
* then the fields in declaration order, each aligned to its own size *relative to the end of
  the encapsulation header* (offset 4 of the buffer): ``int32``/``uint32`` to 4, ``float64``
  to 8; fixed arrays (``float64[9]``) have no length prefix,
* strings as ``uint32`` length *including* the terminating NUL, the bytes, then the NUL.

``builtin_interfaces/Time`` is ``int32 sec`` + ``uint32 nanosec``; everywhere in this package
a stamp is one ``int`` of nanoseconds, ``stamp_ns = sec * 1_000_000_000 + nanosec``.  The
ROS 2 convention keeps ``nanosec`` in ``[0, 1e9)`` also for negative times, so a stamp of
-0.25 s is ``sec = -1, nanosec = 750_000_000``; the encoders split with floor division,
which gives exactly that, and the decoders invert it.  Stamps outside the ``int32`` second
range (years 1901..2038) raise :class:`~double_integrator_ros.core.errors.InputError`.

Byte identity with ``rclpy.serialization.serialize_message``: every field byte is identical.
The alignment padding bytes are not defined by CDR and Fast-CDR leaves them uninitialised
(they change from call to call); the encoders here write zeros there, so their output is
deterministic and deserialises to the same message.

Only numpy and :mod:`struct` are used; the package never imports rclpy or message packages,
so the replay tool runs on machines without ROS.

Modules: :mod:`.cdr` (stamps, alignment, strings and the bounded frame-id cache, argument
checks), :mod:`.bulk` (the vectorised decoder of many messages), :mod:`.imu` (Imu decoding,
one and many), :mod:`.truth` (Odometry with covariances / PoseWithCovarianceStamped /
PoseStamped / PointStamped / Vector3Stamped bulk decoders), :mod:`.aiding` (NavSatFix /
TwistWithCovarianceStamped / FluidPressure bulk decoders), :mod:`.single` (one aiding
message at a time: the node's raw fast path), :mod:`.encoders` (template encoders of every
type, one and many).
"""

from .aiding import (
    FluidPressureBatch,
    NavSatFixBatch,
    TwistBatch,
    decode_fluid_pressure_many,
    decode_navsatfix_many,
    decode_twist_cov_stamped_many,
)
from .cdr import (
    FLUID_PRESSURE_TYPE,
    IMU_TYPE,
    MAX_FRAME_ID_BYTES,
    NAVSATFIX_TYPE,
    ODOMETRY_TYPE,
    POINT_STAMPED_TYPE,
    POSE_COV_STAMPED_TYPE,
    POSE_STAMPED_TYPE,
    TWIST_COV_STAMPED_TYPE,
    VECTOR3_STAMPED_TYPE,
    split_stamp,
)
from .encoders import (
    ODOMETRY_DIAGONAL,
    ODOMETRY_ROTATION_BLOCK,
    ImuEncoder,
    OdometryEncoder,
    PointStampedEncoder,
    PoseStampedEncoder,
    Vector3StampedEncoder,
    encode_imu,
    encode_imu_many,
    encode_odometry,
    encode_odometry_many,
    encode_point_stamped,
    encode_point_stamped_many,
    encode_pose_stamped_many,
    encode_vector3_stamped,
    encode_vector3_stamped_many,
)
from .imu import (
    ImuBatch,
    ImuMsg,
    decode_imu,
    decode_imu_many,
    frame_accepted,
    has_orientation,
)
from .single import (
    FluidPressureMsg,
    NavSatFixMsg,
    OdometryMsg,
    PoseCovMsg,
    TwistCovMsg,
    decode_fluid_pressure,
    decode_navsatfix,
    decode_odometry,
    decode_pose_cov_stamped,
    decode_twist_cov_stamped,
)
from .truth import (
    PoseBatch,
    Vector3Batch,
    decode_odometry_many,
    decode_point_stamped_many,
    decode_pose_cov_stamped_many,
    decode_pose_stamped_many,
    decode_vector3_stamped_many,
)

__all__ = [
    'IMU_TYPE', 'MAX_FRAME_ID_BYTES', 'ODOMETRY_DIAGONAL', 'ODOMETRY_ROTATION_BLOCK',
    'ODOMETRY_TYPE', 'POINT_STAMPED_TYPE', 'POSE_STAMPED_TYPE', 'VECTOR3_STAMPED_TYPE',
    'ImuBatch', 'ImuEncoder', 'ImuMsg', 'OdometryEncoder',
    'PointStampedEncoder', 'PoseBatch', 'PoseStampedEncoder', 'Vector3Batch',
    'Vector3StampedEncoder', 'decode_imu', 'decode_imu_many', 'decode_odometry_many',
    'decode_point_stamped_many', 'decode_pose_stamped_many', 'decode_vector3_stamped_many',
    'encode_imu', 'encode_imu_many', 'encode_odometry', 'encode_odometry_many', 'frame_accepted',
    'has_orientation',
    'encode_point_stamped', 'encode_point_stamped_many', 'encode_pose_stamped_many',
    'encode_vector3_stamped', 'encode_vector3_stamped_many', 'split_stamp',
    # aiding inputs
    'FLUID_PRESSURE_TYPE', 'NAVSATFIX_TYPE', 'POSE_COV_STAMPED_TYPE', 'TWIST_COV_STAMPED_TYPE',
    'FluidPressureBatch', 'FluidPressureMsg', 'NavSatFixBatch', 'NavSatFixMsg', 'OdometryMsg',
    'PoseCovMsg', 'TwistBatch', 'TwistCovMsg', 'decode_fluid_pressure',
    'decode_fluid_pressure_many', 'decode_navsatfix', 'decode_navsatfix_many',
    'decode_odometry', 'decode_pose_cov_stamped', 'decode_pose_cov_stamped_many',
    'decode_twist_cov_stamped', 'decode_twist_cov_stamped_many',
]
