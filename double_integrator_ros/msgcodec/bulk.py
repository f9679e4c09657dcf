"""The vectorised decoder of many "Header, [string], float64 * n" messages at once.

Messages are grouped by size and string lengths (which fix every offset) and read through
zero-copy structured numpy views; distinct strings are decoded once per call (not kept
beyond the call except in the bounded :func:`~.cdr.decode_text` cache).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from ..core.errors import InputError
from .cdr import NS, decode_text, layout

#: Messages for the bulk decoders: bytes-likes, or an (N, size) uint8 array of N messages.
Messages = Sequence[bytes | bytearray | memoryview] | np.ndarray
#: Small scalar fields before and after the doubles: ``({name: numpy code}, {...})``.
Small = tuple[Mapping[str, str], Mapping[str, str]]


class Bulk(NamedTuple):
    """Decoded columns of one bulk call and the distinct strings in order of appearance."""

    stamp_ns: np.ndarray
    values: dict[str, np.ndarray]
    frame_ids: tuple[str, ...]
    child_frame_ids: tuple[str, ...]
    first_frame: str
    first_child: str
    #: (N,) int32: each message's ``frame_id`` as an index into ``frame_ids``
    frame_index: np.ndarray


#: Distinct strings of a group of messages and the output rows holding each.
Strings = list[tuple[str, np.ndarray]]


def _take(col: np.ndarray, loc: np.ndarray | None) -> np.ndarray:
    """Copy of a strided field view, all rows (``loc`` None) or the rows ``loc``."""
    return np.array(col) if loc is None else col[loc]


def _rec(joined: bytes | memoryview, size: int, spec: dict[str, tuple[str, int]]) -> np.ndarray:
    """Zero-copy structured view of ``joined`` (messages of ``size`` bytes) at fixed offsets."""
    names = list(spec)
    dt = np.dtype({'names': names, 'formats': [spec[k][0] for k in names],
                   'offsets': [spec[k][1] for k in names], 'itemsize': size})
    return np.frombuffer(joined, dt)


def _strings(rec: np.ndarray, loc: np.ndarray | None, dst: np.ndarray, length: int,
             name: str, key: str) -> Strings:
    """Distinct strings (CDR length ``length``) and the output rows ``dst`` holding each."""
    if length <= 1:
        return [('', dst)]
    if _take(rec[key + '_nul'], loc).any():
        msg = f'{name} string is not NUL-terminated (CDR length {length})'
        raise InputError(msg)
    col = _take(rec[key], loc)
    if (col == col[0]).all():
        return [(decode_text(col[0], name), dst)]
    uniq, inv = np.unique(col, return_inverse=True)
    order = np.argsort(inv, kind='stable')
    rows = np.split(dst[order], np.flatnonzero(np.diff(inv[order])) + 1)
    return [(decode_text(u, name), r) for u, r in zip(uniq, rows, strict=True)]


def bulk_decode(bufs: Messages, type_name: str,
                 n_doubles: int, fields: dict[str, tuple[int, int]], two_strings: bool = False,
                 small: Small | None = None) -> Bulk:
    """Vectorised decoder of "Header, [string], [head], float64 * n, [tail]" messages.

    Messages are grouped by total size and then by their string lengths (which fix every
    offset); each size group is one ``b''.join`` viewed through structured dtypes at the
    group's offsets, so the bytes are copied once into the output arrays.  ``small`` gives
    the scalar fields before and after the doubles as ``({name: numpy code}, {...})``
    (NavSatFix's status, service and covariance type), decoded into arrays of their type.
    """
    small = small or ({}, {})
    n = len(bufs)
    stamp = np.empty(n, np.int64)
    values = {k: np.empty((n, c) if c > 1 else n, np.float64) for k, (_, c) in fields.items()}
    values.update({k: np.empty(n, np.dtype(code)) for part in small for k, code in
                   part.items()})
    frames: Strings = []
    childs: Strings = []
    if n == 0:
        return Bulk(stamp, values, (), (), '', '', np.empty(0, np.int32))
    if isinstance(bufs, np.ndarray):
        if bufs.ndim != 2 or bufs.dtype != np.uint8:
            msg = (f'{type_name}: an array of messages must be 2-D uint8 (N, size), got '
                   f'dtype {bufs.dtype} shape {bufs.shape}')
            raise InputError(msg)
        if bufs.shape[1] < 16:
            msg = f'{type_name} CDR buffer too short: {bufs.shape[1]} bytes (message 0)'
            raise InputError(msg)
        flat = memoryview(np.ascontiguousarray(bufs)).cast('B')
        _bulk_group(flat, bufs.shape[1], np.arange(n), type_name, n_doubles, fields,
                    two_strings, stamp, values, frames, childs, small)
        return _finish(stamp, values, frames, childs)
    sizes = np.fromiter(map(len, bufs), dtype=np.int64, count=n)
    if sizes.min() == sizes.max():
        groups: list[tuple[int, np.ndarray]] = [(int(sizes[0]), np.arange(n))]
    else:
        order = np.argsort(sizes, kind='stable')
        bounds = np.flatnonzero(np.diff(sizes[order])) + 1
        groups = [(int(sizes[g[0]]), g) for g in np.split(order, bounds)]
    for size, grp in groups:
        if size < 16:
            msg = f'{type_name} CDR buffer too short: {size} bytes (message {int(grp[0])})'
            raise InputError(msg)
        joined = b''.join(bufs) if len(grp) == n else b''.join([bufs[i] for i in grp])
        _bulk_group(joined, size, grp, type_name, n_doubles, fields, two_strings, stamp,
                    values, frames, childs, small)
    return _finish(stamp, values, frames, childs)


def _distinct(strings: Strings) -> tuple[tuple[str, ...], dict[str, int]]:
    """The distinct strings in order of their first row, and each one's index."""
    first: dict[str, int] = {}
    for text, rows in strings:
        at = int(rows.min())
        if first.get(text, at) >= at:
            first[text] = at
    ordered = tuple(sorted(first, key=first.__getitem__))
    return ordered, {t: i for i, t in enumerate(ordered)}


def _finish(stamp: np.ndarray, values: dict[str, np.ndarray], frames: Strings,
            childs: Strings) -> Bulk:
    frame_ids, code = _distinct(frames)
    index = np.empty(stamp.shape[0], np.int32)
    for text, rows in frames:
        index[rows] = code[text]
    child_ids, _ = _distinct(childs)
    return Bulk(stamp, values, frame_ids, child_ids, frame_ids[0],
                child_ids[0] if child_ids else '', index)


def _bulk_group(joined: bytes | memoryview, size: int, grp: np.ndarray, type_name: str,
                n_doubles: int, fields: dict[str, tuple[int, int]], two_strings: bool,
                stamp: np.ndarray, values: dict[str, np.ndarray], frames: Strings,
                childs: Strings, small: Small) -> None:
    """Decode one group of equal-size messages; ``grp`` are their output indices."""
    small_sizes = tuple(tuple(np.dtype(c).itemsize for c in part.values()) for part in small)
    enc = _rec(joined, size, {'e0': ('u1', 0), 'e1': ('u1', 1)})
    e0, e1 = enc['e0'], enc['e1']
    le = (e0 == 0) & (e1 == 1)
    be = (e0 == 0) & (e1 == 0)
    if not (le | be).all():
        bad = int(np.flatnonzero(~(le | be))[0])
        msg = (f'{type_name}: unsupported CDR encapsulation '
               f'{bytes(joined[bad * size:bad * size + 4]).hex()!r} '
               f'in message {int(grp[bad])} (want 0001 or 0000)')
        raise InputError(msg)
    for end, sel in (('<', le), ('>', be)):
        if not sel.any():
            continue
        rows = None if sel.all() else np.flatnonzero(sel)
        dst_rows = grp if rows is None else grp[rows]
        head = _rec(joined, size, {'sec': (end + 'i4', 4), 'nsec': (end + 'u4', 8),
                                   'slen': (end + 'u4', 12)})
        stamp[dst_rows] = (_take(head['sec'], rows).astype(np.int64) * NS
                           + _take(head['nsec'], rows).astype(np.int64))
        key = _take(head['slen'], rows).astype(np.int64)
        if two_strings:
            clen = np.empty_like(key)
            for fl in np.unique(key):
                coff = layout(int(fl), n_doubles, 0).child_len_off
                hit = key == fl
                if coff + 4 > size:
                    msg = (f'{type_name} CDR buffer truncated: {size} bytes, frame_id length '
                           f'{int(fl)} (message {int(dst_rows[np.flatnonzero(hit)[0]])})')
                    raise InputError(msg)
                cl = _take(_rec(joined, size, {'c': (end + 'u4', coff)})['c'], rows)
                clen[hit] = cl[hit]
            key = key * (1 << 32) + clen
        one = key.min() == key.max()
        for kv in ([int(key[0])] if one else np.unique(key).tolist()):
            sub = None if one else np.flatnonzero(key == kv)
            loc = rows if sub is None else (sub if rows is None else rows[sub])
            dst = dst_rows if sub is None else dst_rows[sub]
            fl, cl = (kv >> 32, kv & 0xFFFFFFFF) if two_strings else (kv, -1)
            lay = layout(fl, n_doubles, cl, *small_sizes)
            if lay.size > size:
                lens = f'{fl}' if cl < 0 else f'{fl} and {cl}'
                msg = (f'{type_name} CDR buffer truncated: {size} bytes, string lengths {lens} '
                       f'need {lay.size} (message {int(dst[0])})')
                raise InputError(msg)
            spec: dict[str, tuple[str, int]] = {
                name: (f'{end}f8' if c == 1 else f'({c},){end}f8', lay.data_off + 8 * s)
                for name, (s, c) in fields.items()}
            for part, offs in zip(small, (lay.head_off, lay.tail_off), strict=True):
                spec.update({name: (end + code, off) for (name, code), off in
                             zip(part.items(), offs, strict=True)})
            if fl > 1:
                spec['f'] = (f'S{fl - 1}', 16)
                spec['f_nul'] = ('u1', 16 + fl - 1)
            if cl > 1:
                spec['c'] = (f'S{cl - 1}', lay.child_len_off + 4)
                spec['c_nul'] = ('u1', lay.child_len_off + 4 + cl - 1)
            rec = _rec(joined, size, spec)
            frames.extend(_strings(rec, loc, dst, fl, 'frame_id', 'f'))
            if two_strings:
                childs.extend(_strings(rec, loc, dst, cl, 'child_frame_id', 'c'))
            for name in values:
                values[name][dst] = _take(rec[name], loc)
