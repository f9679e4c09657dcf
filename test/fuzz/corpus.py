"""Corpus generator for the replay fuzz suite (issue 14): corrupt or odd replay inputs.

``make_corpus(root, n, seed)`` writes ``n`` cases under ``root``, deterministically for a
seed: variants of six small valid bags (rosbag2 MCAP directory, bare ``.mcap``, zstd and
lz4 chunked ``.mcap`` of the ``mcap`` library, rosbag2 sqlite3 directory, ROS 1 ``.bag``)
with truncations at many offsets, flipped and zeroed bytes, bad ``metadata.yaml``, wrong
message types and payloads, corrupt compressed chunks and corrupt sqlite3 rows.

Every case may replay (``ok``) or fail with the one-line error (``clean``); anything else
- a traceback, another exit code, a hang, output left behind, memory growth - is a defect
(see ``runner.py``).
"""

from __future__ import annotations

import shutil
import sqlite3
import struct
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from double_integrator_ros.bag import GroundTruth, list_topics, read_raw, write_bag, write_imu_bag
from double_integrator_ros.bag.reader import _typestore
from double_integrator_ros.msgcodec import IMU_TYPE, ODOMETRY_TYPE, ImuBatch

#: Replay options that fit the short bags (3 s): small grid, short horizons, no plots.
REPLAY_ARGS = ('--no-plots', '--no-progress', '--horizons', '0.5,1', '--window-step', '0.5',
               '--grid-epsilon', '0.3', '--grid-alpha3', '0.5,1')
BASES = ('mcap_dir', 'mcap_file', 'zstd', 'lz4', 'sqlite3', 'ros1')


@dataclass(frozen=True)
class Case:
    """One replay input: ``path`` (file or directory), made from ``base`` by ``mutation``."""

    name: str
    base: str
    mutation: str
    path: Path


def _imu_gt(n: int = 300, rate_hz: float = 100.0) -> tuple[ImuBatch, GroundTruth]:
    t = np.arange(n) / rate_hz
    st = 1_685_620_800_000_000_000 + np.round(t * 1e9).astype(np.int64)
    w = 2 * np.pi * 0.5
    acc = np.zeros((n, 3))
    acc[:, 0] = -0.4 * w * w * np.sin(w * t)
    acc[:, 2] = 9.80665
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    imu = ImuBatch(st, 'imu_link', q, np.zeros(n), np.zeros((n, 3)), acc, ('imu_link',))
    k = slice(None, None, 5)
    pos = np.zeros((st[k].size, 3))
    pos[:, 0] = 0.4 * np.sin(w * t[k])
    vel = np.zeros_like(pos)
    vel[:, 0] = 0.4 * w * np.cos(w * t[k])
    gt = GroundTruth(st[k], pos, q[k], vel, 'world', 'base_link', ODOMETRY_TYPE,
                     '/ground_truth/odom')
    return imu, gt


def _mcap_lib_file(path: Path, src: Path, compression: str) -> Path:
    """The messages of ``src`` as an MCAP file of the ``mcap`` library, small chunks."""
    from mcap.writer import CompressionType, Writer

    ts = _typestore()
    ctype = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4}[compression]
    with path.open('wb') as f:
        w = Writer(f, compression=ctype, chunk_size=8192)
        w.start(profile='ros2', library='fuzz')
        msgs = []
        for topic, mt in list_topics(src).items():
            sid = w.register_schema(mt, 'ros2msg',
                                    ts.generate_msgdef(mt, ros_version=2)[0].encode())
            cid = w.register_channel(topic, 'cdr', sid)
            st, data = read_raw(src, topic)
            msgs += [(int(t), cid, d) for t, d in zip(st, data, strict=True)]
        for t, cid, d in sorted(msgs, key=lambda m: m[0]):
            w.add_message(cid, t, d, t)
        w.finish()
    return path


def make_bases(root: Path) -> dict[str, Path]:
    """The six valid bags every case starts from (written once under ``root/base``)."""
    d = root / 'base'
    if d.exists():
        shutil.rmtree(d)
    d.mkdir(parents=True)
    imu, gt = _imu_gt()
    out = {'mcap_dir': write_imu_bag(d / 'mcap_dir', imu, gt),
           'mcap_file': write_imu_bag(d / 'mcap_file.mcap', imu, gt, 'mcapfile'),
           'sqlite3': write_imu_bag(d / 'sqlite3', imu, gt, 'sqlite3'),
           'ros1': write_imu_bag(d / 'ros1.bag', imu, gt, 'ros1')}
    out['zstd'] = _mcap_lib_file(d / 'zstd.mcap', out['mcap_dir'], 'zstd')
    out['lz4'] = _mcap_lib_file(d / 'lz4.mcap', out['mcap_dir'], 'lz4')
    return out


def _data_file(bag: Path) -> Path:
    """The file whose bytes a mutation changes: the bag file, or the storage file inside."""
    if bag.is_file():
        return bag
    return next(p for p in sorted(bag.iterdir()) if p.suffix in ('.mcap', '.db3'))


def _copy(src: Path, dst: Path) -> Path:
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copy(src, dst)
    return dst


def _chunk_data_spans(raw: bytes) -> list[tuple[int, int]]:
    """(start, end) of the compressed data of every top-level chunk of an MCAP file."""
    spans = []
    pos = 8
    while pos + 9 <= len(raw):
        op = raw[pos]
        (ln,) = struct.unpack_from('<Q', raw, pos + 1)
        if op == 0x06:
            (clen,) = struct.unpack_from('<I', raw, pos + 9 + 28)
            at = pos + 9 + 32 + clen
            (csize,) = struct.unpack_from('<Q', raw, at)
            spans.append((at + 8, at + 8 + csize))
        if op == 0x0F:
            break
        pos += 9 + ln
    return spans


# ------------------------------------------------------------------------- mutations
Mutation = Callable[[np.random.Generator, Path, dict[str, Path]], str]


def _truncate(rng: np.random.Generator, bag: Path, bases: dict[str, Path]) -> str:
    f = _data_file(bag)
    raw = f.read_bytes()
    # anywhere, the first/last hundred bytes (headers, footer, summary) weighted up
    choice = rng.integers(3)
    at = (int(rng.integers(0, len(raw))) if choice == 0 else int(rng.integers(0, 100))
          if choice == 1 else len(raw) - int(rng.integers(1, 200)))
    f.write_bytes(raw[:max(at, 0)])
    return f'truncate@{at}/{len(raw)}'


def _flip(rng: np.random.Generator, bag: Path, bases: dict[str, Path]) -> str:
    f = _data_file(bag)
    raw = bytearray(f.read_bytes())
    k = int(rng.choice([1, 1, 1, 2, 8, 64]))
    where = (rng.integers(0, len(raw), k) if rng.random() < 0.6
             else len(raw) - 1 - rng.integers(0, min(len(raw), 4000), k))   # summary/index
    for i in where.tolist():
        raw[i] ^= int(rng.integers(1, 256))
    f.write_bytes(bytes(raw))
    return f'flip{k}@{int(where[0])}'


def _zero(rng: np.random.Generator, bag: Path, bases: dict[str, Path]) -> str:
    f = _data_file(bag)
    raw = bytearray(f.read_bytes())
    n = int(rng.choice([1, 8, 64, 4096]))
    at = int(rng.integers(0, max(1, len(raw) - n)))
    raw[at:at + n] = bytes(min(n, len(raw) - at))
    f.write_bytes(bytes(raw))
    return f'zero{n}@{at}'


def _compressed_chunk(rng: np.random.Generator, bag: Path, bases: dict[str, Path]) -> str:
    f = _data_file(bag)
    raw = bytearray(f.read_bytes())
    spans = _chunk_data_spans(bytes(raw)) or [(8, len(raw))]
    lo, hi = spans[int(rng.integers(len(spans)))]
    if rng.random() < 0.3:
        at = lo                                  # the frame header
    else:
        at = int(rng.integers(lo, max(lo + 1, hi)))
    n = int(rng.choice([1, 4, 32]))
    for i in range(at, min(at + n, len(raw))):
        raw[i] ^= int(rng.integers(1, 256))
    f.write_bytes(bytes(raw))
    return f'chunk{n}@{at}'


_YAML_EDITS: list[tuple[str, Callable[[str], str]]] = [
    ('not yaml', lambda y: y.replace('rosbag2_bagfile_information:', 'rosbag2: [1, 2')),
    ('empty', lambda y: ''),
    ('no info key', lambda y: y.replace('rosbag2_bagfile_information', 'something_else')),
    ('list', lambda y: '- 1\n- 2\n'),
    ('compression zstd file', lambda y: y.replace("compression_format: ''",
                                                  'compression_format: zstd').replace(
        "compression_mode: ''", 'compression_mode: FILE')),
    ('compression zstd message', lambda y: y.replace("compression_format: ''",
                                                     'compression_format: zstd').replace(
        "compression_mode: ''", 'compression_mode: MESSAGE')),
    ('compression only format', lambda y: y.replace("compression_format: ''",
                                                    'compression_format: zstd')),
    ('compression bogus', lambda y: y.replace("compression_mode: ''",
                                              'compression_mode: BOGUS')),
    ('storage sqlite3', lambda y: y.replace('storage_identifier: mcap',
                                            'storage_identifier: sqlite3')),
    ('storage bogus', lambda y: y.replace('storage_identifier: mcap',
                                          'storage_identifier: nope')),
    ('version 99', lambda y: y.replace('version: 9', 'version: 99')),
    ('version str', lambda y: y.replace('version: 9', 'version: nine')),
    ('missing file', lambda y: y.replace('_0.mcap', '_9.mcap')),
    ('path escape', lambda y: y.replace('- mcap_dir_0.mcap', '- ../../etc/passwd')),
    ('type mismatch', lambda y: y.replace('type: sensor_msgs/msg/Imu',
                                          'type: std_msgs/msg/String')),
    ('type unknown', lambda y: y.replace('type: sensor_msgs/msg/Imu', 'type: foo/msg/Bar')),
    ('counts huge', lambda y: y.replace('message_count: 300', 'message_count: 99999999999')),
    ('duration negative', lambda y: y.replace('nanoseconds: 2990000000',
                                              'nanoseconds: -5')),
    ('qos garbage', lambda y: y.replace('offered_qos_profiles: []',
                                        "offered_qos_profiles: '- {depth: x}'")),
    ('binary', lambda y: y[:200] + '\x00\x01\x02\xff' + y[200:]),
    # valid YAML, but parsed whole: refused above bag.MAX_TEXT_BYTES, never a long stall
    ('huge comment', lambda y: y + '#' + 'x' * (2 << 20) + '\n'),
]


def _metadata(rng: np.random.Generator, bag: Path, bases: dict[str, Path]) -> str:
    meta = bag / 'metadata.yaml'
    name, edit = _YAML_EDITS[int(rng.integers(len(_YAML_EDITS)))]
    meta.write_text(edit(meta.read_text()), encoding='utf-8', errors='surrogateescape')
    return f'metadata:{name}'


def _sqlite_rows(rng: np.random.Generator, bag: Path, bases: dict[str, Path]) -> str:
    db = _data_file(bag)
    con = sqlite3.connect(db)
    what = int(rng.integers(5))
    with con:
        if what == 0:
            con.execute('UPDATE messages SET data = randomblob(abs(random()) % 400) '
                        'WHERE id % 7 = 3')
            kind = 'random blobs'
        elif what == 1:
            con.execute("UPDATE messages SET data = substr(data, 1, 20)")
            kind = 'short blobs'
        elif what == 2:
            con.execute('UPDATE messages SET topic_id = 99 WHERE id % 5 = 0')
            kind = 'dangling topic ids'
        elif what == 3:
            con.execute("UPDATE topics SET type = 'nav_msgs/msg/Odometry' WHERE id = 1")
            kind = 'wrong topic type'
        else:
            con.execute('UPDATE messages SET timestamp = -timestamp WHERE id % 11 = 0')
            kind = 'negative stamps'
    con.close()
    return f'sqlite:{kind}'


def _wrong_types(rng: np.random.Generator, bag: Path, bases: dict[str, Path]) -> str:
    """A fresh bag (replacing ``bag``): Imu topic with other payloads, or other types."""
    shutil.rmtree(bag) if bag.is_dir() else bag.unlink()
    imu, gt = _imu_gt()
    st = imu.stamp_ns
    src = bases['mcap_dir']
    _, odom = read_raw(src, '/ground_truth/odom')
    _, imus = read_raw(src, '/imu/data')
    what = int(rng.integers(5))
    if what == 0:      # Odometry bytes declared as Imu
        topics = [('/imu/data', IMU_TYPE, st[:len(odom)], odom)]
    elif what == 1:    # random bytes declared as Imu
        topics = [('/imu/data', IMU_TYPE, st, [rng.bytes(int(rng.integers(0, 400)))
                                               for _ in range(st.size)])]
    elif what == 2:    # Imu bytes as ground truth
        topics = [('/imu/data', IMU_TYPE, st, imus),
                  ('/ground_truth/odom', ODOMETRY_TYPE, st, imus)]
    elif what == 3:    # ground truth with another type under the default name
        topics = [('/imu/data', IMU_TYPE, st, imus),
                  ('/ground_truth/odom', IMU_TYPE, st, imus)]
    else:              # Imu payloads with one byte flipped each (lengths, floats, strings)
        bad = []
        for m in imus:
            b = bytearray(m)
            b[int(rng.integers(len(b)))] ^= int(rng.integers(1, 256))
            bad.append(bytes(b))
        topics = [('/imu/data', IMU_TYPE, st, bad)]
    storage = 'mcap' if rng.random() < 0.7 else 'sqlite3'
    write_bag(bag, topics, storage)
    return f'types:{what}:{storage}'


_MUTATIONS: dict[str, tuple[Mutation, tuple[str, ...]]] = {
    'truncate': (_truncate, BASES),
    'flip': (_flip, BASES),
    'zero': (_zero, BASES),
    'compressed': (_compressed_chunk, ('zstd', 'lz4')),
    'metadata': (_metadata, ('mcap_dir',)),
    'sqlite': (_sqlite_rows, ('sqlite3',)),
    'types': (_wrong_types, ('mcap_dir',)),
}
#: Relative frequency of each mutation in a corpus.
_WEIGHTS = {'truncate': 4, 'flip': 5, 'zero': 2, 'compressed': 3, 'metadata': 2, 'sqlite': 1,
            'types': 1}


def make_corpus(root: Path, n: int, seed: int = 0, bases: dict[str, Path] | None = None
                ) -> list[Case]:
    """``n`` cases under ``root/cases`` (deterministic for ``seed``); the valid bases first.

    The first six cases are the unmodified bases (each must replay: a base that fails makes
    every variant of it meaningless).
    """
    rng = np.random.default_rng(seed)
    bases = bases or make_bases(root)
    d = root / 'cases'
    if d.exists():
        shutil.rmtree(d)
    d.mkdir(parents=True)
    cases = [Case(f'valid_{b}', b, 'none', p) for b, p in bases.items()][:n]
    names = list(_WEIGHTS)
    w = np.array([_WEIGHTS[k] for k in names], float)
    for i in range(len(cases), n):
        kind = names[int(rng.choice(len(names), p=w / w.sum()))]
        fn, allowed = _MUTATIONS[kind]
        base = allowed[int(rng.integers(len(allowed)))]
        src = bases[base]
        dst = _copy(src, d / f'{i:04d}_{kind}_{base}{src.suffix}')
        what = fn(rng, dst, bases)
        cases.append(Case(dst.name, base, what, dst))
    return cases
