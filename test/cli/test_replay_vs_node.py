"""Replay of a bag == the live integrator_node fed the same bag's messages over DDS.

The node runs as its installed executable on a random domain (localhost only); the test
publishes the bag's raw IMU messages (the CDR bytes as stored) one at a time and waits for
the node's four outputs (lockstep, so nothing is dropped by the best-effort sensor QoS);
then ``replay`` runs on a bag of the same messages and its output bag must hold the very
same bytes the node published.  Helpers come from ``test/ros/conftest.py``.
"""

from __future__ import annotations

import importlib.util
import os
import random
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip('rclpy')

from geometry_msgs.msg import PointStamped, Vector3Stamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402

from double_integrator_ros import replay as RP  # noqa: E402
from double_integrator_ros.bag import read_ground_truth, read_raw, write_bag  # noqa: E402
from double_integrator_ros.cli import replay as R  # noqa: E402
from double_integrator_ros.msgcodec import (  # noqa: E402
    IMU_TYPE,
    decode_imu_many,
    decode_odometry_many,
    decode_point_stamped_many,
    decode_vector3_stamped_many,
)
from double_integrator_ros.replay.outputs import log_times  # noqa: E402

REPO = Path(__file__).resolve().parents[2]

QUAD = REPO / 'bags' / 'ansfl_quadrotor' / 'horizontal_path11'
#: An IMU orientation covariance with off-diagonal terms, row-major (rad^2).
OCOV = [4e-4, 1e-5, -2e-5, 1e-5, 5e-4, 3e-5, -2e-5, 3e-5, 9e-3]
_spec = importlib.util.spec_from_file_location('_ros_helpers', REPO / 'test' / 'ros' /
                                               'conftest.py')
H = importlib.util.module_from_spec(_spec)  # type: ignore[arg-type]
_spec.loader.exec_module(H)  # type: ignore[union-attr]


@pytest.fixture
def ros_env(monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    monkeypatch.setenv('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 100)))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    return env


@pytest.fixture
def node(ros_env: dict[str, str], tmp_path: Path) -> Iterator[Callable[..., Any]]:
    procs: list[Any] = []

    def start(params: dict[str, Any]) -> Any:
        ra: list[str] = []
        for k, v in params.items():
            ra += ['-p', f'{k}:={v}']
        p = H.RosProcess('integrator_node', ra, ros_env, tmp_path)
        procs.append(p)
        return p

    yield start
    for p in procs:
        assert p.stop() == 0, p.output()[-3000:]


@pytest.fixture
def ros(ros_env: dict[str, str]) -> Iterator[Any]:
    client = H.RosClient(int(ros_env['ROS_DOMAIN_ID']))
    yield client
    client.close()


@pytest.mark.skipif(not QUAD.is_dir(), reason='bundled quadrotor bag missing')
@pytest.mark.parametrize(('params', 'shift_s', 'ocov'), [
    ({'world_frame': 'ned'}, 0, True),
    ({'world_frame': 'ned', 'epsilon': 0.3, 'alpha3': 1.0, 'method': 'exact',
      'fast_path': 'false'}, 0, True),
    # one header stamp 1 s ahead (log time unchanged): a gap restart, then a time jump
    ({'world_frame': 'ned'}, 1, False),
])
def test_replay_equals_live_node(node: Any, ros: Any, tmp_path: Path,
                                 params: dict[str, Any], shift_s: int, ocov: bool) -> None:
    n = 240
    stamps_all, raw_all = read_raw(QUAD, '/imu/data', (IMU_TYPE,))
    stamps, raw = stamps_all[:n], [bytes(x) for x in raw_all[:n]]
    if ocov:   # an orientation covariance (passed through to the pose) in the first half
        raw = _with_orientation_covariance(raw, n // 2)
    if shift_s:
        moved = bytearray(raw[120])
        sec = int.from_bytes(moved[4:8], 'little', signed=True) + shift_s
        moved[4:8] = sec.to_bytes(4, 'little', signed=True)  # header.stamp.sec (after CDR hdr)
        raw[120] = bytes(moved)
    gt = read_ground_truth(QUAD)
    from double_integrator_ros.bag import encode_ground_truth

    out, live = _live_then_replay(node, ros, tmp_path, params, stamps, raw,
                                  encode_ground_truth(gt) + (gt.stamp_ns,))
    if ocov:
        from rclpy.serialization import deserialize_message

        first, last = (np.asarray(deserialize_message(bytes(live[RP.TOPIC_ODOMETRY][i]),
                                                      Odometry).pose.covariance)
                       .reshape(6, 6)[3:, 3:] for i in (0, -1))
        assert first.reshape(9).tolist() == OCOV
        assert last.tolist() == (-np.eye(3)).tolist()      # all-zero covariance: unknown
    if shift_s:  # the node published the moved stamp, then went back to the others
        live_st = decode_point_stamped_many([bytes(x) for x in live[RP.TOPIC_POSITION]])
        assert np.count_nonzero(np.diff(live_st.stamp_ns) < 0) == 1
        import json

        c = json.loads((out / 'metrics.json').read_text())['pipeline_counters']
        assert (c['gap_restarts'], c['time_jump_restarts']) == (1, 1)


def _with_orientation_covariance(raw: list[bytes], k: int) -> list[bytes]:
    """The messages re-encoded with a full orientation covariance in the first ``k``."""
    from double_integrator_ros.msgcodec import decode_imu_many, encode_imu_many

    imu = decode_imu_many(raw)
    cov = imu.orientation_covariance9().copy()
    cov[:k] = OCOV
    out = encode_imu_many(imu.stamp_ns, imu.frame_id, imu.orientation_xyzw, cov,
                          imu.angular_velocity_rad_s, np.zeros(9), imu.linear_acceleration_mps2,
                          np.zeros(9))
    return [bytes(x) for x in out]


def _still_then_turning_imu(n: int) -> tuple[np.ndarray, list[bytes]]:
    """Raw Imu messages without orientation: at rest with a bias, then turning and moving."""
    from double_integrator_ros.core import frames
    from double_integrator_ros.msgcodec import encode_imu_many

    rng = np.random.default_rng(4)
    stamps = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 5_000_000
    t = np.arange(n) * 5e-3
    tm = np.maximum(t - t[n // 2], 0.0)
    w = np.array([0.2, -0.3, 1.1])
    q = np.stack([frames.quat_from_axis_angle(w, np.linalg.norm(w) * x) for x in tm])
    a_world = np.zeros((n, 3))
    a_world[:, 0] = np.where(tm > 0, 2.0 * np.sin(2 * np.pi * tm), 0.0)
    f = frames.rotate(q, a_world - frames.gravity_vector('enu'), inverse=True)
    f += np.array([0.1, -0.05, 0.12]) + 0.01 * rng.normal(size=(n, 3))
    gyro = np.where(tm[:, None] > 0, w, 0.0) + 0.003 * rng.normal(size=(n, 3))
    cov = np.zeros(9)
    raw = encode_imu_many(stamps, 'imu', np.zeros((n, 4)), np.r_[-1.0, np.zeros(8)], gyro, cov,
                          f, cov)
    return stamps, [bytes(x) for x in raw]


@pytest.mark.parametrize('params', [
    {'orientation_source': 'auto', 'stillness': 'true'},
    {'orientation_source': 'estimate', 'stillness': 'true', 'fast_path': 'false',
     'zupt_position_correction': 'segment'},
])
def test_replay_equals_live_node_estimated_orientation_and_stillness(
        node: Any, ros: Any, tmp_path: Path, params: dict[str, Any]) -> None:
    stamps, raw = _still_then_turning_imu(200)
    out, _ = _live_then_replay(node, ros, tmp_path, params, stamps, raw, None)
    st, data = read_raw(out / 'bag', RP.TOPIC_ODOMETRY)
    odom = decode_odometry_many(data)
    assert np.count_nonzero(np.all(odom.linear_velocity_mps == 0.0, axis=1)) > 50  # ZUPTs
    assert not np.all(odom.orientation_xyzw == odom.orientation_xyzw[0])        # estimated


def _live_then_replay(node: Any, ros: Any, tmp_path: Path, params: dict[str, Any],
                      stamps: np.ndarray, raw: list[bytes],
                      gt: tuple[str, Any, np.ndarray] | None) -> tuple[Path, dict[str, list]]:
    """Feed ``raw`` to a live node, replay a bag of the same messages, compare the outputs."""
    n = len(raw)
    imu = decode_imu_many(raw)
    node(params)
    topics = {RP.TOPIC_ODOMETRY: Odometry, RP.TOPIC_VELOCITY: Vector3Stamped,
              RP.TOPIC_POSITION: PointStamped, RP.TOPIC_ACCELERATION: Vector3Stamped}
    got = {t: ros.collect(cls, t, raw=True) for t, cls in topics.items()}
    pub = ros.node.create_publisher(Imu, '/imu/data', qos_profile_sensor_data)
    ros.wait_matched(pub)
    for t in topics:
        ros.wait_publishers(t)
    ros.spin_for(1.5)   # discovery settles on the node's side too (best-effort input)
    for k in range(n):
        pub.publish(raw[k])  # the bag's own CDR bytes
        ros.wait_for(lambda k=k: min(len(v) for v in got.values()) > k, 10.0,
                     f'outputs of IMU message {k}')
    ros.spin_for(0.2)
    assert all(len(v) == n for v in got.values())
    # replay the same messages (a bag of exactly these, with the ground truth) ...
    topics_in = [('/imu/data', IMU_TYPE, stamps, raw)]
    if gt is not None:
        topics_in.append(('/ground_truth/odom', gt[0], gt[2], gt[1]))
    sub = tmp_path / 'sub'
    write_bag(sub, topics_in)
    out = tmp_path / 'replay'
    args = [str(sub), '--out', str(out), '--no-plots', '--no-csv', '--no-progress',
            '--grid-epsilon', '0.2', '--grid-alpha3', '1', '--horizons', '1']
    for k, v in params.items():
        args += ['--param', f'{k}={v}']
    assert R.main(args) == 0
    # ... and the output bag holds what the node published: every field bit-identical,
    # and on the node's fast path (msgcodec encoders, zero padding) every byte
    decoders = {RP.TOPIC_ODOMETRY: decode_odometry_many,
                RP.TOPIC_VELOCITY: decode_vector3_stamped_many,
                RP.TOPIC_POSITION: decode_point_stamped_many,
                RP.TOPIC_ACCELERATION: decode_vector3_stamped_many}
    for t in topics:
        st, data = read_raw(out / 'bag', t)
        np.testing.assert_array_equal(st, log_times(imu.stamp_ns))
        mine, live = decoders[t](data), decoders[t]([bytes(x) for x in got[t]])
        for field in ('stamp_ns', 'position_m', 'orientation_xyzw', 'linear_velocity_mps',
                      'xyz', 'frame_id', 'child_frame_id'):
            if hasattr(mine, field):
                np.testing.assert_array_equal(getattr(mine, field), getattr(live, field))
        if params.get('fast_path', 'true') == 'true':
            assert [bytes(x) for x in data] == [bytes(x) for x in got[t]], t
        if t == RP.TOPIC_ODOMETRY:   # the covariances, on every path (rclpy's decoder)
            from rclpy.serialization import deserialize_message

            for a, b in zip(data, got[t], strict=True):
                ma, mb = (deserialize_message(bytes(x), Odometry) for x in (a, b))
                assert ma.pose.covariance.tolist() == mb.pose.covariance.tolist()
                assert ma.twist.covariance.tolist() == mb.twist.covariance.tolist()
    return out, got
