"""Reading the aiding topics of a bag (GNSS fix and velocity, barometer, odometry, pose).

:func:`read_aiding` decodes every configured topic in bulk into the ``msgcodec`` batches
that :class:`~double_integrator_ros.core.aiding.sources.SourceConverters` converts;
:func:`read_custom_data` and :func:`bag_datum` give the bag's ``metadata.yaml``
``custom_data`` and the WGS-84 datum of its world frame (``gnss_datum_*``, the shared bags'
convention), so that converted fixes can be compared with the bag's ground truth.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..core.errors import BagError, InputError
from ..msgcodec import (
    FLUID_PRESSURE_TYPE,
    NAVSATFIX_TYPE,
    ODOMETRY_TYPE,
    POSE_COV_STAMPED_TYPE,
    TWIST_COV_STAMPED_TYPE,
    FluidPressureBatch,
    NavSatFixBatch,
    PoseBatch,
    TwistBatch,
    decode_fluid_pressure_many,
    decode_navsatfix_many,
    decode_odometry_many,
    decode_pose_cov_stamped_many,
    decode_twist_cov_stamped_many,
)
from .reader import _open, _topic_messages, _translated, list_topics

__all__ = ['AIDING_TYPES', 'DATUM_KEYS', 'AidingBatches', 'bag_datum', 'read_aiding',
           'read_custom_data']

#: Message type of each aiding source (the keyword arguments of :func:`read_aiding`).
AIDING_TYPES: Mapping[str, str] = {
    'gnss': NAVSATFIX_TYPE, 'gnss_velocity': TWIST_COV_STAMPED_TYPE,
    'baro': FLUID_PRESSURE_TYPE, 'odometry': ODOMETRY_TYPE, 'pose': POSE_COV_STAMPED_TYPE}
_DECODERS: dict[str, Callable[..., object]] = {
    'gnss': decode_navsatfix_many, 'gnss_velocity': decode_twist_cov_stamped_many,
    'baro': decode_fluid_pressure_many, 'odometry': decode_odometry_many,
    'pose': decode_pose_cov_stamped_many}
#: ``custom_data`` keys of the world frame's WGS-84 datum: latitude, longitude (deg) and
#: ellipsoidal altitude (m).
DATUM_KEYS = ('gnss_datum_latitude_deg', 'gnss_datum_longitude_deg', 'gnss_datum_altitude_m')


@dataclass(frozen=True, eq=False)
class AidingBatches:
    """The decoded aiding topics of one bag; None where no topic is configured.

    A configured topic without messages gives an empty batch (an outage for the whole
    bag), not None.  ``datum`` is the bag's ``gnss_datum_*`` custom data, or None.
    """

    gnss: NavSatFixBatch | None = None
    gnss_velocity: TwistBatch | None = None
    baro: FluidPressureBatch | None = None
    odometry: PoseBatch | None = None
    pose: PoseBatch | None = None
    datum: tuple[float, float, float] | None = None
    topics: Mapping[str, str] = field(default_factory=dict)   # source -> topic read

    def counts(self) -> dict[str, int]:
        """Messages per configured source."""
        return {name: len(getattr(self, name)) for name in self.topics}


def read_custom_data(path: str | os.PathLike[str]) -> dict[str, str]:
    """The bag's ``metadata.yaml`` ``custom_data`` strings ({} when it has none, ROS 1).

    Raises
    ------
    BagError
        Missing path, not a bag, or a file the storage library cannot open.
    """
    with _open(path) as (reader, _, p), _translated(p, 'read the metadata of'):
        # rosbags' rosbag2 reader keeps metadata.yaml in its storage's ReaderMetadata
        meta = getattr(getattr(reader, 'storage', None), 'metadata', None)
        custom = getattr(meta, 'custom', None) or {}
        return {str(k): str(v) for k, v in dict(custom).items()}


def bag_datum(custom_data: Mapping[str, str], path: str = '') -> tuple[float, float, float] | None:
    """``(lat deg, lon deg, alt m)`` from :data:`DATUM_KEYS` of ``custom_data``, or None.

    Raises
    ------
    BagError
        Some but not all keys are present, or a value is not a finite number in range; the
        message names the key and the value.
    """
    have = [k for k in DATUM_KEYS if k in custom_data]
    if not have:
        return None
    if len(have) != len(DATUM_KEYS):
        missing = sorted(set(DATUM_KEYS) - set(have))
        msg = f'bag {path!r}: custom_data has {have!r} but not {missing!r} (GNSS datum)'
        raise BagError(msg)
    out = []
    for key, limit in zip(DATUM_KEYS, (90.0, 180.0, 1e6), strict=True):
        raw = custom_data[key]
        try:
            v = float(raw)
        except ValueError:
            v = math.nan
        if not (math.isfinite(v) and abs(v) <= limit):
            msg = (f'bag {path!r}: custom_data {key} must be a number in '
                   f'[-{limit:g}, {limit:g}], got {raw!r}')
            raise BagError(msg)
        out.append(v)
    return (out[0], out[1], out[2])


def read_aiding(path: str | os.PathLike[str], *, gnss: str = '', gnss_velocity: str = '',
                baro: str = '', odometry: str = '', pose: str = '') -> AidingBatches:
    """Decode the configured aiding topics of a bag ('' = that source is off).

    Parameters
    ----------
    path
        rosbag2 directory (MCAP or sqlite3), bare ``.mcap``/``.db3`` or ROS 1 ``.bag``.
    gnss, gnss_velocity, baro, odometry, pose
        Topic of each source, of the type in :data:`AIDING_TYPES` (the shared bags:
        ``/gnss/fix``, ``/gnss/vel``, ``/baro``).

    Raises
    ------
    BagError
        A configured topic is missing or of another type (the message names the topic and
        lists the bag's topics), the data cannot be decoded, or the bag's datum custom data
        is malformed.
    """
    p = Path(path)
    wanted = {name: topic for name, topic in (
        ('gnss', gnss), ('gnss_velocity', gnss_velocity), ('baro', baro),
        ('odometry', odometry), ('pose', pose)) if topic}
    types = list_topics(p)
    decoded: dict[str, object] = {}
    for name, topic in wanted.items():
        msgtype = AIDING_TYPES[name]
        _, bufs = _topic_messages(p, types, topic, (msgtype,), None)
        try:
            decoded[name] = _DECODERS[name](bufs)
        except InputError as err:
            msg = f'cannot decode {msgtype} messages of topic {topic!r} in {str(p)!r}: {err}'
            raise BagError(msg) from err
    datum = bag_datum(read_custom_data(p), str(p))
    return AidingBatches(**decoded, datum=datum, topics=wanted)  # type: ignore[arg-type]
