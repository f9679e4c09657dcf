"""Text a reader parses whole is bounded: a huge one is one BagError, never a long stall.

rosbag2 metadata is kilobytes, yet a valid bag whose ``metadata.yaml`` carried a 50 MB
comment took minutes to replay (the YAML is parsed on every open).  Every text the bag
readers parse whole - ``metadata.yaml``, the QoS YAML and message definitions of MCAP
channel and schema records and of sqlite3 tables - is refused above
:data:`~double_integrator_ros.bag.MAX_TEXT_BYTES` with one line naming the file and the
size; what is never parsed (MCAP attachments and metadata records) may be large.
"""

from __future__ import annotations

import shutil
import sqlite3
import sys
from pathlib import Path

import pytest
from mcap.writer import CompressionType, Writer

from double_integrator_ros.bag import (
    MAX_TEXT_BYTES,
    list_topics,
    read_imu,
    read_raw,
    write_imu_bag,
)
from double_integrator_ros.bag import reader as bag_reader
from double_integrator_ros.cli import replay as R
from double_integrator_ros.core.errors import BagError

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_bag_errors import SHORT, _imu_gt  # noqa: E402


@pytest.fixture(scope='module')
def base(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A valid rosbag2 MCAP directory and a rosbag2 sqlite3 directory."""
    d = tmp_path_factory.mktemp('bounds')
    imu, gt = _imu_gt()
    return {'dir': write_imu_bag(d / 'b', imu, gt),
            'sqlite3': write_imu_bag(d / 's', imu, gt, 'sqlite3')}


def _padded_metadata(src: Path, dst: Path, total: int) -> Path:
    """A copy of the bag ``src`` whose metadata.yaml is padded by a comment to ``total``."""
    shutil.copytree(src, dst)
    y = (dst / 'metadata.yaml').read_bytes()
    pad = total - len(y) - 2
    (dst / 'metadata.yaml').write_bytes(y + b'#' + b'x' * pad + b'\n')
    assert (dst / 'metadata.yaml').stat().st_size == total
    return dst


def test_huge_metadata_yaml_is_one_bag_error(base: dict[str, Path], tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    size = MAX_TEXT_BYTES + 1
    bag = _padded_metadata(base['dir'], tmp_path / 'huge', size)
    meta = bag / 'metadata.yaml'
    what = rf"{meta}.* is {size} bytes, more than the {MAX_TEXT_BYTES} bytes"
    for call in (list_topics, read_imu):
        with pytest.raises(BagError, match=what):
            call(bag)
    # the CLI: one line, exit 2, and the existing output directory kept (--force)
    out = tmp_path / 'out'
    out.mkdir()
    (out / 'kept.txt').write_text('an earlier run')
    assert R.main([str(bag), '--out', str(out), '--force', *SHORT]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith('replay: error: BagError: '), err
    assert str(meta) in err and f'{size} bytes' in err
    assert (out / 'kept.txt').read_text() == 'an earlier run'
    assert not [p for p in tmp_path.iterdir() if p.name.startswith('.')]


def test_metadata_yaml_at_the_bound_is_read(base: dict[str, Path], tmp_path: Path) -> None:
    bag = _padded_metadata(base['dir'], tmp_path / 'edge', MAX_TEXT_BYTES)
    assert list_topics(bag) == list_topics(base['dir'])


def _mcap(path: Path, src: Path, *, qos: str = '', schema_pad: int = 0,
          attachment: int = 0, metadata: int = 0, summary_schemas: bool = True) -> Path:
    """The messages of ``src`` as a zstd MCAP file of the ``mcap`` library.

    ``qos``: the channels' ``offered_qos_profiles`` metadata; ``schema_pad``: a comment of
    that many bytes in every message definition; ``attachment`` / ``metadata``: one
    attachment / metadata record of that many bytes; ``summary_schemas`` False: schemas
    and channels only inside the chunks (a reader must scan them).
    """
    ts = bag_reader._typestore()
    with path.open('wb') as f:
        w = Writer(f, compression=CompressionType.ZSTD, chunk_size=8192,
                   repeat_channels=summary_schemas, repeat_schemas=summary_schemas)
        w.start(profile='ros2', library='test')
        msgs = []
        for topic, mt in list_topics(src).items():
            text = ts.generate_msgdef(mt, ros_version=2)[0]
            if schema_pad:
                text = '# ' + 'x' * schema_pad + '\n' + text
            sid = w.register_schema(mt, 'ros2msg', text.encode())
            cid = w.register_channel(topic, 'cdr', sid,
                                     {'offered_qos_profiles': qos} if qos else {})
            st, data = read_raw(src, topic)
            msgs += [(int(t), cid, x) for t, x in zip(st, data, strict=True)]
        if attachment:
            w.add_attachment(0, 0, 'big.bin', 'application/octet-stream', b'a' * attachment)
        if metadata:
            w.add_metadata('big', {'k': 'z' * metadata})
        for t, cid, x in sorted(msgs, key=lambda m: m[0]):
            w.add_message(cid, t, x, t)
        w.finish()
    return path


_HUGE_QOS = '# ' + 'q' * MAX_TEXT_BYTES + '\n[]'


@pytest.mark.parametrize('summary_schemas', [True, False], ids=['summary', 'in-chunks'])
def test_huge_channel_qos_of_an_mcap_file_is_refused(base: dict[str, Path], tmp_path: Path,
                                                    summary_schemas: bool) -> None:
    """rosbags parses a channel's ``offered_qos_profiles`` YAML whole (3 s for 2 MB)."""
    p = _mcap(tmp_path / 'qos.mcap', base['dir'], qos=_HUGE_QOS,
              summary_schemas=summary_schemas)
    with pytest.raises(BagError, match=rf"{p}.*offset \d+: (a chunk's )?channel record is "
                                       rf"\d+ bytes, more than the {MAX_TEXT_BYTES} bytes"):
        read_imu(p)


def test_huge_schema_of_an_mcap_file_is_refused(base: dict[str, Path], tmp_path: Path) -> None:
    p = _mcap(tmp_path / 'schema.mcap', base['dir'], schema_pad=MAX_TEXT_BYTES)
    with pytest.raises(BagError, match=rf"offset \d+: schema record is \d+ bytes, more than "
                                       rf"the {MAX_TEXT_BYTES} bytes"):
        list_topics(p)


def test_huge_attachment_and_metadata_records_are_not_parsed(base: dict[str, Path],
                                                            tmp_path: Path) -> None:
    """Records no reader parses may be large: the messages are read as without them."""
    big = 8 * MAX_TEXT_BYTES
    p = _mcap(tmp_path / 'att.mcap', base['dir'], attachment=big, metadata=big)
    plain = _mcap(tmp_path / 'plain.mcap', base['dir'])
    assert p.stat().st_size > 2 * big
    a, b = read_imu(p), read_imu(plain)
    assert (a.stamp_ns == b.stamp_ns).all() and len(a) == 300


def test_huge_sqlite3_qos_is_refused(base: dict[str, Path], tmp_path: Path) -> None:
    """rosbags parses the topics table's ``offered_qos_profiles`` YAML whole."""
    bag = tmp_path / 's'
    shutil.copytree(base['sqlite3'], bag)
    db = next(bag.glob('*.db3'))
    with sqlite3.connect(db) as con:
        con.execute('UPDATE topics SET offered_qos_profiles = ?', (_HUGE_QOS,))
    con.close()
    for path in (bag, db):
        with pytest.raises(BagError, match=rf"{db}.*offered_qos_profiles of topic .* is "
                                           rf"\d+ bytes, more than the {MAX_TEXT_BYTES} bytes"):
            read_imu(path)


def test_mcap_without_channels_in_the_summary_reads_every_message(base: dict[str, Path],
                                                                 tmp_path: Path) -> None:
    """Schemas and channels only in the chunks: the fast path defers to rosbags' scan.

    (It used to find no channel of the topic in the summary and return no messages.)
    """
    p = _mcap(tmp_path / 'nochan.mcap', base['dir'], summary_schemas=False)
    assert len(read_imu(p)) == 300
