"""THE parameter table of the integrator (ROS-free): names, types, defaults, units, ranges.

One table serves three users, so they can never disagree:

* the live node declares every entry once as a ROS 2 parameter with a descriptor
  (description, range, read-only) and validates changes with :func:`validate`;
* the offline replay tool takes the same names (``load_params_yaml`` reads the node's
  ROS 2 parameter YAML) and builds the same :class:`PipelineConfig`;
* ``config/integrator.yaml`` is rendered from the table (:func:`render_yaml`; a test
  checks the shipped file against it).

``python -m double_integrator_ros.settings`` prints the YAML.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .core.errors import ConfigError
from .core.params import METHODS, IntegratorParams, check_max_step, check_method

NODE_NAME = 'integrator_node'

#: ROS parameter type names used in the table (``double[]`` has a fixed length of 3).
TYPES = ('double', 'int', 'bool', 'string', 'double[]')

#: Parameters every ROS node has; accepted in YAML files and ignored by :func:`validate`.
ROS_STANDARD_PARAMS = frozenset({'use_sim_time', 'start_type_description_service'})


@dataclass(frozen=True)
class ParamSpec:
    """One entry of the parameter table.

    ``low``/``high`` are inclusive bounds for ROS descriptors (``FloatingPointRange`` or
    ``IntegerRange``); ``open_low``/``open_high`` make the bound strict in :func:`validate`
    (ROS ranges are always inclusive, so the callback enforces the strict part).
    """

    name: str
    type: str
    default: Any
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    open_low: bool = False
    open_high: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False
    group: str = 'integrator'

    def range_text(self) -> str:
        """Human-readable range, e.g. ``(0, 1)`` or ``one of enu, ned``."""
        if self.choices:
            return 'one of ' + ', '.join(self.choices)
        if self.low is None and self.high is None:
            return ''
        lo = '-inf' if self.low is None else f'{self.low:g}'
        hi = 'inf' if self.high is None else f'{self.high:g}'
        left = '(' if self.open_low or self.low is None else '['
        right = ')' if self.open_high or self.high is None else ']'
        return f'{left}{lo}, {hi}{right}'


def _p(*args: Any, **kwargs: Any) -> ParamSpec:
    return ParamSpec(*args, **kwargs)


_DEFAULT = IntegratorParams()

#: The table, in declaration (and YAML) order.
PARAMS: tuple[ParamSpec, ...] = (
    # --- integrator (paper eqs. 1, 3, 4, 5, 7) ---
    _p('epsilon', 'double', _DEFAULT.epsilon, '1',
       'epsilon = 1/R of eq. 1: time scale of the integrator (smaller = faster tracking, '
       'wider pass band)', 0.0, 1.0, open_low=True, open_high=True),
    _p('k1', 'double', _DEFAULT.k1, '1', 'gain k1 of eq. 1 (> 0, eq. 4)',
       0.0, None, open_low=True),
    _p('k2', 'double', _DEFAULT.k2, '1',
       'gain k2 of eq. 1; eq. 4 needs k2 > epsilon^(3 alpha3) k1 / k3', 0.0, None,
       open_low=True),
    _p('k3', 'double', _DEFAULT.k3, '1', 'gain k3 of eq. 1 (> 0, eq. 4)',
       0.0, None, open_low=True),
    _p('alpha3', 'double', _DEFAULT.alpha3, '1',
       'exponent alpha3 of eq. 3 in (0, 1]; 1 selects the linear integrator of eq. 5',
       0.0, 1.0, open_low=True),
    _p('method', 'string', 'implicit', '',
       'discretisation: implicit (backward Euler, unconditionally stable), euler '
       "(forward Euler, the paper's recursion; needs max_step < 2 epsilon^4 / k3), "
       'exact (zero-order hold, linear alpha3 = 1 only)', choices=METHODS),
    _p('max_step', 'double', 1e-3, 's',
       'longest integration substep; a sample interval is split into substeps no longer '
       'than this', 0.0, 1.0, open_low=True),
    # --- frames and gravity (REP-103, REP-145) ---
    _p('world_frame', 'string', 'enu', '',
       'axes convention of the IMU orientation reference and of all world-frame outputs '
       '(REP-103): enu (z up) or ned (z down)', choices=('enu', 'ned'), read_only=True,
       group='frames'),
    _p('gravity', 'double', 9.80665, 'm/s^2',
       'magnitude of gravity removed from the world-frame specific force (REP-145: the '
       'IMU reports specific force including gravity)', 0.0, 100.0, open_low=True,
       group='frames'),
    _p('use_orientation', 'bool', True, '',
       'use the IMU orientation when present (orientation_covariance[0] != -1); false '
       'treats every message as having no orientation', read_only=True, group='frames'),
    _p('no_orientation', 'string', 'refuse', '',
       'without orientation: refuse (reject the message, throttled diagnostic; never '
       'integrate raw gravity) or estimate (estimate a gravity/bias vector over an initial '
       'still period and integrate in the fixed sensor frame; valid only if the sensor '
       'does not rotate)', choices=('refuse', 'estimate'), read_only=True, group='frames'),
    _p('still_period', 'double', 1.0, 's',
       'no_orientation=estimate: length of the initial still period over which the '
       'gravity/bias vector is averaged', 0.0, 600.0, open_low=True, read_only=True,
       group='frames'),
    _p('still_max_std', 'double', 0.5, 'm/s^2',
       'no_orientation=estimate: largest per-axis standard deviation of the specific '
       'force accepted as "still"; a noisier period is discarded and collection restarts',
       0.0, 100.0, open_low=True, read_only=True, group='frames'),
    _p('imu_frame', 'string', '', '',
       'expected header.frame_id of the IMU messages; messages from another frame are '
       'rejected (empty: accept any)', group='frames'),
    _p('odom_frame', 'string', 'odom', '',
       'frame_id of every output (REP-105 odom: the world frame the estimate lives in)',
       group='frames'),
    _p('base_frame', 'string', 'base_link', '',
       'child_frame_id of integrator/odometry (the body frame of twist.linear, REP-105)',
       group='frames'),
    # --- input checks and resets ---
    _p('max_gap', 'double', 0.5, 's',
       'a stamp gap longer than this restarts the estimate instead of integrating across '
       'it; a stamp this much older than the last one is a time jump backwards (bag loop, '
       'use_sim_time restart) and also restarts, a smaller step back is out of order and '
       'rejected', 0.0, 3600.0, open_low=True, group='input'),
    _p('imu_queue_depth', 'int', 50, 'messages',
       'depth of the imu/data subscription queue: qos_profile_sensor_data (best effort, '
       'volatile) with this depth (5 = the profile as is); a deeper queue rides out '
       'scheduling hiccups at high IMU rates (cf. robot_localization imu0_queue_size)',
       1, 10000, read_only=True, group='input'),
    _p('max_accel', 'double', 200.0, 'm/s^2',
       'messages whose specific-force magnitude exceeds this are rejected as absurd',
       0.0, 1e6, open_low=True, group='input'),
    # --- initial state (used at start and after every restart) ---
    _p('initial_position', 'double[]', (0.0, 0.0, 0.0), 'm',
       'initial x1 per world axis (x, y, z) at the first sample after a (re)start',
       group='initial'),
    _p('initial_velocity', 'double[]', (0.0, 0.0, 0.0), 'm/s',
       'initial x2 per world axis (x, y, z)', group='initial'),
    _p('initial_acceleration', 'double[]', (0.0, 0.0, 0.0), 'm/s^2',
       'initial x3 (tracked acceleration) per world axis (x, y, z)', group='initial'),
    # --- publishing ---
    _p('publish_odometry', 'bool', True, '', 'publish integrator/odometry',
       group='output'),
    _p('publish_vectors', 'bool', True, '',
       'publish integrator/velocity, integrator/position and integrator/acceleration',
       group='output'),
    _p('diagnostics_period', 'double', 1.0, 's', 'period of the /diagnostics status',
       0.01, 3600.0, group='output'),
    _p('log_throttle', 'double', 5.0, 's',
       'minimum time between two log lines about the same bad-input class',
       0.0, 3600.0, group='output'),
    _p('reset_queue_depth', 'int', 10, 'requests',
       'depth of the integrator/reset service queues (reliable, keep last; 10 = '
       'qos_profile_services_default): a burst of more calls than this loses the excess '
       'in the middleware, so a client sending many at once needs this depth (and as deep '
       'a queue of its own)', 1, 10000, read_only=True, group='output'),
    _p('fast_path', 'bool', True, '',
       'raw (serialized) subscription decoded by msgcodec, pre-encoded raw publishing and '
       'the EventsExecutor; false: deserialised messages and the default executor',
       read_only=True, group='output'),
)

SPECS: dict[str, ParamSpec] = {s.name: s for s in PARAMS}

_GROUP_TITLES = {
    'integrator': 'Integrator (paper eqs. 1, 3, 4, 5, 7); changes apply at run time, state kept',
    'frames': 'Frames and gravity (REP-103, REP-105, REP-145)',
    'input': 'Input checks and automatic restarts',
    'initial': 'Initial state (at start and after every restart)',
    'output': 'Outputs',
}


def defaults() -> dict[str, Any]:
    """Every parameter at its default value (a fresh dict)."""
    return {s.name: (list(s.default) if s.type == 'double[]' else s.default) for s in PARAMS}


def _coerce(spec: ParamSpec, value: Any) -> Any:
    """Type-check and range-check one value; return it in its canonical Python type."""
    name = spec.name
    if spec.type == 'bool':
        if not isinstance(value, bool):
            msg = f'{name} must be a bool, got {value!r}'
            raise ConfigError(msg)
        return value
    if spec.type == 'string':
        if not isinstance(value, str):
            msg = f'{name} must be a string, got {value!r}'
            raise ConfigError(msg)
        if spec.choices and value not in spec.choices:
            msg = f'{name} must be one of {", ".join(spec.choices)}, got {value!r}'
            raise ConfigError(msg)
        return value
    if spec.type == 'double[]':
        try:
            items = [float(v) for v in value]
        except (TypeError, ValueError) as err:
            msg = f'{name} must be a list of 3 numbers (x, y, z in {spec.unit}), got {value!r}'
            raise ConfigError(msg) from err
        if any(isinstance(v, bool) for v in value) or len(items) != 3:
            msg = f'{name} must be a list of 3 numbers (x, y, z in {spec.unit}), got {value!r}'
            raise ConfigError(msg)
        if not all(math.isfinite(v) for v in items):
            msg = f'{name} must be finite, got {value!r}'
            raise ConfigError(msg)
        return items
    # numbers
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        msg = f'{name} must be a number ({spec.unit or "dimensionless"}), got {value!r}'
        raise ConfigError(msg)
    if spec.type == 'int':
        if int(value) != value:
            msg = f'{name} must be an integer, got {value!r}'
            raise ConfigError(msg)
        out: float = int(value)
    else:
        out = float(value)
        if not math.isfinite(out):
            msg = f'{name} must be finite, got {value!r}'
            raise ConfigError(msg)
    lo, hi = spec.low, spec.high
    bad_lo = lo is not None and (out <= lo if spec.open_low else out < lo)
    bad_hi = hi is not None and (out >= hi if spec.open_high else out > hi)
    if bad_lo or bad_hi:
        unit = f' {spec.unit}' if spec.unit not in ('', '1') else ''
        msg = f'{name} must be in {spec.range_text()}{unit}, got {name}={value!r}'
        raise ConfigError(msg)
    return out


@dataclass(frozen=True)
class PipelineConfig:
    """A complete, validated parameter set (what :func:`validate` returns).

    ``values`` holds every parameter of the table by name in its canonical type; the
    typed attributes are what :class:`~double_integrator_ros.core.pipeline.ImuPipeline`
    and the node use.
    """

    values: Mapping[str, Any] = field(repr=False)
    params: IntegratorParams
    method: str
    max_step_s: float
    world_frame: str
    gravity_mps2: float
    use_orientation: bool
    no_orientation: str
    still_period_s: float
    still_max_std_mps2: float
    imu_frame: str
    odom_frame: str
    base_frame: str
    max_gap_s: float
    max_accel_mps2: float
    x0: tuple[tuple[float, float, float], ...]

    def __getitem__(self, name: str) -> Any:
        """The value of parameter ``name``."""
        return self.values[name]

    def replace(self, **changes: Any) -> PipelineConfig:
        """A new validated config with some parameters changed (by table name)."""
        return validate(changes, base=self.values)


def validate(params: Mapping[str, Any] | None = None, *,
             base: Mapping[str, Any] | None = None) -> PipelineConfig:
    """Validate a full or partial parameter dict and build the :class:`PipelineConfig`.

    Parameters
    ----------
    params
        Parameter values by table name; missing ones come from ``base`` or the defaults.
        Names in :data:`ROS_STANDARD_PARAMS` (``use_sim_time``) are ignored.
    base
        Values to start from (e.g. the node's current parameters); default the table's.

    Raises
    ------
    ConfigError
        Unknown name, wrong type, value out of range, or an invalid combination (eq. 4,
        ``exact`` with alpha3 != 1, forward Euler with an unstable ``max_step``); the
        message names the parameter and the value.
    """
    merged = defaults()
    if base is not None:
        merged.update({k: v for k, v in base.items() if k not in ROS_STANDARD_PARAMS})
    merged.update({k: v for k, v in (params or {}).items() if k not in ROS_STANDARD_PARAMS})
    unknown = sorted(set(merged) - set(SPECS))
    if unknown:
        msg = f'unknown parameter {unknown[0]!r} (known: {", ".join(SPECS)})'
        raise ConfigError(msg)
    values = {name: _coerce(SPECS[name], merged[name]) for name in SPECS}
    ip = IntegratorParams(epsilon=values['epsilon'], k1=values['k1'], k2=values['k2'],
                          k3=values['k3'], alpha3=values['alpha3'])
    check_method(values['method'], ip)
    h = check_max_step(values['max_step'])
    if values['method'] == 'euler':
        limit = ip.euler_stability_limit_s()
        if not h < limit:
            msg = (f"method 'euler' is unstable for max_step >= 2 epsilon^4 / k3 = {limit:.6g} s, "
                   f'got max_step={values["max_step"]!r} (epsilon={ip.epsilon!r}, k3={ip.k3!r})')
            raise ConfigError(msg)
    x0 = tuple((values['initial_position'][i], values['initial_velocity'][i],
                values['initial_acceleration'][i]) for i in range(3))
    return PipelineConfig(
        values=values, params=ip, method=values['method'], max_step_s=h,
        world_frame=values['world_frame'], gravity_mps2=values['gravity'],
        use_orientation=values['use_orientation'], no_orientation=values['no_orientation'],
        still_period_s=values['still_period'], still_max_std_mps2=values['still_max_std'],
        imu_frame=values['imu_frame'], odom_frame=values['odom_frame'],
        base_frame=values['base_frame'], max_gap_s=values['max_gap'],
        max_accel_mps2=values['max_accel'], x0=x0)


def _flatten(prefix: str, tree: Mapping[str, Any], out: dict[str, Any]) -> None:
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            _flatten(name + '.', value, out)
        else:
            out[name] = value


def _node_keys(node_name: str) -> tuple[str, ...]:
    bare = node_name.strip('/')
    return ('/**', f'/**/{bare}', bare, f'/{bare}')


def load_params_yaml(path: str | Path, node_name: str = NODE_NAME) -> dict[str, Any]:
    """Read the parameters of ``node_name`` from a ROS 2 parameter YAML file.

    Accepts the ``ros2 run ... --ros-args --params-file`` format: top-level keys
    ``/**`` (every node), ``/**/<node>``, ``/<namespace>/<node>``, ``<node>`` or ``/<node>``,
    each holding a ``ros__parameters`` mapping (nested mappings become dotted names).
    More specific keys win over ``/**``. The values are returned unvalidated; pass them to
    :func:`validate`.

    Raises
    ------
    ConfigError
        The file is missing, is not YAML, or has no ``ros__parameters`` for the node.
    """
    import yaml  # local: only the file readers need PyYAML

    p = Path(path)
    try:
        text = p.read_text(encoding='utf-8')
    except OSError as err:
        msg = f'cannot read parameter file {str(p)!r}: {err}'
        raise ConfigError(msg) from err
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as err:
        msg = f'parameter file {str(p)!r} is not valid YAML: {err}'
        raise ConfigError(msg) from err
    if not isinstance(doc, Mapping):
        msg = f'parameter file {str(p)!r} must map node names to ros__parameters, got {doc!r}'
        raise ConfigError(msg)
    out: dict[str, Any] = {}
    found = False
    bare = node_name.strip('/')
    # generic first, then namespaced (/ns/<node>), then the exact node keys
    keys = [k for k in _node_keys(node_name)[:2] if k in doc]
    keys += [k for k in doc if isinstance(k, str) and k.startswith('/') and k.endswith(
        '/' + bare) and k not in _node_keys(node_name)]
    keys += [k for k in _node_keys(node_name)[2:] if k in doc]
    for key in keys:
        section = doc.get(key)
        if section is None:
            continue
        if not isinstance(section, Mapping) or 'ros__parameters' not in section:
            msg = (f'parameter file {str(p)!r}: section {key!r} must contain '
                   f'ros__parameters, got {section!r}')
            raise ConfigError(msg)
        rp = section['ros__parameters'] or {}
        if not isinstance(rp, Mapping):
            msg = f'parameter file {str(p)!r}: {key}.ros__parameters must be a mapping'
            raise ConfigError(msg)
        _flatten('', rp, out)
        found = True
    if not found:
        msg = (f'parameter file {str(p)!r} has no ros__parameters for node {node_name!r} '
               f'(looked for keys {", ".join(_node_keys(node_name))}; found {list(doc)})')
        raise ConfigError(msg)
    return out


def _yaml_value(spec: ParamSpec, value: Any) -> str:
    if spec.type == 'bool':
        return 'true' if value else 'false'
    if spec.type == 'string':
        return "''" if value == '' else value
    if spec.type == 'double[]':
        return '[' + ', '.join(repr(float(v)) for v in value) + ']'
    return repr(float(value)) if spec.type == 'double' else str(int(value))


def render_yaml(values: Mapping[str, Any] | None = None, node_name: str = NODE_NAME) -> str:
    """The commented ROS 2 parameter file of the node (``config/integrator.yaml``).

    Each parameter gets a comment with its meaning, unit, range and default; the values
    are the defaults unless ``values`` overrides some.
    """
    vals = validate(values).values
    lines = [
        '# Parameters of integrator_node (double_integrator_ros), generated from the table in',
        '# double_integrator_ros/settings.py by `python -m double_integrator_ros.settings`.',
        '# Use: ros2 run double_integrator_ros integrator_node --ros-args --params-file <this>',
        '# The replay tool reads the same file (replay BAG --params <this>).',
        '# Topics (relative, remappable): in imu/data (sensor_msgs/Imu); out',
        '# integrator/odometry, integrator/velocity, integrator/position,',
        '# integrator/acceleration, /diagnostics; service integrator/reset (std_srvs/Trigger).',
        f'{node_name}:',
        '  ros__parameters:',
    ]
    group = ''
    for spec in PARAMS:
        if spec.group != group:
            group = spec.group
            lines.append('')
            lines.append(f'    # === {_GROUP_TITLES[group]} ===')
        rng = spec.range_text()
        meta = f'[{spec.type}' + (f'; {spec.unit}' if spec.unit not in ('', '1') else '')
        meta += f'; {rng}' if rng else ''
        meta += f'; default {_yaml_value(spec, spec.default)}'
        meta += '; read-only: set at start]' if spec.read_only else ']'
        for text in _wrap(f'{spec.description} {meta}', 88):
            lines.append(f'    # {text}')
        lines.append(f'    {spec.name}: {_yaml_value(spec, vals[spec.name])}')
    return '\n'.join(lines) + '\n'


def _wrap(text: str, width: int) -> list[str]:
    import textwrap

    return textwrap.wrap(text, width=width, break_on_hyphens=False)


def main(argv: list[str] | None = None) -> int:
    """Print the commented parameter YAML (or write it to the path given)."""
    args = sys.argv[1:] if argv is None else argv
    text = render_yaml()
    if args:
        Path(args[0]).write_text(text, encoding='utf-8')
    else:
        sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
