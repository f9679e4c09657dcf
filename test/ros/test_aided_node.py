"""integrator_node in aided mode: GNSS fix + velocity (+ barometer) messages fused live.

The reference: the core called directly on the same data (the bulk decoders, the batch
conversion ``SourceConverters.convert`` and ``AidedPipeline.process``): what the replay
computes.  Each reference message reaches the node before the IMU message whose stamp
reaches it, so the node's published positions, velocities and accelerations must equal it
bit for bit, in process (real rclpy publishers, both paths) and across processes.
"""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np
import pymap3d
import pytest

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import (  # noqa: E402
    PointStamped,
    PoseWithCovarianceStamped,
    TwistWithCovarianceStamped,
    Vector3Stamped,
)
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import FluidPressure, Imu, NavSatFix  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from double_integrator_ros import msgcodec  # noqa: E402
from double_integrator_ros.core import frames  # noqa: E402
from double_integrator_ros.core.aiding.pipeline import AidedPipeline  # noqa: E402
from double_integrator_ros.core.estimation.pipeline import ImuPipeline  # noqa: E402
from double_integrator_ros.settings import validate  # noqa: E402

T0 = 1_685_620_800_000_000_000
DT_NS = 10_000_000              # IMU 100 Hz
REF_EVERY = 10                  # GNSS 10 Hz
DATUM = (45.0, 7.0, 300.0)
COURSE = math.radians(30.0)
G = 9.80665
OUT_TOPICS = ((Odometry, 'integrator/odometry'), (Vector3Stamped, 'integrator/velocity'),
              (PointStamped, 'integrator/position'), (Vector3Stamped, 'integrator/acceleration'))
AIDED = {'gnss_topic': 'gnss/fix', 'gnss_velocity_topic': 'gnss/vel',
         'gnss_datum': list(DATUM), 'orientation_source': 'auto', 'diagnostics_period': 0.2}


def _qmul(p, q):
    """Hamilton product of quaternions (x, y, z, w)."""
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    return np.array([pw * qx + qw * px + py * qz - pz * qy,
                     pw * qy + qw * py + pz * qx - px * qz,
                     pw * qz + qw * pz + px * qy - py * qx,
                     pw * qw - px * qx - py * qy - pz * qz])


def _stamp(msg, stamp_ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return msg


class Drive:
    """A level car on a 30 deg course at ~5 m/s, IMU without orientation (estimated).

    Along the course a = 0.5 sin(pi t) m/s^2, so v = 5 + (1 - cos(pi t)) / (2 pi) and the
    GNSS (noisy fixes about ``DATUM``, velocity) sees it; the attitude is estimated, its
    heading starts at 0, so the node must align its heading to the GNSS course.
    """

    def __init__(self, n: int = 400, seed: int = 0, t0: int = T0) -> None:
        rng = np.random.default_rng(seed)
        self.stamps = t0 + np.arange(n, dtype=np.int64) * DT_NS
        t = (self.stamps - T0) * 1e-9
        along = np.stack([0.5 * np.sin(np.pi * t),
                          5.0 + (1.0 - np.cos(np.pi * t)) / (2.0 * np.pi),
                          5.0 * t + (t - np.sin(np.pi * t) / np.pi) / (2.0 * np.pi)], axis=1)
        u = np.array([math.cos(COURSE), math.sin(COURSE), 0.0])
        a_world = along[:, :1] * u
        q = frames.quat_from_axis_angle([0.0, 0.0, 1.0], COURSE)
        self.f = frames.rotate(np.tile(q, (n, 1)), a_world + [0.0, 0.0, G], inverse=True)
        self.f += 0.02 * rng.normal(size=(n, 3))
        self.gyro = 0.001 * rng.normal(size=(n, 3))
        self.q = np.zeros((n, 4))
        self.hasq = np.zeros(n, dtype=bool)
        self.ref = np.arange(0, n, REF_EVERY)
        self.pos = along[self.ref, 2:3] * u + 0.3 * rng.normal(size=(len(self.ref), 3))
        self.vel = along[self.ref, 1:2] * u + 0.05 * rng.normal(size=(len(self.ref), 3))

    def imu(self, k: int) -> Imu:
        m = _stamp(Imu(), self.stamps[k])
        m.header.frame_id = 'imu_link'
        m.orientation.w = 0.0                       # absent: REP-145
        m.orientation_covariance[0] = -1.0
        a, w = m.linear_acceleration, m.angular_velocity
        a.x, a.y, a.z = (float(v) for v in self.f[k])
        w.x, w.y, w.z = (float(v) for v in self.gyro[k])
        return m

    def fix(self, j: int) -> NavSatFix:
        m = _stamp(NavSatFix(), self.stamps[self.ref[j]])
        m.header.frame_id = 'gnss'
        m.status.status = 0
        m.latitude, m.longitude, m.altitude = (float(v) for v in pymap3d.enu2geodetic(
            *self.pos[j], *DATUM))
        m.position_covariance_type = 0
        return m

    def velocity(self, j: int) -> TwistWithCovarianceStamped:
        m = _stamp(TwistWithCovarianceStamped(), self.stamps[self.ref[j]])
        m.header.frame_id = 'enu'
        v = m.twist.twist.linear
        v.x, v.y, v.z = (float(x) for x in self.vel[j])
        return m

    def schedule(self, lead: int = 0):
        """(kind, index) in sending order: the references ``lead`` IMU samples early.

        The velocity of an epoch goes out before its fix: the node must still fuse them in
        the replay's order (fix first, a stable sort by stamp over the sources in order).
        """
        out = []
        refs = {int(k): j for j, k in enumerate(self.ref)}
        for k in range(-lead, len(self.stamps)):
            j = refs.get(k + lead)
            if j is not None:
                out += [('velocity', j), ('fix', j)]
            if k >= 0:
                out.append(('imu', k))
        return out

    def expected(self, cfg, n_ref: int | None = None):
        """The core on the same data: bulk decode, batch conversion, AidedPipeline.process."""
        m = len(self.ref) if n_ref is None else n_ref
        batches = SimpleNamespace(
            gnss=msgcodec.decode_navsatfix_many([serialize_message(self.fix(j))
                                                 for j in range(m)]),
            gnss_velocity=msgcodec.decode_twist_cov_stamped_many(
                [serialize_message(self.velocity(j)) for j in range(m)]),
            baro=None, odometry=None, pose=None)
        rows, dropped = cfg.aiding.converters().convert(batches)
        assert not any(dropped.values())
        aided = AidedPipeline(ImuPipeline(cfg.pipeline), cfg.aiding.config)
        po, ao = aided.process(self.stamps, self.f, self.q, self.hasq,
                               np.ones(len(self.stamps), bool), self.gyro, rows)
        return aided, po, ao


def check_aided_outputs(out, po, ao, cfg):
    """Every published message equals the core's aided result, bit for bit."""
    has = po.has_estimate
    stamps = po.stamp_ns[has]
    pos, vel, acc = ao.position_m[has], ao.velocity_mps[has], ao.accel_mps2[has]
    odom, v_msgs, p_msgs, a_msgs = out
    assert len(odom) == len(v_msgs) == len(p_msgs) == len(a_msgs) == int(has.sum())
    for k, m in enumerate(odom):
        assert m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec == stamps[k]
        assert m.header.frame_id == cfg.odom_frame and m.child_frame_id == cfg.base_frame
        p = m.pose.pose.position
        assert [p.x, p.y, p.z] == pos[k].tolist()
        assert [v_msgs[k].vector.x, v_msgs[k].vector.y, v_msgs[k].vector.z] == vel[k].tolist()
        assert [p_msgs[k].point.x, p_msgs[k].point.y, p_msgs[k].point.z] == pos[k].tolist()
        assert [a_msgs[k].vector.x, a_msgs[k].vector.y, a_msgs[k].vector.z] == acc[k].tolist()
        pcov = np.asarray(m.pose.covariance).reshape(6, 6)
        assert np.diag(pcov)[:3].tolist() == ao.position_variance_m2[has][k].tolist()
    # the twist: the velocity turned by -psi, then R(q)^T, in the replay's operations: bits
    q = po.orientation_xyzw[has]
    psi = ao.heading_offset_rad[has]
    c, s = np.cos(-psi), np.sin(-psi)
    v_frame = np.column_stack([c * vel[:, 0] - s * vel[:, 1], s * vel[:, 0] + c * vel[:, 1],
                               vel[:, 2]])
    twist = frames.rotate(q, v_frame, inverse=True)
    got = np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z]
                    for m in odom])
    assert np.array_equal(got, twist)
    # the attitude in use: the estimated one turned by the heading offset (numpy, an
    # independent formula): orientation, the twist again and its covariance
    vvar = ao.velocity_variance_m2ps2[has]
    for k in range(0, len(odom), 7):
        rz = frames.quat_from_axis_angle([0.0, 0.0, 1.0], psi[k])
        r = frames.rotation_matrix(*rz) @ frames.rotation_matrix(*q[k])
        o = odom[k].pose.pose.orientation
        assert np.allclose([o.x, o.y, o.z, o.w], _qmul(rz, q[k]), atol=1e-12)
        t = odom[k].twist.twist.linear
        assert np.allclose([t.x, t.y, t.z], r.T @ vel[k], rtol=1e-12, atol=1e-12)
        tcov = np.asarray(odom[k].twist.covariance).reshape(6, 6)
        assert np.allclose(np.diag(tcov)[:3], np.diag(r.T @ np.diag(vvar[k]) @ r), rtol=1e-12)
        assert np.diag(tcov)[3:].tolist() == [-1.0] * 3


def _values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


# ----------------------------------------------------------------------------- in process
class InProcess:
    """A node and a test client in one context, spun by one executor (real DDS messages)."""

    def __init__(self, ros_env, **params) -> None:
        from double_integrator_ros.ros.integrator_node import IntegratorNode

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=int(ros_env['ROS_DOMAIN_ID']))
        params = {'log_throttle': 60.0} | params
        self.node = IntegratorNode(context=self.ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        self.client = rclpy.create_node('test_aided_client', context=self.ctx)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self.executor.add_node(self.client)
        self.out = [self._collect(t, name) for t, name in OUT_TOPICS]
        self.pubs = {'imu': self.client.create_publisher(Imu, 'imu/data',
                                                         qos_profile_sensor_data),
                     'fix': self.client.create_publisher(NavSatFix, 'gnss/fix',
                                                         qos_profile_sensor_data),
                     'velocity': self.client.create_publisher(
                         TwistWithCovarianceStamped, 'gnss/vel', qos_profile_sensor_data)}
        self.wait(lambda: all(p.get_subscription_count() for p in self.pubs.values())
                  and all(self.node.count_subscribers(n) for _, n in OUT_TOPICS)
                  and self.node._out.want == (True, True, True, True), 'discovery')

    def _collect(self, msg_type, topic):
        box = []
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                         reliability=ReliabilityPolicy.RELIABLE)
        self.client.create_subscription(msg_type, topic, box.append, qos)
        return box

    def wait(self, predicate, what, timeout=30.0):
        end = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > end:
                pytest.fail(f'timed out after {timeout} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.01)

    def received(self) -> int:
        a = self.node._aiding
        return self.node._imu.received + sum(c.received + c.refused['undecodable']
                                             for c in a.counts.values())

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.client.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def inproc_aided(ros_env):
    made = []

    def make(**params):
        made.append(InProcess(ros_env, **params))
        return made[-1]
    yield make
    for p in made:
        p.close()


def send_lockstep(h: InProcess, drive: Drive, po, schedule) -> None:
    """Publish in ``schedule`` order; each message is taken before the next is sent."""
    published = min(len(b) for b in h.out) + np.cumsum(po.has_estimate)
    make = {'imu': drive.imu, 'fix': drive.fix, 'velocity': drive.velocity}
    for kind, i in schedule:
        before = h.received()
        h.pubs[kind].publish(make[kind](i))
        h.wait(lambda b=before: h.received() > b, f'the node taking {kind} {i}')
        if kind == 'imu':
            h.wait(lambda n=int(published[i]): min(len(b) for b in h.out) >= n,
                   f'the outputs of IMU sample {i}')


@pytest.mark.parametrize(('fast', 'world'), [(True, 'enu'), (False, 'ned')])
def test_in_process_aided_node_equals_the_core(inproc_aided, fast, world):
    params = AIDED | {'fast_path': fast, 'world_frame': world}
    cfg = validate(params)
    drive = Drive(seed=1)
    if world == 'ned':     # the same car, its IMU x forward, y right, z down
        drive.f = drive.f * [1.0, -1.0, -1.0]
        drive.gyro = drive.gyro * [1.0, -1.0, -1.0]
    aided, po, ao = drive.expected(cfg)
    assert ao.aligned[-1] and not ao.aligned[0] and ao.valid[-1]
    assert int(po.has_estimate.sum()) > 350
    h = inproc_aided(**params)
    send_lockstep(h, drive, po, drive.schedule())
    check_aided_outputs(h.out, po, ao, cfg)
    # the counts too: every row fused with the same outcome
    assert h.node._aided.counters() == aided.counters()
    assert h.node._pipeline.counters() == aided.pipeline.counters()
    status = h.node.aided_diagnostic_status()
    values = _values(status)
    assert status.level == DiagnosticStatus.OK, status.message
    assert values['aligned'] == 'True' and values['estimate valid'] == 'True'
    psi = float(values['heading offset [deg]'])
    assert psi == pytest.approx(math.degrees(ao.heading_offset_rad[-1]), rel=1e-5)
    assert abs(psi - (30.0 if world == 'enu' else 60.0)) < 10.0, psi   # the course
    n = len(drive.ref)
    assert values['gnss: messages queued'] == values['gnss_velocity: messages queued'] == str(n)
    assert values['gnss: rows initialised'] == '1'
    outcomes = ('accepted', 'initialised', 'reset', 'rejected', 'late', 'empty')
    assert sum(int(values[f'gnss: rows {o}']) for o in outcomes) == n
    assert int(values['gnss: rows accepted']) >= n - 3
    assert status.name == 'integrator_node: aided navigation'


def test_in_process_not_aligned_then_reset_restarts_the_frame(inproc_aided):
    """Before the course aligns: WARN 'not aligned'; the reset service takes a new datum."""
    params = AIDED | {'gnss_datum': []}
    drive = Drive(n=60, seed=2)
    cfg = validate(params)
    _, po, ao = drive.expected(cfg)
    h = inproc_aided(**params)
    send_lockstep(h, drive, po, drive.schedule())
    check_aided_outputs(h.out, po, ao, cfg)
    status = h.node.aided_diagnostic_status()
    assert status.level == DiagnosticStatus.WARN
    assert status.message.startswith('not aligned: no heading yet'), status.message
    # the first fix became position 0 of the frame; after a reset the next one does
    res = h.node._on_reset(Trigger.Request(), Trigger.Response())
    assert res.success
    later = Drive(n=40, seed=3, t0=int(drive.stamps[-1]) + 10 * DT_NS)
    _, po2, ao2 = later.expected(cfg)
    n0 = [len(b) for b in h.out]
    send_lockstep(h, later, po2, later.schedule())
    check_aided_outputs([b[n:] for b, n in zip(h.out, n0, strict=True)], po2, ao2, cfg)


def test_in_process_epsilon_is_fixed_while_aided(inproc_aided):
    h = inproc_aided(**AIDED)
    (res,) = h.node.set_parameters([Parameter('epsilon', value=0.2)])
    assert not res.successful and 'epsilon=0.2' in res.reason and 'aided' in res.reason
    (res,) = h.node.set_parameters([Parameter('k2', value=0.002)])
    assert res.successful, res.reason


# ----------------------------------------------------------------------------- refusals
_ENC = msgcodec.ImuEncoder('imu_link')
_COV = [0.0] * 9


def _imu_buf(k):
    return _ENC.encode(T0 + k * DT_NS, (0.0, 0.0, 0.0, 1.0), _COV, (0.0, 0.0, 0.0), _COV,
                       (0.0, 0.0, G), _COV)


def _fix(k, status=0, lat=45.0, frame='gnss'):
    m = _stamp(NavSatFix(), T0 + k * DT_NS)
    m.header.frame_id = frame
    m.status.status = status
    m.latitude, m.longitude, m.altitude = lat, 7.0, 300.0
    return m


def _with(msg, stamp_ns, **fields):
    _stamp(msg, stamp_ns)
    for k, v in fields.items():
        setattr(msg, k, v)
    return msg


def _pose(k, frame='odom', var=0.0):
    m = _stamp(PoseWithCovarianceStamped(), T0 + k * DT_NS)
    m.header.frame_id = frame
    m.pose.pose.orientation.w = 1.0
    m.pose.covariance = [var if i in (0, 7, 14) else 0.0 for i in range(36)]
    return m


@pytest.mark.parametrize('fast', [True, False])
def test_in_process_bad_aiding_messages_are_refused_and_counted(inproc, fast):
    from double_integrator_ros.ros.aiding_input import SOURCES

    node = inproc(fast_path=fast, gnss_topic='gnss/fix', baro_topic='baro', pose_topic='pose',
                  diagnostics_period=1.0)
    feed = {name: node._aiding._callback(SOURCES[name], fast) for name in SOURCES}
    node._imu.on_raw(_imu_buf(0)) if fast else node._imu.on_cdr(_imu_buf(0))
    long_frame = 'f' * 300
    cases = [
        ('gnss', b'\x00\x01\x00\x00garbage', 'undecodable'),
        ('gnss', _fix(1, status=-1), 'status'),
        ('gnss', _fix(2, lat=float('nan')), 'nonfinite'),
        ('gnss', _fix(3, lat=95.0), 'nonfinite'),
        ('gnss', _fix(4, frame=long_frame), 'frame'),
        ('gnss', _with(_fix(0), 0), 'stamp'),
        ('gnss', _fix(10**4), 'future'),                  # 100 s ahead of the IMU
        ('baro', _with(FluidPressure(), T0 + 5 * DT_NS, fluid_pressure=0.0), 'nonfinite'),
        ('baro', _with(FluidPressure(), T0 + 6 * DT_NS, fluid_pressure=float('inf')),
         'nonfinite'),
        ('pose', _pose(7, frame='map'), 'frame'),         # not odom_frame
        ('pose', _pose(8, var=-1.0), 'unmeasured'),        # negative variances: no axis
        ('pose', _nan_pose(9), 'nonfinite'),
    ]
    for name, msg, _ in cases:
        feed[name](msg if isinstance(msg, bytes) else serialize_message(msg))
    good = [('gnss', _fix(11)), ('baro', _with(FluidPressure(), T0 + 11 * DT_NS,
                                              fluid_pressure=101000.0)),
            ('pose', _pose(11))]
    for name, msg in good:
        feed[name](serialize_message(msg))
    for k in range(1, 20):
        node._imu.on_raw(_imu_buf(k)) if fast else node._imu.on_cdr(_imu_buf(k))
    assert node._imu.internal_errors == 0
    status = node.aided_diagnostic_status()
    values = _values(status)
    want: dict[tuple[str, str], int] = {}
    for name, _, why in cases:
        want[(name, why)] = want.get((name, why), 0) + 1
    for name in ('gnss', 'baro', 'pose'):
        for why in ('undecodable', 'stamp', 'frame', 'status', 'nonfinite', 'unmeasured',
                    'future', 'stale'):
            assert values[f'{name}: refused: {why}'] == str(want.get((name, why), 0)), (
                name, why, values)
        assert values[f'{name}: messages queued'] == '1'
    assert values['gnss: rows initialised'] == '1'      # then the pose: accepted
    assert values['pose: rows accepted'] == '1', values
    # the estimate is valid (a pose and a fix), so the text names the refusals
    assert status.level == DiagnosticStatus.WARN, status.message
    assert status.message.startswith(f'{len(cases)} aiding messages refused in the last '), (
        status.message)
    for part in ('1 gnss undecodable', '1 gnss no fix', '2 gnss non-finite',
                 '1 gnss wrong frame', '1 gnss bad stamp', '1 gnss stamp ahead',
                 '2 baro non-finite', '1 pose wrong frame', '1 pose nothing measured'):
        assert part in status.message, (part, status.message)
    # the next period is clean
    status = node.aided_diagnostic_status()
    assert 'refused' not in status.message, status.message


def _nan_pose(k):
    m = _pose(k)
    m.pose.pose.position.x = float('nan')
    m.pose.pose.position.y = float('nan')
    m.pose.pose.position.z = float('nan')
    return m


def test_in_process_stale_queue_while_the_imu_is_silent(inproc):
    from double_integrator_ros.ros.aiding_input import MAX_QUEUED, SOURCES

    node = inproc(baro_topic='baro')
    feed = node._aiding._callback(SOURCES['baro'], True)
    for k in range(MAX_QUEUED + 5):
        feed(serialize_message(_with(FluidPressure(), T0 + k * DT_NS, fluid_pressure=1e5)))
    assert node._aiding.counts['baro'].refused['stale'] == 5
    assert len(node._aiding._queue) == MAX_QUEUED


def test_imu_only_node_has_no_aiding(inproc):
    """Every aiding topic '' (the default): no aided pipeline, one status, no subscriptions."""
    node = inproc()
    assert node._aided is None and node._aiding is None
    assert node._imu._process_one == node._pipeline.process_one
    assert [s.topic_name for s in node.subscriptions] == ['/imu/data']
    msgs = []
    node._pub_diag.publish = msgs.append
    node._on_diag()
    assert len(msgs[0].status) == 1


# ----------------------------------------------------------------------------- processes
def test_node_process_equals_the_core(launch, ros):
    """The installed executable, fast path, references sent 5 IMU samples ahead."""
    from test_integrator_node import diag_values

    params = AIDED | {'fast_path': True}
    node = launch('integrator_node', params)
    cfg = validate(params)
    drive = Drive(n=300, seed=4)
    aided, po, ao = drive.expected(cfg)
    assert ao.aligned[-1]
    out = [ros.collect(t, name) for t, name in OUT_TOPICS]
    diag = ros.collect(DiagnosticArray, '/diagnostics')
    pubs = {'imu': ros.node.create_publisher(Imu, 'imu/data', qos_profile_sensor_data),
            'fix': ros.node.create_publisher(NavSatFix, 'gnss/fix', qos_profile_sensor_data),
            'velocity': ros.node.create_publisher(TwistWithCovarianceStamped, 'gnss/vel',
                                                  qos_profile_sensor_data)}
    for p in pubs.values():
        ros.wait_matched(p)
    for _, name in OUT_TOPICS:
        ros.wait_publishers(name)
    ros.spin_for(1.5)
    published = np.cumsum(po.has_estimate)
    make = {'imu': drive.imu, 'fix': drive.fix, 'velocity': drive.velocity}
    for kind, i in drive.schedule(lead=5):
        pubs[kind].publish(make[kind](i))
        if kind == 'imu' and po.has_estimate[i]:
            try:
                ros.wait_for(lambda n=int(published[i]): min(len(b) for b in out) >= n, 10.0,
                             f'outputs of IMU sample {i}')
            except BaseException:
                print(node.output()[-4000:])
                raise
    check_aided_outputs(out, po, ao, cfg)
    n = len(drive.ref)

    def done(m):
        if len(m.status) != 2:
            return False
        v = {kv.key: kv.value for kv in m.status[1].values}
        return (v['gnss: messages queued'] == v['gnss_velocity: messages queued'] == str(n)
                and diag_values(SimpleNamespace(status=[m.status[0]]))['messages received']
                == str(len(drive.stamps)))
    try:
        ros.wait_for(lambda: any(done(m) for m in diag), 10.0, 'aided diagnostics')
    except BaseException:
        print([(kv.key, kv.value) for kv in diag[-1].status[-1].values] if diag else 'none')
        raise
    m = next(m for m in diag if done(m))
    values = {kv.key: kv.value for kv in m.status[1].values}
    assert values['aligned'] == 'True' and values['estimate valid'] == 'True'
    assert m.status[1].name == 'integrator_node: aided navigation'


@pytest.mark.parametrize('fast', [True, False])
def test_in_process_mangled_aiding_cdr_is_counted_never_raised(inproc, fast):
    """Truncated, flipped and random bytes on every source: refused or used, never a crash."""
    from double_integrator_ros.ros.aiding_input import SOURCES

    node = inproc(fast_path=fast, gnss_topic='a', gnss_velocity_topic='b', baro_topic='c',
                  odometry_topic='d', pose_topic='e', odometry_use='both')
    rng = np.random.default_rng(5)
    good = {'gnss': _fix(3), 'gnss_velocity': _with(TwistWithCovarianceStamped(),
                                                    T0 + 3 * DT_NS),
            'baro': _with(FluidPressure(), T0 + 3 * DT_NS, fluid_pressure=1e5),
            'odometry': _with(Odometry(), T0 + 3 * DT_NS), 'pose': _pose(3)}
    good['odometry'].header.frame_id = 'odom'
    node._imu.on_raw(_imu_buf(0))
    sent = dict.fromkeys(SOURCES, 0)
    for name, msg in good.items():
        feed = node._aiding._callback(SOURCES[name], fast)
        whole = bytearray(serialize_message(msg))
        for i in range(150):
            buf = bytearray(whole)
            how = i % 3
            if how == 0:
                buf = buf[:int(rng.integers(0, len(buf)))]
            elif how == 1:
                for j in rng.integers(0, len(buf), 3):
                    buf[j] = int(rng.integers(0, 256))
            else:
                buf = bytearray(rng.integers(0, 256, int(rng.integers(0, 200)), dtype=np.uint8))
            feed(bytes(buf))
            sent[name] += 1
        for k in range(1, 4):
            node._imu.on_raw(_imu_buf(k + 10 * sent[name]))
    assert node._imu.internal_errors == 0
    for name, c in node._aiding.counts.items():
        seen = c.received + c.refused['undecodable']
        assert seen == sent[name], (name, c)
        assert c.queued + sum(n for k, n in c.refused.items() if k != 'undecodable') + \
            len([q for q in node._aiding._queue if q[4] == name]) == c.received, (name, c)
        assert c.refused['undecodable'] > 0
