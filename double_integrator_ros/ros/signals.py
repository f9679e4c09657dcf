"""SIGINT and SIGTERM from the first line of a node's entry point to its end (stdlib only).

rclpy installs its handlers in ``rclpy.init``, after 1.5-2 s of imports, and on a signal
it shuts the context down under whatever runs: a SIGTERM before it killed the node
(status -15), one during the node's construction or numba warm-up broke the construction
(a traceback).  :class:`StopSignals` is installed first instead (``rclpy.init`` is told to
install nothing) and works in two phases:

* **armed** (start-up: imports, ``rclpy.init``, construction, warm-up): the first signal
  raises :class:`StopRequested` at once, wherever the main thread is, so a 20 s numba
  compile does not outlast a supervisor's patience; it is raised once only;
* **disarmed** (spinning and cleaning up): a signal is only remembered
  (:attr:`StopSignals.requested`); the spin loop looks at it between executor slices.

A signal that arrives while the interpreter itself starts, before the entry point's first
line, meets the kernel's default action; nothing in Python can catch that one.
"""

from __future__ import annotations

import signal
from types import FrameType

#: The signals that stop a node.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequested(BaseException):
    """A stop signal during start-up (a BaseException: ``except Exception`` lets it pass)."""


class StopSignals:
    """The installed handler of :data:`STOP_SIGNALS` and the signal it received."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._armed = True

    @classmethod
    def install(cls) -> StopSignals:
        """Handle SIGINT and SIGTERM from now on (main thread only); armed."""
        stop = cls()
        for s in STOP_SIGNALS:
            signal.signal(s, stop._on_signal)
        return stop

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        if self.signum is None:
            self.signum = signum
        if self._armed:
            self._armed = False          # once: the cleanup after it is not interrupted
            raise StopRequested(signal.Signals(signum).name)

    def disarm(self) -> None:
        """From now on a signal is only remembered (the spin loop and the cleanup)."""
        self._armed = False

    @property
    def requested(self) -> bool:
        """A stop signal has arrived."""
        return self.signum is not None
