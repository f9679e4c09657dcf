"""The node under test as a sweep needs it: its parameters read and checked, the plan.

:func:`read_target` takes the parameters the sweep node read from ``target_node``
(:data:`TARGET_PARAMS`) and the sweep's settings and returns the :class:`Target`: the
integrator's parameters, method and step, the sample schedule (:class:`SweepPlan`), the
offline sweep's lanes (start state, settling and fit of every frequency) and the frame id
of the synthetic IMU messages; a node the sweep cannot measure is refused with a
:class:`~double_integrator_ros.core.errors.ConfigError` naming the parameter and value.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..core.analysis.sweep_plan import SweepPlan
from ..core.errors import ConfigError
from ..core.params import IntegratorParams, check_max_step, check_method

__all__ = ['INITIAL', 'TARGET_PARAMS', 'Target', 'read_target']

#: Parameters read from the node under test.
TARGET_PARAMS: tuple[str, ...] = ('epsilon', 'k1', 'k2', 'k3', 'alpha3', 'method', 'max_step',
                                  'world_frame', 'gravity', 'orientation_source',
                                  'stillness', 'max_gap',
                                  'initial_position', 'initial_velocity',
                                  'initial_acceleration', 'imu_frame')
#: The node's initial-state parameters (set per frequency for start ideal/periodic/auto).
INITIAL = ('initial_position', 'initial_velocity', 'initial_acceleration')


@dataclass(frozen=True)
class Target:
    """The node under test: what the sweep sends it and fits its outputs against."""

    params: IntegratorParams
    method: str
    max_step: float
    plan: SweepPlan
    lanes: Any                        #: SweepPlan.lanes(...): the offline sweep's lanes
    start: str                        #: the start state actually used (zero, ideal, ...)
    initial: dict[str, list[float]]   #: the node's own initial_* (restored at the end)
    frame: str                        #: header.frame_id of the synthetic IMU messages

    def describe(self) -> str:
        """One log line: the node's integrator, the world frame, the start and the step."""
        plan = self.plan
        return (f'node under test: {self.params!r}, method={self.method}, '
                f'max_step={self.max_step!r} s, world_frame={plan.world_frame}, '
                f'gravity={plan.gravity_mps2!r}; start={self.start}, dt={plan.dt_s!r} s')


def read_target(cfg: Mapping[str, Any], vals: Mapping[str, Any]) -> Target:
    """The :class:`Target` of the sweep settings ``cfg`` and the node's parameters ``vals``.

    Raises
    ------
    ConfigError
        A missing parameter, stillness on, an estimated orientation, a sample period not
        shorter than the node's ``max_gap``, a frame the node refuses, or ``start=zero`` with
        a non-zero initial state on the swept axis.
    """
    missing = [n for n in TARGET_PARAMS if vals.get(n) is None]
    if missing:
        msg = f"node {cfg['target_node']!r} lacks parameters {missing!r}"
        raise ConfigError(msg)
    params = IntegratorParams(epsilon=vals['epsilon'], k1=vals['k1'], k2=vals['k2'],
                              k3=vals['k3'], alpha3=vals['alpha3'])
    method = str(vals['method'])
    check_method(method, params)
    max_step = check_max_step(vals['max_step'])
    if vals['stillness']:
        msg = ('the node under test has stillness=True: its zero-velocity updates would '
               'corrupt the measured response (a sine without rotation can look still); '
               'start it with stillness:=false')
        raise ConfigError(msg)
    if vals['orientation_source'] == 'estimate':
        msg = ("the node under test has orientation_source='estimate'; the sweep sends an "
               'identity orientation and no angular rate, and needs message or auto')
        raise ConfigError(msg)
    plan = SweepPlan(cfg['freqs'], cfg['amplitude'], int(cfg['sample_period_ns']),
                     int(cfg['n_samples']), axis=cfg['axis'],
                     world_frame=str(vals['world_frame']), gravity_mps2=float(vals['gravity']),
                     between=cfg['between'])
    if plan.dt_s >= float(vals['max_gap']):
        msg = (f"sample_period_ns={cfg['sample_period_ns']} is not shorter than the "
               f"node's max_gap={vals['max_gap']!r} s: it would restart on every sample")
        raise ConfigError(msg)
    frame = str(cfg['frame_id']) or str(vals['imu_frame']) or 'imu_link'
    if vals['imu_frame'] and frame != vals['imu_frame']:
        msg = (f"frame_id={frame!r} but the node under test accepts only "
               f"imu_frame={vals['imu_frame']!r}")
        raise ConfigError(msg)
    start = cfg['start']
    sf = float(cfg['settle_fraction'])
    # the offline sweep's lanes: start state, settling and fit of every frequency
    lanes = plan.lanes(params, method=method, max_step=max_step, estimator=cfg['estimator'],
                       harmonics=int(cfg['harmonics']),
                       start=None if start == 'auto' else start,
                       settle_fraction=None if sf < 0.0 else sf)
    used = lanes.start[0]
    ax = plan.axis_index
    initial = {n: [float(v) for v in vals[n]] for n in INITIAL}
    if used == 'zero':
        node_x0 = [initial[n][ax] for n in INITIAL]
        if any(v != 0.0 for v in node_x0):
            msg = (f"start=zero, but the node's initial state on axis {plan.axis} is "
                   f'{node_x0!r}; set its initial_* parameters to 0 or use another start')
            raise ConfigError(msg)
    return Target(params, method, max_step, plan, lanes, used, initial, frame)
