"""rosbag2 / MCAP / ROS 1 bag reading and writing (rosbags + the package's CDR codec).

Reading decodes whole topics in bulk (:func:`read_imu`, :func:`read_ground_truth`, the
aiding topics with :func:`read_aiding`);
:func:`iter_raw` streams undecoded CDR messages; :func:`write_bag` writes atomically.
"""

from ._bounds import MAX_TEXT_BYTES
from .aiding import (
    AIDING_TYPES,
    DATUM_KEYS,
    AidingBatches,
    bag_datum,
    read_aiding,
    read_custom_data,
)
from .reader import (
    DEFAULT_GT_TOPIC,
    GT_TYPES,
    BagInfo,
    GroundTruth,
    bag_info,
    iter_raw,
    list_topics,
    read_ground_truth,
    read_imu,
    read_raw,
)
from .writer import (
    STORAGES,
    MessageRows,
    TopicData,
    encode_ground_truth,
    encode_imu_batch,
    write_bag,
    write_imu_bag,
)

__all__ = ['AIDING_TYPES', 'DATUM_KEYS', 'DEFAULT_GT_TOPIC', 'GT_TYPES', 'MAX_TEXT_BYTES',
           'STORAGES', 'AidingBatches', 'BagInfo', 'GroundTruth', 'MessageRows', 'TopicData',
           'bag_datum', 'bag_info', 'encode_ground_truth', 'encode_imu_batch', 'iter_raw',
           'list_topics', 'read_aiding', 'read_custom_data', 'read_ground_truth', 'read_imu',
           'read_raw', 'write_bag', 'write_imu_bag']
