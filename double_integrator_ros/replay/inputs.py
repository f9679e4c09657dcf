"""The replay's input: the IMU topic and the (optional) ground truth of a bag."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import bag as bagio
from ..bag import DEFAULT_GT_TOPIC, GroundTruth
from ..core.errors import BagError
from ..msgcodec import IMU_TYPE, ImuBatch
from . import progress as prog


@dataclass(frozen=True)
class ReplayInput:
    """IMU samples and (optional) world-frame ground truth read from a bag."""

    imu_topic: str
    imu: ImuBatch
    gt_topic: str | None
    gt: GroundTruth | None
    t0_ns: int


def read_input(bag: Path, imu_topic: str | None, gt_topic: str | None,
               use_ground_truth: bool = True, progress: bool = False) -> ReplayInput:
    """Read the IMU and ground-truth topics with :mod:`double_integrator_ros.bag`.

    ``imu_topic`` None: the first ``sensor_msgs/msg/Imu`` topic.  The ground truth
    defaults to :data:`~double_integrator_ros.bag.DEFAULT_GT_TOPIC` only when the bag has
    it (never another Odometry topic, which could be an earlier replay's output);
    ``use_ground_truth=False`` skips it.
    """
    types = bagio.list_topics(bag)
    imu_name = imu_topic or next((t for t, ty in types.items() if ty == IMU_TYPE), None)
    if imu_name is None:
        avail = ', '.join(f'{t} ({m})' for t, m in sorted(types.items())) or 'none'
        msg = f'no {IMU_TYPE} topic in bag {str(bag)!r}; available topics: {avail}'
        raise BagError(msg)
    bar: Any = prog.NoBar()

    def tick(done: int, n: int) -> None:
        nonlocal bar
        if isinstance(bar, prog.NoBar) and bar.n == 0 and done < n:
            bar = prog.progress_bar(n, 'read', progress)
        bar.update(done - bar.n)

    imu = bagio.read_imu(bag, imu_name, tick)
    bar.close()
    gt_name: str | None = None
    if not use_ground_truth:
        gt_name = None
    elif gt_topic is None:
        gt_name = DEFAULT_GT_TOPIC if DEFAULT_GT_TOPIC in types else None
    else:
        gt_name = gt_topic
    gt = None
    if gt_name is not None:
        gt = bagio.read_ground_truth(bag, gt_name)
        if gt is None or len(gt) < 2:
            msg = f'ground-truth topic {gt_name!r} of {str(bag)!r} has fewer than 2 messages'
            raise BagError(msg)
    return ReplayInput(imu_name, imu, gt_name, gt, int(imu.stamp_ns[0]))
