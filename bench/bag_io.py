"""Throughput of the bag layer (not a test; run by hand): ratios vs rosbags' raw read.

    .venv/bin/python bench/bag_io.py [N] [REPEATS]

Writes a synthetic N-message Imu bag (default 200_000) into a temporary directory and
prints messages/s for: rosbags raw read (rosbag2 Reader.messages, bytes only: the
baseline), iter_raw, read_imu on the vectorised MCAP path and on the rosbags path, bulk
decode and encode in memory, write_bag (vectorised MCAP) against rosbags' per-message
writer, and the replay tool's output (Odometry + 3 Vector3/PointStamped per IMU sample,
encoded as bytes lists or as arrays, then write_bag).  Each figure is the best of REPEATS
(default 3) CPU-time measurements of this single-threaded process, the most stable figure
on a shared VM; ratios are against the baseline of the same run.
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from double_integrator_ros import msgcodec as mc
from double_integrator_ros.bag import iter_raw, read_imu, write_bag
from double_integrator_ros.bag import reader as bag_reader

REPEATS = int(sys.argv[2]) if len(sys.argv) > 2 else 3


def _rate(n: int, fn: Callable[[], object]) -> tuple[float, object]:
    best, out = float('inf'), None
    for _ in range(REPEATS):
        t0 = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t0)
    return n / best, out


def _rosbags_raw(path: Path) -> int:
    from rosbags.rosbag2 import Reader
    k = 0
    with Reader(path) as r:
        for _c, _t, _d in r.messages():
            k += 1
    return k


def _rosbags_write(out: Path, st: np.ndarray, bufs: list[bytes]) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection('/imu/data', mc.IMU_TYPE, typestore=ts)
        for t, b in zip(st.tolist(), bufs, strict=True):
            w.write(c, t, b)


def _replay_outputs(st: np.ndarray, x: np.ndarray, q: np.ndarray, as_array: bool) -> list:
    od = mc.OdometryEncoder('odom', 'base_link')
    vec, pnt = mc.Vector3StampedEncoder('odom'), mc.PointStampedEncoder('odom')
    return [('/integrator/odometry', mc.ODOMETRY_TYPE, st,
             od.encode_many(st, x, q, linear=x, as_array=as_array)),
            ('/integrator/velocity', mc.VECTOR3_STAMPED_TYPE, st,
             vec.encode_many(st, x, as_array=as_array)),
            ('/integrator/position', mc.POINT_STAMPED_TYPE, st,
             pnt.encode_many(st, x, as_array=as_array)),
            ('/integrator/acceleration', mc.VECTOR3_STAMPED_TYPE, st,
             vec.encode_many(st, x, as_array=as_array))]


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 200_000
    rng = np.random.default_rng(0)
    st = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 1_000_000
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    acc, gyr = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    enc = mc.ImuEncoder('imu_link')
    r_enc, bufs = _rate(n, lambda: enc.encode_many(st, q, np.zeros(9), gyr, np.zeros(9), acc,
                                                    np.zeros(9)))
    rows: list[tuple[str, float]] = []
    with tempfile.TemporaryDirectory() as td:
        k = iter(range(10 ** 6))
        src = Path(td) / 'src'
        write_bag(src, [('/imu/data', mc.IMU_TYPE, st, bufs)])
        r_raw, cnt = _rate(n, lambda: _rosbags_raw(src))
        assert cnt == n
        rows.append(('rosbags raw read (baseline)', r_raw))
        rows.append(('iter_raw', _rate(n, lambda: sum(1 for _ in iter_raw(src)))[0]))
        r_read, imu = _rate(n, lambda: read_imu(src))
        assert np.array_equal(imu.linear_acceleration_mps2, acc)
        rows.append(('read_imu (vectorised MCAP + bulk decode)', r_read))
        fast = bag_reader._mcap_files
        bag_reader._mcap_files = lambda p: None    # force the rosbags path
        try:
            r_rb, imu2 = _rate(n, lambda: read_imu(src))
        finally:
            bag_reader._mcap_files = fast
        assert np.array_equal(imu2.linear_acceleration_mps2, acc)
        rows.append(('read_imu (rosbags read + bulk decode)', r_rb))
        rows.append(('decode_imu_many (in memory)', _rate(n, lambda: mc.decode_imu_many(bufs))[0]))
        rows.append(('ImuEncoder.encode_many (in memory)', r_enc))
        rows.append(('write_bag Imu (vectorised MCAP)', _rate(n, lambda: write_bag(
            Path(td) / f'w{next(k)}', [('/imu/data', mc.IMU_TYPE, st, bufs)]))[0]))
        rows.append(('rosbags Writer Imu, per message', _rate(n, lambda: _rosbags_write(
            Path(td) / f'w{next(k)}', st, bufs))[0]))
        for as_array in (False, True):
            name = f'replay outputs x4: encode{" as_array" if as_array else ""} + write_bag'
            rows.append((name, _rate(n, lambda a=as_array: write_bag(
                Path(td) / f'w{next(k)}', _replay_outputs(st, acc, q, a)))[0]))
    print(f'N = {n} sensor_msgs/msg/Imu messages (MCAP, rosbags {_rosbags_version()}), '
          f'best of {REPEATS}, CPU time')
    print(f'{"step":52s} {"msgs/s":>10s} {"ratio vs raw read":>18s}')
    for name, r in rows:
        print(f'{name:52s} {r:10.0f} {r / r_raw:18.2f}')
    print('(replay outputs: rate in IMU samples/s, 4 output messages each)')


def _rosbags_version() -> str:
    from importlib.metadata import version
    return version('rosbags')


if __name__ == '__main__':
    main()
