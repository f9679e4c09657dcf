"""The vectorised MCAP reader/writer agree with rosbags and the mcap library."""

from __future__ import annotations

import io
import zlib
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Chunk, DataEnd, Footer
from mcap.stream_reader import CRCValidationError, StreamReader
from mcap.writer import CompressionType, IndexType, Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2

from double_integrator_ros.bag import MessageRows, read_imu, read_raw, write_bag
from double_integrator_ros.bag import reader as bag_reader
from double_integrator_ros.bag._mcap import crc32_combine
from double_integrator_ros.bag._mcap_read import FastPathUnavailable, fill_crcs, read_topic
from double_integrator_ros.core.errors import BagError
from double_integrator_ros.msgcodec import (
    IMU_TYPE,
    VECTOR3_STAMPED_TYPE,
    ImuEncoder,
    Vector3StampedEncoder,
)

#: the shared bags beside the checkout (CI: a copy of shared/ next to the clone), else here
SHARED = next((p for p in (Path(__file__).resolve().parents[3] / 'shared' / 'bags',
                          Path('/work/shared/bags')) if p.is_dir()), Path('/work/shared/bags'))
REAL_BAGS = sorted(p.parent for p in SHARED.glob('*/*/metadata.yaml'))


def _fast_and_rosbags(path: Path, topic: str) -> tuple[tuple, tuple]:
    types = bag_reader.list_topics(path)
    t_fast, d_fast = bag_reader._topic_messages(path, types, topic, (types[topic],), None)
    t_rb, d_rb = read_raw(path, topic)
    if isinstance(d_fast, np.ndarray):
        d_fast = [r.tobytes() for r in d_fast]
    return (t_fast.tolist(), list(d_fast)), (t_rb.tolist(), d_rb)


def _no_rosbags_messages(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: object, **kw: object) -> None:
        raise AssertionError('the rosbags per-message path was used')
    monkeypatch.setattr(bag_reader, 'read_raw', refuse)


def _interleaved(rng: np.random.Generator, n: int = 3000):
    """Two topics, unequal rates, an IMU with two frame ids (two message sizes)."""
    st_i = np.cumsum(rng.integers(1, 3_000_000, n)).astype(np.int64)
    st_v = np.sort(rng.integers(0, int(st_i[-1]), n // 3)).astype(np.int64)
    q = rng.normal(size=(n, 4))
    a = ImuEncoder('imu').encode_many(st_i, q, np.zeros(9), q[:, :3], np.zeros(9), q[:, 1:],
                                      np.zeros(9))
    b = ImuEncoder('imu_long_frame').encode_many(st_i, q, np.zeros(9), q[:, :3], np.zeros(9),
                                                 q[:, 1:], np.zeros(9))
    imu = [a[i] if i % 7 else b[i] for i in range(n)]
    vec = Vector3StampedEncoder('odom').encode_many(st_v, rng.normal(size=(len(st_v), 3)))
    return st_i, imu, st_v, vec


def test_own_writer_fast_read_equals_rosbags(tmp_path: Path, monkeypatch) -> None:
    st_i, imu, st_v, vec = _interleaved(np.random.default_rng(0))
    out = write_bag(tmp_path / 'b', [('/imu', IMU_TYPE, st_i, imu),
                                     ('/v', VECTOR3_STAMPED_TYPE, st_v, vec)])
    for topic in ('/imu', '/v'):
        fast, rb = _fast_and_rosbags(out, topic)
        assert fast == rb
    assert _fast_and_rosbags(out, '/imu')[0][1] == imu
    # the mcap library validates every CRC of our file and sees the same messages
    with (out / 'b_0.mcap').open('rb') as f:
        got = [(c.topic, m.log_time, m.data)
               for _, c, m in make_reader(f, validate_crcs=True).iter_messages()]
    assert [g for g in got if g[0] == '/v'] == [('/v', int(t), d) for t, d in zip(st_v, vec,
                                                                                   strict=True)]
    _no_rosbags_messages(monkeypatch)
    assert len(read_imu(out, '/imu')) == len(imu)


def test_array_messages_are_written_like_bytes(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    st = np.arange(500, dtype=np.int64) * 1000
    enc = Vector3StampedEncoder('odom')
    xyz = rng.normal(size=(500, 3))
    arr = enc.encode_many(st, xyz, as_array=True)
    assert arr.dtype == np.uint8 and arr.shape == (500, enc.size)
    for storage, name in (('mcap', 'a'), ('sqlite3', 'b'), ('ros1', 'c.bag'), ('mcapfile',
                                                                               'd.mcap')):
        out = write_bag(tmp_path / name, [('/v', VECTOR3_STAMPED_TYPE, st, arr)], storage)
        assert read_raw(out, '/v')[1] == enc.encode_many(st, xyz)


def test_message_rows_are_written_like_the_array(tmp_path: Path) -> None:
    """Messages encoded a chunk at a time give the same file as the whole array."""
    rng = np.random.default_rng(3)
    n = 30_000                     # several MCAP chunks
    st = np.arange(n, dtype=np.int64) * 1_000_000
    enc = Vector3StampedEncoder('odom')
    xyz = rng.normal(size=(n, 3))
    arr = enc.encode_many(st, xyz, as_array=True)
    calls = []

    def encode(lo: int, hi: int) -> np.ndarray:
        calls.append((lo, hi))
        return enc.encode_many(st[lo:hi], xyz[lo:hi], as_array=True)

    lazy = MessageRows(n, enc.size, encode)
    # same stamps on two topics (the interleaved merge) and a topic of its own stamps
    st2 = st[::3] + 1
    other = arr[::3].copy()
    (tmp_path / 'ref').mkdir()
    (tmp_path / 'lazy').mkdir()
    for storage, name in (('mcap', 'a'), ('mcapfile', 'a.mcap'), ('sqlite3', 'c')):
        ref = write_bag(tmp_path / 'ref' / name, [('/v', VECTOR3_STAMPED_TYPE, st, arr),
                                                   ('/w', VECTOR3_STAMPED_TYPE, st, arr),
                                                   ('/x', VECTOR3_STAMPED_TYPE, st2, other)],
                        storage)
        calls.clear()
        out = write_bag(tmp_path / 'lazy' / name, [('/v', VECTOR3_STAMPED_TYPE, st, lazy),
                                          ('/w', VECTOR3_STAMPED_TYPE, st, lazy),
                                          ('/x', VECTOR3_STAMPED_TYPE, st2, other)], storage)
        for topic in ('/v', '/w', '/x'):
            assert read_raw(out, topic)[1] == read_raw(ref, topic)[1]
        if storage != 'sqlite3':
            # the MCAP writer asks for one chunk's rows at a time, never for all of them
            assert len(calls) > 2 and max(hi - lo for lo, hi in calls) < n
            f_ref = ref if ref.is_file() else next(ref.glob('*.mcap'))
            f_out = out if out.is_file() else next(out.glob('*.mcap'))
            assert f_out.read_bytes() == f_ref.read_bytes()
            # many chunks, written by the writer thread: every CRC and offset holds
            with f_out.open('rb') as f:
                seen = sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages())
            assert seen == 2 * n + st2.size


def test_message_rows_with_a_wrong_block_is_an_error(tmp_path: Path) -> None:
    st = np.arange(10, dtype=np.int64)
    bad = MessageRows(10, 60, lambda lo, hi: np.zeros((hi - lo, 59), np.uint8))
    with pytest.raises(BagError, match=r'MessageRows.encode\(0, 10\) must give uint8 \(10, 60\)'):
        write_bag(tmp_path / 'x', [('/v', VECTOR3_STAMPED_TYPE, st, bad)])
    assert not (tmp_path / 'x').exists()


def _mcap_lib_bag(path: Path, compression: CompressionType, st_i, imu, st_v, vec) -> None:
    ts = bag_reader._typestore()
    with path.open('wb') as f:
        w = Writer(f, chunk_size=20_000, compression=compression)
        w.start(profile='ros2', library='test')
        ids = {}
        for topic, msgtype in (('/imu', IMU_TYPE), ('/v', VECTOR3_STAMPED_TYPE)):
            sid = w.register_schema(msgtype, 'ros2msg',
                                    ts.generate_msgdef(msgtype, ros_version=2)[0].encode())
            ids[topic] = w.register_channel(topic, 'cdr', sid)
        order = sorted([(int(t), '/imu', d) for t, d in zip(st_i, imu, strict=True)]
                       + [(int(t), '/v', d) for t, d in zip(st_v, vec, strict=True)],
                       key=lambda x: x[0])
        for t, topic, d in order:
            w.add_message(ids[topic], t, d, t)
        w.finish()


@pytest.mark.parametrize('compression', [CompressionType.NONE, CompressionType.ZSTD,
                                         CompressionType.LZ4])
def test_mcap_library_files(tmp_path: Path, compression, monkeypatch) -> None:
    st_i, imu, st_v, vec = _interleaved(np.random.default_rng(2))
    p = tmp_path / 'lib.mcap'
    _mcap_lib_bag(p, compression, st_i, imu, st_v, vec)
    for topic in ('/imu', '/v'):
        fast, rb = _fast_and_rosbags(p, topic)
        assert fast == rb
    assert read_topic(p, '/v').payload.shape == (len(vec), len(vec[0]))
    _no_rosbags_messages(monkeypatch)
    assert np.array_equal(read_imu(p, '/imu').stamp_ns, st_i)


@pytest.mark.skipif(not REAL_BAGS, reason='shared real bags not present')
@pytest.mark.parametrize('bagdir', REAL_BAGS, ids=lambda p: p.name)
def test_real_bags_fast_path(bagdir: Path, monkeypatch) -> None:
    for topic in ('/imu/data', '/ground_truth/odom'):
        fast, rb = _fast_and_rosbags(bagdir, topic)
        assert fast == rb
    _no_rosbags_messages(monkeypatch)
    read_imu(bagdir)
    bag_reader.read_ground_truth(bagdir)


def test_corrupt_payload_detected_by_crc(tmp_path: Path) -> None:
    st_i, imu, _, _ = _interleaved(np.random.default_rng(3), 600)
    out = write_bag(tmp_path / 'b', [('/imu', IMU_TYPE, st_i, imu)])
    f = out / 'b_0.mcap'
    data = bytearray(f.read_bytes())
    at = data.find(imu[300][40:60])      # inside a message payload, inside a chunk
    assert at > 0
    data[at] ^= 0xFF
    f.write_bytes(bytes(data))
    start = data.rfind(b'\x06', 0, at)
    with pytest.raises(BagError, match=r"b_0.mcap': the file is corrupt or truncated "
                                       r"\(offset \d+: chunk CRC mismatch \(stored 0x"):
        read_topic(f, '/imu')
    with pytest.raises(BagError, match='chunk CRC mismatch'):
        read_imu(out)
    assert start > 0


def test_unindexed_file_falls_back(tmp_path: Path) -> None:
    st_i, imu, _, _ = _interleaved(np.random.default_rng(4), 300)
    p = tmp_path / 'u.mcap'
    ts = bag_reader._typestore()
    with p.open('wb') as f:
        w = Writer(f, use_chunking=False, use_summary_offsets=False, index_types=IndexType.NONE,
                   use_statistics=False, repeat_channels=False, repeat_schemas=False)
        w.start(profile='ros2', library='test')
        sid = w.register_schema(IMU_TYPE, 'ros2msg',
                                ts.generate_msgdef(IMU_TYPE, ros_version=2)[0].encode())
        cid = w.register_channel('/imu', 'cdr', sid)
        for t, d in zip(st_i.tolist(), imu, strict=True):
            w.add_message(cid, t, d, t)
        w.finish()
    with pytest.raises(FastPathUnavailable):
        read_topic(p, '/imu')
    assert np.array_equal(read_imu(p).stamp_ns, st_i)


def test_crc32_combine_equals_zlib() -> None:
    rng = np.random.default_rng(5)
    for n1, n2 in [(0, 0), (0, 7), (5, 0), (1, 1), (1000, 1 << 20), (333, 12345)]:
        a, b = rng.bytes(n1), rng.bytes(n2)
        assert crc32_combine(zlib.crc32(a), zlib.crc32(b), n2) == zlib.crc32(a + b)


def test_written_file_carries_every_crc(tmp_path: Path) -> None:
    """Issue 14 item 11: chunk, data-section and summary CRCs are stored and validate."""
    st_i, imu, st_v, vec = _interleaved(np.random.default_rng(6), 6000)
    out = write_bag(tmp_path / 'b', [('/imu', IMU_TYPE, st_i, imu),
                                     ('/v', VECTOR3_STAMPED_TYPE, st_v, vec)])
    f = out / 'b_0.mcap'
    with f.open('rb') as fh:
        recs = list(StreamReader(fh, emit_chunks=True, validate_crcs=True).records)
    chunks = [r for r in recs if isinstance(r, Chunk)]
    assert len(chunks) > 1 and all(c.uncompressed_crc != 0 for c in chunks)
    assert [r.data_section_crc != 0 for r in recs if isinstance(r, DataEnd)] == [True]
    (footer,) = [r for r in recs if isinstance(r, Footer)]
    raw = f.read_bytes()
    # the mcap library does not check it: the summary CRC covers summary + footer fields
    assert footer.summary_crc == zlib.crc32(raw[footer.summary_start:len(raw) - 8 - 4])
    # every message through both readers of the mcap library, CRCs validated
    with f.open('rb') as fh:
        seek = [(c.topic, m.log_time, m.data)
                for _, c, m in make_reader(fh, validate_crcs=True).iter_messages()]
    with f.open('rb') as fh:
        stream = [(c.topic, m.log_time, m.data) for _, c, m in
                  NonSeekingReader(fh, validate_crcs=True).iter_messages()]
    assert seek == stream and len(seek) == len(imu) + len(vec)
    # one flipped byte anywhere in the data section is seen by the data-section CRC
    raw = bytearray(f.read_bytes())
    raw[len(raw) // 3] ^= 0x01
    with pytest.raises(CRCValidationError):
        list(StreamReader(io.BytesIO(bytes(raw)), validate_crcs=True).records)


BUNDLED = sorted((Path(__file__).resolve().parents[2] / 'bags').glob('**/*.mcap'))


@pytest.mark.parametrize('path', BUNDLED, ids=lambda p: p.parent.name)
def test_bundled_bags_carry_crcs(path: Path) -> None:
    """Issue 14 item 11: corruption inside a bundled bag's chunks is detectable."""
    with path.open('rb') as fh:
        recs = list(StreamReader(fh, emit_chunks=True, validate_crcs=True).records)
    assert all(r.uncompressed_crc for r in recs if isinstance(r, Chunk))
    assert all(r.data_section_crc for r in recs if isinstance(r, DataEnd))
    raw = path.read_bytes()
    assert [r.summary_crc for r in recs if isinstance(r, Footer)] == [
        zlib.crc32(raw[r.summary_start:len(raw) - 12]) for r in recs if isinstance(r, Footer)]


def test_fill_crcs_is_lossless(tmp_path: Path) -> None:
    """A CRC-less file of rosbags' writer gets its CRCs; only those 4-byte fields change."""
    st_i, imu, _, _ = _interleaved(np.random.default_rng(7), 5000)
    ts = bag_reader._typestore()
    with Writer2(tmp_path / 'rb', version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection('/imu', IMU_TYPE, typestore=ts)
        for t, d in zip(st_i.tolist(), imu, strict=True):
            w.write(conn, t, d)
    src = tmp_path / 'rb' / 'rb.mcap'
    dst = tmp_path / 'filled.mcap'
    assert fill_crcs(src, dst) >= 2
    a = np.frombuffer(src.read_bytes(), np.uint8)
    b2 = np.frombuffer(dst.read_bytes(), np.uint8)
    with dst.open('rb') as fh:
        recs = list(StreamReader(fh, emit_chunks=True, validate_crcs=True).records)
    n_chunks = sum(isinstance(r, Chunk) for r in recs)
    assert a.size == b2.size and np.count_nonzero(a != b2) <= 4 * (n_chunks + 2)
    assert all(r.uncompressed_crc for r in recs if isinstance(r, Chunk))
    raw = dst.read_bytes()
    assert recs[-1].summary_crc == zlib.crc32(raw[recs[-1].summary_start:len(raw) - 12])
    assert read_topic(dst, '/imu').payload == read_topic(src, '/imu').payload == imu
