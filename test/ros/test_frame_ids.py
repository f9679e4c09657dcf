"""One frame-id rule on the node's fast path, its plain path and the replay.

A ``header.frame_id`` longer than :data:`~double_integrator_ros.msgcodec.MAX_FRAME_ID_BYTES`
UTF-8 bytes is refused as a wrong frame whatever ``imu_frame`` is (the fast path does not
even decode it); the plain path (rclpy's deserialised message) and the replay (the bulk
decoder's strings) used to accept it when ``imu_frame`` was empty.  All three call
:func:`~double_integrator_ros.msgcodec.frame_accepted` and count the refusal in the same
class, ``rejected: frame`` / "wrong frame".
"""

from __future__ import annotations

import pytest

pytest.importorskip('rclpy')

from double_integrator_ros import msgcodec  # noqa: E402
from double_integrator_ros.replay.run import run_pipeline  # noqa: E402
from double_integrator_ros.settings import validate  # noqa: E402

T0 = 1_685_620_800_000_000_000
DT_NS = 5_000_000
_COV = [0.0] * 9
#: Frame ids at and beyond the limit, in characters and in UTF-8 bytes.
FRAMES = ['imu_link', 'a' * 256, 'a' * 257, '\u00e9' * 128, '\u00e9' * 129, 'imu_link',
          'x' * 100_000, 'imu_link', '\u00e9' * 200, 'imu_link']


def _bufs() -> list[bytes]:
    return [msgcodec.encode_imu(T0 + k * DT_NS, f, (0.0, 0.0, 0.0, 1.0), _COV, (0.0, 0.0, 0.0),
                                _COV, (0.0, 0.0, 9.80665), _COV) for k, f in enumerate(FRAMES)]


@pytest.mark.parametrize('imu_frame', ['', 'imu_link'])
def test_one_frame_id_rule_on_both_paths_and_the_replay(inproc, imu_frame):
    want = [True, True, False, True, False, True, False, True, False, True]
    if imu_frame:
        want = [f == imu_frame for f in FRAMES]
    assert [msgcodec.frame_accepted(f, imu_frame) for f in FRAMES] == want
    refused = want.count(False)
    params = {'imu_frame': imu_frame, 'orientation_source': 'message'}
    got = {}
    for fast in (True, False):
        node = inproc(fast_path=fast, **params)
        feed = node._imu.on_raw if fast else node._imu.on_cdr
        for buf in _bufs():
            feed(buf)
        status = node.diagnostic_status()
        values = {kv.key: kv.value for kv in status.values}
        assert node._imu.decode_errors == 0 and node._imu.internal_errors == 0
        assert values['rejected: frame'] == str(refused), (fast, values)
        assert f'{refused} wrong frame' in status.message, (fast, status.message)
        got['fast' if fast else 'plain'] = node._pipeline.counters()
    run = run_pipeline(msgcodec.decode_imu_many(_bufs()), validate(params))
    got['replay'] = run.counters
    assert {k: (c['accepted'], c['reject_frame']) for k, c in got.items()} == {
        k: (len(FRAMES) - refused, refused) for k in got}
