"""``integrator_node``: IMU in, velocity and position out (rclpy; the maths is in the core).

Interfaces (relative names, remappable)

* subscribes ``imu/data`` (``sensor_msgs/Imu``, ``qos_profile_sensor_data`` with the depth
  ``imu_queue_depth``);
* publishes, stamped with the IMU message's stamp, frame ``odom_frame`` (reliable, depth 10):
  ``integrator/odometry`` (``nav_msgs/Odometry``), ``integrator/velocity``
  (``geometry_msgs/Vector3Stamped``, x2), ``integrator/position``
  (``geometry_msgs/PointStamped``, x1), ``integrator/acceleration``
  (``geometry_msgs/Vector3Stamped``, x3, gravity removed);
* publishes ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``) every
  ``diagnostics_period``;
* serves ``integrator/reset`` (``std_srvs/Trigger``; queues of depth ``reset_queue_depth``)
  and the parameter services (queues of depth ``parameter_queue_depth``);
* aided navigation, when some aiding topic is set (``gnss_topic``, ``gnss_velocity_topic``,
  ``baro_topic``, ``odometry_topic``, ``pose_topic``; all '' by default: the node is then
  exactly the IMU-only node): subscribes each (``qos_profile_sensor_data``), runs
  :class:`~double_integrator_ros.core.aiding.pipeline.AidedPipeline` instead of the
  ``ImuPipeline`` alone, publishes the aided observer's estimate on the same four topics
  and a second status, "aided navigation", on ``/diagnostics`` (docs/node.md).

Each callback does message -> :class:`~double_integrator_ros.core.estimation.pipeline.ImuPipeline`
call -> messages; the replay tool calls the same pipeline with the same parameter table,
so both give the same numbers for the same messages.

Fast path (``fast_path``, default true): raw subscription decoded by
:func:`double_integrator_ros.msgcodec.decode_imu`, outputs encoded by the msgcodec
template encoders and published as serialized bytes, ``EventsExecutor``. With
``fast_path:=false``: the same raw subscription deserialised by rclpy
(``rclpy.serialization.deserialize_message``), message objects and the default
single-threaded executor. Both paths count an undecodable message the same way.

The node is split by job: this module wires the parameters, subscriptions, publishers,
the reset service and the diagnostics; :mod:`.imu_input` holds the IMU callbacks of both
paths, :mod:`.aiding_input` the reference subscriptions, :mod:`.outputs` the publishers and
the encoding, :mod:`.aiding_status` the aided diagnostics, :mod:`.warmup` the JIT warm-up,
:mod:`.logs` the throttled log.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, qos_profile_services_default
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger

from .. import jit_cache
from ..core.aiding.pipeline import AidedPipeline
from ..core.errors import ConfigError
from ..core.estimation.pipeline import ImuPipeline, SampleStatus
from ..settings import INTEGRATOR_PARAMS, NODE_NAME, IntegratorSettings, validate
from .aiding_input import AidingInput
from .aiding_status import AidedStatus
from .diagnostics import Window, level_and_text
from .imu_input import ImuInput
from .logs import ThrottledLog
from .outputs import OUTPUT_QOS, Outputs
from .parameters import current_values, declare_table, start_parameter_services
from .signals import StopRequested, StopSignals
from .spin import spin
from .warmup import warm_up


class IntegratorNode(Node):
    """The live node: one :class:`ImuPipeline` (and :class:`AidedPipeline`), thin adapters."""

    def __init__(self, **kwargs: Any) -> None:
        # parameter services with queues of parameter_queue_depth (rclpy's are 1000 deep)
        super().__init__(NODE_NAME, start_parameter_services=False, **kwargs)
        if not jit_cache.is_warm('node'):       # say what a silent 20 s would be, first
            self.get_logger().info(jit_cache.cold_start_note())
        values = declare_table(self, INTEGRATOR_PARAMS)
        self._cfg: IntegratorSettings = validate(values)  # ConfigError: bad --ros-args values
        start_parameter_services(self, self._cfg.parameter_queue_depth)
        cfg = self._cfg
        self._pipeline = ImuPipeline(cfg.pipeline)
        #: aided navigation (some aiding topic set): the pipeline feeds the observer
        self._aided = (AidedPipeline(self._pipeline, cfg.aiding.config)
                       if cfg.aiding.enabled else None)
        # compile (or load from numba's cache) the per-sample kernels now, on throwaway
        # objects, so that the first messages are not held up by the JIT
        warm_up(cfg)
        jit_cache.mark_warm('node')
        self._pending: IntegratorSettings | None = None
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._post_set_parameters)
        self.fast_path: bool = cfg.fast_path
        self._log = ThrottledLog(self.get_logger(), cfg.log_throttle_s)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)   # runs with use_sim_time too
        self._out = Outputs(self, cfg, self._pipeline, self._steady, self._aided)
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', OUTPUT_QOS)
        self._aiding: AidingInput | None = None
        if self._aided is None:
            self._imu = ImuInput(cfg, self._pipeline, self._pipeline.process_one,
                                 self._out.publish, self._log)
        else:
            self._aiding = AidingInput(cfg, self._aided, self._log,
                                       lambda what: self._imu.internal_error(what))
            self._imu = ImuInput(cfg, self._pipeline, self._aiding.process_one,
                                 self._out.publish_aided, self._log)
            self._aiding.subscribe(self)
            self._aided_status = AidedStatus(self._aided, self._aiding, cfg)
        self._sub = self._imu.subscribe(self)
        # Requests beyond the depth of the service's queues are dropped by the middleware
        # (KEEP_LAST): a burst of more than reset_queue_depth calls loses the excess.
        reset_qos = QoSProfile(history=qos_profile_services_default.history,
                               depth=cfg.reset_queue_depth,
                               reliability=qos_profile_services_default.reliability,
                               durability=qos_profile_services_default.durability)
        self._srv = self.create_service(Trigger, 'integrator/reset', self._on_reset,
                                        qos_profile=reset_qos)

        # diagnostics bookkeeping
        self._totals_at_period = (0, 0, 0)    # decode errors, internal errors, lost
        self._period_start = time.monotonic()
        self._counts_at_period = self._pipeline.counters()
        self._diag_timer = self.create_timer(cfg.diagnostics_period_s, self._on_diag,
                                             clock=self._steady)
        pc = cfg.pipeline
        aiding = ''
        if self._aided is not None:
            topics = cfg.aiding.topics.as_dict()
            aiding = ', aided by ' + ', '.join(f'{s} ({topics[s]})'
                                               for s in cfg.aiding.topics.enabled)
        self.get_logger().info(
            f'integrating imu/data ({"raw + msgcodec" if self.fast_path else "deserialised"}),'
            f' world_frame={pc.world_frame}, epsilon={pc.params.epsilon}, '
            f'alpha3={pc.params.alpha3}, method={pc.method}{aiding}')

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params: Sequence[Parameter]) -> SetParametersResult:
        """Validate a change of table parameters as a whole (combinations included)."""
        changes = {p.name: (list(p.value) if isinstance(p.value, (list, tuple)) or
                            type(p.value).__name__ == 'array' else p.value)
                   for p in params if p.name in INTEGRATOR_PARAMS}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            cfg = validate(changes, base=current_values(self, INTEGRATOR_PARAMS))
        except ConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
        old, new = self._cfg.pipeline.params, cfg.pipeline.params
        if self._aided is not None and (old.epsilon, old.k3) != (new.epsilon, new.k3):
            # AidedObserver takes its x3 lag eps^4 / k3 at construction (core API)
            return SetParametersResult(successful=False, reason=(
                'epsilon and k3 set the aided observer\'s x3 lag (epsilon^4 / k3) and are '
                'fixed while an aiding topic is set (restart the node to change them), got '
                f'epsilon={new.epsilon!r}, k3={new.k3!r}'))
        self._pending = cfg
        return SetParametersResult(successful=True)

    def _post_set_parameters(self, params: Sequence[Parameter]) -> None:
        cfg, self._pending = self._pending, None
        if cfg is None:
            return
        restarted = self._pipeline.configure(cfg.pipeline)
        old, self._cfg = self._cfg, cfg
        self._out.configure(cfg)
        self._imu.configure(cfg)
        if self._aiding is not None:
            self._aiding.configure(cfg)
        self._log.throttle_s = cfg.log_throttle_s
        if old.diagnostics_period_s != cfg.diagnostics_period_s:
            self._diag_timer.cancel()
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(cfg.diagnostics_period_s, self._on_diag,
                                                 clock=self._steady)
        names = ', '.join(f'{p.name}={p.value!r}' for p in params)
        self.get_logger().info(f'parameters set: {names}'
                               + ('; estimate restarted' if restarted else '; state kept'))

    # ------------------------------------------------------------------ reset service
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        if self._aided is None:
            self._pipeline.reset()
        else:   # the IMU pipeline, the observer, the heading, the queued rows; the
            self._aided.reset()     # converters anew (datum and barometer reference)
            self._aiding.reset()    # type: ignore[union-attr]
        self._imu.last_rx_stamp = 0
        self._log.log('reset', 'reset requested (integrator/reset): estimate restarted',
                      'info')
        response.success = True
        response.message = ('estimate restarted: the next accepted sample starts from the '
                            'initial state')
        return response

    # ------------------------------------------------------------------ diagnostics
    def diagnostic_status(self) -> DiagnosticStatus:
        """The node's ``DiagnosticStatus``; level and text follow the period since the last call.

        Rejections, undecodable and lost messages, internal errors and restarts count in the
        window since the previous status (one ``diagnostics_period``); the values keep the
        totals since start.
        """
        now = time.monotonic()
        elapsed = max(now - self._period_start, 1e-9)
        pipe = self._pipeline
        imu = self._imu
        counts = pipe.counters()
        delta = {k: v - self._counts_at_period.get(k, 0) for k, v in counts.items()}
        totals = (imu.decode_errors, imu.internal_errors, imu.lost)
        undecodable, internal, lost = (
            max(a - b, 0) for a, b in zip(totals, self._totals_at_period, strict=True))
        received, max_gap_ns = imu.take_period()
        window = Window(elapsed, received, delta, undecodable, internal, lost,
                        pipe.last_bias_refusal)
        level, text = level_and_text(window)
        rate = received / elapsed
        cfg = self._cfg.pipeline
        values: list[tuple[str, str]] = [
            ('input rate [Hz]', f'{rate:.3f}'),
            ('messages received', str(imu.received)),
            ('messages published', str(self._out.published)),
            ('undecodable messages', str(imu.decode_errors)),
            ('messages lost (middleware)', str(imu.lost)),
            ('rejected in period', str(window.rejected)),
            ('internal errors', str(imu.internal_errors)),
            ('max stamp gap in period [s]', f'{max_gap_ns * 1e-9:.6f}'),
            ('mode', pipe.mode),
            ('integrating', str(pipe.integrating)),
            ('world_frame', cfg.world_frame),
        ]
        values += [(f'rejected: {s.name.lower()[7:]}', str(counts[s.name.lower()]))
                   for s in SampleStatus if s.is_reject]
        values += [(k.replace('_', ' '), str(counts[k])) for k in (
            'gap_restarts', 'time_jump_restarts', 'nonfinite_restarts', 'external_resets',
            'zero_velocity_updates', 'bias_accepted', 'bias_refused', 'bias_refused_large',
            'bias_refused_noisy')]
        x = pipe.state
        if self._aided is None:     # aided: the published estimate is the aided status's
            for i, axis in enumerate('xyz'):
                values.append((f'position {axis} [m]', f'{x[i, 0]:.6g}'))
                values.append((f'velocity {axis} [m/s]', f'{x[i, 1]:.6g}'))
        b = pipe.bias_estimate
        values += [('stillness', ('still' if pipe.still else 'moving') if cfg.stillness
                    else 'off'),
                   ('bias estimate (sensor frame) [m/s^2]',
                    'none' if b is None else ', '.join(f'{v:.5g}' for v in b)),
                   ('bias status', pipe.bias_status),
                   ('last bias refusal', pipe.last_bias_refusal or 'none')]
        if self._aided is None:
            values += [('position sigma [m]', f'{pipe.position_variance ** 0.5:.4g}'),
                       ('velocity sigma [m/s]', f'{pipe.velocity_variance ** 0.5:.4g}')]
        self._period_start = now
        self._counts_at_period = counts
        self._totals_at_period = totals
        return DiagnosticStatus(level=level, name=f'{self.get_name()}: IMU integrator',
                                message=text, hardware_id=cfg.imu_frame or 'imu',
                                values=[KeyValue(key=k, value=v) for k, v in values])

    def _on_diag(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.diagnostic_status()]
        if self._aided is not None:
            msg.status.append(self.aided_diagnostic_status())
        self._pub_diag.publish(msg)

    def aided_diagnostic_status(self) -> DiagnosticStatus:
        """The aided estimate's ``DiagnosticStatus`` (aiding on; :mod:`.aiding_status`)."""
        return self._aided_status.status(self.get_name(), self._cfg)


def usage() -> str:
    """Help text: interfaces and every parameter with unit, range and default."""
    return INTEGRATOR_PARAMS.usage([
        'usage: integrator_node [-h] [--ros-args -p NAME:=VALUE ... '
        '--params-file FILE -r imu/data:=TOPIC]', '',
        'IMU in (imu/data, sensor_msgs/Imu), velocity and position out:',
        '  integrator/odometry (nav_msgs/Odometry), integrator/velocity, '
        'integrator/acceleration', '  (geometry_msgs/Vector3Stamped), integrator/position '
        '(geometry_msgs/PointStamped),', '  /diagnostics; service integrator/reset '
        '(std_srvs/Trigger).', '', 'parameters:'])


def main(args: list[str] | None = None, stop: StopSignals | None = None) -> int:
    """Run the node (Jazzy idiom); SIGINT or SIGTERM at any moment ends it with status 0.

    ``stop``: the handler the console entry point (:mod:`.entry`) installed before the
    imports; without one it is installed here, first.  rclpy installs none of its own.
    """
    stop = StopSignals.install() if stop is None else stop
    node: IntegratorNode | None = None
    code = 0
    try:
        try:
            argv = sys.argv if args is None else args
            user = argv[1:argv.index('--ros-args')] if '--ros-args' in argv else argv[1:]
            if '-h' in user or '--help' in user:
                print(usage())
                return 0
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
            node = IntegratorNode()
            spin(node, events=node.fast_path, stop=stop)
        finally:
            stop.disarm()       # the cleanup is not interrupted: a signal is remembered
    except (StopRequested, KeyboardInterrupt, ExternalShutdownException):
        pass
    except ConfigError as err:
        print(f'integrator_node: invalid parameters: {err}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
