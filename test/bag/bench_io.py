"""Throughput of the bag layer (not a test; run by hand, ratios vs rosbags raw read).

    .venv/bin/python test/bag/bench_io.py [N]

Writes a synthetic N-message Imu bag (default 200_000) into a temporary directory and
prints messages/s for: rosbags raw read (rosbag2 Reader.messages, bytes only: the
baseline), iter_raw, read_imu on the vectorised MCAP path and on the rosbags path, bulk
decode and encode in memory, write_bag (vectorised MCAP) and rosbags' per-message writer,
and rosbags per-message deserialisation; ratios are vs the baseline of the same run.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from double_integrator_ros.bag import iter_raw, read_imu, write_bag
from double_integrator_ros.msgcodec import IMU_TYPE, ImuEncoder, decode_imu_many


def _rate(n: int, fn) -> tuple[float, object]:
    # CPU time of this (single-threaded) process: less disturbed by other users of the VM
    t0 = time.process_time()
    out = fn()
    return n / (time.process_time() - t0), out


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 200_000
    rng = np.random.default_rng(0)
    st = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 1_000_000
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    acc, gyr = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    enc = ImuEncoder('imu_link')
    r_enc, bufs = _rate(n, lambda: enc.encode_many(st, q, np.zeros(9), gyr, np.zeros(9), acc,
                                                    np.zeros(9)))
    with tempfile.TemporaryDirectory() as td:
        out = Path(td) / 'bench_bag'
        r_write, _ = _rate(n, lambda: write_bag(out, [('/imu/data', IMU_TYPE, st, bufs)]))
        from rosbags.rosbag2 import Reader

        def raw() -> int:
            k = 0
            with Reader(out) as r:
                for _c, _t, _d in r.messages():
                    k += 1
            return k

        def deser() -> int:
            from rosbags.typesys import Stores, get_typestore
            ts = get_typestore(Stores.ROS2_JAZZY)
            k = 0
            with Reader(out) as r:
                for _c, _t, d in r.messages():
                    ts.deserialize_cdr(d, IMU_TYPE)
                    k += 1
                    if k == 20_000:
                        break
            return k

        r_raw, k = _rate(n, raw)
        assert k == n
        r_iter, _ = _rate(n, lambda: sum(1 for _ in iter_raw(out)))
        r_read, imu = _rate(n, lambda: read_imu(out))
        assert np.array_equal(imu.linear_acceleration_mps2, acc)
        from double_integrator_ros.bag import reader as bag_reader
        fast = bag_reader._mcap_files
        bag_reader._mcap_files = lambda p: None    # force the rosbags path
        try:
            r_read_rb, imu2 = _rate(n, lambda: read_imu(out))
        finally:
            bag_reader._mcap_files = fast
        assert np.array_equal(imu2.linear_acceleration_mps2, acc)
        out_rb = Path(td) / 'bench_bag_rosbags'
        r_write_rb, _ = _rate(n, lambda: _rosbags_write(out_rb, st, bufs))
        r_dec, _ = _rate(n, lambda: decode_imu_many(bufs))
        r_deser, _ = _rate(20_000, deser)
    print(f'N = {n} sensor_msgs/msg/Imu messages (MCAP, rosbags {_rosbags_version()})')
    print(f'{"step":42s} {"msgs/s CPU":>12s} {"ratio vs raw read":>18s}')
    for name, r in [('rosbags raw read (baseline)', r_raw), ('iter_raw', r_iter),
                    ('read_imu (vectorised MCAP + bulk decode)', r_read),
                    ('read_imu (rosbags read + bulk decode)', r_read_rb),
                    ('decode_imu_many (in memory)', r_dec), ('encode_many (in memory)', r_enc),
                    ('write_bag (mcap, vectorised)', r_write),
                    ('rosbags Writer, per message (mcap)', r_write_rb),
                    ('rosbags deserialize_cdr per message', r_deser)]:
        print(f'{name:42s} {r:12.0f} {r / r_raw:18.2f}')


def _rosbags_write(out: Path, st: np.ndarray, bufs: list[bytes]) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection('/imu/data', IMU_TYPE, typestore=ts)
        for t, b in zip(st.tolist(), bufs, strict=True):
            w.write(c, t, b)


def _rosbags_version() -> str:
    from importlib.metadata import version
    return version('rosbags')


if __name__ == '__main__':
    main()
