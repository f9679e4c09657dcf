"""Writing rosbag2 bags (MCAP or sqlite3, format version 9), bare MCAP and ROS 1 bags.

MCAP output goes through the package's vectorised chunk writer (:mod:`._mcap`, about ten
times faster than rosbags' per-message writer); sqlite3 and ROS 1 use rosbags' writers.

Output is atomic: everything is written into a hidden temporary sibling directory and
moved into place with one ``os.replace`` when complete, so a failure or an interrupt never
leaves a partial bag behind.  An existing output is refused unless ``overwrite=True``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..core.errors import BagError, InputError
from ..core.frames import rotate
from ..msgcodec import (
    IMU_TYPE,
    ODOMETRY_TYPE,
    POINT_STAMPED_TYPE,
    POSE_STAMPED_TYPE,
    ImuBatch,
    ImuEncoder,
    OdometryEncoder,
    PointStampedEncoder,
    PoseStampedEncoder,
)
from ._mcap import ChannelSpec, MessageRows, write_mcap
from .reader import DEFAULT_GT_TOPIC, GroundTruth, _typestore

__all__ = ['STORAGES', 'MessageRows', 'TopicData', 'encode_ground_truth', 'encode_imu_batch',
           'write_bag', 'write_imu_bag']

#: One output topic: (topic name, ROS 2 message type, stamps int64 ns (N,), N CDR messages
#: as bytes, one (N, size) uint8 array of equal-size messages, e.g. from
#: ``encoder.encode_many(..., as_array=True)``, or a :class:`MessageRows` that encodes them
#: a chunk at a time while the MCAP writer writes).
TopicData = tuple[str, str, npt.ArrayLike, 'Sequence[bytes] | np.ndarray | MessageRows']
#: Storage formats of :func:`write_bag`.
STORAGES: tuple[str, ...] = ('mcap', 'sqlite3', 'ros1', 'mcapfile')
_FILE_SUFFIX = {'ros1': '.bag', 'mcapfile': '.mcap'}


@contextmanager
def _atomic_target(out: Path, overwrite: bool) -> Iterator[Path]:
    """Yield a path in a temporary sibling directory; move it onto ``out`` on success."""
    if out.exists() or out.is_symlink():
        if not overwrite:
            msg = f'output {str(out)!r} exists already; pass overwrite=True to replace it'
            raise BagError(msg)
    parent = out.parent
    if not parent.is_dir():
        msg = f'output directory {str(parent)!r} does not exist'
        raise BagError(msg)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f'.{out.name}.', suffix='.tmp', dir=parent))
    except OSError as err:
        msg = f'cannot create a temporary directory next to {str(out)!r}: {err}'
        raise BagError(msg) from err
    try:
        target = tmp / out.name
        yield target
        if out.exists() or out.is_symlink():
            # keep the old output until the new one is complete, then swap
            trash = tmp / (out.name + '.old')
            os.replace(out, trash)
        os.replace(target, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


_Item = tuple[str, str, np.ndarray, 'Sequence[bytes] | np.ndarray']


def _check_topics(topics: Sequence[TopicData]) -> list[_Item]:
    out: list[_Item] = []
    seen: set[str] = set()
    for item in topics:
        try:
            name, msgtype, stamps, data = item
        except (TypeError, ValueError) as err:
            msg = f'each topic must be (topic, msgtype, stamps_ns, messages), got {item!r:.200}'
            raise InputError(msg) from err
        if not isinstance(name, str) or not name:
            msg = f'topic name must be a non-empty str, got {name!r}'
            raise InputError(msg)
        if name in seen:
            msg = f'topic {name!r} given twice'
            raise InputError(msg)
        seen.add(name)
        st = np.asarray(stamps)
        if st.ndim != 1 or (st.size and not np.issubdtype(st.dtype, np.integer)):
            msg = (f'stamps of topic {name!r} must be a 1-D integer array of ns, got dtype '
                   f'{st.dtype} shape {st.shape}')
            raise InputError(msg)
        if isinstance(data, np.ndarray) and (data.ndim != 2 or data.dtype != np.uint8):
            msg = (f'messages of topic {name!r} given as an array must be 2-D uint8 '
                   f'(N, size), got dtype {data.dtype} shape {data.shape}')
            raise InputError(msg)
        if st.shape[0] != len(data):
            msg = f'topic {name!r} has {st.shape[0]} stamps but {len(data)} messages'
            raise InputError(msg)
        if st.size and st.min() < 0:
            msg = f'stamps of topic {name!r} must be >= 0 ns, got {int(st.min())}'
            raise InputError(msg)
        try:
            _typestore().get_msgdef(msgtype)
        except Exception as err:  # noqa: BLE001 - rosbags raises several types here
            msg = f'unknown message type {msgtype!r} for topic {name!r}'
            raise InputError(msg) from err
        out.append((name, msgtype, st.astype(np.int64, copy=False), data))
    return out


def _merged_order(items: list[_Item]
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(topic index, index within topic, stamp) of all messages, merged by stamp (stable)."""
    if not items:
        return (np.empty(0, np.int64),) * 3  # type: ignore[return-value]
    first = items[0][2]
    if (len(items) > 1 and first.size > 1 and bool(np.all(np.diff(first) > 0))
            and all(it[2] is first or np.array_equal(it[2], first) for it in items[1:])):
        # the replay tool's case: every topic has the same strictly increasing stamps, so
        # the stable merge is the plain interleaving (no sort of K*N stamps)
        k = len(items)
        return (np.tile(np.arange(k, dtype=np.int64), first.size),
                np.repeat(np.arange(first.size, dtype=np.int64), k), np.repeat(first, k))
    stamps = np.concatenate([it[2] for it in items])
    which = np.concatenate([np.full(len(it[2]), k, np.int64) for k, it in enumerate(items)])
    local = np.concatenate([np.arange(len(it[2]), dtype=np.int64) for it in items])
    order = np.argsort(stamps, kind='stable')
    return which[order], local[order], stamps[order]


def _rosbag2_metadata(items: list[_Item], stamps: np.ndarray, file_name: str,
                      custom_data: dict[str, str]) -> dict[str, object]:
    """The ``rosbag2_bagfile_information`` dict of a version-9 bag (as ros2 bag writes)."""
    ts = _typestore()
    n = int(stamps.shape[0])
    start = int(stamps.min()) if n else 0
    duration = int(stamps.max()) - start if n else 0
    return {
        'version': 9,
        'storage_identifier': 'mcap',
        'relative_file_paths': [file_name],
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': n,
        'topics_with_message_count': [
            {'topic_metadata': {'name': name, 'type': msgtype, 'serialization_format': 'cdr',
                                'offered_qos_profiles': [],
                                'type_description_hash': ts.hash_rihs01(msgtype)},
             'message_count': len(data)}
            for name, msgtype, _, data in items],
        'compression_format': '',
        'compression_mode': '',
        'files': [{'path': file_name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': n}],
        'custom_data': custom_data or None,
        'ros_distro': 'jazzy',
    }


def _yaml(obj: object) -> str:
    from io import StringIO

    from ruamel.yaml import YAML

    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    out = StringIO()
    yaml.dump(obj, out)
    return out.getvalue()


def _write_mcap_bag(target: Path, items: list[_Item], custom_data: dict[str, str],
                    bare: bool) -> None:
    """rosbag2 MCAP directory (or a bare ``.mcap`` when ``bare``) via the vectorised writer."""
    ts = _typestore()
    which, local, stamps = _merged_order(items)
    chans = [ChannelSpec(name, msgtype, ts.generate_msgdef(msgtype, ros_version=2)[0], '[]')
             for name, msgtype, _, _ in items]
    datas = [it[3] for it in items]
    if bare:
        info = _rosbag2_metadata(items, stamps, target.name, custom_data)
        write_mcap(target, chans, datas, which, local, stamps, _yaml(info).strip())
        return
    target.mkdir()
    fname = f'{target.name}_0.mcap'
    info = _rosbag2_metadata(items, stamps, fname, custom_data)
    write_mcap(target / fname, chans, datas, which, local, stamps, _yaml(info).strip())
    (target / 'metadata.yaml').write_text(_yaml({'rosbag2_bagfile_information': info}),
                                          encoding='utf-8')


def _write_ros2(target: Path, items: list[_Item], storage: str,
                custom_data: dict[str, str]) -> None:
    """rosbag2 directory through rosbags' writer (sqlite3 storage)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if storage in ('mcap', 'mcapfile') else StoragePlugin.SQLITE3
    ts = _typestore()
    which, local, stamps = _merged_order(items)
    with Writer(target, version=9, storage_plugin=plugin) as writer:
        for key, value in custom_data.items():
            writer.set_custom_data(key, value)
        conns = [writer.add_connection(name, msgtype, typestore=ts)
                 for name, msgtype, _, _ in items]
        datas = [_payloads(it[3]) for it in items]
        write = writer.write
        for k, i, st in zip(which.tolist(), local.tolist(), stamps.tolist(), strict=True):
            write(conns[k], st, datas[k][i])


def _payloads(data: Sequence[bytes] | np.ndarray | MessageRows) -> Sequence[bytes]:
    if isinstance(data, MessageRows):
        data = data.materialise()
    if isinstance(data, np.ndarray):
        return np.ascontiguousarray(data).view(f'V{data.shape[1]}').ravel().tolist()
    return data


def _write_ros1(target: Path, items: list[_Item]
                ) -> None:
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = _typestore()
    ts1 = get_typestore(Stores.ROS1_NOETIC)
    which, local, stamps = _merged_order(items)
    with Writer(target) as writer:
        conns = [writer.add_connection(name, msgtype, typestore=ts1)
                 for name, msgtype, _, _ in items]
        types = [it[1] for it in items]
        datas = [_payloads(it[3]) for it in items]
        for k, i, st in zip(which.tolist(), local.tolist(), stamps.tolist(), strict=True):
            writer.write(conns[k], st, ts.cdr_to_ros1(datas[k][i], types[k]))


def write_bag(out: str | os.PathLike[str], topics: Sequence[TopicData], storage: str = 'mcap',
              *, overwrite: bool = False, custom_data: dict[str, str] | None = None) -> Path:
    """Write CDR messages of several topics into a new bag, merged in time order, atomically.

    Parameters
    ----------
    out
        Output path: a rosbag2 directory for ``storage`` 'mcap' / 'sqlite3', a file for
        'ros1' (``.bag``) and 'mcapfile' (bare ``.mcap``; the suffix is required).
    topics
        ``(topic, msgtype, stamps_ns, messages)`` per topic; ``messages`` are CDR bytes
        (e.g. from :mod:`double_integrator_ros.msgcodec`), ``stamps_ns`` the log times (ns,
        usually the header stamps).  Ties keep the order of ``topics``.
    storage
        One of :data:`STORAGES`.
    overwrite
        Replace an existing output (only once the new one is complete).
    custom_data
        rosbag2 ``metadata.yaml`` custom_data strings (rosbag2 storages only).

    Returns
    -------
    Path
        The output path.

    Raises
    ------
    BagError
        Output exists (without ``overwrite``), parent missing, or the writer failed; no
        partial output is left in any case.
    InputError
        Malformed ``topics`` (the message names the topic and the value).
    """
    if storage not in STORAGES:
        msg = f'storage must be one of {STORAGES}, got {storage!r}'
        raise InputError(msg)
    out_p = Path(out)
    want = _FILE_SUFFIX.get(storage)
    if want and out_p.suffix.lower() != want:
        msg = f'storage {storage!r} writes a {want} file, got output path {str(out_p)!r}'
        raise InputError(msg)
    items = _check_topics(topics)
    cdata = {str(k): str(v) for k, v in (custom_data or {}).items()}
    with _atomic_target(out_p, overwrite) as target:
        try:
            if storage == 'ros1':
                _write_ros1(target, items)
            elif storage == 'sqlite3':
                _write_ros2(target, items, storage, cdata)
            else:
                _write_mcap_bag(target, items, cdata, bare=storage == 'mcapfile')
        except (BagError, InputError):
            raise
        except Exception as err:
            msg = f'cannot write bag {str(out_p)!r} ({type(err).__name__}: {err})'
            raise BagError(msg) from err
    return out_p


def encode_imu_batch(imu: ImuBatch, frame_id: str | None = None) -> list[bytes]:
    """CDR Imu messages of a batch (of the covariances only the orientation's is kept)."""
    ocov = imu.orientation_covariance9()
    return ImuEncoder(imu.frame_id if frame_id is None else frame_id).encode_many(
        imu.stamp_ns, imu.orientation_xyzw, ocov, imu.angular_velocity_rad_s, np.zeros(9),
        imu.linear_acceleration_mps2, np.zeros(9))


def encode_ground_truth(gt: GroundTruth) -> tuple[str, list[bytes]]:
    """``(msgtype, CDR messages)`` of a ground truth, in its own message type.

    For Odometry the twist is stored in the body frame as nav_msgs defines
    (``v_body = R(q)^T v_world``), the inverse of :func:`read_ground_truth`.
    """
    if gt.msgtype == ODOMETRY_TYPE:
        q = gt.orientation_xyzw
        if q is None:
            q = np.tile([0.0, 0.0, 0.0, 1.0], (len(gt), 1))
        if gt.velocity_world_mps is None:
            vb = np.zeros((len(gt), 3))
        else:
            vb = rotate(q, gt.velocity_world_mps, inverse=True)
        enc = OdometryEncoder(gt.frame_id, gt.child_frame_id)
        return ODOMETRY_TYPE, enc.encode_many(gt.stamp_ns, gt.position_m, q, None, vb)
    if gt.msgtype == POSE_STAMPED_TYPE:
        q = gt.orientation_xyzw
        if q is None:
            q = np.tile([0.0, 0.0, 0.0, 1.0], (len(gt), 1))
        return POSE_STAMPED_TYPE, PoseStampedEncoder(gt.frame_id).encode_many(
            gt.stamp_ns, gt.position_m, q)
    if gt.msgtype == POINT_STAMPED_TYPE:
        return POINT_STAMPED_TYPE, PointStampedEncoder(gt.frame_id).encode_many(
            gt.stamp_ns, gt.position_m)
    msg = f'cannot encode ground truth of message type {gt.msgtype!r}'
    raise InputError(msg)


def write_imu_bag(out: str | os.PathLike[str], imu: ImuBatch, gt: GroundTruth | None = None,
                  storage: str = 'mcap', *, imu_topic: str = '/imu/data',
                  gt_topic: str = DEFAULT_GT_TOPIC, overwrite: bool = False,
                  custom_data: dict[str, str] | None = None) -> Path:
    """Write IMU samples (and optionally ground truth) as a bag; log time = header stamp.

    ``storage``: 'mcap' / 'sqlite3' (rosbag2 directory), 'ros1' (``.bag`` file) or
    'mcapfile' (bare ``.mcap``).  See :func:`write_bag` for atomicity and errors.
    """
    topics: list[TopicData] = [(imu_topic, IMU_TYPE, imu.stamp_ns, encode_imu_batch(imu))]
    if gt is not None:
        msgtype, data = encode_ground_truth(gt)
        topics.append((gt_topic, msgtype, gt.stamp_ns, data))
    return write_bag(out, topics, storage, overwrite=overwrite, custom_data=custom_data)
