"""Issue 14 item 4: every undecodable input is one BagError line (exit 2), never a traceback.

Each case is a bag the outside fuzz campaign turned into a traceback (exit 1); the replay
must exit 2 with one line on stderr naming the file and what is wrong, and leave no output
directory behind.
"""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer

from double_integrator_ros.bag import read_imu, read_raw, write_imu_bag
from double_integrator_ros.bag import reader as bag_reader
from double_integrator_ros.bag._mcap import MAGIC
from double_integrator_ros.cli import replay as R
from double_integrator_ros.core.errors import BagError
from double_integrator_ros.msgcodec import ODOMETRY_TYPE, ImuBatch

REPO = Path(__file__).resolve().parents[2]
SHORT = ['--no-plots', '--no-progress', '--horizons', '0.5,1', '--window-step', '0.5',
         '--grid-epsilon', '0.3', '--grid-alpha3', '1']


def _imu_gt(n: int = 300, rate: float = 100.0):
    t = np.arange(n) / rate
    st = 1_000_000_000 + np.round(t * 1e9).astype(np.int64)
    acc = np.zeros((n, 3))
    acc[:, 0] = np.sin(t)
    acc[:, 2] = 9.80665
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    imu = ImuBatch(st, 'imu', q, np.zeros(n), np.zeros((n, 3)), acc, ('imu',))
    k = slice(None, None, 5)
    pos = np.zeros((st[k].size, 3))
    pos[:, 0] = -np.sin(t[k])
    vel = np.zeros_like(pos)
    vel[:, 0] = -np.cos(t[k])
    gt = bag_reader.GroundTruth(st[k], pos, q[k], vel, 'world', 'base_link', ODOMETRY_TYPE)
    return imu, gt


@pytest.fixture(scope='module')
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A valid rosbag2 directory, a bare .mcap and zstd / lz4 files of the mcap library."""
    d = tmp_path_factory.mktemp('valid')
    imu, gt = _imu_gt()
    out = {'dir': write_imu_bag(d / 'b', imu, gt), 'file': write_imu_bag(d / 'b.mcap', imu, gt,
                                                                         'mcapfile')}
    ts = bag_reader._typestore()
    for comp, ctype in (('zstd', CompressionType.ZSTD), ('lz4', CompressionType.LZ4)):
        p = d / f'{comp}.mcap'
        with p.open('wb') as f:
            w = Writer(f, compression=ctype, chunk_size=8192)
            w.start(profile='ros2', library='test')
            msgs = []
            for topic, mt in bag_reader.list_topics(out['dir']).items():
                sid = w.register_schema(mt, 'ros2msg',
                                        ts.generate_msgdef(mt, ros_version=2)[0].encode())
                cid = w.register_channel(topic, 'cdr', sid)
                st, data = read_raw(out['dir'], topic)
                msgs += [(int(t), cid, x) for t, x in zip(st, data, strict=True)]
            for t, cid, x in sorted(msgs, key=lambda m: m[0]):
                w.add_message(cid, t, x, t)
            w.finish()
        out[comp] = p
    return out


def _first_chunk_data(raw: bytes | bytearray) -> int:
    """Offset of the (compressed) data of the first chunk record of an MCAP file."""
    pos = 8
    while raw[pos] != 0x06:
        pos += 9 + struct.unpack_from('<Q', raw, pos + 1)[0]
    (clen,) = struct.unpack_from('<I', raw, pos + 9 + 28)
    return pos + 9 + 32 + clen + 8


def _eight_bytes(bags: dict[str, Path], d: Path) -> Path:
    (d / 'eight.mcap').write_bytes(MAGIC)
    return d / 'eight.mcap'


def _corrupt_chunk(comp: str):
    def make(bags: dict[str, Path], d: Path) -> Path:
        raw = bytearray(bags[comp].read_bytes())
        at = _first_chunk_data(raw)
        raw[at:at + 8] = bytes(b ^ 0xA5 for b in raw[at:at + 8])   # the frame header
        (d / f'c_{comp}.mcap').write_bytes(raw)
        return d / f'c_{comp}.mcap'
    return make


def _metadata_zstd(bags: dict[str, Path], d: Path) -> Path:
    b = d / 'meta'
    shutil.copytree(bags['dir'], b)
    y = (b / 'metadata.yaml').read_text()
    y = y.replace("compression_format: ''", 'compression_format: zstd')
    (b / 'metadata.yaml').write_text(y.replace("compression_mode: ''", 'compression_mode: FILE'))
    return b


def _summary_flip(bags: dict[str, Path], d: Path) -> Path:
    raw = bytearray(bags['file'].read_bytes())
    (summary_start,) = struct.unpack_from('<Q', raw, len(raw) - 8 - 29 + 9)
    raw[summary_start + 8] ^= 0x10          # high byte of the first summary record's length
    (d / 'flip.mcap').write_bytes(raw)
    return d / 'flip.mcap'


CASES = {
    'eight_byte_mcap': (_eight_bytes, r'offset 0: 8 bytes is too short for an MCAP file'),
    'corrupt_zstd_chunk': (_corrupt_chunk('zstd'), r'offset \d+: zstd chunk does not '
                                                   r'decompress \(ZstdError'),
    'corrupt_lz4_chunk': (_corrupt_chunk('lz4'), r'offset \d+: lz4 chunk does not '
                                                 r'decompress \(RuntimeError'),
    'metadata_says_zstd': (_metadata_zstd, r'corrupt or truncated \(ZstdError'),
    'summary_length_flipped': (_summary_flip, r'offset \d+: record of opcode 0x03 claims '
                                              r'\d+ bytes but the summary section has'),
}


@pytest.mark.parametrize('case', sorted(CASES))
def test_bad_input_is_one_bag_error_line(bags: dict[str, Path], tmp_path: Path, case: str,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    make, what = CASES[case]
    bad = make(bags, tmp_path)
    with pytest.raises(BagError, match=what):
        read_imu(bad)
    out = tmp_path / 'out'
    assert R.main([str(bad), '--out', str(out), *SHORT]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith('replay: error: BagError: ')
    assert str(bad) in err
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith('.')]


@pytest.mark.parametrize('case', ['eight_byte_mcap', 'summary_length_flipped'])
def test_bad_input_cli_exit_2(bags: dict[str, Path], tmp_path: Path, case: str) -> None:
    """As the campaign ran it: ``python -m double_integrator_ros replay BAD --out DIR``."""
    bad = CASES[case][0](bags, tmp_path)
    out = tmp_path / 'out'
    env = {**os.environ, 'PYTHONPATH': str(REPO)}
    r = subprocess.run([sys.executable, '-m', 'double_integrator_ros', 'replay', str(bad),
                        '--out', str(out), *SHORT], capture_output=True, text=True, env=env,
                       timeout=300, check=False)
    assert r.returncode == 2, r.stderr
    assert r.stderr.count('\n') == 1 and 'Traceback' not in r.stderr
    assert not out.exists()


def test_valid_inputs_of_the_cases_replay(bags: dict[str, Path], tmp_path: Path) -> None:
    """The unmodified inputs replay (so each case fails for its corruption only)."""
    for key in ('dir', 'zstd', 'lz4'):
        assert R.main([str(bags[key]), '--out', str(tmp_path / key), *SHORT]) == 0


def test_length_beyond_file_is_refused_before_allocation(bags: dict[str, Path],
                                                         tmp_path: Path) -> None:
    """A chunk index claiming an exabyte chunk: an offset/size check, not a MemoryError."""
    raw = bytearray(bags['file'].read_bytes())
    (summary_start,) = struct.unpack_from('<Q', raw, len(raw) - 8 - 29 + 9)
    pos = summary_start
    while raw[pos] != 0x08:                 # first chunk index record
        pos += 9 + struct.unpack_from('<Q', raw, pos + 1)[0]
    struct.pack_into('<Q', raw, pos + 9 + 24, 1 << 60)     # chunk length
    p = tmp_path / 'ci.mcap'
    p.write_bytes(raw)
    with pytest.raises(BagError, match=r'offset \d+: chunk index record: chunk at \d+ of '
                                       r'1152921504606846976 bytes is outside'):
        read_imu(p)
