"""Bounds of the text the bag readers parse whole (metadata.yaml, QoS YAML, definitions).

rosbags parses ``metadata.yaml`` and every topic's ``offered_qos_profiles`` YAML whole with
a pure-Python YAML loader (about 1 s per MB, on every open), so a valid bag with a 50 MB
comment in its metadata took minutes to replay while its messages took milliseconds.
rosbag2 writes these texts in kilobytes; anything beyond :data:`MAX_TEXT_BYTES` is refused
before it is read, with one :class:`~double_integrator_ros.core.errors.BagError` naming the
file and the size.  The MCAP records are checked with the rest of the framing in
:mod:`._mcap_read`; records no reader parses (attachments, metadata records) may be large.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

from ..core.errors import BagError

#: Longest text (bytes) a reader parses whole: metadata.yaml, a topic's QoS YAML, a message
#: definition, an MCAP schema or channel record.  rosbag2 writes a few kilobytes of each.
MAX_TEXT_BYTES = 1 << 20


def too_long(path: Path, what: str, size: int) -> BagError:
    """The BagError of a text over :data:`MAX_TEXT_BYTES` (file, what, size)."""
    msg = (f'cannot read bag {str(path)!r}: {what} is {size} bytes, more than the '
           f'{MAX_TEXT_BYTES} bytes a bag reader parses (rosbag2 writes kilobytes)')
    return BagError(msg)


def check_metadata(bag_dir: Path) -> None:
    """Refuse a rosbag2 directory whose ``metadata.yaml`` is over :data:`MAX_TEXT_BYTES`."""
    meta = bag_dir / 'metadata.yaml'
    try:
        size = meta.stat().st_size
    except OSError:
        return                  # missing or unreadable: the reader reports it
    if size > MAX_TEXT_BYTES:
        raise too_long(meta, 'the file', size)


#: (table, text column, column naming the row, what it names) of the sqlite3 texts
#: rosbags reads whole.
_DB3_TEXTS = (('topics', 'offered_qos_profiles', 'name', 'topic'),
              ('message_definitions', 'encoded_message_definition', 'topic_type', 'type'))


def check_db3(path: Path) -> None:
    """Refuse a sqlite3 bag file with a QoS YAML or definition over :data:`MAX_TEXT_BYTES`.

    A file that sqlite3 cannot read is left to the reader (which reports it).
    """
    try:
        con = sqlite3.connect(f'{path.resolve().as_uri()}?mode=ro&immutable=1', uri=True)
    except sqlite3.Error:
        return
    try:
        for table, column, key, label in _DB3_TEXTS:
            cols = {row[1] for row in con.execute(f'PRAGMA table_info({table})')}
            if column not in cols or key not in cols:
                continue
            row = con.execute(f'SELECT {key}, length(CAST({column} AS BLOB)) AS n FROM {table} '
                              f'ORDER BY n DESC LIMIT 1').fetchone()
            if row is not None and row[1] is not None and row[1] > MAX_TEXT_BYTES:
                raise too_long(path, f'{column} of {label} {str(row[0])[:80]!r}', int(row[1]))
    except sqlite3.Error:
        return
    finally:
        con.close()
