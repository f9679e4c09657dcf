"""The parameter table of ``sweep_node`` (ROS-free), built with the shared :class:`ParamTable`.

All entries are read-only: a sweep is configured once, at start. :func:`validate_sweep`
checks a whole set on top of the table (the frequency grid, the start/between combination)
and returns the values by name, as the node keeps them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..core.analysis.sweep import ESTIMATORS, parse_freq_grid
from ..core.analysis.sweep_plan import AXES, BETWEEN
from ..core.errors import ConfigError
from .table import ParamSpec, ParamTable

SWEEP_NODE_NAME = 'sweep_node'
PACINGS: tuple[str, ...] = ('lockstep', 'realtime')
START_CHOICES: tuple[str, ...] = ('zero', 'ideal', 'periodic', 'auto')


def _p(name: str, type_: str, default: Any, unit: str, description: str,
       *args: Any, **kwargs: Any) -> ParamSpec:
    return ParamSpec(name, type_, default, unit, description, *args, read_only=True,
                     **kwargs)


_SPECS = (
    _p('target_node', 'string', 'integrator_node', '',
       'name of the node under test (its parameter services; topics and the reset '
       'service are the relative names imu/data, integrator/*, remappable)'),
    # the grid may come as a number or a list from the command line (-p freqs:=5)
    _p('freqs', 'string', '0.5,1,2,5,10', 'Hz',
       "frequency grid: 'start:step:stop' (inclusive) or a comma list",
       dynamic_typing=True),
    _p('amplitude', 'double', 1.0, 'm/s^2', 'sine amplitude A_m', 1e-9, 1e4),
    _p('axis', 'string', 'x', '', 'world axis of the sine (x and y are bit-exact; z adds '
       'and removes gravity, exact to float rounding)', choices=AXES),
    _p('sample_period_ns', 'int', 1_000_000, 'ns',
       'sample period in integer ns; the node sees dt = sample_period_ns * 1e-9 s',
       1_000, 1_000_000_000),
    _p('n_samples', 'int', 5000, 'samples',
       "samples per frequency (the offline sweep's n_samples)", 16, 100_000_000),
    _p('pacing', 'string', 'lockstep', '', 'lockstep (next sample when outputs are back, '
       'bounded window) or realtime (wall-clock rate)', choices=PACINGS),
    _p('window', 'int', 1, 'samples', 'lockstep: largest number of samples in flight; keep '
       "it below the depth of the node's sensor-data subscription (its imu_queue_depth) "
       'to avoid drops', 1, 1000),
    _p('between', 'string', 'reset', '', 'between frequencies: reset (integrator/reset '
       'service) or settle (no reset; the steady estimator discards settle_fraction)',
       choices=BETWEEN),
    _p('estimator', 'string', 'steady', '',
       'steady or paper (eqs. 14-21), as the offline sweep', choices=ESTIMATORS),
    _p('start', 'string', 'zero', '', "start state of each frequency: zero (the node's "
       'reset state, which must then be zero on the axis), ideal, periodic (linear only) '
       "or auto (the offline sweep's default for the estimator); non-zero starts set the "
       "node's initial_* parameters before each reset", choices=START_CHOICES),
    _p('harmonics', 'int', 5, '', 'steady: harmonics fitted', 1, 50),
    _p('settle_fraction', 'double', -1.0, '1', 'steady: fraction of each record discarded '
       'before the fit; negative selects the offline default (0 for a periodic start, '
       'else 0.5)', -1.0, 0.999),
    _p('timeout', 'double', 2.0, 's', 'a frequency without progress for this long (wall '
       'clock) ends; its missing outputs count as lost', 0.05, 600.0),
    _p('retries', 'int', 2, '', 'lockstep + reset: runs of a frequency with losses '
       'repeated', 0, 100),
    _p('wait_for_node', 'double', 30.0, 's', 'how long to wait for the node under test',
       0.0, 3600.0),
    _p('frame_id', 'string', '', '', "header.frame_id of the published Imu messages; "
       "empty: the node's imu_frame if it sets one (it rejects other frames), else "
       "'imu_link'", frame='optional'),
    _p('output_dir', 'string', 'sweep_out', '', 'folder for sweep.csv, bode.png, '
       'samples.csv, summary.json (created)'),
    _p('plot', 'bool', True, '', 'write bode.png, bode_relative.png and quality.png'),
)

_HEADER = (
    'Parameters of sweep_node (double_integrator_ros), generated from the table in',
    'double_integrator_ros/settings/sweep.py by `sweep_node --print-yaml`; a test keeps',
    'them equal. Use: ros2 run double_integrator_ros sweep_node --ros-args --params-file',
    '<this>. It sweeps a running integrator_node: publishes imu/data (sensor_msgs/Imu),',
    'records integrator/position, integrator/velocity, integrator/acceleration, calls',
    'integrator/reset and reads/sets the parameters of target_node. Writes sweep.csv,',
    'bode.png, bode_relative.png, quality.png, samples.csv, summary.json, records.npy.',
)

#: The parameter table of sweep_node.
SWEEP_PARAMS = ParamTable(SWEEP_NODE_NAME, _SPECS, header=_HEADER)


def validate_sweep(values: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Check a (full or partial) parameter set of sweep_node; the values by name.

    ``freqs`` may be a grid string, a number or a list of numbers (it is kept as a
    string); the grid is parsed here so that a bad one fails before any discovery.

    Raises
    ------
    ConfigError
        A value the table refuses, a bad grid, an empty ``target_node`` or
        ``output_dir``, or a non-zero ``start`` with ``between='settle'``.
    """
    given = dict(values or {})
    grid = given.get('freqs', SWEEP_PARAMS['freqs'].default)
    if isinstance(grid, (list, tuple)) or hasattr(grid, 'tolist'):
        grid = ','.join(repr(float(v)) for v in grid)
    elif isinstance(grid, (int, float)) and not isinstance(grid, bool):
        grid = str(grid)
    given['freqs'] = grid
    out = SWEEP_PARAMS.validate(given)
    parse_freq_grid(out['freqs'])
    if not out['target_node'].strip():
        msg = f"target_node must name the node under test, got {out['target_node']!r}"
        raise ConfigError(msg)
    if not out['output_dir'].strip():
        msg = f"output_dir must be a folder path, got {out['output_dir']!r}"
        raise ConfigError(msg)
    if out['between'] == 'settle' and out['start'] != 'zero':
        msg = (f"start={out['start']!r} sets the state at a reset, but between='settle' "
               f'never resets; use start=zero')
        raise ConfigError(msg)
    return out
