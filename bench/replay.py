"""Replay throughput vs the raw read rate of rosbags, on one generated bag, in one run.

    .venv/bin/python bench/replay.py [--messages 1000000] [--repeat 2]

1. Generates (once; cached in ``bench/_data/``, not committed) a rosbag2 MCAP bag of
   ``--messages`` ``sensor_msgs/msg/Imu`` messages at 1 kHz (a tilted, turning IMU with
   orientation, REP-145 specific force) with the package's own writer.
2. Baseline: ``rosbags.rosbag2.Reader.messages()`` over the whole bag, raw CDR bytes, no
   decoding ("raw read rate").
3. Replay: the ``replay`` tool's own ``main()`` (``--gt-topic none --no-plots --no-csv``):
   read + bulk decode, ``ImuPipeline`` (the node's pipeline), encode the four output
   topics, write the output MCAP bag, metrics.json - everything but the evaluation, which
   needs ground truth.  Stage times come from the same functions called one by one.

Prints messages/s of both and the ratio replay / raw (goal >= 0.5). Each measurement is
the best of ``--repeat`` runs; both run in this process, one after the other, so machine
noise hits both alike (no absolute timing is asserted anywhere).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from double_integrator_ros.bag import read_imu, write_imu_bag
from double_integrator_ros.cli import replay as R
from double_integrator_ros.msgcodec import ImuBatch
from double_integrator_ros.replay.outputs import encode_outputs
from double_integrator_ros.replay.run import run_pipeline
from double_integrator_ros.settings import validate

DATA = Path(__file__).resolve().parent / '_data'


def make_bag(n: int) -> Path:
    """The benchmark bag of n IMU messages (generated once, then reused)."""
    out = DATA / f'imu_{n}'
    if (out / 'metadata.yaml').is_file():
        return out
    DATA.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    t = np.arange(n) * 1e-3
    yaw = 0.2 * np.sin(0.05 * t)
    roll = 0.1 * np.sin(0.3 * t)
    cy, sy, cr, sr = np.cos(yaw / 2), np.sin(yaw / 2), np.cos(roll / 2), np.sin(roll / 2)
    q = np.stack([sr * cy, sr * sy, cr * sy, cr * cy], axis=1)  # yaw (z) after roll (x)
    acc = 0.3 * rng.standard_normal((n, 3))
    acc[:, 2] += 9.80665
    stamps = 1_685_620_800_000_000_000 + np.arange(n, dtype=np.int64) * 1_000_000
    imu = ImuBatch(stamps, 'imu', q, np.zeros(n), 0.01 * rng.standard_normal((n, 3)), acc,
                   ('imu',))
    t0 = time.perf_counter()
    write_imu_bag(out, imu)
    print(f'generated {out} ({n} messages) in {time.perf_counter() - t0:.1f} s')
    return out


def raw_read(bag: Path) -> tuple[int, float]:
    """rosbags raw read: every message's bytes, no decoding."""
    from rosbags.rosbag2 import Reader

    t0 = time.perf_counter()
    count = 0
    nbytes = 0
    with Reader(bag) as reader:
        for _, _, data in reader.messages():
            count += 1
            nbytes += len(data)
    return count, time.perf_counter() - t0


def replay_cli(bag: Path, out: Path, *extra: str) -> float:
    """The whole replay tool (no ground truth, no plots, no CSV) into a new directory."""
    t0 = time.perf_counter()
    rc = R.main([str(bag), '--out', str(out), '--gt-topic', 'none', '--no-plots',
                 '--no-csv', '--no-progress', *extra])
    dt = time.perf_counter() - t0
    shutil.rmtree(out, ignore_errors=True)  # outside the timed part, keeps the disk free
    if rc != 0:
        msg = f'replay failed with exit code {rc}'
        raise SystemExit(msg)
    return dt


def stages(bag: Path, out: Path) -> dict[str, float]:
    """Time of each replay stage (same functions as the tool)."""
    from double_integrator_ros.bag import write_bag

    times: dict[str, float] = {}
    t0 = time.perf_counter()
    imu = read_imu(bag)
    times['read+decode'] = time.perf_counter() - t0
    t0 = time.perf_counter()
    run = run_pipeline(imu, validate({}), progress=False)
    times['pipeline'] = time.perf_counter() - t0
    t0 = time.perf_counter()
    # the outputs are encoded a chunk at a time inside write_bag (MessageRows)
    topics = encode_outputs(run, imu)
    write_bag(out, topics, storage='mcap', overwrite=True)
    times['encode + write bag'] = time.perf_counter() - t0
    return times


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--messages', type=int, default=1_000_000)
    p.add_argument('--repeat', type=int, default=2)
    args = p.parse_args()
    bag = make_bag(args.messages)
    work = Path(tempfile.mkdtemp(prefix='bench_replay_'))
    try:
        # warm-up: numba caches, imports, page cache of the bag file
        R.main([str(bag), '--out', str(work / 'warm'), '--gt-topic', 'none', '--no-plots',
                '--no-csv', '--no-progress'])
        shutil.rmtree(work / 'warm', ignore_errors=True)
        raw = []
        rep = []
        vec = []
        for i in range(args.repeat):
            n, dt = raw_read(bag)
            raw.append(dt)
            rep.append(replay_cli(bag, work / f'out{i}'))
            vec.append(replay_cli(bag, work / f'vec{i}', '--param', 'publish_odometry=false'))
        st = stages(bag, work / 'stage_bag')
    finally:
        shutil.rmtree(work, ignore_errors=True)
    raw_rate = n / min(raw)
    rep_rate = n / min(rep)
    print(f'bag: {bag} ({n} Imu messages, '
          f'{sum(f.stat().st_size for f in bag.iterdir()) / 1e6:.0f} MB)')
    print(f'rosbags raw read (no decoding):  {raw_rate:12,.0f} msg/s  '
          f'(best of {args.repeat}: {min(raw):.2f} s)')
    print(f'replay (read, decode, pipeline, 4 output topics, write MCAP): {rep_rate:12,.0f} '
          f'msg/s  (best of {args.repeat}: {min(rep):.2f} s)')
    print(f'ratio replay / raw read: {rep_rate / raw_rate:.2f}  (goal >= 0.5)')
    vec_rate = n / min(vec)
    print(f'same without integrator/odometry (publish_odometry=false; 3 small topics): '
          f'{vec_rate:,.0f} msg/s, ratio {vec_rate / raw_rate:.2f}')
    total = sum(st.values())
    print('stages (one run): ' + ', '.join(f'{k} {v:.2f} s ({100 * v / total:.0f}%)'
                                           for k, v in st.items()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
