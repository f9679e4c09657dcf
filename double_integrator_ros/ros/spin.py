"""The one executor and spin loop of the package's nodes.

rclpy 7.1.6's ``EventsExecutor`` never returns from a blocking ``spin()`` on SIGINT or
SIGTERM (the signal is not delivered to Python and the context shutdown does not wake it:
checked with a bare node), so every node is spun in slices bounded by :data:`SLICE_S`,
between which Python sees the signal and the loop sees a finished future.  With a
:class:`~.signals.StopSignals` (``stop``) the loop also ends once it has remembered a
signal; the nodes then tell ``rclpy.init`` to install no handlers of its own.
"""

from __future__ import annotations

from typing import Any

from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

from .signals import StopSignals

#: Longest time (s) one executor call may block before the loop looks again.
SLICE_S = 0.25


def make_executor(context: Context, events: bool) -> Any:
    """The ``EventsExecutor`` (``events``, where rclpy has it) or the default executor."""
    if events:
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:     # older rclpy: the plain executor
            pass
        else:
            return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def spin(node: Node, *, events: bool, until: Future | None = None,
         stop: StopSignals | None = None) -> None:
    """Spin ``node`` until its context shuts down or ``until`` (if given) is done.

    Parameters
    ----------
    node
        The node; its context decides when to stop.
    events
        Use the ``EventsExecutor`` (the fast path) instead of the default executor.
    until
        A future that ends the spin when done (e.g. a node's "finished" result).
    stop
        The node's stop signals: disarmed here (a signal is remembered, not raised, while
        the executor runs callbacks) and looked at between slices.
    """
    if stop is not None:
        stop.disarm()
    executor = make_executor(node.context, events)
    executor.add_node(node)
    try:
        while node.context.ok() and not (until is not None and until.done()) and not (
                stop is not None and stop.requested):
            if until is None:
                executor.spin_once(timeout_sec=SLICE_S)
            else:
                executor.spin_until_future_complete(until, timeout_sec=SLICE_S)
    finally:
        executor.remove_node(node)
        executor.shutdown()
