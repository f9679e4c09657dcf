"""Throttled log lines of integrator_node: one line per class of event per ``log_throttle``.

Bad input arrives at sensor rates; one line per message would flood the log. Each class
(``key``: a rejection status, ``decode``, ``internal``, an aiding source and class, ...) logs
at most once per ``throttle_s``; the lines held back are counted and the next line of that
class says how many.
"""

from __future__ import annotations

import time
from typing import Any


class ThrottledLog:
    """A node's logger with a per-key rate limit (``throttle_s``, seconds, monotonic clock)."""

    def __init__(self, logger: Any, throttle_s: float) -> None:
        self.logger = logger
        self.throttle_s = throttle_s
        self.last: dict[str, float] = {}
        #: lines held back per key since that key's last line
        self.suppressed: dict[str, int] = {}

    def log(self, key: str, text: str, level: str = 'warn') -> None:
        """Log ``text`` at ``level`` ('warn', 'error', 'info') unless ``key`` logged recently."""
        now = time.monotonic()
        last = self.last.get(key)
        if last is not None and now - last < self.throttle_s:
            self.suppressed[key] = self.suppressed.get(key, 0) + 1
            return
        more = self.suppressed.pop(key, 0)
        self.last[key] = now
        if more:
            text += f' ({more} more since the last report)'
        # rclpy binds one severity to each call site: one call per level
        if level == 'error':
            self.logger.error(text)
        elif level == 'info':
            self.logger.info(text)
        else:
            self.logger.warning(text)
