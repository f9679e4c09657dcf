"""Replay robustness: one bad IMU stamp (issue 14 item 3), partial outputs of killed runs (item 5).

Bags are built as the fuzz campaign built them: an otherwise valid bag in which one IMU
message's header stamp is moved, its log time (the bag's order) left alone.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from double_integrator_ros.bag import encode_ground_truth, encode_imu_batch, read_raw, write_bag
from double_integrator_ros.cli import replay as R
from double_integrator_ros.core.estimation.pipeline import ImuPipeline
from double_integrator_ros.msgcodec import IMU_TYPE, ImuBatch, decode_point_stamped_many
from double_integrator_ros.replay import TOPIC_POSITION
from double_integrator_ros.settings import validate

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_replay import SMALL_GRID, _samples  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
MOVED = 700  # index of the IMU message whose header stamp is moved


def _moved_bag(path: Path, shift_s: float, with_truth: bool = True) -> ImuBatch:
    imu, gt = _samples()
    st = imu.stamp_ns.copy()
    st[MOVED] += int(round(shift_s * 1e9))
    bad = ImuBatch(st, imu.frame_id, imu.orientation_xyzw, imu.orientation_cov0,
                   imu.angular_velocity_rad_s, imu.linear_acceleration_mps2, imu.frame_ids)
    topics = [('/imu/data', IMU_TYPE, imu.stamp_ns, encode_imu_batch(bad))]
    if with_truth:
        msgtype, data = encode_ground_truth(gt)
        topics.append(('/ground_truth/odom', msgtype, gt.stamp_ns, data))
    write_bag(path, topics)
    return bad


# shift -> (gap restarts, time-jump restarts, rejected): the live node's rules (max_gap 0.5 s)
CASES = {1.0: (1, 1, 0), -1.0: (1, 1, 0), 100.0: (1, 1, 0), -100.0: (1, 1, 0),
         -0.2: (0, 0, 1), 0.2: (0, 0, 20)}


@pytest.mark.parametrize('shift_s', list(CASES))
def test_one_moved_imu_stamp_is_rejected_or_restarts(shift_s: float, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    bag = tmp_path / 'bag'
    bad = _moved_bag(bag, shift_s)
    out = tmp_path / 'o'
    assert R.main([str(bag), '--out', str(out), '--no-plots', *SMALL_GRID]) == 0, \
        capsys.readouterr().err
    assert (out / 'estimates.csv').is_file() and (out / 'bag' / 'metadata.yaml').is_file()
    m = json.loads((out / 'metrics.json').read_text())
    c = m['pipeline_counters']
    gaps, jumps, rejected = CASES[shift_s]
    assert (c['gap_restarts'], c['time_jump_restarts'], c['rejected']) == (gaps, jumps, rejected)
    s = m['evaluation']['samples']
    assert (s['rejected'], s['restarts']) == (rejected, gaps + jumps)
    assert s['estimates'] == len(bad) - rejected
    # the sample out of time order (a segment of its own) is left out of the evaluation
    assert s['not_evaluated'] == (1 if gaps else 0)
    assert s['evaluated'] + s['not_evaluated'] == s['estimates']
    assert m['evaluation']['settings']['n_samples'] == s['evaluated']
    # the output bag holds what the node publishes, in the node's order, readable by rosbags
    ref = ImuPipeline(validate({}).pipeline).process(bad.stamp_ns, bad.linear_acceleration_mps2,
                                            bad.orientation_xyzw, bad.has_orientation)
    log, raw = read_raw(out / 'bag', TOPIC_POSITION)
    pos = decode_point_stamped_many(raw)
    np.testing.assert_array_equal(pos.stamp_ns, ref.stamp_ns[ref.has_estimate])
    np.testing.assert_array_equal(pos.position_m, ref.position_m[ref.has_estimate])
    assert np.all(np.diff(log) > 0)
    from rosbags.rosbag2 import Reader

    with Reader(out / 'bag') as reader:
        assert reader.message_count == 4 * int(np.count_nonzero(ref.has_estimate))
        assert sum(1 for _ in reader.messages()) == reader.message_count


@pytest.mark.parametrize('shift_s', [100.0, -100.0])
def test_moved_stamp_without_truth(shift_s: float, tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    _moved_bag(bag, shift_s, with_truth=False)
    out = tmp_path / 'o'
    assert R.main([str(bag), '--out', str(out), '--no-plots', '--no-progress']) == 0
    m = json.loads((out / 'metrics.json').read_text())
    assert m['pipeline_counters']['gap_restarts'] == 1 and 'evaluation' not in m


def test_clean_bag_has_no_samples_block(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    _moved_bag(bag, 0.0)
    out = tmp_path / 'o'
    assert R.main([str(bag), '--out', str(out), '--no-plots', *SMALL_GRID]) == 0
    m = json.loads((out / 'metrics.json').read_text())
    assert 'samples' not in m['evaluation'] and m['notes'] == []



@pytest.mark.parametrize('imu_frame', ['', 'imu_link'])
def test_long_and_other_frame_ids_are_refused_per_message(imu_frame: str, tmp_path: Path
                                                         ) -> None:
    """The node's frame rule per message: over 256 UTF-8 bytes refused even with an empty
    imu_frame (the replay used to accept it), another frame refused when imu_frame is set
    (the replay used to refuse a bag mixing frames as a whole)."""
    imu, _ = _samples()
    bufs = encode_imu_batch(imu, 'imu_link')
    odd = {100: 'f' * 257, 200: '\u00e9' * 129, 300: 'other', 400: 'f' * 256}
    for k, frame in odd.items():
        bufs[k] = encode_imu_batch(imu, frame)[k]
    bag = tmp_path / 'bag'
    write_bag(bag, [('/imu/data', IMU_TYPE, imu.stamp_ns, bufs)])
    out = tmp_path / 'o'
    args = ['--param', f'imu_frame={imu_frame}'] if imu_frame else []
    assert R.main([str(bag), '--out', str(out), '--no-plots', '--no-progress', *args]) == 0
    c = json.loads((out / 'metrics.json').read_text())['pipeline_counters']
    assert c['reject_frame'] == (4 if imu_frame else 2), c


# --------------------------------------------------------------------------- partial outputs

_HOLD = r'''
import sys, time
from double_integrator_ros.replay import api
def hold(*args, **kwargs):
    print('holding', flush=True)
    time.sleep(600)
api.install_output = hold
from double_integrator_ros.cli import replay
sys.exit(replay.main(sys.argv[1:]))
'''


def _start_holding(bag: Path, out: Path) -> subprocess.Popen[str]:
    """A replay that stops just before installing its output (its partial dir complete)."""
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    return subprocess.Popen([sys.executable, '-c', _HOLD, str(bag), '--out', str(out),
                             '--no-plots', '--no-csv', '--no-progress', '--gt-topic', 'none'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)


def _partials(parent: Path, name: str) -> list[Path]:
    return sorted(p for p in parent.iterdir() if p.name.startswith(f'.{name}.'))


def _wait_partial(proc: subprocess.Popen[str], parent: Path, name: str) -> Path:
    assert proc.stdout is not None
    line = proc.stdout.readline()  # 'holding' once the partial dir is complete
    assert line.strip() == 'holding', proc.stderr.read() if proc.stderr else ''
    found = _partials(parent, name)
    assert len(found) == 1 and (found[0] / 'metrics.json').is_file(), found
    return found[0]


def test_partial_dir_of_a_killed_replay_is_removed_a_live_one_kept(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = tmp_path / 'bag'
    _moved_bag(bag, 0.0, with_truth=False)
    work = tmp_path / 'work'
    work.mkdir()
    dead = _start_holding(bag, work / 'a')
    live = _start_holding(bag, work / 'b')
    try:
        stale = _wait_partial(dead, work, 'a')
        kept = _wait_partial(live, work, 'b')
        dead.send_signal(signal.SIGKILL)
        dead.wait(timeout=60)
        assert stale.is_dir()  # kill -9 leaves it behind ...
        # ... and a foreign hidden directory of the same pattern (no owner lock) is not ours
        foreign = work / '.a.zzzzzzzz.partial'
        foreign.mkdir()
        assert R.main([str(bag), '--out', str(work / 'a'), '--no-plots', '--no-progress',
                       '--gt-topic', 'none']) == 0
        text = capsys.readouterr().out
        assert not stale.exists() and str(stale) in text  # ... the next run removes it
        assert kept.is_dir() and live.poll() is None  # a live replay's partial is kept
        assert foreign.is_dir()
        assert (work / 'a' / 'metrics.json').is_file()
        assert not (work / 'a' / '.owner').exists()
    finally:
        for p in (dead, live):
            if p.poll() is None:
                p.kill()
            p.wait(timeout=60)
    # once its owner is dead, the second one goes too
    assert R.main([str(bag), '--out', str(work / 'a'), '--force', '--no-plots',
                   '--no-progress', '--gt-topic', 'none']) == 0
    assert not kept.exists()
    assert sorted(p.name for p in work.iterdir()) == ['.a.zzzzzzzz.partial', 'a']


def test_partial_of_a_process_that_exited_without_cleanup(tmp_path: Path) -> None:
    """os._exit inside the partial (no finally, no atexit: as kill -9) -> removed later."""
    code = ('import os, sys\n'
            'from pathlib import Path\n'
            'from double_integrator_ros.replay.output_dir import PartialDir\n'
            'p = PartialDir(Path(sys.argv[1]))\n'
            "(p.path / 'big').write_bytes(b'x' * 1000)\n"
            'print(p.path, flush=True)\n'
            'os._exit(0)\n')
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    res = subprocess.run([sys.executable, '-c', code, str(tmp_path / 'o')], env=env,
                         capture_output=True, text=True, timeout=120, check=True)
    left = Path(res.stdout.strip())
    assert left.is_dir() and left.parent == tmp_path
    from double_integrator_ros.replay.output_dir import remove_stale_partials

    assert remove_stale_partials(tmp_path) == [left]
    assert not left.exists()


def test_ordered_segments_picks_the_largest_time_ordered_chain() -> None:
    from double_integrator_ros.replay.evaluation import ordered_segments

    def run(stamps: list[int], starts: list[int]) -> tuple[list[int], int, int]:
        st = np.array(stamps, np.int64)
        mark = np.zeros(st.size, np.bool_)
        mark[starts] = True
        idx, n_seg, n_used = ordered_segments(st, mark)
        return idx.tolist(), n_seg, n_used

    # increasing stamps (gaps included): everything, whatever the restarts
    assert run([1, 2, 50, 51], [0, 2]) == ([0, 1, 2, 3], 2, 2)
    # one stamp far ahead, then back: the outlier segment goes, not the 3 after it
    assert run([1, 2, 90, 3, 4, 5], [0, 2, 3]) == ([0, 1, 3, 4, 5], 3, 2)
    # one stamp far back: same
    assert run([10, 11, 1, 12, 13], [0, 2, 3]) == ([0, 1, 3, 4], 3, 2)
    # a long later segment beats a greedy early one
    assert run([5, 6, 1, 2, 3, 4, 7], [0, 2]) == ([2, 3, 4, 5, 6], 2, 1)
    assert run([7], [0]) == ([0], 1, 1)


def test_bias_refused_on_a_vibrating_table_is_in_the_metrics(tmp_path: Path) -> None:
    """A level IMU on a table vibrating at 64 Hz (0.8 m/s^2 on x, 200 Hz): every window
    passes the detector, the bias run is refused; counted and noted in metrics.json."""
    n = 400
    f = np.tile([0.0, 0.0, 9.80665], (n, 1))
    f[:, 0] += 0.8 * np.sin(np.arange(n) * 2.0)
    stamps = 1_685_620_800_000_000_000 + np.arange(n, dtype=np.int64) * 5_000_000
    imu = ImuBatch(stamps, 'imu', np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)), np.zeros(n),
                   np.zeros((n, 3)), f, ('imu',))
    bag = tmp_path / 'bag'
    write_bag(bag, [('/imu/data', IMU_TYPE, stamps, encode_imu_batch(imu))])
    out = tmp_path / 'o'
    assert R.main([str(bag), '--out', str(out), '--no-plots', '--no-progress',
                   '--param', 'stillness=true']) == 0
    m = json.loads((out / 'metrics.json').read_text())
    c = m['pipeline_counters']
    assert c['bias_refused'] == c['bias_refused_noisy'] == 1 and c['bias_accepted'] == 0
    assert c['zero_velocity_updates'] == 1
    note = next(t for t in m['notes'] if 'bias estimates refused' in t)
    assert 'refused: not still (residual std on some axis 0.5' in note
    assert 'bias_max_std 0.5 m/s^2' in note
