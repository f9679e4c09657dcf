"""The nodes' console entry points: the stop signals are handled before anything else.

``integrator_node`` imports rclpy, numpy, scipy and numba (1.5-2 s) before its ``main()``
could run; this module imports only :mod:`.signals` (the standard library), so a SIGTERM
during those imports already ends the node with exit status 0.
"""

from __future__ import annotations

from .signals import StopRequested, StopSignals


def integrator_node(args: list[str] | None = None) -> int:
    """``ros2 run double_integrator_ros integrator_node``: :func:`.integrator_node.main`."""
    stop = StopSignals.install()
    try:
        from .integrator_node import main
    except StopRequested:
        return 0
    return main(args, stop=stop)
