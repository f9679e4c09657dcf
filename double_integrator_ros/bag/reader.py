"""Reading rosbag2 (MCAP, sqlite3), bare ``.mcap``/``.db3`` and ROS 1 ``.bag`` files.

Messages are never deserialised one by one: the raw CDR bytes of a topic are collected and
decoded in bulk by :mod:`double_integrator_ros.msgcodec` (ROS 1 messages are first converted
byte-wise to CDR with rosbags).  Every failure of the storage libraries is translated into
:class:`~double_integrator_ros.core.errors.BagError` naming the file (and topic).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Collection, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path, PurePath
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import BagError, InputError
from ..core.frames import rotate
from ..msgcodec import (
    IMU_TYPE,
    ODOMETRY_TYPE,
    POINT_STAMPED_TYPE,
    POSE_STAMPED_TYPE,
    ImuBatch,
    PoseBatch,
    decode_imu_many,
    decode_odometry_many,
    decode_point_stamped_many,
    decode_pose_stamped_many,
)
from ._bounds import check_db3, check_metadata
from ._mcap_read import FastPathUnavailable, check_file, read_topic

if TYPE_CHECKING:
    from rosbags.interfaces import Connection
    from rosbags.typesys.store import Typestore

__all__ = ['DEFAULT_GT_TOPIC', 'GT_TYPES', 'BagInfo', 'GroundTruth', 'bag_info', 'iter_raw',
           'list_topics', 'read_ground_truth', 'read_imu', 'read_raw']

#: Ground-truth topic used when present and no topic is given.
DEFAULT_GT_TOPIC = '/ground_truth/odom'
#: Message types accepted as ground truth, in order of preference for the default topic.
GT_TYPES: tuple[str, ...] = (ODOMETRY_TYPE, POSE_STAMPED_TYPE, POINT_STAMPED_TYPE)
_GT_DECODERS: dict[str, Callable[[Sequence[bytes]], PoseBatch]] = {
    ODOMETRY_TYPE: decode_odometry_many,
    POSE_STAMPED_TYPE: decode_pose_stamped_many,
    POINT_STAMPED_TYPE: decode_point_stamped_many,
}
#: Called as ``progress(done, total)`` while reading (``total`` from the bag's index).
ProgressFn = Callable[[int, int], None]
_PROGRESS_EVERY = 1 << 14


@lru_cache(maxsize=1)
def _typestore() -> Typestore:
    """ROS 2 Jazzy type store (ROS 1 <-> CDR conversion, message definitions)."""
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


@contextmanager
def _translated(path: Path, what: str) -> Iterator[None]:
    """Turn the storage libraries' exceptions into :class:`BagError` (``what`` = context).

    rosbags (and sqlite3, apsw, zstd, lz4 below it) parse untrusted bytes; whatever they
    raise on a bad file - their own errors, ``struct.error``, ``TypeError`` from ``ord()``
    on a short read, a decompressor's error, ``MemoryError`` from a length they trusted -
    means the file cannot be read, so every ``Exception`` becomes a one-line BagError.
    """
    try:
        yield
    except BagError:
        raise
    except Exception as err:  # noqa: BLE001 - the library boundary, see the docstring
        # one line: YAML and sqlite errors span several (the CLI prints one line)
        why = f'{type(err).__name__}: {" ".join(str(err).split())}'[:500]
        if type(err) in (OSError, PermissionError, FileNotFoundError, IsADirectoryError):
            # the file system, not the content (e.g. a file listed in metadata.yaml is gone)
            msg = f'cannot {what} {str(path)!r}: {why}'
        else:
            msg = f'cannot {what} {str(path)!r}: the file is corrupt or truncated ({why})'
        raise BagError(msg) from err


def _kind(path: Path) -> str:
    """'ros2' (directory, .mcap, .db3) or 'ros1' (.bag); BagError if not a bag."""
    if not path.exists():
        msg = f'bag path does not exist: {str(path)!r}'
        raise BagError(msg)
    if path.is_dir():
        if not (path / 'metadata.yaml').is_file():
            inside = sorted(p.name for p in path.iterdir())[:8]
            msg = (f'not a rosbag2 directory (no metadata.yaml): {str(path)!r}, '
                   f'contains {inside!r}')
            raise BagError(msg)
        check_metadata(path)            # parsed whole on every open: bounded first
        return 'ros2'
    suffix = path.suffix.lower()
    if suffix in ('.mcap', '.db3'):
        return 'ros2'
    if suffix == '.bag':
        return 'ros1'
    msg = (f'not a bag: {str(path)!r} (want a rosbag2 directory, a .mcap or .db3 file, '
           f'or a ROS 1 .bag file)')
    raise BagError(msg)


@contextmanager
def _open(path: str | os.PathLike[str]) -> Iterator[tuple[object, str, Path]]:
    """Open a bag with rosbags; yields (reader, kind, path)."""
    p = Path(path)
    kind = _kind(p)
    with _translated(p, 'open bag'):
        if p.is_file() and p.stat().st_size == 0:
            msg = f'cannot open bag {str(p)!r}: the file is empty (0 bytes)'
            raise BagError(msg)
        # rosbags trusts the length fields of MCAP records (a flipped byte allocates
        # exabytes): check the framing of every MCAP file against its size first
        for f in _mcap_files(p) or ():
            check_file(f)
        # rosbags parses the QoS YAML of every topic of a sqlite3 file whole
        for f in [p] if p.suffix.lower() == '.db3' else sorted(p.glob('*.db3')):
            check_db3(f)
        if kind == 'ros1':
            from rosbags.rosbag1 import Reader as Reader1
            reader: object = Reader1(p)
        else:
            from rosbags.rosbag2 import Reader as Reader2
            reader = Reader2(p)
        reader.open()  # type: ignore[attr-defined]
    try:
        yield reader, kind, p
    finally:
        with _translated(p, 'close bag'):
            reader.close()  # type: ignore[attr-defined]


@dataclass(frozen=True)
class BagInfo:
    """Summary of a bag: topics with type and message count, log-time span in ns.

    ``end_ns`` is exclusive (last log time + 1, as rosbags reports it); both are 0 for a bag
    without messages.
    """

    path: str
    kind: str                       # 'ros2' or 'ros1'
    topics: dict[str, str]          # topic -> ROS 2 type name (e.g. sensor_msgs/msg/Imu)
    counts: dict[str, int]          # topic -> message count from the bag's index
    start_ns: int
    end_ns: int

    @property
    def message_count(self) -> int:
        """Total number of messages."""
        return sum(self.counts.values())


def _topics(reader: object) -> tuple[dict[str, str], dict[str, int]]:
    types: dict[str, str] = {}
    counts: dict[str, int] = {}
    for conn in reader.connections:  # type: ignore[attr-defined]
        prev = types.setdefault(conn.topic, conn.msgtype)
        if prev != conn.msgtype:
            types[conn.topic] = f'{prev}|{conn.msgtype}'
        counts[conn.topic] = counts.get(conn.topic, 0) + max(int(conn.msgcount), 0)
    return types, counts


def bag_info(path: str | os.PathLike[str]) -> BagInfo:
    """Topics, types, message counts and time span of a bag (no message is read).

    Raises
    ------
    BagError
        Missing path, not a bag, or a file the storage library cannot open.
    """
    with _open(path) as (reader, kind, p), _translated(p, 'read the index of'):
        types, counts = _topics(reader)
        start = int(reader.start_time) if counts and sum(counts.values()) else 0  # type: ignore
        end = int(reader.end_time) if counts and sum(counts.values()) else 0  # type: ignore
    return BagInfo(str(p), kind, types, counts, start, end)


def list_topics(path: str | os.PathLike[str]) -> dict[str, str]:
    """``{topic: message type}`` of a bag, ROS 2 type names (ROS 1 names are mapped).

    Raises
    ------
    BagError
        Missing path, not a bag, or a file the storage library cannot open.
    """
    return bag_info(path).topics


def _select(p: Path, types: dict[str, str], topic: str, wanted: Collection[str]) -> None:
    if topic not in types:
        avail = ', '.join(f'{t} ({m})' for t, m in sorted(types.items())) or 'none'
        msg = f'topic {topic!r} not in bag {str(p)!r}; available topics: {avail}'
        raise BagError(msg)
    if types[topic] not in wanted:
        msg = (f'topic {topic!r} in bag {str(p)!r} has message type {types[topic]!r}, '
               f'expected {" or ".join(wanted)}')
        raise BagError(msg)


def _messages(reader: object, kind: str, p: Path, conns: list[Connection],
              progress: ProgressFn | None, total: int) -> Iterator[tuple[Connection, int, bytes]]:
    """Raw messages (CDR bytes; ROS 1 converted) of ``conns`` in log-time order."""
    ts = _typestore() if kind == 'ros1' else None
    done = 0
    with _translated(p, 'read messages from'):
        for conn, stamp, data in reader.messages(connections=conns):  # type: ignore
            if ts is not None:
                data = bytes(ts.ros1_to_cdr(data, conn.msgtype))
            yield conn, stamp, data
            done += 1
            if progress is not None and not done % _PROGRESS_EVERY:
                progress(done, total)
    if progress is not None:
        progress(done, total)


def iter_raw(path: str | os.PathLike[str], topics: Collection[str] | None = None
             ) -> Iterator[tuple[str, int, bytes]]:
    """Yield ``(topic, log_time_ns, cdr_bytes)`` for every message, without decoding.

    ROS 1 messages are converted to CDR (so every consumer sees one wire format); the stamp
    is the bag's log/receive time, not ``header.stamp``.

    Parameters
    ----------
    path
        Bag directory or file.
    topics
        Only these topics (all when None); a name not in the bag raises :class:`BagError`.
    """
    with _open(path) as (reader, kind, p):
        types, counts = _topics(reader)
        conns = list(reader.connections)  # type: ignore[attr-defined]
        if topics is not None:
            for t in topics:
                _select(p, types, t, {types.get(t, '')})
            conns = [c for c in conns if c.topic in set(topics)]
        if not conns:
            return
        for conn, stamp, data in _messages(reader, kind, p, conns, None, 0):
            yield conn.topic, stamp, data


def read_raw(path: str | os.PathLike[str], topic: str, msgtypes: Collection[str] = (),
             progress: ProgressFn | None = None) -> tuple[np.ndarray, list[bytes]]:
    """All messages of one topic: ``(log_time_ns int64 (N,), [cdr_bytes] * N)``.

    Raises
    ------
    BagError
        Topic missing (the message lists the available topics), wrong message type (when
        ``msgtypes`` is given), or a corrupt/truncated file.
    """
    with _open(path) as (reader, kind, p):
        types, counts = _topics(reader)
        _select(p, types, topic, msgtypes or {types.get(topic, '')})
        conns = [c for c in reader.connections if c.topic == topic]  # type: ignore
        stamps: list[int] = []
        data: list[bytes] = []
        add_s, add_d = stamps.append, data.append
        for _, st, raw in _messages(reader, kind, p, conns, progress, counts.get(topic, 0)):
            add_s(st)
            add_d(raw)
    return np.array(stamps, dtype=np.int64), data


def _mcap_files(p: Path) -> list[Path] | None:
    """The MCAP file(s) of a bag when the vectorised reader applies, else None."""
    if p.is_file():
        return [p] if p.suffix.lower() == '.mcap' else None
    try:
        from ruamel.yaml import YAML

        info = YAML(typ='safe').load((p / 'metadata.yaml').read_text())
        info = info['rosbag2_bagfile_information']
        if info.get('storage_identifier') != 'mcap' or info.get('compression_mode'):
            return None
        files = [p / PurePath(str(x)).name for x in info['relative_file_paths']]
    except Exception:  # noqa: BLE001 - any doubt: rosbags reads the bag instead
        return None
    return files if files and all(f.is_file() for f in files) else None


def _topic_messages(p: Path, types: dict[str, str], topic: str, msgtypes: Collection[str],
                    progress: ProgressFn | None
                    ) -> tuple[np.ndarray, Sequence[bytes] | np.ndarray]:
    """``(log_time_ns, payloads)`` of one topic: vectorised MCAP path, else rosbags.

    The payloads are a 2-D uint8 array when every message has the same size (the MCAP
    path), else a list of bytes.
    """
    _select(p, types, topic, msgtypes)
    files = _mcap_files(p)
    if files is not None:
        try:
            parts = [read_topic(f, topic) for f in files]
        except BagError:
            raise                   # corrupt (the fast path checks chunk CRCs)
        except (FastPathUnavailable, OSError):
            parts = None
        if parts is not None:
            t = np.concatenate([x.log_time_ns for x in parts])
            if len(parts) == 1:
                data = parts[0].payload
            else:
                order = np.argsort(t, kind='stable')
                t = t[order]
                flat: list[bytes] = []
                for x in parts:
                    pl = x.payload
                    flat.extend(pl.view(f'V{pl.shape[1]}').ravel().tolist()
                                if isinstance(pl, np.ndarray) else pl)
                data = [flat[i] for i in order.tolist()]
            if progress is not None:
                progress(len(t), len(t))
            return t, data
    return read_raw(p, topic, msgtypes, progress)


def _first_of_type(types: dict[str, str], msgtype: str) -> str | None:
    return next((t for t, m in types.items() if m == msgtype), None)


def read_imu(path: str | os.PathLike[str], topic: str | None = None,
             progress: ProgressFn | None = None) -> ImuBatch:
    """IMU samples of a bag, decoded in bulk; stamps are ``header.stamp`` (int64 ns).

    Parameters
    ----------
    path
        rosbag2 directory (MCAP or sqlite3), bare ``.mcap``/``.db3`` or ROS 1 ``.bag``.
    topic
        ``sensor_msgs/msg/Imu`` topic; default the first Imu topic of the bag.
    progress
        Optional ``progress(done, total)`` callback (message counts).

    Raises
    ------
    BagError
        Missing/unknown file, no Imu topic, topic missing, wrong type, no messages, corrupt
        or truncated data (including undecodable CDR).
    """
    p = Path(path)
    types = list_topics(p)
    if not types:
        msg = f'bag {str(p)!r} is empty (no topics, no messages)'
        raise BagError(msg)
    if topic is None:
        topic = _first_of_type(types, IMU_TYPE)
        if topic is None:
            avail = ', '.join(f'{t} ({m})' for t, m in sorted(types.items())) or 'none'
            msg = f'no {IMU_TYPE} topic in bag {str(p)!r}; available topics: {avail}'
            raise BagError(msg)
    _, bufs = _topic_messages(p, types, topic, (IMU_TYPE,), progress)
    if not len(bufs):
        msg = f'topic {topic!r} in bag {str(p)!r} has no messages'
        raise BagError(msg)
    try:
        return decode_imu_many(bufs)
    except InputError as err:
        msg = f'cannot decode {IMU_TYPE} messages of topic {topic!r} in {str(p)!r}: {err}'
        raise BagError(msg) from err


@dataclass(frozen=True, eq=False)
class GroundTruth:
    """Reference trajectory from a bag, world-frame quantities (SI units).

    ``velocity_world_mps`` is Odometry's ``twist.linear`` rotated from ``child_frame_id``
    (body) into ``frame_id`` (world): ``v_world = R(q) v_body``; None for PoseStamped /
    PointStamped (differentiate ``position_m`` if needed).  ``orientation_xyzw`` rotates
    body vectors into the world frame; None for PointStamped.
    """

    stamp_ns: np.ndarray                      # (N,) int64 ns, header.stamp
    position_m: np.ndarray                    # (N, 3) m in frame_id
    orientation_xyzw: np.ndarray | None       # (N, 4) body -> world, or None
    velocity_world_mps: np.ndarray | None     # (N, 3) m/s in frame_id, or None
    frame_id: str
    child_frame_id: str
    msgtype: str
    topic: str = ''
    velocity_body_mps: np.ndarray | None = None   # (N, 3) as stored (Odometry only)

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])


def _gt_from_batch(b: PoseBatch, topic: str, p: Path) -> GroundTruth:
    vel = None
    if b.linear_velocity_mps is not None:
        try:
            vel = rotate(b.orientation_xyzw, b.linear_velocity_mps)
        except InputError as err:
            msg = (f'ground truth {topic!r} in {str(p)!r}: cannot rotate twist.linear to the '
                   f'world frame: {err}')
            raise BagError(msg) from err
    return GroundTruth(b.stamp_ns, b.position_m, b.orientation_xyzw, vel, b.frame_id,
                       b.child_frame_id, b.msgtype, topic, b.linear_velocity_mps)


def read_ground_truth(path: str | os.PathLike[str], topic: str | None = None
                      ) -> GroundTruth | None:
    """Ground truth of a bag (Odometry, PoseStamped or PointStamped), or None if absent.

    Parameters
    ----------
    path
        Bag directory or file.
    topic
        Ground-truth topic; default :data:`DEFAULT_GT_TOPIC` when present, else the first
        Odometry, then PoseStamped, then PointStamped topic; None when there is none.

    Raises
    ------
    BagError
        A given topic is missing, of another type, empty, or the data are corrupt.
    """
    p = Path(path)
    types = list_topics(p)
    if topic is None:
        if types.get(DEFAULT_GT_TOPIC) in GT_TYPES:
            topic = DEFAULT_GT_TOPIC
        else:
            topic = next((t for m in GT_TYPES if (t := _first_of_type(types, m))), None)
        if topic is None:
            return None
    _, bufs = _topic_messages(p, types, topic, GT_TYPES, None)
    if not len(bufs):
        msg = f'ground-truth topic {topic!r} in bag {str(p)!r} has no messages'
        raise BagError(msg)
    try:
        batch = _GT_DECODERS[types[topic]](bufs)
    except InputError as err:
        msg = f'cannot decode {types[topic]} messages of topic {topic!r} in {str(p)!r}: {err}'
        raise BagError(msg) from err
    return _gt_from_batch(batch, topic, p)
