"""integrator_node as its installed executable, driven over DDS by a test client.

Every test checks the node's outputs against ImuPipeline's batch result for the same
samples (bit-identical), then stops the node with SIGINT (exit status 0, via ``launch``).
"""

from __future__ import annotations

import math
import struct
import time

import numpy as np
import pytest

pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PointStamped, Vector3Stamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from double_integrator_ros import msgcodec  # noqa: E402
from double_integrator_ros.core import frames  # noqa: E402
from double_integrator_ros.core.estimation.noise_model import orientation_covariance  # noqa: E402
from double_integrator_ros.core.estimation.pipeline import ImuPipeline, SampleStatus  # noqa: E402
from double_integrator_ros.settings import validate  # noqa: E402

S = SampleStatus
T0 = 1_685_620_800_000_000_000
DT_NS = 5_000_000
NODE = 'integrator_node'
#: The paper's Section IV gains with stillness off (config/paper.yaml; the node's defaults
#: are the tuned setting): the parameter checks below are written for these values.
PAPER = {'epsilon': 0.2, 'k1': 0.1, 'k2': 0.1, 'k3': 1.0, 'alpha3': 0.3, 'stillness': False}
#: An IMU orientation covariance with off-diagonal terms, row-major (rad^2).
OCOV = [4e-4, 1e-5, -2e-5, 1e-5, 5e-4, 3e-5, -2e-5, 3e-5, 9e-3]


class Samples:
    """IMU samples as arrays (what both the node and the batch pipeline get)."""

    def __init__(self, stamps, f, q, hasq, frame_ids, gyro=None, ocov=None):
        self.stamps = np.asarray(stamps, dtype=np.int64)
        self.gyro = np.zeros((len(self.stamps), 3)) if gyro is None else np.asarray(gyro, float)
        # orientation_covariance (N, 9); [0] = -1 where there is no orientation
        self.ocov = np.zeros((len(self.stamps), 9)) if ocov is None else np.asarray(ocov, float)
        self.f = np.asarray(f, dtype=float)
        self.q = np.asarray(q, dtype=float)
        self.hasq = np.asarray(hasq, dtype=bool)
        self.frame_ids = list(frame_ids)

    def __len__(self):
        return len(self.stamps)

    def msg(self, k: int) -> Imu:
        m = Imu()
        sec, nsec = divmod(int(self.stamps[k]), 1_000_000_000)
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
        m.header.frame_id = self.frame_ids[k]
        o = m.orientation
        o.x, o.y, o.z, o.w = (float(v) for v in self.q[k])
        m.orientation_covariance = self.ocov[k].tolist()
        if not self.hasq[k]:
            m.orientation_covariance[0] = -1.0
        a = m.linear_acceleration
        a.x, a.y, a.z = (float(v) for v in self.f[k])
        w = m.angular_velocity
        w.x, w.y, w.z = (float(v) for v in self.gyro[k])
        return m

    def expected(self, pipeline: ImuPipeline, sl=slice(None)):
        return pipeline.process(self.stamps[sl], self.f[sl], self.q[sl], self.hasq[sl],
                                pipeline.frame_ok(self.frame_ids[sl]), self.gyro[sl])


def profile(n, world='enu', orientation=True, seed=0, t0=T0, frame='imu_link'):
    rng = np.random.default_rng(seed)
    stamps = t0 + np.arange(n, dtype=np.int64) * DT_NS + rng.integers(-50_000, 50_000, n)
    t = (stamps - T0) * 1e-9
    a_world = np.stack([np.sin(2 * np.pi * 0.7 * t), 0.5 * np.cos(2 * np.pi * 1.1 * t),
                        0.3 * np.sin(2 * np.pi * 1.9 * t)], axis=1)
    if orientation:
        q = np.stack([frames.quat_from_axis_angle([1.0, -0.4, 0.3], 0.5 * np.sin(tt))
                      for tt in t])
        f = frames.rotate(q, a_world - frames.gravity_vector(world), inverse=True)
    else:   # no orientation in the messages: a tilted sensor at rest, then moving (not rotating)
        q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
        g_body = frames.rotate(frames.quat_from_axis_angle([0, 1, 0], 0.3),
                               -frames.gravity_vector(world), inverse=True)
        f = a_world + g_body
        f[:40] = g_body + 0.001 * rng.normal(size=(40, 3))   # still period first
    gyro = 0.01 * rng.normal(size=(n, 3))
    # a full orientation covariance (rad^2, off-diagonal terms) for the first half, then
    # zeros ("unknown", sensor_msgs/Imu)
    ocov = np.zeros((n, 9))
    ocov[:n // 2] = OCOV
    return Samples(stamps, f, q, np.full(n, orientation), [frame] * n, gyro, ocov)


class Outputs:
    def __init__(self, ros):
        self.odom = ros.collect(Odometry, 'integrator/odometry')
        self.vel = ros.collect(Vector3Stamped, 'integrator/velocity')
        self.pos = ros.collect(PointStamped, 'integrator/position')
        self.acc = ros.collect(Vector3Stamped, 'integrator/acceleration')
        self.diag = ros.collect(DiagnosticArray, '/diagnostics')

    def wait_discovered(self, ros):
        for topic in ('integrator/odometry', 'integrator/velocity', 'integrator/position',
                      'integrator/acceleration'):
            ros.wait_publishers(topic)


def connect(ros):
    out = Outputs(ros)
    pub = ros.node.create_publisher(Imu, 'imu/data', qos_profile_sensor_data)
    ros.wait_matched(pub)
    out.wait_discovered(ros)
    # Let discovery settle on the node's side too: its reader may match our best-effort
    # writer later than our writer matched it (seen under load: the first samples lost).
    ros.spin_for(1.5)
    return pub, out


def drive(ros, pub, out, samples, expected, node, start=0):
    """Lockstep: send each sample, wait for its outputs when the pipeline publishes one."""
    n_out = len(out.odom)
    for k in range(len(samples)):
        pub.publish(samples.msg(k))
        if expected.has_estimate[k]:
            n_out += 1
            try:
                ros.wait_for(lambda n=n_out: min(len(out.odom), len(out.vel), len(out.pos),
                                                 len(out.acc)) >= n, 10.0,
                             f'outputs of sample {start + k}')
            except BaseException:
                counts = [len(out.odom), len(out.vel), len(out.pos), len(out.acc)]
                print(f'received {counts}, want {n_out}; node log:\n{node.output()[-4000:]}')
                raise
        else:
            ros.spin_for(0.02)


def stamp_ns(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def check_outputs(out, samples_list, expected_list, cfg, first=0):
    """Every published message equals the batch pipeline, bit for bit."""
    stamps = np.concatenate([s.stamps for s in samples_list])
    q = np.concatenate([e.orientation_xyzw for e in expected_list])
    has = np.concatenate([e.has_estimate for e in expected_list])
    # the pose covariance's rotation block: the message's, or the estimated attitude's
    pc = cfg.pipeline
    rot = orientation_covariance(
        np.concatenate([s.ocov for s in samples_list])[has],
        np.concatenate([s.hasq for s in samples_list])[has] & (pc.orientation_source
                                                                != 'estimate'),
        pc.noise.tilt_sigma_rad).reshape(-1, 3, 3)
    pvar = np.concatenate([e.position_variance_m2 for e in expected_list])[has]
    vvar = np.concatenate([e.velocity_variance_m2ps2 for e in expected_list])[has]
    state = np.concatenate([e.state for e in expected_list])[has]
    vbody = np.concatenate([e.velocity_body_mps for e in expected_list])[has]
    stamps, q = stamps[has], q[has]
    odom, vel, pos, acc = (x[first:] for x in (out.odom, out.vel, out.pos, out.acc))
    assert len(odom) == len(vel) == len(pos) == len(acc) == int(has.sum())
    for k, m in enumerate(odom):
        assert stamp_ns(m.header) == stamps[k]
        assert m.header.frame_id == cfg.odom_frame and m.child_frame_id == cfg.base_frame
        p = m.pose.pose.position
        assert [p.x, p.y, p.z] == state[k, :, 0].tolist()
        t = m.twist.twist.linear
        assert [t.x, t.y, t.z] == vbody[k].tolist()
        o = m.pose.pose.orientation
        assert [o.x, o.y, o.z, o.w] == q[k].tolist()   # the message's (normalised) or estimated
        # the covariance model on x, y, z; the orientation block (pose); angular rate
        # unknown (-1, twist)
        for c, var, block in ((m.pose.covariance, pvar[k], rot[k]),
                              (m.twist.covariance, vvar[k], -np.eye(3))):
            cov = np.asarray(c).reshape(6, 6)
            assert np.diag(cov)[:3].tolist() == [var] * 3
            assert cov[3:, 3:].tolist() == block.tolist()
            rest = cov.copy()
            rest[3:, 3:] = 0.0
            assert np.count_nonzero(rest - np.diag(np.diag(rest))) == 0
        assert [vel[k].vector.x, vel[k].vector.y, vel[k].vector.z] == state[k, :, 1].tolist()
        assert [pos[k].point.x, pos[k].point.y, pos[k].point.z] == state[k, :, 0].tolist()
        assert [acc[k].vector.x, acc[k].vector.y, acc[k].vector.z] == state[k, :, 2].tolist()
        for msg in (vel[k], pos[k], acc[k]):
            assert stamp_ns(msg.header) == stamps[k] and msg.header.frame_id == cfg.odom_frame


def diag_values(msg: DiagnosticArray) -> dict[str, str]:
    (status,) = msg.status
    return {kv.key: kv.value for kv in status.values}


def wait_diag(ros, out, predicate, timeout=10.0, what='diagnostics'):
    def ok():
        return any(predicate(m) for m in out.diag)
    ros.wait_for(ok, timeout, what)
    return next(m for m in out.diag if predicate(m))


@pytest.mark.parametrize(('world', 'fast', 'orientation'), [
    ('enu', True, True), ('ned', False, True), ('enu', True, False)])
def test_known_profile_equals_batch_pipeline(launch, ros, world, fast, orientation):
    params = {'world_frame': world, 'fast_path': fast, 'diagnostics_period': 0.2,
              'initial_velocity': [0.1, -0.2, 0.3], 'stillness': True}
    node = launch('integrator_node', params)
    pub, out = connect(ros)
    samples = profile(120, world, orientation)
    cfg = validate(params)
    expected = samples.expected(ImuPipeline(cfg.pipeline))
    if not orientation:   # estimated orientation, a real still period first
        assert expected.still.sum() > 15 and expected.bias_mps2.any()
    assert expected.has_estimate.sum() > 60
    drive(ros, pub, out, samples, expected, node)
    check_outputs(out, [samples], [expected], cfg)
    # REP-145 pass-through of the orientation covariance: the IMU's as it is (first half),
    # unknown (-1) where it is all zeros; the estimated attitude: tilt_sigma^2 on roll and
    # pitch, heading unknown
    first, last = (np.asarray(out.odom[i].pose.covariance).reshape(6, 6)[3:, 3:]
                   for i in (0, -1))
    if orientation:
        assert first.reshape(9).tolist() == OCOV
        assert last.tolist() == (-np.eye(3)).tolist()
    else:
        tilt = cfg.pipeline.noise.tilt_sigma_rad ** 2
        assert first.tolist() == np.diag([tilt, tilt, -1.0]).tolist() == last.tolist()
    n = len(samples)
    d = wait_diag(ros, out, lambda m: diag_values(m)['messages received'] == str(n))
    values = diag_values(d)
    assert values['messages published'] == str(int(expected.has_estimate.sum()))
    assert values['mode'] == ('world' if orientation else 'estimated')
    assert d.status[0].name == 'integrator_node: IMU integrator'


def _messy_samples():
    """Every bad-input class once, between good samples (orientation present)."""
    s = profile(60, 'enu', seed=4)
    stamps, f, q, hasq, fids = (s.stamps.copy(), s.f.copy(), s.q.copy(), s.hasq.copy(),
                                list(s.frame_ids))
    f[10] = [np.nan, 0.0, 9.8]                 # NaN
    f[12] = [np.inf, 0.0, 9.8]                 # Inf
    stamps[14] = 0                             # zero / missing stamp
    stamps[16] = stamps[15]                    # duplicate
    stamps[18] = stamps[17] - 1_000_000        # out of order
    f[20] = [0.0, 0.0, 5000.0]                 # absurd
    fids[22] = 'other_frame'                   # wrong frame
    q[24] = [0.0, 0.0, 0.0, 0.5]               # invalid quaternion (a zero one = absent)
    hasq[26] = False                           # no orientation (refuse)
    stamps[30:] += 2_000_000_000               # a 2 s gap -> restart
    stamps[40:] -= 10_000_000_000              # a 10 s jump back (bag loop) -> restart
    return Samples(stamps, f, q, hasq, fids)


def test_bad_inputs_time_jump_and_diagnostics(launch, ros):
    params = {'imu_frame': 'imu_link', 'diagnostics_period': 0.2, 'log_throttle': 0.0,
              'orientation_source': 'message'}
    node = launch('integrator_node', params)
    pub, out = connect(ros)
    samples = _messy_samples()
    pipeline = ImuPipeline(validate(params).pipeline)
    expected = samples.expected(pipeline)
    statuses = set(expected.status.tolist())
    assert {S.REJECT_NONFINITE, S.REJECT_STAMP, S.REJECT_DUPLICATE, S.REJECT_OUT_OF_ORDER,
            S.REJECT_ABSURD, S.REJECT_FRAME, S.REJECT_BAD_ORIENTATION,
            S.REJECT_NO_ORIENTATION, S.RESET_GAP, S.RESET_TIME_JUMP} <= statuses
    drive(ros, pub, out, samples, expected, node)
    # an undecodable message (truncated CDR) on the raw fast path
    whole = msgcodec.encode_imu(T0, 'imu_link', (0, 0, 0, 1), [0.0] * 9, (0, 0, 0), [0.0] * 9,
                                (0, 0, 9.8), [0.0] * 9)
    pub.publish(whole[:60])
    check_outputs(out, [samples], [expected], validate(params))
    assert np.isfinite(expected.state).all()
    counts = pipeline.counters()
    d = wait_diag(ros, out, lambda m: diag_values(m)['undecodable messages'] == '1')
    values = diag_values(d)
    assert values['messages received'] == str(len(samples))
    for s in SampleStatus:
        if s >= 10:
            assert values[f'rejected: {s.name.lower()[7:]}'] == str(counts[s.name.lower()])
    assert values['gap restarts'] == '1' and values['time jump restarts'] == '1'
    # only messages without orientation: refused, ERROR diagnostic naming the cause
    refuse = profile(300, 'enu', orientation=False, t0=T0 + 100 * 10**9)
    start = time.monotonic()
    k = 0
    while time.monotonic() - start < 3.0 and k < len(refuse):
        pub.publish(refuse.msg(k))
        k += 1
        ros.spin_for(0.01)
        if any(m.status[0].level == DiagnosticStatus.ERROR for m in out.diag):
            break
    err = wait_diag(ros, out, lambda m: m.status[0].level == DiagnosticStatus.ERROR)
    assert 'no orientation' in err.status[0].message
    text = node.output()
    assert 'time jumped backwards' in text and 'stamp gap longer than max_gap' in text
    assert 'orientation_source=message' in text and 'undecodable Imu message' in text


def test_parameters_and_reset_service(launch, ros):
    params = {'diagnostics_period': 0.5, **PAPER}
    node = launch('integrator_node', params)
    pub, out = connect(ros)
    cfg_a = validate(params)
    pipeline = ImuPipeline(cfg_a.pipeline)
    s1 = profile(30, seed=1)
    e1 = s1.expected(pipeline)
    drive(ros, pub, out, s1, e1, node)

    # refused changes name the value; the node keeps its parameters
    bad = [({'k2': 0.001, 'epsilon': 0.9, 'alpha3': 1.0}, r'k2=0.001'),   # eq. 7, atomic
           ({'method': 'exact'}, r'alpha3=0.3'),
           ({'method': 'euler', 'max_step': 0.01}, r'max_step=0.01'),
           # issue 14: would stall the node / overflowed to 1 substep; refused by the
           # descriptor's range [MIN_MAX_STEP_S, 1] (rclpy's message names it and the value)
           ({'max_step': 1e-10}, r'max_step out of range Min: 1e-06'),
           ({'max_step': 1e-300}, r'max_step out of range Min: 1e-06'),
           ({'epsilon': 1.0}, r'epsilon=1.0'),
           ({'epsilon': 1.5}, r'1.5'),
           ({'method': 'rk4'}, r"'rk4'"),
           ({'world_frame': 'ned'}, r'read-only'),
           ({'initial_position': [1.0, 2.0]}, r'initial_position'),
           # issue 14 item 8: frame ids are TF frame ids, refused at run time too
           ({'odom_frame': ''}, 'odom_frame must not be empty'),
           ({'base_frame': ''}, 'base_frame must not be empty'),
           ({'odom_frame': 'x' * 1_000_000}, 'odom_frame must be at most 256 characters'),
           ({'base_frame': '/base_link'}, "base_frame='/base_link'")]
    for change, needle in bad:
        result = ros.set_parameters_atomically(NODE, **change)
        assert not result.successful, change
        assert needle in result.reason, (change, result.reason)
    # every parameter is declared from the table with its descriptor
    from rcl_interfaces.srv import DescribeParameters

    req = DescribeParameters.Request()
    req.names = ['epsilon', 'world_frame', 'k1', 'imu_queue_depth', 'odom_frame']
    eps, world, k1, depth, odom = ros.call(DescribeParameters, f'/{NODE}/describe_parameters',
                                     req).descriptors
    assert 'epsilon = 1/R' in eps.description and not eps.read_only
    assert (eps.floating_point_range[0].from_value, eps.floating_point_range[0].to_value) == (
        0.0, 1.0) and eps.additional_constraints == '(0, 1)'
    assert world.read_only and world.additional_constraints == 'one of enu, ned'
    assert not k1.floating_point_range and k1.additional_constraints == '(0, inf)'
    assert depth.integer_range[0].to_value == 10000 and depth.read_only
    assert odom.additional_constraints.startswith('TF frame id')
    assert ros.get_parameters(NODE, 'odom_frame', 'base_frame') == ['odom', 'base_link']
    # one by one (the SetParameters service), each value is checked against the others
    (res,) = ros.set_parameters(NODE, k2=0.001)
    assert not res.successful and 'k2=0.001' in res.reason and 'eq. 4' in res.reason
    assert ros.get_parameters(NODE, 'epsilon', 'method', 'k2') == [0.2, 'implicit', 0.1]

    # a valid change applies at once, state kept
    results = ros.set_parameters(NODE, epsilon=0.1, k2=0.2)
    assert all(r.successful for r in results), [r.reason for r in results]
    assert ros.get_parameters(NODE, 'epsilon', 'k2') == [0.1, 0.2]
    pipeline.configure(cfg_a.replace(epsilon=0.1).pipeline)
    pipeline.configure(cfg_a.replace(epsilon=0.1, k2=0.2).pipeline)
    s2 = profile(30, seed=2, t0=int(s1.stamps[-1]) + DT_NS)
    e2 = s2.expected(pipeline)
    drive(ros, pub, out, s2, e2, node, start=30)

    # reset service: the next sample starts from the initial state
    res = ros.call(Trigger, 'integrator/reset', Trigger.Request())
    assert res.success and 'restarted' in res.message
    pipeline.reset()
    s3 = profile(20, seed=3, t0=int(s2.stamps[-1]) + DT_NS)
    e3 = s3.expected(pipeline)
    assert e3.status[0] == S.START
    drive(ros, pub, out, s3, e3, node, start=60)
    check_outputs(out, [s1, s2, s3], [e1, e2, e3], validate(params))
    assert out.odom[-20].pose.pose.position.x == 0.0


def _malformed_cdr():
    """Truncated, huge frame_id length, garbage: what rclpy cannot deserialise either."""
    whole = msgcodec.encode_imu(T0, 'imu_link', (0, 0, 0, 1), [0.0] * 9, (0, 0, 0),
                                [0.0] * 9, (0, 0, 9.8), [0.0] * 9)
    huge = bytearray(whole)
    struct.pack_into('<I', huge, 12, 0x7FFF_FFFF)     # header.frame_id length
    return [whole[:60], bytes(huge), b'\x00\x01\x00\x00garbage']


def test_plain_path_counts_malformed_cdr(launch, ros):
    """Issue 14.7: with fast_path:=false, malformed CDR is counted, logged, and recovered from."""
    params = {'fast_path': False, 'diagnostics_period': 0.2, 'log_throttle': 0.0}
    node = launch('integrator_node', params)
    pub, out = connect(ros)
    bad = _malformed_cdr() * 10
    for buf in bad:
        pub.publish(buf)
        ros.spin_for(0.02)
    d = wait_diag(ros, out, lambda m: diag_values(m)['undecodable messages'] == str(len(bad)),
                  what=f'{len(bad)} undecodable messages counted')
    assert diag_values(d)['messages received'] == '0'
    assert any('undecodable' in m.status[0].message and m.status[0].level ==
               DiagnosticStatus.ERROR for m in out.diag)
    samples = profile(20, seed=5)
    expected = samples.expected(ImuPipeline(validate(params).pipeline))
    n_diag = len(out.diag)
    drive(ros, pub, out, samples, expected, node)
    check_outputs(out, [samples], [expected], validate(params))
    ros.wait_for(lambda: any(m.status[0].level == DiagnosticStatus.OK
                             for m in out.diag[n_diag:]), 10.0, 'OK diagnostics after clean input')
    assert 'undecodable Imu message dropped' in node.output()


@pytest.mark.parametrize('fast', [True, False])
def test_reset_burst_within_queue_depth_all_answered(launch, ros, fast):
    """Issue 14.10: a burst of reset calls within reset_queue_depth is answered in full."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    n = 200
    launch('integrator_node', {'fast_path': fast, 'reset_queue_depth': n})
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=n,
                     reliability=ReliabilityPolicy.RELIABLE)
    cli = ros.node.create_client(Trigger, 'integrator/reset', qos_profile=qos)
    ros.wait_for(cli.service_is_ready, 45.0, 'service integrator/reset')
    futures = [cli.call_async(Trigger.Request()) for _ in range(n)]
    ros.wait_for(lambda: all(f.done() for f in futures), 60.0,
                 f'answers to {n} reset calls sent at once')
    assert all(f.result().success for f in futures)
    assert ros.get_parameters(NODE, 'reset_queue_depth') == [n]


def test_invalid_startup_parameters_exit_with_reason(ros_env, tmp_path):
    from conftest import RosProcess

    p = RosProcess('integrator_node', ['-p', 'epsilon:=0.9', '-p', 'k2:=0.001', '-p', 'k1:=0.1',
                                       '-p', 'alpha3:=0.3'], ros_env, tmp_path)
    try:
        p.proc.wait(timeout=30)
    finally:
        p.stop()
    assert p.proc.returncode == 2
    assert 'k2 must be >' in p.output() and 'k2=0.001' in p.output()


@pytest.mark.parametrize(('arg', 'needle'), [
    ("base_frame:=''", 'base_frame must not be empty'),
    ('odom_frame:=/odom', "odom_frame must not start with '/'"),
])
def test_invalid_frame_at_start_exits_with_reason(ros_env, tmp_path, arg, needle):
    from conftest import RosProcess

    p = RosProcess('integrator_node', ['-p', arg], ros_env, tmp_path)
    try:
        p.proc.wait(timeout=30)
    finally:
        p.stop()
    assert p.proc.returncode == 2, p.output()
    assert needle in p.output()


@pytest.mark.parametrize('fast', [True, False])
def test_sigterm_is_a_clean_external_shutdown(ros_env, tmp_path, fast):
    import signal

    from conftest import RosProcess

    p = RosProcess('integrator_node', ['-p', f'fast_path:={str(fast).lower()}'], ros_env,
                   tmp_path)
    try:
        end = time.monotonic() + 60.0
        while 'integrating imu/data' not in p.output():
            assert p.proc.poll() is None, p.output()
            assert time.monotonic() < end, 'node did not start within 60 s'
            time.sleep(0.1)
        p.proc.send_signal(signal.SIGTERM)
        p.proc.wait(timeout=15)
    finally:
        p.stop()
    assert p.proc.returncode == 0, p.output()
    assert 'Traceback' not in p.output()


@pytest.mark.parametrize('imu_frame', ['', 'imu_link'])
def test_too_long_frame_id_is_rejected_on_the_fast_path(ros_env, imu_frame):
    """Issue 14: an absurd frame id is refused like a wrong frame, and nothing keeps it."""
    import rclpy
    from rclpy.parameter import Parameter

    from double_integrator_ros.msgcodec import cdr
    from double_integrator_ros.ros.integrator_node import IntegratorNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(ros_env['ROS_DOMAIN_ID']))
    try:
        node = IntegratorNode(context=ctx, parameter_overrides=[
            Parameter('fast_path', value=True), Parameter('imu_frame', value=imu_frame)])
        cov = [0.0] * 9

        def buf(k, frame):
            return msgcodec.encode_imu(T0 + k * DT_NS, frame, (0.0, 0.0, 0.0, 1.0), cov,
                                       (0.0, 0.0, 0.0), cov, (0.0, 0.0, 9.80665), cov)

        node._imu.on_raw(buf(0, 'imu_link'))
        for k in range(1, 41):
            node._imu.on_raw(buf(k, f'{k:03d}' + 'x' * 100_000))
        node._imu.on_raw(buf(41, 'imu_link'))
        counts = node._pipeline.counters()
        assert counts['reject_frame'] == 40
        assert counts['accepted'] == 2
        assert node._imu.decode_errors == 0 and node._imu.internal_errors == 0
        assert cdr.text_cache_size()[1] <= cdr.TEXT_CACHE_ENTRIES * 8 * cdr.MAX_FRAME_ID_BYTES
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


_ENC = msgcodec.ImuEncoder('imu_link')
_COV = [0.0] * 9


def _buf(k, f=(0.0, 0.0, 9.80665), cov0=0.0):
    return _ENC.encode(T0 + k * DT_NS, (0.0, 0.0, 0.0, 1.0), [cov0] + _COV[1:],
                       (0.0, 0.0, 0.0), _COV, f, _COV)


def _status(node):
    status = node.diagnostic_status()
    return status, {kv.key: kv.value for kv in status.values}


def test_in_process_diagnostics_and_log_throttling(inproc):
    """The node class without DDS round trips: callbacks fed directly."""
    node = inproc()
    for k in range(10):
        node._imu.on_raw(_buf(k))
    for k in range(10, 15):
        node._imu.on_raw(_buf(k, f=(float('nan'), 0.0, 9.8)))
    node._imu.on_raw(b'\x00\x01\x00\x00garbage')
    status, values = _status(node)
    assert values['messages received'] == '15' and values['rejected: nonfinite'] == '5'
    assert values['undecodable messages'] == '1' and values['mode'] == 'world'
    assert float(values['input rate [Hz]']) > 0.0
    assert status.level == DiagnosticStatus.WARN and '6 messages rejected' in status.message
    assert '5 non-finite' in status.message and '1 undecodable' in status.message
    # one log line for five NaN messages within log_throttle; the rest counted
    assert node._log.suppressed.get('REJECT_NONFINITE') == 4
    # a period with only refused messages: ERROR naming the cause
    for k in range(20, 25):
        node._imu.on_raw(_buf(k, cov0=-1.0))
    status, _ = _status(node)
    assert status.level == DiagnosticStatus.ERROR
    assert 'orientation_source=message' in status.message
    # a quiet period: WARN, no input
    status, _ = _status(node)
    assert status.level == DiagnosticStatus.WARN and status.message == 'no IMU messages'


@pytest.mark.parametrize('fast', [True, False])
def test_in_process_diagnostics_recover_after_bad_input(inproc, fast):
    """Issue 14.6: the level and text follow the last period; totals stay as values."""
    node = inproc(fast_path=fast)
    feed = node._imu.on_raw if fast else node._imu.on_cdr
    for k in range(20):
        feed(_buf(k)[:60])                  # truncated CDR: undecodable
    status, values = _status(node)
    assert status.level == DiagnosticStatus.ERROR, status.message
    assert '20 undecodable' in status.message, status.message
    assert values['undecodable messages'] == '20'
    for k in range(20, 40):
        feed(_buf(k))
    status, values = _status(node)
    assert status.level == DiagnosticStatus.OK, status.message
    assert status.message == 'integrating'
    assert values['undecodable messages'] == '20'          # cumulative total kept
    assert values['rejected in period'] == '0'
    for k in range(40, 50):                # mixed: some rejected, some accepted
        feed(_buf(k, f=(float('inf'), 0.0, 9.8)) if k % 5 == 0 else _buf(k))
    feed(b'\x00\x01\x00\x00garbage')
    stamp_back = _ENC.encode(T0 + 45 * DT_NS - 1, (0.0, 0.0, 0.0, 1.0), _COV,
                             (0.0, 0.0, 0.0), _COV, (0.0, 0.0, 9.8), _COV)
    feed(stamp_back)                        # out of order
    status, values = _status(node)
    assert status.level == DiagnosticStatus.WARN, status.message
    assert status.message.startswith('4 messages rejected in the last '), status.message
    for part in ('2 non-finite', '1 undecodable', '1 out of order'):
        assert part in status.message, status.message
    assert values['rejected in period'] == '4'
    status, _ = _status(node)
    assert status.level == DiagnosticStatus.WARN and status.message == 'no IMU messages'
    for k in range(50, 60):
        feed(_buf(k))
    status, _ = _status(node)
    assert status.level == DiagnosticStatus.OK, status.message


def test_in_process_bias_refusal_is_a_warning_naming_reason_and_value(inproc):
    """A table vibrating at 64 Hz (0.8 m/s^2 on x): still windows, the bias run refused."""
    node = inproc(stillness=True)
    for k in range(200):
        node._imu.on_raw(_buf(k, f=(0.8 * math.sin(2.0 * k), 0.0, 9.80665)))
    status, values = _status(node)
    assert status.level == DiagnosticStatus.WARN, status.message
    assert status.message.startswith('1 bias estimates refused in the last '), status.message
    assert ('the previous one stays in use: refused: not still (residual std on some axis 0.5'
            in status.message)
    assert values['bias refused'] == values['bias refused noisy'] == '1'
    assert values['bias status'] == 'refused: not still'
    assert values['last bias refusal'].endswith('> bias_max_std 0.5 m/s^2)')
    for k in range(200, 210):              # the next period: no new refusal
        node._imu.on_raw(_buf(k, f=(0.8 * math.sin(2.0 * k), 0.0, 9.80665)))
    status, _ = _status(node)
    assert status.level == DiagnosticStatus.OK, status.message


def test_in_process_log_line_of_a_huge_frame_id_is_clipped(inproc):
    node = inproc(imu_frame='imu_link', log_throttle=0.0, fast_path=False)
    lines = []
    node._log.log = lambda key, text, level='warn': lines.append(text)
    enc = msgcodec.ImuEncoder('x' * 1_000_000)
    node._imu.on_cdr(enc.encode(T0, (0.0, 0.0, 0.0, 1.0), _COV, (0.0, 0.0, 0.0), _COV,
                                (0.0, 0.0, 9.8), _COV))   # the plain path: no frame-id limit
    (line,) = lines
    assert len(line) < 300 and '(1000000 characters)' in line, line[:300]
