"""The aided-navigation parameters of ``integrator_node`` (ROS-free), part of its one table.

:data:`AIDING_SPECS` are appended to :data:`~.integrator.INTEGRATOR_PARAMS`, so the node,
the replay and ``config/integrator.yaml`` see them like every other parameter;
:func:`aiding_settings` builds :class:`AidingSettings` from the validated values: the topics,
each source's parameters (:mod:`~double_integrator_ros.core.aiding.source_params`) and the
observer's :class:`~double_integrator_ros.core.aiding.AidingConfig`.  Every topic ``''``
(the default): aiding is off and the node runs exactly as without these parameters.

Every entry is read-only: the converters keep state for the run (the GNSS datum, the
barometer's reference pressure), so a change needs a restart.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

from ..core.aiding import (
    AIDING_RANGES,
    AXES,
    ODOMETRY_USES,
    AidingConfig,
    BaroConverter,
    BaroParams,
    GnssFixConverter,
    GnssFixParams,
    GnssVelocityConverter,
    GnssVelocityParams,
    LocalTangentPlane,
    OdometryConverter,
    OdometryParams,
    PoseConverter,
    PoseParams,
    SourceConverters,
)
from ..core.aiding.measurements import UNMEASURED_SIGMA
from ..core.aiding.source_params import MAX_DELAY_S
from ..core.errors import ConfigError
from .table import ParamSpec

__all__ = ['AIDING_GROUP_TITLES', 'AIDING_SPECS', 'CONFIG_FIELDS', 'AidingSettings',
           'AidingTopics', 'aiding_settings']

_CFG = AidingConfig()
_GNSS, _VEL, _BARO = GnssFixParams(), GnssVelocityParams(), BaroParams()
_ODOM, _POSE = OdometryParams(), PoseParams()
#: A ROS 2 topic name: tokens of [A-Za-z0-9_] not starting with a digit, '/'-separated,
#: optionally absolute ('/') or private ('~/').
_TOPIC = re.compile(r'(?:~/|/)?[A-Za-z_]\w*(?:/[A-Za-z_]\w*)*', re.ASCII)


def _topic(name: str, msgtype: str, example: str) -> ParamSpec:
    return ParamSpec(f'{name}_topic', 'string', '', '',
                     f"{msgtype} topic of this aiding source ('' = off){example}",
                     read_only=True, group='aiding')


def _sigma(name: str, default: float, unit: str, text: str) -> ParamSpec:
    return ParamSpec(name, 'double', default, unit, text, 0.0, UNMEASURED_SIGMA, open_low=True,
                     open_high=True, read_only=True, group='aiding')


def _delay(name: str, default: float) -> ParamSpec:
    return ParamSpec(name, 'double', default, 's',
                     'how long the measurement was taken before its header stamp (a driver '
                     'that stamps on reception); at most aiding_history', 0.0, MAX_DELAY_S,
                     read_only=True, group='aiding')


def _axes(name: str, default: str, what: str) -> ParamSpec:
    return ParamSpec(name, 'string', default, '', f'{what} axes used (the others ignored)',
                     choices=AXES, read_only=True, group='aiding')


_FALLBACK = ' where the message gives no variance (covariance type 0, or a zero variance)'
_SOURCE_SPECS = (
    _topic('gnss', 'sensor_msgs/NavSatFix', ' (the shared bags: /gnss/fix)'),
    ParamSpec('gnss_datum', 'double[]', (), 'deg, deg, m',
              'WGS-84 datum of the world frame: [latitude, longitude, ellipsoidal altitude]; '
              '[] = the first good fix of the run (or a datum the caller gives)',
              read_only=True, group='aiding', dynamic_typing=True, lengths=(0, 3)),
    _sigma('gnss_sigma_h', _GNSS.sigma_h_m, 'm', 'horizontal GNSS position sigma' + _FALLBACK),
    _sigma('gnss_sigma_v', _GNSS.sigma_v_m, 'm', 'vertical GNSS position sigma' + _FALLBACK),
    _delay('gnss_delay', _GNSS.delay_s),
    _axes('gnss_axes', _GNSS.axes, 'world'),
    _topic('gnss_velocity', 'geometry_msgs/TwistWithCovarianceStamped (local ENU)',
           ' (the shared bags: /gnss/vel)'),
    _sigma('gnss_velocity_sigma', _VEL.sigma_mps, 'm/s', 'GNSS velocity sigma' + _FALLBACK),
    _delay('gnss_velocity_delay', _VEL.delay_s),
    _axes('gnss_velocity_axes', _VEL.axes, 'world'),
    _topic('baro', 'sensor_msgs/FluidPressure', ' (the shared bags: /baro)'),
    _sigma('baro_sigma', _BARO.sigma_m, 'm',
           'barometric height sigma where the message\'s variance is 0 (else the variance '
           'through the standard atmosphere\'s dh/dp)'),
    _delay('baro_delay', _BARO.delay_s),
    _topic('odometry', 'nav_msgs/Odometry', ' (pose in the world frame, twist in the body)'),
    ParamSpec('odometry_use', 'string', _ODOM.use, '',
              'odometry rows: position (pose.position, world), velocity (twist.linear, body) '
              'or both', choices=ODOMETRY_USES, read_only=True, group='aiding'),
    _sigma('odometry_sigma_position', _ODOM.sigma_position_m, 'm',
           'odometry position sigma where the pose covariance is 0'),
    _sigma('odometry_sigma_velocity', _ODOM.sigma_velocity_mps, 'm/s',
           'odometry body-velocity sigma where the twist covariance is 0'),
    _delay('odometry_delay', _ODOM.delay_s),
    _axes('odometry_axes', _ODOM.axes, 'position (world) and velocity (body)'),
    _topic('pose', 'geometry_msgs/PoseWithCovarianceStamped', ' (position in the world frame)'),
    _sigma('pose_sigma', _POSE.sigma_m, 'm', 'pose position sigma where the covariance is 0'),
    _delay('pose_delay', _POSE.delay_s),
    _axes('pose_axes', _POSE.axes, 'world'),
)

#: Parameter -> :class:`AidingConfig` field (``accel_noise_density`` is the covariance
#: model's, shared with the pipeline's noise model).
CONFIG_FIELDS: Mapping[str, str] = {
    'aiding_time_constant_h': 'time_constant_h_s', 'aiding_time_constant_v': 'time_constant_v_s',
    'aiding_bias_time_constant': 'bias_time_constant_s',
    'aiding_alpha': 'alpha', 'aiding_gate_sigma': 'gate_sigma',
    'aiding_reset_after': 'reset_after_s', 'aiding_timeout': 'timeout_s',
    'aiding_valid_position_sigma': 'valid_position_sigma_m',
    'aiding_moving_speed': 'moving_speed_mps', 'aiding_moving_hold': 'moving_hold_s',
    'aiding_zupt_sigma': 'zupt_sigma_mps', 'aiding_zupt_period': 'zupt_period_s',
    'aiding_bias_random_walk': 'bias_random_walk',
    'aiding_bias_sigma_initial': 'bias_sigma_initial_mps2', 'aiding_max_bias': 'max_bias_mps2',
    'aiding_history': 'history_s', 'heading_speed': 'heading_speed_mps',
    'heading_time_constant': 'heading_time_constant_s', 'accel_noise_density':
    'accel_noise_density'}

_CONFIG_TEXT = {
    'aiding_time_constant_h': ('s', 'crossover time constant of the horizontal channels: below '
                               'about 3/(2 pi T) Hz the estimate follows the references, above '
                               'it the IMU'),
    'aiding_time_constant_v': ('s', 'crossover time constant of the vertical channel'),
    'aiding_bias_time_constant': ('s', 'time constant of the accelerometer-bias state (slower '
                                  'than the crossover, so that the bias does not absorb short '
                                  'unmodelled accelerations an outage would integrate)'),
    'aiding_alpha': ('1', 'exponent of the innovation power law (1: the linear observer; < 1 '
                     'pulls harder on small, softer on large innovations)'),
    'aiding_gate_sigma': ('sigma', 'innovation gate (chi-square over the measured axes at '
                          'the two-sided probability of this many sigmas)'),
    'aiding_reset_after': ('s', 'a source rejected this long (still sending) resets its axes '
                           'to its measurement (0: at the first rejection)'),
    'aiding_timeout': ('s', 'a source without an accepted row this long stops pulling (an '
                       'outage: the IMU carries on with the learned bias)'),
    'aiding_valid_position_sigma': ('m', 'the estimate is valid (aided) while its horizontal '
                                    'position sigma stays below this'),
    'aiding_moving_speed': ('m/s', 'a velocity reference above this vetoes the stillness '
                            "detector's zero-velocity updates"),
    'aiding_moving_hold': ('s', 'how long such a velocity vetoes stillness'),
    'aiding_zupt_sigma': ('m/s', 'velocity sigma of the zero-velocity pseudo-measurement'),
    'aiding_zupt_period': ('s', 'interval of the zero-velocity pseudo-measurements while still'),
    'aiding_bias_random_walk': ('(m/s^2)/sqrt(s)', 'world-frame accelerometer bias random walk '
                                'of the covariance model'),
    'aiding_bias_sigma_initial': ('m/s^2', 'initial sigma of the bias state'),
    'aiding_max_bias': ('m/s^2', 'the bias state is clamped to this per axis'),
    'aiding_history': ('s', 'how far back a late measurement can still be fused at its time'),
    'heading_speed': ('m/s', 'without an absolute heading, the yaw is aligned to the GNSS '
                      'course over ground above this horizontal speed'),
    'heading_time_constant': ('s', 'time constant of that course-over-ground correction'),
}


def _config_spec(name: str) -> ParamSpec:
    unit, text = _CONFIG_TEXT[name]
    key = CONFIG_FIELDS[name]
    default = getattr(_CFG, key)
    if key == 'alpha':
        return ParamSpec(name, 'double', default, unit, text, 0.0, 1.0, open_low=True,
                         read_only=True, group='observer')
    r = AIDING_RANGES[key]
    return ParamSpec(name, 'double', default, unit, text, r.lo, r.hi, open_low=not r.lo_closed,
                     read_only=True, group='observer')


#: The aiding entries of integrator_node's table, in YAML order.
AIDING_SPECS: tuple[ParamSpec, ...] = _SOURCE_SPECS + tuple(
    _config_spec(name) for name in CONFIG_FIELDS if name != 'accel_noise_density')
AIDING_GROUP_TITLES = {
    'aiding': "Aided navigation inputs (every topic '' = off); docs/aiding_inputs.md",
    'observer': 'Aided observer (used when an aiding topic is set)',
}


@dataclass(frozen=True)
class AidingTopics:
    """The topic of each aiding source, '' where off (the keywords of ``bag.read_aiding``)."""

    gnss: str = ''
    gnss_velocity: str = ''
    baro: str = ''
    odometry: str = ''
    pose: str = ''

    def as_dict(self) -> dict[str, str]:
        """``{source: topic}`` of every source (``read_aiding(bag, **topics.as_dict())``)."""
        return asdict(self)

    @property
    def enabled(self) -> tuple[str, ...]:
        """The sources with a topic."""
        return tuple(k for k, v in self.as_dict().items() if v)


@dataclass(frozen=True)
class AidingSettings:
    """The aided inputs and observer of one run (part of ``IntegratorSettings``)."""

    topics: AidingTopics
    gnss: GnssFixParams
    gnss_velocity: GnssVelocityParams
    baro: BaroParams
    odometry: OdometryParams
    pose: PoseParams
    config: AidingConfig
    world_frame: str

    @property
    def enabled(self) -> bool:
        """True when at least one aiding topic is set."""
        return bool(self.topics.enabled)

    def converters(self, datum: tuple[float, float, float] | None = None) -> SourceConverters:
        """Fresh stateful converters of the enabled sources (the node's and the replay's).

        ``datum`` is the GNSS datum to use when ``gnss_datum`` is empty, e.g. a bag's
        ``gnss_datum_*`` custom data (the ground truth's world frame); None: the first good
        fix, as the live node does (a replay that passes a datum the node was not given
        converts the fixes into another frame than the node).
        """
        t = self.topics
        wf = self.world_frame
        return SourceConverters(
            gnss=GnssFixConverter(self.gnss, wf, datum) if t.gnss else None,
            gnss_velocity=GnssVelocityConverter(self.gnss_velocity, wf)
            if t.gnss_velocity else None,
            baro=BaroConverter(self.baro, wf) if t.baro else None,
            odometry=OdometryConverter(self.odometry) if t.odometry else None,
            pose=PoseConverter(self.pose) if t.pose else None)


def aiding_settings(v: Mapping[str, Any]) -> AidingSettings:
    """:class:`AidingSettings` from validated table values (``ParamTable.validate``).

    Raises
    ------
    ConfigError
        A topic that is not a ROS 2 name, a datum out of range, or an enabled source whose
        delay exceeds ``aiding_history``; the message names the parameter and the value.
    """
    for name in ('gnss', 'gnss_velocity', 'baro', 'odometry', 'pose'):
        topic = v[f'{name}_topic']
        if topic and not _TOPIC.fullmatch(topic):
            msg = (f"{name}_topic must be '' (off) or a ROS 2 topic name (tokens of "
                   f'A-Za-z0-9_ not starting with a digit, separated by /), got {topic!r}')
            raise ConfigError(msg)
        delay = v.get(f'{name}_delay', 0.0)
        if topic and delay > v['aiding_history']:
            msg = (f'{name}_delay must be at most aiding_history ({v["aiding_history"]!r} s): '
                   f'a row that late can never be fused, got {name}_delay={delay!r}')
            raise ConfigError(msg)
    datum = tuple(v['gnss_datum']) or None
    if datum is not None:
        try:
            LocalTangentPlane(*datum)
        except ConfigError as err:
            msg = f'gnss_datum: {err}'
            raise ConfigError(msg) from err
    gnss = GnssFixParams(v['gnss_sigma_h'], v['gnss_sigma_v'], v['gnss_delay'], v['gnss_axes'],
                         datum)
    config = AidingConfig(**{field: v[name] for name, field in CONFIG_FIELDS.items()})
    return AidingSettings(
        topics=AidingTopics(v['gnss_topic'], v['gnss_velocity_topic'], v['baro_topic'],
                            v['odometry_topic'], v['pose_topic']),
        gnss=gnss,
        gnss_velocity=GnssVelocityParams(v['gnss_velocity_sigma'], v['gnss_velocity_delay'],
                                         v['gnss_velocity_axes']),
        baro=BaroParams(v['baro_sigma'], v['baro_delay']),
        odometry=OdometryParams(v['odometry_use'], v['odometry_sigma_position'],
                                v['odometry_sigma_velocity'], v['odometry_delay'],
                                v['odometry_axes']),
        pose=PoseParams(v['pose_sigma'], v['pose_delay'], v['pose_axes']),
        config=config, world_frame=v['world_frame'])
