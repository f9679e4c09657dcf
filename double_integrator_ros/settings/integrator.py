"""The parameter table of ``integrator_node`` and what it builds (ROS-free).

One table serves three users, so they can never disagree:

* the live node declares every entry once as a ROS 2 parameter with a descriptor
  (:mod:`double_integrator_ros.ros.parameters`) and validates changes with :func:`validate`;
* the offline replay tool takes the same names (:func:`~.yamlio.load_params_yaml` reads the
  node's ROS 2 parameter YAML) and builds the same :class:`IntegratorSettings`;
* ``config/integrator.yaml`` is rendered from the table (``python -m
  double_integrator_ros.settings``; a test checks the shipped file against it).

:func:`validate` returns an :class:`IntegratorSettings`: the core's
:class:`~core.estimation.config.PipelineConfig` (what the pipeline needs), the aided inputs
and observer (:class:`~.aiding.AidingSettings`, from the entries of :mod:`.aiding`) plus the
node-only settings (output frames, publishing, queue depth, diagnostics, logs, fast path).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from ..core.estimation.attitude import ATTITUDE_RANGES
from ..core.estimation.bias import BIAS_RANGES, BiasParams
from ..core.estimation.config import ORIENTATION_SOURCES, ZUPT_CORRECTIONS, PipelineConfig
from ..core.estimation.noise_model import NOISE_RANGES, NoiseModelParams
from ..core.estimation.stillness import STILLNESS_RANGES, StillnessParams
from ..core.frames import WORLD_FRAMES
from ..core.params import METHODS, MIN_MAX_STEP_S, IntegratorParams
from .aiding import AIDING_GROUP_TITLES, AIDING_SPECS, AidingSettings, aiding_settings
from .table import ParamSpec, ParamTable

NODE_NAME = 'integrator_node'

#: THE node's defaults where they differ from the core's.  The core's own defaults
#: (``IntegratorParams()``, ``PipelineConfig()``) stay the paper's Section IV choice
#: (epsilon 0.2, k = (0.1, 0.1, 1), alpha3 0.3, stillness off), which the paper reproduction
#: and config/paper.yaml use.  The node serves robots instead: the general-purpose setting
#: chosen by leave-one-bag-out ``tune-bags`` over the 11 ANSFL flights, the PX4 rest log and
#: the two gaitmap foot walks with objective ``worst`` (docs/evaluation.md, "Tuning across
#: bags": the command and the held-out table), with the stillness stages on (zero-velocity
#: updates and the sensor-frame bias; a platform that moves smoothly without vibration looks
#: still to the detector: replay such data with config/paper.yaml or stillness false).
NODE_DEFAULTS: Mapping[str, Any] = MappingProxyType({
    'epsilon': 0.1, 'k1': 1e-6, 'k2': 1e-3, 'k3': 1.0, 'alpha3': 1.0, 'stillness': True})

_P = ParamSpec
_CORE = PipelineConfig()    # every other default of the pipeline lives in the core
_STILL, _BIAS, _NOISE = _CORE.still, _CORE.bias, _CORE.noise
_NODE = NODE_DEFAULTS


def _att(name: str, key: str, default: float, unit: str, text: str) -> ParamSpec:
    r = ATTITUDE_RANGES[key]
    return _P(name, 'double', default, unit, text, r.lo, r.hi, open_low=not r.lo_closed,
              group='orientation')


def _still(name: str, key: str, default: float, text: str) -> ParamSpec:
    r = STILLNESS_RANGES[key]
    return _P(name, 'double', default, r.unit, text, r.lo, r.hi, open_low=not r.lo_closed,
              group='stillness')


def _bias(name: str, key: str, default: float, text: str) -> ParamSpec:
    r = BIAS_RANGES[key]
    return _P(name, 'double', default, r.unit, text, r.lo, r.hi, open_low=not r.lo_closed,
              group='stillness')


def _noise(name: str, key: str, default: float, unit: str, text: str) -> ParamSpec:
    r = NOISE_RANGES[key]
    return _P(name, 'double', default, unit, text, r.lo, r.hi, open_low=not r.lo_closed,
              group='covariance')


def _x0_column(j: int) -> tuple[float, float, float]:
    x0 = _CORE.x0
    return (x0[0][j], x0[1][j], x0[2][j])


_SPECS = (
    # --- integrator (paper eqs. 1, 3, 4, 5, 7) ---
    _P('epsilon', 'double', _NODE['epsilon'], '1',
       'epsilon = 1/R of eq. 1: time scale of the integrator (smaller = faster tracking, '
       'wider pass band)', 0.0, 1.0, open_low=True, open_high=True, group='integrator'),
    _P('k1', 'double', _NODE['k1'], '1', 'gain k1 of eq. 1 (> 0, eq. 4)',
       0.0, None, open_low=True, group='integrator'),
    _P('k2', 'double', _NODE['k2'], '1',
       'gain k2 of eq. 1; eq. 4 needs k2 > epsilon^(3 alpha3) k1 / k3', 0.0, None,
       open_low=True, group='integrator'),
    _P('k3', 'double', _NODE['k3'], '1', 'gain k3 of eq. 1 (> 0, eq. 4)',
       0.0, None, open_low=True, group='integrator'),
    _P('alpha3', 'double', _NODE['alpha3'], '1',
       'exponent alpha3 of eq. 3 in (0, 1]; 1 selects the linear integrator of eq. 5',
       0.0, 1.0, open_low=True, group='integrator'),
    _P('method', 'string', _CORE.method, '',
       'discretisation: implicit (backward Euler, unconditionally stable), euler '
       "(forward Euler, the paper's recursion; needs max_step < 2 epsilon^4 / k3), "
       'exact (zero-order hold, linear alpha3 = 1 only)', choices=METHODS, group='integrator'),
    _P('max_step', 'double', _CORE.max_step_s, 's',
       'longest integration substep; a sample interval is split into substeps no longer '
       'than this', MIN_MAX_STEP_S, 1.0, group='integrator'),
    # --- frames and gravity (REP-103, REP-145) ---
    _P('world_frame', 'string', _CORE.world_frame, '',
       'axes convention of the IMU orientation reference and of all world-frame outputs '
       '(REP-103): enu (z up) or ned (z down)', choices=WORLD_FRAMES, read_only=True,
       group='frames'),
    _P('gravity', 'double', _CORE.gravity_mps2, 'm/s^2',
       'magnitude of gravity removed from the world-frame specific force (REP-145: the '
       'IMU reports specific force including gravity)', 0.0, 100.0, open_low=True,
       group='frames'),
    _P('imu_frame', 'string', _CORE.imu_frame, '',
       'expected header.frame_id of the IMU messages; messages from another frame are '
       'rejected (empty: accept any)', group='frames', frame='optional'),
    _P('odom_frame', 'string', 'odom', '',
       'frame_id of every output (REP-105 odom: the world frame the estimate lives in)',
       group='frames', frame='required'),
    _P('base_frame', 'string', 'base_link', '',
       'child_frame_id of integrator/odometry (the body frame of twist.linear, REP-105)',
       group='frames', frame='required'),
    # --- input checks and resets ---
    _P('max_gap', 'double', _CORE.max_gap_s, 's',
       'a stamp gap longer than this restarts the estimate instead of integrating across '
       'it; a stamp this much older than the last one is a time jump backwards (bag loop, '
       'use_sim_time restart) and also restarts, a smaller step back is out of order and '
       'rejected', 0.0, 3600.0, open_low=True, group='input'),
    _P('imu_queue_depth', 'int', 50, 'messages',
       'depth of the imu/data subscription queue: qos_profile_sensor_data (best effort, '
       'volatile) with this depth (5 = the profile as is); a deeper queue rides out '
       'scheduling hiccups at high IMU rates (cf. robot_localization imu0_queue_size)',
       1, 10000, read_only=True, group='input'),
    _P('max_accel', 'double', _CORE.max_accel_mps2, 'm/s^2',
       'messages whose specific-force magnitude exceeds this are rejected as absurd',
       0.0, 1e6, open_low=True, group='input'),
    # --- orientation (issue 12) ---
    _P('orientation_source', 'string', _CORE.orientation_source, '',
       'where the orientation comes from: message (the IMU message\'s; a message without '
       'one, orientation_covariance[0] == -1 or a zero quaternion, is refused), estimate '
       '(imufusion AHRS on angular_velocity + linear_acceleration, the message\'s ignored; '
       'heading starts at 0) or auto (the message\'s when present, else estimated)',
       choices=ORIENTATION_SOURCES, group='orientation'),
    _att('ahrs_gain', 'gain', _CORE.ahrs_gain, '1',
         'AHRS (imufusion) gain: weight of the accelerometer in the attitude'),
    _att('ahrs_accel_rejection', 'acceleration_rejection_deg', _CORE.ahrs_accel_rejection_deg,
         'deg', 'AHRS: accelerometer samples further than this from the estimated gravity '
         'direction are not used (0: off; needed on a foot)'),
    _att('ahrs_rejection_timeout', 'rejection_timeout_s', _CORE.ahrs_rejection_timeout_s, 's',
         'AHRS: after this long of rejected samples the filter re-initialises on the '
         'accelerometer'),
    # --- stillness, zero-velocity updates, bias (issue 12) ---
    _P('stillness', 'bool', _NODE['stillness'], '',
       'run the stillness detector: while still, zero-velocity updates (x1 = x2 = x3 = 0, '
       'position held) and the sensor-frame accelerometer bias estimate', group='stillness'),
    _still('still_window', 'window_s', _STILL.window_s,
           'detector window ending at the current sample (0.1 s: no detection in flight)'),
    _still('still_accel_std_max', 'accel_std_max_mps2', _STILL.accel_std_max_mps2,
           'still needs std(|a|) over the window below this'),
    _still('still_gyro_max', 'gyro_mean_max_rad_s', _STILL.gyro_mean_max_rad_s,
           'still needs mean(|w|) over the window below this'),
    _still('still_gravity_tol', 'gravity_tol_mps2', _STILL.gravity_tol_mps2,
           'still needs |mean(|a|) - gravity| over the window below this'),
    _still('still_world_accel_max', 'world_accel_max_mps2', _STILL.world_accel_max_mps2,
           'still needs the mean over the window of |R(q) a + g_vec| (the gravity-removed '
           'world acceleration, with the orientation in use) below this: a steady horizontal '
           'acceleration barely changes |a| but fails this test'),
    _bias('bias_min_still', 'min_still_s', _BIAS.min_still_s,
          'a still run gives a bias estimate once it lasts this long'),
    _bias('bias_max', 'max_bias_mps2', _BIAS.max_bias_mps2,
          'a still run whose mean residual (the bias estimate) exceeds this is refused for the '
          'rest of the run: its estimate is withdrawn, the previous one stays (WARN on '
          '/diagnostics, counted)'),
    _bias('bias_max_std', 'max_std_mps2', _BIAS.max_std_mps2,
          'a still run whose residual std on some axis exceeds this is refused as not still '
          '(e.g. a vibrating table), like bias_max'),
    _P('zupt_position_correction', 'string', _CORE.zupt_position_correction, '',
       'at each still onset correct the position by -v_end T / 2, as a Kalman zero-velocity '
       'update does: T = still_window (window), T = the time since the last still sample '
       '(segment: best end point and height on the foot bags, worse horizontal error), or '
       'none', choices=ZUPT_CORRECTIONS, group='stillness'),
    # --- covariance model (issue 12) ---
    _noise('accel_noise_density', 'accel_noise_density_mps2_per_sqrt_hz',
           _NOISE.accel_noise_density_mps2_per_sqrt_hz, '(m/s^2)/sqrt(Hz)',
           'accelerometer white-noise density N of the covariance model'),
    _noise('bias_sigma', 'bias_sigma_mps2', _NOISE.bias_sigma_mps2, 'm/s^2',
           'bias standard deviation of the covariance model before any accepted bias '
           'estimate (uncalibrated)'),
    _noise('bias_sigma_calibrated', 'bias_sigma_mps2', _CORE.bias_sigma_calibrated_mps2,
           'm/s^2', 'bias standard deviation of the covariance model after an accepted '
           'bias estimate'),
    _noise('velocity_sigma_zupt', 'velocity_sigma_at_zupt_mps',
           _NOISE.velocity_sigma_at_zupt_mps, 'm/s',
           'velocity standard deviation right after a zero-velocity update'),
    _noise('velocity_sigma_initial', 'velocity_sigma_initial_mps',
           _NOISE.velocity_sigma_initial_mps, 'm/s',
           'velocity standard deviation of initial_velocity at a start or restart, until the '
           'first zero-velocity update (the node may start on a moving platform)'),
    _noise('tilt_sigma', 'tilt_sigma_rad', _NOISE.tilt_sigma_rad, 'rad',
           'attitude (tilt) error of the covariance model: g * tilt_sigma of acceleration '
           'error'),
    _noise('dynamic_error_fraction', 'dynamic_error_fraction', _NOISE.dynamic_error_fraction,
           '', 'velocity / position error per unit of velocity change / displacement since '
           'the last zero-velocity update (scale factor, misalignment, attitude error under '
           'motion)'),
    # --- initial state (used at start and after every restart) ---
    _P('initial_position', 'double[]', _x0_column(0), 'm',
       'initial x1 per world axis (x, y, z) at the first sample after a (re)start',
       group='initial'),
    _P('initial_velocity', 'double[]', _x0_column(1), 'm/s',
       'initial x2 per world axis (x, y, z)', group='initial'),
    _P('initial_acceleration', 'double[]', _x0_column(2), 'm/s^2',
       'initial x3 (tracked acceleration) per world axis (x, y, z)', group='initial'),
    # --- publishing ---
    _P('publish_odometry', 'bool', True, '', 'publish integrator/odometry',
       group='output'),
    _P('publish_vectors', 'bool', True, '',
       'publish integrator/velocity, integrator/position and integrator/acceleration',
       group='output'),
    _P('diagnostics_period', 'double', 1.0, 's', 'period of the /diagnostics status',
       0.01, 3600.0, group='output'),
    _P('log_throttle', 'double', 5.0, 's',
       'minimum time between two log lines about the same bad-input class',
       0.0, 3600.0, group='output'),
    _P('reset_queue_depth', 'int', 10, 'requests',
       'depth of the integrator/reset service queues (reliable, keep last; 10 = '
       'qos_profile_services_default): a burst of more calls than this loses the excess '
       'in the middleware, so a client sending many at once needs this depth (and as deep '
       'a queue of its own)', 1, 10000, read_only=True, group='output'),
    _P('parameter_queue_depth', 'int', 10, 'requests',
       'depth of the request queues of the node\'s parameter services (reliable, keep last; '
       'rclpy\'s default is 1000): the middleware keeps a buffer per queued request, grown '
       'to the largest request seen, so this bounds the memory hostile 1 MB requests can '
       'hold; a burst of more calls than this at once loses the excess', 1, 10000,
       read_only=True, group='output'),
    _P('fast_path', 'bool', True, '',
       'raw (serialized) subscription decoded by msgcodec, pre-encoded raw publishing and '
       'the EventsExecutor; false: deserialised messages and the default executor',
       read_only=True, group='output'),
)


_GROUP_TITLES = {
    'integrator': 'Integrator (paper eqs. 1, 3, 4, 5, 7); changes apply at run time, state kept',
    'frames': 'Frames and gravity (REP-103, REP-105, REP-145)',
    'input': 'Input checks and automatic restarts',
    'orientation': 'Orientation: from the message or estimated (imufusion AHRS)',
    'stillness': 'Stillness detector, zero-velocity updates, sensor-frame accelerometer bias',
    'covariance': ('Covariance model of the odometry: velocity / position variance since the '
                   'last zero-velocity update'),
    'initial': 'Initial state (at start and after every restart)',
    'output': 'Outputs',
    **AIDING_GROUP_TITLES,
}

_HEADER = (
    'Parameters of integrator_node (double_integrator_ros), generated from the table in',
    'double_integrator_ros/settings/integrator.py by `python -m double_integrator_ros.settings`.',
    'Use: ros2 run double_integrator_ros integrator_node --ros-args --params-file <this>',
    'The replay tool reads the same file (replay BAG --params <this>).',
    'Topics (relative, remappable): in imu/data (sensor_msgs/Imu); out',
    'integrator/odometry, integrator/velocity, integrator/position,',
    'integrator/acceleration, /diagnostics; service integrator/reset (std_srvs/Trigger).',
    'Aiding inputs (optional, all off by default): gnss_topic, gnss_velocity_topic,',
    'baro_topic, odometry_topic, pose_topic (docs/aiding_inputs.md).',
)

#: THE parameter table of integrator_node, in declaration (and YAML) order.
INTEGRATOR_PARAMS = ParamTable(NODE_NAME, _SPECS + AIDING_SPECS, header=_HEADER,
                               group_titles=_GROUP_TITLES)


@dataclass(frozen=True)
class IntegratorSettings:
    """A complete, validated parameter set of integrator_node (what :func:`validate` returns).

    ``pipeline`` is what :class:`~double_integrator_ros.core.estimation.pipeline.ImuPipeline` runs
    with; ``aiding`` the aided inputs and observer (``aiding.enabled`` False: every aiding
    topic is off); the other fields are used by the node and the replay tool only.
    ``values`` holds every parameter of the table by name in its canonical type (for reports
    and changes).
    """

    values: Mapping[str, Any] = field(repr=False)
    pipeline: PipelineConfig
    odom_frame: str
    base_frame: str
    imu_queue_depth: int
    publish_odometry: bool
    publish_vectors: bool
    diagnostics_period_s: float
    log_throttle_s: float
    reset_queue_depth: int
    parameter_queue_depth: int
    fast_path: bool
    aiding: AidingSettings

    def replace(self, **changes: Any) -> IntegratorSettings:
        """A new validated parameter set with some parameters changed (by table name)."""
        return validate(changes, base=self.values)


def validate(params: Mapping[str, Any] | None = None, *,
             base: Mapping[str, Any] | None = None) -> IntegratorSettings:
    """Validate a full or partial parameter dict of integrator_node.

    Parameters
    ----------
    params
        Parameter values by table name; missing ones come from ``base`` or the defaults.
        Names in :data:`~.table.ROS_STANDARD_PARAMS` (``use_sim_time``) are ignored.
    base
        Values to start from (e.g. the node's current parameters); default the table's.

    Raises
    ------
    ConfigError
        Unknown name, wrong type, value out of range, an invalid frame id, or an invalid
        combination (eq. 4, ``exact`` with alpha3 != 1, forward Euler with an unstable
        ``max_step``, a source delay beyond ``aiding_history``); the message names the
        parameter and the value.
    """
    v = INTEGRATOR_PARAMS.validate(params, base=base)
    ip = IntegratorParams(epsilon=v['epsilon'], k1=v['k1'], k2=v['k2'], k3=v['k3'],
                          alpha3=v['alpha3'])
    x0 = tuple((v['initial_position'][i], v['initial_velocity'][i],
                v['initial_acceleration'][i]) for i in range(3))
    pipeline = PipelineConfig(
        params=ip, method=v['method'], max_step_s=v['max_step'],
        world_frame=v['world_frame'], gravity_mps2=v['gravity'],
        orientation_source=v['orientation_source'], ahrs_gain=v['ahrs_gain'],
        ahrs_accel_rejection_deg=v['ahrs_accel_rejection'],
        ahrs_rejection_timeout_s=v['ahrs_rejection_timeout'], stillness=v['stillness'],
        still=StillnessParams(window_s=v['still_window'],
                              accel_std_max_mps2=v['still_accel_std_max'],
                              gyro_mean_max_rad_s=v['still_gyro_max'],
                              gravity_tol_mps2=v['still_gravity_tol'],
                              world_accel_max_mps2=v['still_world_accel_max']),
        bias=BiasParams(min_still_s=v['bias_min_still'], max_bias_mps2=v['bias_max'],
                        max_std_mps2=v['bias_max_std']),
        zupt_position_correction=v['zupt_position_correction'],
        noise=NoiseModelParams(accel_noise_density_mps2_per_sqrt_hz=v['accel_noise_density'],
                               bias_sigma_mps2=v['bias_sigma'],
                               velocity_sigma_at_zupt_mps=v['velocity_sigma_zupt'],
                               velocity_sigma_initial_mps=v['velocity_sigma_initial'],
                               tilt_sigma_rad=v['tilt_sigma'],
                               dynamic_error_fraction=v['dynamic_error_fraction']),
        bias_sigma_calibrated_mps2=v['bias_sigma_calibrated'],
        imu_frame=v['imu_frame'], max_gap_s=v['max_gap'], max_accel_mps2=v['max_accel'],
        x0=x0)
    return IntegratorSettings(
        values=v, pipeline=pipeline, odom_frame=v['odom_frame'], base_frame=v['base_frame'],
        imu_queue_depth=v['imu_queue_depth'], publish_odometry=v['publish_odometry'],
        publish_vectors=v['publish_vectors'], diagnostics_period_s=v['diagnostics_period'],
        log_throttle_s=v['log_throttle'], reset_queue_depth=v['reset_queue_depth'],
        parameter_queue_depth=v['parameter_queue_depth'], fast_path=v['fast_path'],
        aiding=aiding_settings(v))

