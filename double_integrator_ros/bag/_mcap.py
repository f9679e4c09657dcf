"""Vectorised MCAP writing for rosbag2 bags (https://mcap.dev/spec).

rosbags writes and reads MCAP one record at a time in Python (a few microseconds per
message).  The replay tool writes millions of messages, so this module builds whole chunks
with numpy: the 31-byte message-record headers of a chunk are one structured array, the
chunk body one ``b''.join`` of headers and payloads, the message indexes one array per
channel.

Files written here are ordinary rosbag2 MCAP files (profile ``ros2``, schemas
``ros2msg``, message encoding ``cdr``, the ``rosbag2`` metadata record), readable by
rosbags, the ``mcap`` library, ``ros2 bag`` and Foxglove; every CRC is filled in (chunks,
data section, summary).  Reading and validation are in :mod:`._mcap_read`.
"""

from __future__ import annotations

import io
import queue
import struct
import threading
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MAGIC = b'\x89MCAP0\r\n'
CHUNK_BYTES = 1 << 20          # uncompressed chunk size target, as rosbags and ros2 bag
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
_OP_CHUNK, _OP_MSG_INDEX, _OP_CHUNK_INDEX, _OP_STATS = 0x06, 0x07, 0x08, 0x0B
_OP_METADATA, _OP_METADATA_INDEX, _OP_SUMMARY_OFFSET, _OP_DATA_END = 0x0C, 0x0D, 0x0E, 0x0F
_MSG_HDR = np.dtype({'names': ['op', 'len', 'cid', 'seq', 'log', 'pub'],
                     'formats': ['u1', '<u8', '<u2', '<u4', '<u8', '<u8'],
                     'offsets': [0, 1, 9, 11, 15, 23], 'itemsize': 31})
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')


class FastPathUnavailable(Exception):
    """The file is valid for rosbags perhaps, but not for the vectorised path here."""


# --------------------------------------------------------------------------- writing
def _s(text: str) -> bytes:
    raw = text.encode('utf-8')
    return _U32.pack(len(raw)) + raw


def _b(raw: bytes) -> bytes:
    return _U32.pack(len(raw)) + raw


def _map(pairs: dict[str, str]) -> bytes:
    return _b(b''.join(_s(k) + _s(v) for k, v in pairs.items()))


def _record(op: int, body: bytes) -> bytes:
    return bytes((op,)) + _U64.pack(len(body)) + body


@dataclass(frozen=True)
class ChannelSpec:
    """One channel (topic) of an MCAP file written by :func:`write_mcap`."""

    topic: str
    msgtype: str
    msgdef: str                 # ros2msg text (typestore.generate_msgdef(..., ros_version=2))
    offered_qos_profiles: str   # rosbag2 channel metadata string


@dataclass(frozen=True)
class MessageRows:
    """``n`` messages of ``size`` bytes each, serialised on demand a block of rows at a time.

    ``encode(lo, hi)`` returns messages ``lo..hi-1`` as a ``(hi - lo, size)`` uint8 array.
    The writer asks for one chunk's rows at a time, so a million large messages (Odometry
    is 720 bytes) never exist in memory at once: the encoding works in cache-sized blocks
    and no gigabyte buffer is allocated (and page-faulted in) before the first byte is
    written.  Anything that takes a ``(N, size)`` array of messages takes this too.
    """

    n: int
    size: int
    encode: Callable[[int, int], np.ndarray]

    def __len__(self) -> int:
        return self.n

    @property
    def shape(self) -> tuple[int, int]:
        """(n, size), as the equivalent array."""
        return (self.n, self.size)

    def rows(self, lo: int, hi: int) -> np.ndarray:
        """Messages ``lo..hi-1`` (checked: a wrong shape or dtype is a programming error)."""
        out = self.encode(lo, hi)
        if (not isinstance(out, np.ndarray) or out.dtype != np.uint8
                or out.shape != (hi - lo, self.size)):
            got = (type(out).__name__ if not isinstance(out, np.ndarray)
                   else f'{out.dtype} {out.shape}')
            msg = (f'MessageRows.encode({lo}, {hi}) must give uint8 ({hi - lo}, {self.size}),'
                   f' got {got}')
            raise TypeError(msg)
        return out

    def materialise(self, block: int = 65536) -> np.ndarray:
        """All messages as one ``(n, size)`` array."""
        out = np.empty((self.n, self.size), np.uint8)
        for lo in range(0, self.n, block):
            hi = min(self.n, lo + block)
            out[lo:hi] = self.rows(lo, hi)
        return out


def _as_list(data: Sequence[bytes] | np.ndarray | MessageRows, rows: np.ndarray
             ) -> list[bytes]:
    """Payloads of ``rows`` as bytes objects (2-D uint8 arrays: fixed-size messages)."""
    if isinstance(data, MessageRows):
        data = data.materialise()
    if isinstance(data, np.ndarray):
        sub = np.ascontiguousarray(data[rows])
        return sub.view(f'V{data.shape[1]}').ravel().tolist()
    return [data[i] for i in rows.tolist()]


def _chunk_from_arrays(hdr: np.ndarray, offsets: np.ndarray, size: int, w: np.ndarray,
                       loc: np.ndarray, datas: Sequence[np.ndarray | MessageRows],
                       present: np.ndarray, buf: np.ndarray) -> np.ndarray:
    """Chunk body from fixed-size payloads: row copies into ``buf[:size]``, no objects."""
    body = buf[:size]

    def rows(width: int) -> np.ndarray:
        # writable overlapping windows as one void item each (a row copy is one memcpy);
        # every row written here is a disjoint byte range of the body
        return np.ndarray((size - width + 1,), f'V{width}', body, 0, (1,))

    rows(31)[offsets] = hdr.view('V31')
    for k in present.tolist():
        sel = np.flatnonzero(w == k)
        arr = datas[k]
        idx = loc[sel]
        lo, hi = int(idx[0]), int(idx[-1]) + 1
        # a topic's messages are usually a consecutive run of its rows: no gather copy
        run = hi - lo == idx.size and bool(np.all(np.diff(idx) == 1))
        if isinstance(arr, MessageRows):
            src = arr.rows(lo, hi) if run else arr.rows(lo, hi)[idx - lo]
        else:
            src = arr[lo:hi] if run else arr[idx]
        rows(arr.shape[1])[offsets[sel] + 31] = np.ascontiguousarray(src).view(
            f'V{arr.shape[1]}').ravel()
    return body


_CRC_POLY = 0xEDB88320          # CRC-32 (zlib, MCAP), reflected


def _gf2_mulmod(a: int, b: int) -> int:
    """``a(x) b(x) mod P(x)`` for reflected CRC-32 polynomials (zlib's ``multmodp``)."""
    m, p = 1 << 31, 0
    while True:
        if a & m:
            p ^= b
            if not a & (m - 1):
                return p
        m >>= 1
        b = (b >> 1) ^ _CRC_POLY if b & 1 else b >> 1


_X2N = [1 << 30]                # x^(2^k) mod P, k = 0..31
for _ in range(31):
    _X2N.append(_gf2_mulmod(_X2N[-1], _X2N[-1]))


def crc32_combine(crc1: int, crc2: int, len2: int) -> int:
    """CRC-32 of ``A + B`` from ``crc32(A)``, ``crc32(B)`` and ``len(B)`` (zlib's algorithm).

    The data-section CRC of a file then costs nothing over the chunk CRCs: a chunk body is
    read once, not twice.  (``zlib.crc32_combine`` exists only from Python 3.14.)
    """
    p, k, n = 1 << 31, 3, len2          # x^(8 len2): 2^3 bits per byte
    while n:
        if n & 1:
            p = _gf2_mulmod(_X2N[k & 31], p)
        n >>= 1
        k += 1
    return _gf2_mulmod(p, crc1) ^ crc2


class _ChunkWriter:
    """Writes chunk records from a second thread.

    Building the next chunk (encoding, row copies) then overlaps the CRC and the write of
    this one (zlib and file writes release the GIL).  ``crc`` is the running CRC-32 of every
    byte written so far (the data-section CRC), continued from ``crc`` given at the start.
    An error in the thread is raised in the caller, at the latest on exit.
    """

    def __init__(self, f: io.BufferedWriter, crc: int) -> None:
        self._f = f
        self.crc = crc
        self._q: queue.Queue = queue.Queue(maxsize=1)
        self._err: list[BaseException] = []
        self._t = threading.Thread(target=self._run, name='mcap-writer', daemon=True)

    def __enter__(self) -> _ChunkWriter:
        self._t.start()
        return self

    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is None:
                return
            if self._err:
                continue            # drain after an error, so the producer never blocks
            before, body, after, tail = item
            try:
                body_crc = zlib.crc32(body)
                head = before + _U32.pack(body_crc) + after
                nbody = body.nbytes if isinstance(body, np.ndarray) else len(body)
                self.crc = zlib.crc32(tail, crc32_combine(zlib.crc32(head, self.crc),
                                                          body_crc, nbody))
                self._f.write(head)
                self._f.write(body)
                self._f.write(tail)
            except BaseException as err:  # noqa: BLE001 - re-raised in the caller
                self._err.append(err)

    def chunk(self, before: bytes, body: bytes | np.ndarray, after: bytes, tail: bytes
              ) -> None:
        """Queue one chunk record (CRC computed here) and its message index records."""
        if self._err:
            raise self._err[0]
        self._q.put((before, body, after, tail))

    def __exit__(self, *exc: object) -> None:
        self._q.put(None)
        self._t.join()
        if self._err and exc[0] is None:
            raise self._err[0]


def message_sizes(data: Sequence[bytes] | np.ndarray | MessageRows) -> np.ndarray:
    """Byte length of every message (int64)."""
    if isinstance(data, np.ndarray | MessageRows):
        return np.full(data.shape[0], data.shape[1], np.int64)
    return np.fromiter(map(len, data), dtype=np.int64, count=len(data))


def write_mcap(path: Path, channels: Sequence[ChannelSpec],
               datas: Sequence[Sequence[bytes] | np.ndarray | MessageRows], which: np.ndarray,
               local: np.ndarray, stamps: np.ndarray, rosbag2_metadata: str) -> None:
    """Write a chunked, indexed MCAP file.

    Parameters
    ----------
    path
        New file (opened with mode 'xb').
    channels
        Channel ``k`` gets id ``k + 1``; schemas are shared per message type.
    datas
        Payloads per channel: a sequence of bytes, a 2-D uint8 array (N, size) or a
        :class:`MessageRows` (encoded one chunk at a time, while writing).
    which, local, stamps
        Message order: channel index, row in ``datas[which]``, log time (ns, >= 0), already
        sorted by time.
    rosbag2_metadata
        YAML text stored in the ``rosbag2`` metadata record (``serialized_metadata``).
    """
    n = int(stamps.shape[0])
    sizes_per = [message_sizes(d) for d in datas]
    # equal-size bytes payloads become one (N, size) array: chunks are then built by row
    # copies instead of a per-message Python step
    datas = [np.frombuffer(b''.join(d), np.uint8).reshape(len(d), int(sz[0]))
             if not isinstance(d, np.ndarray | MessageRows) and len(d)
             and sz.min() == sz.max() > 0
             and all(isinstance(x, bytes) for x in d[:1]) else d
             for d, sz in zip(datas, sizes_per, strict=True)]
    fixed = [int(sz[0]) if isinstance(d, np.ndarray | MessageRows) and len(d) else -1
             for d, sz in zip(datas, sizes_per, strict=True)]
    if min(fixed, default=-1) >= 0:
        sizes = np.asarray(fixed, np.int64)[which]      # equal-size messages per channel
    else:
        sizes = np.empty(n, np.int64)
        for k, sz in enumerate(sizes_per):
            sel = which == k
            sizes[sel] = sz[local[sel]]
    rec_sizes = sizes + 31
    ends = np.cumsum(rec_sizes)
    # chunk boundaries: close a chunk once it holds >= CHUNK_BYTES
    bounds = [0]
    while bounds[-1] < n:
        base = ends[bounds[-1] - 1] if bounds[-1] else 0
        nxt = int(np.searchsorted(ends, base + CHUNK_BYTES, side='left')) + 1
        bounds.append(min(max(nxt, bounds[-1] + 1), n))

    schema_ids: dict[str, int] = {}
    schema_recs: list[bytes] = []
    for ch in channels:
        if ch.msgtype not in schema_ids:
            sid = len(schema_ids) + 1
            schema_ids[ch.msgtype] = sid
            schema_recs.append(_record(_OP_SCHEMA, _U16.pack(sid) + _s(ch.msgtype)
                                       + _s('ros2msg') + _b(ch.msgdef.encode('utf-8'))))
    channel_recs = [
        _record(_OP_CHANNEL, _U16.pack(k + 1) + _U16.pack(schema_ids[ch.msgtype])
                + _s(ch.topic) + _s('cdr')
                + _map({'offered_qos_profiles': ch.offered_qos_profiles}))
        for k, ch in enumerate(channels)]

    with path.open('xb') as f:
        pos = 0
        crc = 0                     # data-section CRC: every byte before the DataEnd record

        def put(data: bytes) -> None:
            nonlocal pos, crc
            f.write(data)
            pos += len(data)
            crc = zlib.crc32(data, crc)

        put(MAGIC)
        put(_record(_OP_HEADER, _s('ros2') + _s('double_integrator_ros')))
        for rec in schema_recs + channel_recs:
            put(rec)
        chunk_index: list[bytes] = []
        all_arrays = all(isinstance(d, np.ndarray | MessageRows) for d in datas)
        # bytes payloads: one list per channel (arrays converted once), picked per message
        lists = None if all_arrays else [_as_list(d, np.arange(len(d))) for d in datas]
        # one body buffer for every chunk (a chunk is at most CHUNK_BYTES + one record)
        edges = np.concatenate(([0], ends))[np.asarray(bounds)]
        max_body = int(np.diff(edges).max()) if n else 0
        # three body buffers in turn: the writer thread holds at most two (one being
        # written, one queued) while the next chunk is built
        bufs = [np.empty(max_body if lists is None else 0, np.uint8) for _ in range(3)]
        with _ChunkWriter(f, crc) as cw:
            for ci, (a, b) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
                w, loc, st = which[a:b], local[a:b], stamps[a:b]
                m = b - a
                hdr = np.zeros(m, _MSG_HDR)
                hdr['op'] = _OP_MESSAGE
                hdr['len'] = sizes[a:b] + 22
                hdr['cid'] = w + 1
                hdr['log'] = st
                hdr['pub'] = st
                offsets = np.concatenate(([0], np.cumsum(rec_sizes[a:b])[:-1]))
                present = np.flatnonzero(np.bincount(w, minlength=len(datas)))
                if lists is None:
                    body = _chunk_from_arrays(hdr, offsets, int(rec_sizes[a:b].sum()), w, loc,
                                              datas, present, bufs[ci % 3])  # type: ignore[arg-type]
                else:
                    parts: list[bytes] = [b''] * (2 * m)
                    parts[0::2] = hdr.view('V31').tolist()
                    parts[1::2] = [lists[k][i] for k, i in zip(w.tolist(), loc.tolist(),
                                                               strict=True)]
                    body = b''.join(parts)
                t_lo, t_hi = int(st.min()), int(st.max())
                chunk_start = pos
                nbody = body.nbytes if isinstance(body, np.ndarray) else len(body)
                # chunk record: opcode, length, start/end time, size, CRC (filled in by the
                # writer thread), compression '', compressed size, then the records
                before = (bytes((_OP_CHUNK,)) + _U64.pack(40 + nbody) + _U64.pack(t_lo)
                          + _U64.pack(t_hi) + _U64.pack(nbody))
                after = _s('') + _U64.pack(nbody)
                chunk_len = len(before) + 4 + len(after) + nbody
                idx_pos = chunk_start + chunk_len
                idx_offsets = b''
                idx_recs = []
                for k in present.tolist():
                    sel = w == k
                    pairs = np.empty((int(sel.sum()), 2), '<u8')
                    pairs[:, 0] = st[sel]
                    pairs[:, 1] = offsets[sel]
                    idx_offsets += _U16.pack(k + 1) + _U64.pack(idx_pos)
                    rec = _record(_OP_MSG_INDEX, _U16.pack(k + 1) + _b(pairs.tobytes()))
                    idx_pos += len(rec)
                    idx_recs.append(rec)
                tail = b''.join(idx_recs)
                cw.chunk(before, body, after, tail)
                pos = idx_pos
                chunk_index.append(_record(
                    _OP_CHUNK_INDEX, _U64.pack(t_lo) + _U64.pack(t_hi) + _U64.pack(chunk_start)
                    + _U64.pack(chunk_len) + _b(idx_offsets)
                    + _U64.pack(len(tail)) + _s('') + _U64.pack(nbody)
                    + _U64.pack(nbody)))
        crc = cw.crc
        meta_start = pos
        put(_record(_OP_METADATA, _s('rosbag2') + _map({'serialized_metadata':
                                                        rosbag2_metadata})))
        meta_len = pos - meta_start
        put(_record(_OP_DATA_END, _U32.pack(crc)))

        summary_start = pos
        groups: list[tuple[int, int, int]] = []

        def group(op: int, recs: list[bytes]) -> bytes:
            start = summary_start + sum(len(x) for x in summary)
            data = b''.join(recs)
            if recs:
                groups.append((op, start, len(data)))
            return data

        summary: list[bytes] = []
        summary.append(group(_OP_SCHEMA, schema_recs))
        summary.append(group(_OP_CHANNEL, channel_recs))
        counts = np.bincount(which, minlength=len(channels)) if n else np.zeros(len(channels),
                                                                                 np.int64)
        stats = (_U64.pack(n) + _U16.pack(len(schema_recs)) + _U32.pack(len(channel_recs))
                 + _U32.pack(0) + _U32.pack(1) + _U32.pack(len(chunk_index))
                 + _U64.pack(int(stamps.min()) if n else 0)
                 + _U64.pack(int(stamps.max()) if n else 0)
                 + _b(b''.join(_U16.pack(k + 1) + _U64.pack(int(c))
                               for k, c in enumerate(counts.tolist()))))
        summary.append(group(_OP_STATS, [_record(_OP_STATS, stats)]))
        summary.append(group(_OP_CHUNK_INDEX, chunk_index))
        summary.append(group(_OP_METADATA_INDEX, [_record(
            _OP_METADATA_INDEX, _U64.pack(meta_start) + _U64.pack(meta_len) + _s('rosbag2'))]))
        summary_offset_start = summary_start + sum(len(x) for x in summary)
        summary.append(b''.join(_record(_OP_SUMMARY_OFFSET, bytes((op,)) + _U64.pack(s)
                                        + _U64.pack(ln)) for op, s, ln in groups))
        summary_data = b''.join(summary)
        footer_head = (bytes((_OP_FOOTER,)) + _U64.pack(20) + _U64.pack(summary_start)
                       + _U64.pack(summary_offset_start))
        summary_crc = zlib.crc32(footer_head, zlib.crc32(summary_data))
        put(summary_data)
        put(footer_head + _U32.pack(summary_crc))
        put(MAGIC)
