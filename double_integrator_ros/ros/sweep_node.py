"""``sweep_node``: the frequency response of a running ``integrator_node``, end to end.

For each frequency of a grid the node publishes ``n_samples`` synthetic ``sensor_msgs/Imu``
messages on ``imu/data`` - a sine of ``amplitude`` along world ``axis``, identity
orientation (``orientation_covariance[0] = 0``: present), specific force = sine + gravity
reaction in the node's ``world_frame`` (read from the node) - records the node's
``integrator/position``, ``integrator/velocity`` and ``integrator/acceleration`` for every
sample, and fits gain and phase with the estimators of the offline sweep
(:mod:`double_integrator_ros.core.analysis.sweep`).  The schedule, the bookkeeping and the fits are
ROS-free (:mod:`double_integrator_ros.core.analysis.sweep_plan`); this module is the rclpy adapter.

Pacing
------
``lockstep`` (default): synthetic stamps ``start + k * sample_period_ns``; at most ``window``
samples are in flight (sent, outputs not all back); the next one goes out when the outputs
of the oldest arrive - as fast as the node can go, independent of wall-clock.  A frequency
with a lost sample is never fitted: it is run again (``retries``) or marked (NaN in the CSV,
counts in ``samples.csv`` / ``summary.json``).
``realtime``: the same stamps, published at the wall-clock rate of the sample period;
latencies, lost and late outputs are counted.

Between frequencies the node is reset through ``integrator/reset`` (``between: reset``),
or the stamps run on and the state carries over (``between: settle``; the ``steady``
estimator then discards ``settle_fraction`` of each record).

Parameters of the node under test (gains, ``method``, ``max_step``, ``world_frame``,
``gravity``, ``initial_*``) are read from it through its parameter services
(``target_node``); with ``start: ideal|periodic|auto`` its ``initial_*`` parameters are set
to the offline sweep's start state before each reset (and restored at the end).

Outputs in ``output_dir``: ``sweep.csv`` (the offline sweep's columns, via
:func:`~double_integrator_ros.csvio.write_sweep_csv`), ``bode.png`` (the offline Bode
plot), ``samples.csv`` (per frequency: attempts, sent, complete, lost, out of order,
duplicates, stray, latency), ``summary.json`` (settings, node parameters, counts, wall
time, message rate); written by :mod:`.sweep_results`.

Split by job: this module is the node (discovery, the state machine, pacing, the services
of the node under test); :mod:`.sweep_target` reads and checks the node under test's
parameters into the plan and the offline lanes; :mod:`.sweep_run` is one attempt at one
frequency (its messages and its record).
"""

from __future__ import annotations

import math
import struct
import sys
import time
from typing import Any

import numpy as np
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.task import Future
from std_srvs.srv import Trigger

from .. import msgcodec
from ..core.analysis.sweep import fit_records
from ..core.analysis.sweep_plan import SampleTracker
from ..core.errors import ConfigError, IntegratorError
from ..settings import SWEEP_PARAMS, validate_sweep
from .parameters import declare_table
from .spin import spin
from .sweep_results import write_sweep_results
from .sweep_run import OUTPUT_TOPICS, Run, run_messages, run_record
from .sweep_target import INITIAL, TARGET_PARAMS, read_target

NODE_NAME = SWEEP_PARAMS.node_name
_STAMP = struct.Struct('<iI')


class SweepNode(Node):
    """Publishes the sweep, records the node under test, fits and writes the results."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        values = declare_table(self, SWEEP_PARAMS)
        self.add_on_set_parameters_callback(self._on_set)
        self.cfg = validate_sweep(values)
        self.finished: Future = Future()
        self.exit_code = 1
        self._encoder = msgcodec.ImuEncoder(str(self.cfg['frame_id']) or 'imu_link')
        self._pub = self.create_publisher(_msg_class('imu'), 'imu/data',
                                          qos_profile_sensor_data)
        depth = max(100, 4 * int(self.cfg['window']))
        out_qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        self._subs = []
        for j, topic in enumerate(OUTPUT_TOPICS):
            mtype = _msg_class('point' if j == 0 else 'vector3')
            self._subs.append(self.create_subscription(
                mtype, topic, lambda buf, j=j: self._on_output(j, buf), out_qos, raw=True))
        self._reset_cli = self.create_client(Trigger, 'integrator/reset')
        self._param_cli = AsyncParameterClient(self, str(self.cfg['target_node']))
        self._t_wait0 = time.monotonic()
        self._phase = 'discover'
        self._run: Run | None = None
        self._freq = 0
        self._block = 0
        self._records: np.ndarray | None = None
        self._valid: np.ndarray | None = None
        self._stats: list[dict[str, Any]] = []
        self._target: dict[str, Any] = {}
        self._t_sweep0 = 0.0
        self._n_sent_total = 0
        self._n_recv_total = 0
        self._rt_timer = None
        self._watchdog = self.create_timer(0.05, self._tick)
        self.get_logger().info(
            f"sweep of {self.cfg['target_node']!r}: freqs {self.cfg['freqs']!r} Hz, "
            f"A={self.cfg['amplitude']!r} m/s^2 on {self.cfg['axis']}, "
            f"dt={self.cfg['sample_period_ns']} ns, {self.cfg['n_samples']} samples, "
            f"{self.cfg['pacing']} (window {self.cfg['window']}), {self.cfg['between']}, "
            f"{self.cfg['estimator']}")

    # --- parameters ------------------------------------------------------------------
    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name in SWEEP_PARAMS:
                return SetParametersResult(
                    successful=False,
                    reason=f'{p.name} is fixed for the run (got {p.value!r}); restart the '
                           f'sweep to change it')
        return SetParametersResult(successful=True)

    # --- state machine ---------------------------------------------------------------
    def _fail(self, text: str, code: int = 1) -> None:
        self.get_logger().error(text)
        self.exit_code = code
        self._phase = 'failed'
        if not self.finished.done():
            self.finished.set_result(code)

    def _foreign(self) -> str:
        """Describe endpoints that would corrupt the sweep, or return ''.

        Another IMU source, or another node publishing the outputs (e.g. a second test on
        the same ROS domain).
        """
        me = (self.get_name(), self.get_namespace())
        bad = []
        pubs = self.get_publishers_info_by_topic(self._pub.topic_name)
        bad += [f'{p.node_namespace.rstrip("/")}/{p.node_name} publishes imu/data'
                for p in pubs if (p.node_name, p.node_namespace) != me]
        for sub in self._subs:
            pubs = self.get_publishers_info_by_topic(sub.topic_name)
            if len(pubs) > 1:
                names = sorted(f'{p.node_namespace.rstrip("/")}/{p.node_name}' for p in pubs)
                bad.append(f'{len(pubs)} publishers on {sub.topic_name}: {", ".join(names)}')
        return '; '.join(bad)

    def _tick(self) -> None:
        """Discovery, and the stall watchdog of the running frequency."""
        now = time.monotonic()
        if self._phase == 'discover':
            ready = (self._pub.get_subscription_count() > 0
                     and all(s.get_publisher_count() > 0 for s in self._subs)
                     and self._reset_cli.service_is_ready()
                     and self._param_cli.services_are_ready())
            foreign = self._foreign() if ready else ''
            if foreign and now - self._t_wait0 > float(self.cfg['wait_for_node']):
                self._fail(f'cannot sweep: {foreign} (one node under test and this sweep '
                           'must be alone on these topics)')
                return
            if ready and not foreign:
                self._phase = 'params'
                self._t_wait0 = now
                fut = self._param_cli.get_parameters(list(TARGET_PARAMS))
                fut.add_done_callback(self._on_target_params)
            elif now - self._t_wait0 > float(self.cfg['wait_for_node']):
                self._fail(f"node under test {self.cfg['target_node']!r} not found within "
                           f"wait_for_node={self.cfg['wait_for_node']!r} s (needs a "
                           'subscriber on imu/data, publishers on ' + ', '.join(OUTPUT_TOPICS)
                           + ', the integrator/reset service and its parameter services)')
            return
        if self._phase == 'params' and now - self._t_wait0 > float(self.cfg['timeout']):
            self._fail(f"{self.cfg['target_node']!r} did not answer get_parameters within "
                       f"timeout={self.cfg['timeout']!r} s")
            return
        run = self._run
        if self._phase == 'running' and run is not None and not run.closed:
            if not run.begun and now - run.t_progress > float(self.cfg['timeout']):
                self._fail(f"{self.cfg['target_node']!r} did not answer integrator/reset or "
                           f"set_parameters within timeout={self.cfg['timeout']!r} s")
            elif now - run.t_progress > float(self.cfg['timeout']):
                self.get_logger().warning(
                    f'{self.plan.freq_hz[run.freq_index]:g} Hz: no progress for '
                    f"{self.cfg['timeout']:g} s, {run.tracker.lost} samples lost "
                    f'({run.tracker.sent}/{run.tracker.n} sent)')
                self._close_run()

    def _on_target_params(self, fut: Future) -> None:
        if self._phase != 'params':
            return                          # a late answer after a failure
        try:
            res = fut.result()
            vals = {n: parameter_value_to_python(v) for n, v in zip(TARGET_PARAMS,
                                                                      res.values, strict=False)}
            self._target = vals
            self._configure(vals)
        except IntegratorError as err:
            self._fail(f'cannot sweep this node: {err}', 2)
            return
        except Exception as err:  # noqa: BLE001 - a failed service call, reported
            self._fail(f"cannot read the parameters of {self.cfg['target_node']!r}: {err!r}")
            return
        self._t_sweep0 = time.monotonic()
        self._phase = 'running'
        self._start_frequency()

    def _configure(self, vals: dict[str, Any]) -> None:
        t = read_target(self.cfg, vals)
        self.params, self.method, self.max_step = t.params, t.method, t.max_step
        self.plan, self.lanes, self.start, self._initial = t.plan, t.lanes, t.start, t.initial
        self._encoder = msgcodec.ImuEncoder(t.frame)
        self._records = np.full((self.plan.n_freqs, self.plan.n_samples, 3), np.nan)
        self._valid = np.zeros(self.plan.n_freqs, dtype=np.bool_)
        self.get_logger().info(t.describe())

    def _start_frequency(self, attempt: int = 0) -> None:
        i = self._freq
        plan = self.plan
        msgs = run_messages(plan, self._encoder, i, self._block)
        n = plan.n_samples
        self._run = Run(freq_index=i, attempt=attempt, block=self._block,
                         tracker=SampleTracker(n, len(OUTPUT_TOPICS), int(self.cfg['window'])
                                               if self.cfg['pacing'] == 'lockstep' else n),
                         msgs=msgs)
        # the stall timeout also covers the reset call; t_start is set when sending starts
        self._run.t_start = self._run.t_progress = time.monotonic()
        self._block += 1
        need_reset = self.cfg['between'] == 'reset' or (i == 0 and attempt == 0)
        if not need_reset:
            self._begin_sending()
            return
        if self.start != 'zero':
            ax = plan.axis_index
            ps = []
            for j, name in enumerate(INITIAL):
                v = list(self._initial[name])
                v[ax] = float(self.lanes.x0[i, j])
                ps.append(Parameter(name, Parameter.Type.DOUBLE_ARRAY, v))
            fut = self._param_cli.set_parameters(ps)
            fut.add_done_callback(self._on_initial_set)
        else:
            self._call_reset()

    def _on_initial_set(self, fut: Future) -> None:
        if self._phase != 'running':
            return                          # a late answer after a failure
        try:
            results = fut.result().results
        except Exception as err:  # noqa: BLE001 - a failed service call, reported
            self._fail(f'setting the initial state of the node under test failed: {err!r}')
            return
        bad = [r.reason for r in results if not r.successful]
        if bad:
            self._fail(f'the node under test refused its initial state: {bad!r}', 2)
            return
        self._call_reset()

    def _call_reset(self) -> None:
        fut = self._reset_cli.call_async(Trigger.Request())
        fut.add_done_callback(self._on_reset)

    def _on_reset(self, fut: Future) -> None:
        if self._phase != 'running':
            return                          # a late answer after a failure
        try:
            resp = fut.result()
        except Exception as err:  # noqa: BLE001 - a failed service call, reported
            self._fail(f'integrator/reset failed: {err!r}')
            return
        if not resp.success:
            self._fail(f'integrator/reset refused: {resp.message!r}')
            return
        self._begin_sending()

    def _begin_sending(self) -> None:
        run = self._run
        if run is None or run.closed or self._phase != 'running':
            return                          # a late answer after a failure
        run.begun = True
        run.t_start = run.t_progress = time.monotonic()
        if self.cfg['pacing'] == 'lockstep':
            self._send_lockstep(run)
        else:
            period = max(self.plan.dt_s, 1e-3)
            self._rt_timer = self.create_timer(period, self._send_realtime)
            self._send_realtime()

    def _send_one(self, run: Run) -> None:
        k = run.tracker.mark_sent(time.monotonic_ns())
        self._pub.publish(run.msgs[k])
        self._n_sent_total += 1

    def _send_lockstep(self, run: Run) -> None:
        while run.tracker.can_send():
            self._send_one(run)

    def _send_realtime(self) -> None:
        run = self._run
        if run is None or run.closed:
            return
        due = min(run.tracker.n,
                  int((time.monotonic() - run.t_start) / self.plan.dt_s) + 1)
        if due - run.tracker.sent > 1:
            run.late_sends += due - run.tracker.sent - 1
        while run.tracker.sent < due:
            self._send_one(run)
        if run.tracker.sent >= run.tracker.n and self._rt_timer is not None:
            self._rt_timer.cancel()
            self.destroy_timer(self._rt_timer)
            self._rt_timer = None

    def _on_output(self, topic: int, buf: bytes) -> None:
        run = self._run
        if run is None:
            return
        if run.closed:
            run.tracker.stray += 1          # an output after its frequency ended
            return
        sec, nsec = _STAMP.unpack_from(buf, 4)
        idx = self.plan.index_of(run.block, sec * 1_000_000_000 + nsec)
        fresh = 0 <= idx < run.tracker.sent and not run.tracker.got[idx, topic]
        completed = run.tracker.receive(topic, idx, time.monotonic_ns())
        if fresh:
            run.bufs[topic].append(buf)
        if completed:
            self._n_recv_total += 1
            run.t_progress = time.monotonic()
            if run.tracker.finished:
                self._close_run()
            elif self.cfg['pacing'] == 'lockstep':
                self._send_lockstep(run)

    # --- end of a frequency / of the sweep -------------------------------------------
    def _close_run(self) -> None:
        run = self._run
        assert run is not None
        run.closed = True
        if self._rt_timer is not None:
            self._rt_timer.cancel()
            self.destroy_timer(self._rt_timer)
            self._rt_timer = None
        i = run.freq_index
        tr = run.tracker
        wall = time.monotonic() - run.t_start
        rec = run_record(self.plan, run)
        foreign = self._foreign()
        if foreign:
            self._fail(f'cannot sweep: {foreign} (one node under test and this sweep must be '
                       'alone on these topics); sweep aborted')
            return
        problems = tr.problems(bool(np.all(np.isfinite(rec))))
        ok = not problems
        stat = {'freq_hz': float(self.plan.freq_hz[i]), 'attempt': run.attempt,
                **tr.summary(), 'late_sends': run.late_sends, 'fitted': ok,
                **tr.timing(wall), 'problems': '; '.join(problems)}
        self._stats.append(stat)
        retry = (not ok and self.cfg['pacing'] == 'lockstep' and self.cfg['between'] == 'reset'
                 and run.attempt < int(self.cfg['retries']))
        self.get_logger().info(
            f'[{i + 1}/{self.plan.n_freqs}] {stat["freq_hz"]:g} Hz: {tr.complete}/{tr.n} '
            f'samples in {wall:.2f} s ({stat["rate_hz"]:.0f}/s), lost {tr.lost}, '
            f'out of order {tr.out_of_order}, duplicates {tr.duplicates}'
            + (f'; retrying ({run.attempt + 1}/{self.cfg["retries"]})' if retry else ''))
        if retry:
            self.get_logger().warning(f'{stat["freq_hz"]:g} Hz: {stat["problems"]}')
            self._start_frequency(run.attempt + 1)
            return
        if ok:
            self._records[i] = rec
            self._valid[i] = True
        else:
            self.get_logger().warning(f'{stat["freq_hz"]:g} Hz not fitted (NaN in sweep.csv):'
                                      f' {stat["problems"]}')
        self._freq += 1
        if self._freq < self.plan.n_freqs:
            self._start_frequency()
        else:
            self._finish()

    def _finish(self) -> None:
        self._phase = 'writing'
        total = time.monotonic() - self._t_sweep0
        if self.start == 'zero':
            self._write_results(total)
            return
        # give the node under test its own initial state back before writing and exiting
        ps = [Parameter(n, Parameter.Type.DOUBLE_ARRAY, self._initial[n]) for n in INITIAL]
        fut = self._param_cli.set_parameters(ps)
        fut.add_done_callback(lambda f: self._on_restored(f, total))

    def _on_restored(self, fut: Future, total: float) -> None:
        try:
            bad = [r.reason for r in fut.result().results if not r.successful]
        except Exception as err:  # noqa: BLE001 - a failed service call, reported
            bad = [repr(err)]
        if bad:
            self.get_logger().warning(f'restoring the initial state of the node under test '
                                      f'failed: {bad!r}')
        self._write_results(total)

    def _write_results(self, total: float) -> None:
        try:
            result = fit_records(self.lanes, self._records, self._valid)
            out = str(self.cfg['output_dir'])
            summary = {
                'settings': self.cfg, 'node_params': self._target, 'start': self.start,
                'dt_s': self.plan.dt_s, 'freq_hz': self.plan.freq_hz.tolist(),
                'fitted': self._valid.tolist(), 'wall_s': total,
                'samples_sent': self._n_sent_total, 'samples_complete': self._n_recv_total,
                'sample_rate_hz': self._n_recv_total / total if total > 0 else math.nan,
                'messages_per_s': (self._n_sent_total + 3 * self._n_recv_total) / total
                if total > 0 else math.nan,
                'lost': int(sum(s['lost'] for s in self._stats)),
                'per_frequency': self._stats}
            write_sweep_results(out, result, self._records, self._stats, summary,
                                bool(self.cfg['plot']))
        except (IntegratorError, OSError) as err:
            self._fail(f'writing the results failed: {err}')
            return
        n_bad = int((~self._valid).sum())
        self.get_logger().info(
            f'sweep done in {total:.1f} s: {self._n_recv_total} samples '
            f'({summary["sample_rate_hz"]:.0f}/s), {n_bad} of {self.plan.n_freqs} '
            f'frequencies not fitted; results in {out!r}')
        self.exit_code = 0
        self._phase = 'done'
        if not self.finished.done():
            self.finished.set_result(0)


def _msg_class(kind: str) -> Any:
    """The rclpy message class of a kind ('imu', 'point', 'vector3')."""
    if kind == 'imu':
        from sensor_msgs.msg import Imu
        return Imu
    if kind == 'point':
        from geometry_msgs.msg import PointStamped
        return PointStamped
    from geometry_msgs.msg import Vector3Stamped
    return Vector3Stamped


def usage() -> str:
    """Help text: the command line and every parameter with its default."""
    return SWEEP_PARAMS.usage([
        'usage: sweep_node [-h | --print-yaml] [--ros-args -p NAME:=VALUE ...]', '',
        __doc__.split('\n\n')[0], '', 'parameters (all read-only):'])


def main(args: list[str] | None = None) -> int:
    """Entry point: ``ros2 run double_integrator_ros sweep_node --ros-args -p ...``."""
    argv = sys.argv if args is None else args
    user = argv[1:argv.index('--ros-args')] if '--ros-args' in argv else argv[1:]
    if '-h' in user or '--help' in user:
        print(usage())
        return 0
    if '--print-yaml' in user:
        print(SWEEP_PARAMS.render_yaml(), end='')
        return 0
    rclpy.init(args=args)
    node = None
    code = 1
    try:
        node = SweepNode()
        spin(node, events=True, until=node.finished)
        code = node.exit_code if node.finished.done() else 130
    except (ConfigError, InvalidParameterTypeException, InvalidParameterValueException) as err:
        rclpy.logging.get_logger(NODE_NAME).error(f'bad parameters: {err}')
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 130
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    raise SystemExit(main())
