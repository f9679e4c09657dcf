"""Validating MCAP reader: structure checks, chunk CRCs, vectorised topic gathering.

Every length and offset of an MCAP file is checked against the file size (or the record
that encloses it) before anything is read or allocated, so a corrupt file gives a
:class:`~double_integrator_ros.core.errors.BagError` naming the file, the offset and what
was wrong, never a ``MemoryError`` or a decompressor's exception.  :func:`check_file` runs
before rosbags opens an MCAP file, so rosbags (which trusts length fields) only ever sees
files whose record framing is sound.

:func:`read_topic` gathers the records of one channel with the chunk indexes and message
indexes of the summary section; it validates the CRC of every chunk it reads.  A file that
is valid but not indexed the way it needs is reported by :class:`FastPathUnavailable`, and
the caller reads it with rosbags instead.
"""

from __future__ import annotations

import mmap
import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import BagError
from ._bounds import MAX_TEXT_BYTES, too_long
from ._mcap import (
    _MSG_HDR,
    _OP_CHANNEL,
    _OP_CHUNK,
    _OP_CHUNK_INDEX,
    _OP_DATA_END,
    _OP_FOOTER,
    _OP_HEADER,
    _OP_MESSAGE,
    _OP_MSG_INDEX,
    _OP_SCHEMA,
    _U16,
    _U32,
    _U64,
    MAGIC,
)

#: Chunk compressions the readers handle (rosbags and this module).
COMPRESSIONS = ('', 'zstd', 'lz4')
#: Largest uncompressed chunk accepted (ros2 bag and rosbags write 1 MiB chunks; a length
#: field beyond this is taken as corruption rather than allocated).
MAX_CHUNK_BYTES = 1 << 30
#: Records whose text rosbags parses whole (a schema's message definition, the QoS YAML in
#: a channel's metadata): at most MAX_TEXT_BYTES long.
_TEXT_RECORDS = {_OP_SCHEMA: 'schema record', _OP_CHANNEL: 'channel record'}
_FOOTER_LEN = 9 + 20                     # opcode, length, summary start/offset start, CRC
_MIN_FILE = 2 * len(MAGIC) + 9 + _FOOTER_LEN


class FastPathUnavailable(Exception):
    """The file is valid for rosbags perhaps, but not for the vectorised path here."""


def corrupt(path: Path, offset: int, what: str) -> BagError:
    """The BagError of a corrupt MCAP file (file, byte offset, what was wrong)."""
    msg = (f'cannot read bag {str(path)!r}: the file is corrupt or truncated '
           f'(offset {offset}: {what})')
    return BagError(msg)


@dataclass(frozen=True)
class ChunkInfo:
    """A chunk record as the summary's chunk index describes it (offsets in the file)."""

    start: int
    length: int
    index_offsets: dict[int, int]
    compression: str
    compressed_size: int
    uncompressed_size: int


@dataclass(frozen=True)
class Summary:
    """What a validated MCAP file holds: section bounds and (if indexed) its summary."""

    size: int
    data_end: int                         # end of the data section (summary start)
    has_summary: bool
    channels: dict[int, tuple[str, int]]  # id -> (topic, schema id)
    schemas: dict[int, str]
    chunks: list[ChunkInfo]


class _Cursor:
    """Bounded reads inside one record: every field is checked against the record's end."""

    def __init__(self, path: Path, data: memoryview, rec: int, pos: int, end: int,
                 what: str) -> None:
        self.path, self.data, self.rec, self.pos, self.end, self.what = (
            path, data, rec, pos, end, what)

    def fail(self, why: str) -> BagError:
        return corrupt(self.path, self.rec, f'{self.what}: {why}')

    def take(self, n: int, field: str) -> int:
        """Start of the next ``n`` bytes (checked), advancing past them."""
        if n < 0 or n > self.end - self.pos:
            raise self.fail(f'{field} of {n} bytes overruns the record '
                            f'({self.end - self.pos} bytes left)')
        at = self.pos
        self.pos += n
        return at

    def u16(self, field: str) -> int:
        return _U16.unpack_from(self.data, self.take(2, field))[0]

    def u32(self, field: str) -> int:
        return _U32.unpack_from(self.data, self.take(4, field))[0]

    def u64(self, field: str) -> int:
        return _U64.unpack_from(self.data, self.take(8, field))[0]

    def blob(self, field: str) -> memoryview:
        n = self.u32(f'{field} length')
        at = self.take(n, field)
        return self.data[at:at + n]

    def text(self, field: str) -> str:
        raw = self.blob(field)
        try:
            return bytes(raw).decode('utf-8')
        except UnicodeDecodeError as err:
            raise self.fail(f'{field} is not UTF-8 ({err})') from err


def _records(path: Path, data: memoryview, start: int, end: int, section: str
             ) -> list[tuple[int, int, int]]:
    """``(offset, opcode, body length)`` of the records tiling ``[start, end)`` exactly."""
    out = []
    pos = start
    while pos < end:
        if end - pos < 9:
            raise corrupt(path, pos, f'{end - pos} stray bytes at the end of the {section}')
        op = data[pos]
        (ln,) = _U64.unpack_from(data, pos + 1)
        if ln > end - pos - 9:
            raise corrupt(path, pos, f'record of opcode 0x{op:02x} claims {ln} bytes but the '
                                     f'{section} has {end - pos - 9} left')
        out.append((pos, op, ln))
        pos += 9 + ln
    return out


def _chunk_fields(c: _Cursor) -> tuple[int, int, str, int, int]:
    """(uncompressed size, CRC, compression, compressed size, data offset) of a chunk."""
    c.u64('start time')
    c.u64('end time')
    usize = c.u64('uncompressed size')
    crc = c.u32('CRC')
    comp = c.text('compression')
    csize = c.u64('compressed size')
    at = c.take(csize, 'compressed data')
    if comp not in COMPRESSIONS:
        raise c.fail(f'unknown compression {comp!r} (want one of {COMPRESSIONS})')
    if comp == '' and usize != csize:
        raise c.fail(f'uncompressed chunk of {csize} bytes claims {usize} uncompressed')
    if usize > MAX_CHUNK_BYTES:
        raise c.fail(f'uncompressed size {usize} exceeds the {MAX_CHUNK_BYTES} byte limit')
    return usize, crc, comp, csize, at


def _summary(path: Path, data: memoryview) -> Summary:
    """Validate the framing of the whole file and parse its summary section."""
    size = len(data)
    if size < _MIN_FILE:
        raise corrupt(path, 0, f'{size} bytes is too short for an MCAP file '
                               f'(at least {_MIN_FILE})')
    if data[:8] != MAGIC:
        raise corrupt(path, 0, 'no MCAP magic at the start')
    if data[-8:] != MAGIC:
        raise corrupt(path, size - 8, 'no MCAP magic at the end (an unfinished file?)')
    foot = size - 8 - _FOOTER_LEN
    if data[foot] != _OP_FOOTER or _U64.unpack_from(data, foot + 1)[0] != 20:
        raise corrupt(path, foot, 'no footer record before the closing magic')
    summary_start, offsets_start = struct.unpack_from('<QQ', data, foot + 9)
    if data[8] != _OP_HEADER:
        raise corrupt(path, 8, f'first record has opcode 0x{data[8]:02x}, not a header')
    if summary_start and not 8 < summary_start <= foot:
        raise corrupt(path, foot, f'summary start {summary_start} outside the file')
    if offsets_start and not summary_start <= offsets_start <= foot:
        raise corrupt(path, foot, f'summary offset section start {offsets_start} outside '
                                  f'[{summary_start}, {foot}]')
    data_end = summary_start or foot
    for pos, op, ln in _records(path, data, 8, data_end, 'data section'):
        _check_text(path, pos, op, ln)
        if op == _OP_CHUNK:
            _chunk_fields(_Cursor(path, data, pos, pos + 9, pos + 9 + ln, 'chunk record'))
        elif op == _OP_MESSAGE and ln < 22:
            raise corrupt(path, pos, f'message record of {ln} bytes (at least 22)')
    channels: dict[int, tuple[str, int]] = {}
    schemas: dict[int, str] = {}
    chunks: list[ChunkInfo] = []
    if not summary_start:
        _check_chunk_texts(path, data, data_end)
        return Summary(size, data_end, False, channels, schemas, chunks)
    for pos, op, ln in _records(path, data, summary_start, foot, 'summary section'):
        _check_text(path, pos, op, ln)
        if op == _OP_SCHEMA:
            c = _Cursor(path, data, pos, pos + 9, pos + 9 + ln, 'schema record')
            sid = c.u16('id')
            schemas[sid] = c.text('name')
            c.text('encoding')
            c.blob('data')
        elif op == _OP_CHANNEL:
            c = _Cursor(path, data, pos, pos + 9, pos + 9 + ln, 'channel record')
            cid, sid = c.u16('id'), c.u16('schema id')
            channels[cid] = (c.text('topic'), sid)
            c.text('message encoding')
            c.blob('metadata')
        elif op == _OP_CHUNK_INDEX:
            chunks.append(_chunk_index(path, data, pos, ln, data_end))
    if not schemas or not channels:     # a reader finds them in the chunks
        _check_chunk_texts(path, data, data_end)
    return Summary(size, data_end, True, channels, schemas, chunks)


def _check_text(path: Path, pos: int, op: int, ln: int, where: str = '') -> None:
    """Refuse a schema or channel record over MAX_TEXT_BYTES (before anything parses it)."""
    if op in _TEXT_RECORDS and ln > MAX_TEXT_BYTES:
        raise too_long(path, f'offset {pos}: {where}{_TEXT_RECORDS[op]}', ln)


def _check_chunk_texts(path: Path, data: memoryview, data_end: int) -> None:
    """:func:`_check_text` of the records inside every chunk (the reader scans them).

    Only for files whose summary does not list the schemas and channels: rosbags then
    scans the records of every chunk, and so does this check.  The framing inside a chunk
    is the reader's to report; the walk stops at a length that overruns the chunk.
    """
    for pos, op, _ in _records(path, data, 8, data_end, 'data section'):
        if op != _OP_CHUNK:
            continue
        body = chunk_body(path, data, pos)
        at, end = 0, len(body)
        while end - at >= 9:
            (ln,) = _U64.unpack_from(body, at + 1)
            if ln > end - at - 9:
                break
            _check_text(path, pos, body[at], ln, "a chunk's ")
            at += 9 + ln


def _chunk_index(path: Path, data: memoryview, pos: int, ln: int, data_end: int
                 ) -> ChunkInfo:
    """One chunk index record, checked against the chunk record it points at."""
    c = _Cursor(path, data, pos, pos + 9, pos + 9 + ln, 'chunk index record')
    c.u64('start time')
    c.u64('end time')
    start, length = c.u64('chunk offset'), c.u64('chunk length')
    raw = c.blob('message index offsets')
    if len(raw) % 10:
        raise c.fail(f'message index offsets of {len(raw)} bytes (not a multiple of 10)')
    offs = dict(struct.iter_unpack('<HQ', bytes(raw)))
    c.u64('message index length')
    comp = c.text('compression')
    csize, usize = c.u64('compressed size'), c.u64('uncompressed size')
    if not (8 <= start and length >= 9 + 40 and start + length <= data_end):
        raise c.fail(f'chunk at {start} of {length} bytes is outside the data section '
                     f'[8, {data_end})')
    if data[start] != _OP_CHUNK or _U64.unpack_from(data, start + 1)[0] != length - 9:
        raise c.fail(f'offset {start} does not hold a chunk record of {length} bytes')
    chunk = _Cursor(path, data, start, start + 9, start + length, 'chunk record')
    got = _chunk_fields(chunk)
    if (got[0], got[2], got[3]) != (usize, comp, csize):
        raise c.fail(f'disagrees with the chunk record at {start} (sizes/compression)')
    for cid, off in offs.items():
        if not start + length <= off <= data_end - 15:
            raise c.fail(f'message index of channel {cid} at {off} is outside '
                         f'[{start + length}, {data_end - 15}]')
    return ChunkInfo(start, length, offs, comp, csize, usize)


def _mapped(path: Path) -> memoryview:
    with path.open('rb') as f:
        if os.fstat(f.fileno()).st_size == 0:
            msg = f'cannot open bag {str(path)!r}: the file is empty (0 bytes)'
            raise BagError(msg)
        # mapped, not read: chunks are checked and gathered straight from the page cache.
        # Every array returned is a copy, so the mapping is released with the last view.
        return memoryview(mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ))


def check_file(path: Path) -> Summary:
    """Validate the record framing of an MCAP file (lengths vs file size); BagError if bad."""
    return _summary(path, _mapped(path))


def _decompress(path: Path, at: int, raw: memoryview, compression: str, size: int
                ) -> bytes | memoryview:
    if compression == '':
        return raw
    try:
        if compression == 'zstd':
            import zstandard
            return zstandard.ZstdDecompressor().decompress(raw, max_output_size=size)
        import lz4.frame
        return lz4.frame.decompress(raw)
    except Exception as err:  # noqa: BLE001 - zstandard.ZstdError, lz4's RuntimeError, ...
        raise corrupt(path, at, f'{compression} chunk does not decompress '
                                f'({type(err).__name__}: {err})') from err


def chunk_body(path: Path, data: memoryview, start: int) -> bytes | memoryview:
    """The decompressed records of the chunk at ``start``, size and CRC checked."""
    rec_len = _U64.unpack_from(data, start + 1)[0]
    c = _Cursor(path, data, start, start + 9, start + 9 + rec_len, 'chunk record')
    usize, crc, comp, csize, at = _chunk_fields(c)
    body = _decompress(path, start, data[at:at + csize], comp, usize)
    if len(body) != usize:
        raise corrupt(path, start, f'chunk decompresses to {len(body)} bytes, its record '
                                   f'says {usize}')
    if crc and zlib.crc32(body) != crc:
        raise corrupt(path, start, f'chunk CRC mismatch (stored 0x{crc:08x}, data gives '
                                   f'0x{zlib.crc32(body):08x})')
    return body


@dataclass(frozen=True)
class ChannelMessages:
    """Messages of one channel: log times and payloads (a 2-D array when sizes agree)."""

    log_time_ns: np.ndarray               # (N,) int64
    payload: np.ndarray | list[bytes]     # (N, size) uint8, or N bytes objects


def read_topic(path: Path, topic: str) -> ChannelMessages:
    """All messages of ``topic`` in an indexed MCAP file, in log-time order.

    Raises
    ------
    BagError
        The file is corrupt: a length or offset outside the file or its record, a chunk
        that does not decompress, a chunk CRC mismatch (the message names file and offset).
    FastPathUnavailable
        Unindexed file, a chunk without message index, or an index inconsistent with the
        records (the caller then reads the file with rosbags).
    """
    data = _mapped(path)
    summary = _summary(path, data)
    if not summary.has_summary:
        raise FastPathUnavailable('no summary section')
    try:
        return _read_topic(path, data, summary, topic)
    except (struct.error, IndexError, ValueError, KeyError) as err:
        raise FastPathUnavailable(f'{type(err).__name__}: {err}') from err


def _rows(buf: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """``buf[s:s + width]`` for every start, as one (N, width) copy (row-wise memcpy)."""
    win = np.ndarray((buf.size - width + 1,), f'V{width}', buf, 0, (1,))
    return win[starts].view(np.uint8).reshape(-1, width)


def _index_entries(data: memoryview, off: int, cid: int) -> np.ndarray:
    """(log time, offset) pairs of the message index record at ``off`` (checked)."""
    (ln,) = _U64.unpack_from(data, off + 1)
    if (data[off] != _OP_MSG_INDEX or ln < 6 or off + 9 + ln > len(data)
            or _U16.unpack_from(data, off + 9)[0] != cid):
        raise FastPathUnavailable('bad message index record')
    (elen,) = _U32.unpack_from(data, off + 11)
    if elen % 16 or elen > ln - 6:
        raise FastPathUnavailable('message index entries overrun their record')
    return np.frombuffer(data, '<u8', elen // 8, off + 15).reshape(-1, 2)


def _read_topic(path: Path, data: memoryview, summary: Summary, topic: str
                ) -> ChannelMessages:
    cids = {cid for cid, (t, _) in summary.channels.items() if t == topic}
    if not cids:
        # the summary does not list the topic's channel (written without repeated
        # channels): only a scan of the chunks finds its messages
        raise FastPathUnavailable(f'no channel of topic {topic!r} in the summary')
    times: list[np.ndarray] = []
    parts: list[np.ndarray | list[bytes]] = []   # per chunk: (m, size) array or bytes
    for ch in summary.chunks:
        want = [(cid, off) for cid, off in ch.index_offsets.items() if cid in cids]
        if not want:
            continue
        body = chunk_body(path, data, ch.start)
        ents = [_index_entries(data, off, cid) for cid, off in want]
        ent = np.concatenate(ents) if len(ents) > 1 else ents[0]
        if not ent.size:
            continue
        ent = ent[np.lexsort((ent[:, 1], ent[:, 0]))]
        buf = np.frombuffer(body, np.uint8)
        if int(ent[:, 1].max()) + 31 > buf.size:
            raise FastPathUnavailable('message index points outside the chunk')
        off = ent[:, 1].astype(np.int64)
        hdr = _rows(buf, off, 31).view(_MSG_HDR).ravel()
        if (np.any(hdr['op'] != _OP_MESSAGE) or not np.isin(hdr['cid'], list(cids)).all()
                or not np.array_equal(hdr['log'], ent[:, 0])):
            raise FastPathUnavailable('message index disagrees with the records')
        if np.any(hdr['len'] < 22) or np.any(hdr['len'] > buf.size):
            raise FastPathUnavailable('message record overruns the chunk')
        sizes = hdr['len'].astype(np.int64) - 22
        if np.any(off + 31 + sizes > buf.size):
            raise FastPathUnavailable('message record overruns the chunk')
        times.append(ent[:, 0].astype(np.int64))
        if sizes.min() == sizes.max():
            parts.append(_rows(buf, off + 31, int(sizes[0])))
        else:
            parts.append([bytes(body[o + 31:o + 31 + n])
                          for o, n in zip(off.tolist(), sizes.tolist(), strict=True)])
    if not times:
        return ChannelMessages(np.empty(0, np.int64), [])
    t = np.concatenate(times)
    order = np.argsort(t, kind='stable')
    in_order = bool(np.all(order[1:] > order[:-1]))
    widths = {p.shape[1] for p in parts if isinstance(p, np.ndarray)}
    if all(isinstance(p, np.ndarray) for p in parts) and len(widths) == 1:
        arr = parts[0] if len(parts) == 1 else np.concatenate(parts)  # type: ignore[arg-type]
        return ChannelMessages(t[order] if not in_order else t, arr if in_order else arr[order])
    payload: list[bytes] = []
    for p in parts:
        payload.extend(p.view(f'V{p.shape[1]}').ravel().tolist() if isinstance(p, np.ndarray)
                       else p)
    return ChannelMessages(t[order], payload if in_order else [payload[i] for i in
                                                               order.tolist()])


def fill_crcs(src: Path, dst: Path) -> int:
    """Copy an MCAP file with every CRC filled in; all other bytes stay as they are.

    Chunk CRCs (of the decompressed records), the data-section CRC (DataEnd) and the
    summary CRC (Footer) of ``src`` are computed and written into ``dst`` (a new file);
    records, their order and layout are untouched, so the messages are the same bit for
    bit.  Existing non-zero CRCs are checked first (a mismatch is a BagError).

    Returns
    -------
    int
        Number of chunk CRCs that were 0 and are now filled in.
    """
    data = _mapped(src)
    summary = _summary(src, data)
    out = bytearray(data)
    filled = 0
    data_end_at = None
    for pos, op, _ in _records(src, data, 8, summary.data_end, 'data section'):
        if op == _OP_CHUNK:
            body = chunk_body(src, data, pos)       # checks a stored CRC
            at = pos + 9 + 24
            if not _U32.unpack_from(data, at)[0]:
                _U32.pack_into(out, at, zlib.crc32(body))
                filled += 1
        elif op == _OP_DATA_END:
            data_end_at = pos
    if data_end_at is None:
        raise corrupt(src, summary.data_end, 'no DataEnd record at the end of the data section')
    _U32.pack_into(out, data_end_at + 9, zlib.crc32(memoryview(out)[:data_end_at]))
    foot = len(out) - 8 - _FOOTER_LEN
    if summary.has_summary:
        start = _U64.unpack_from(out, foot + 9)[0]
        _U32.pack_into(out, foot + 25, zlib.crc32(memoryview(out)[start:foot + 25]))
    with dst.open('xb') as f:
        f.write(out)
    return filled
