"""Progress bars of the long replay stages (tqdm on stderr, only for large bags)."""

from __future__ import annotations

import sys
from typing import Any

#: Bags with fewer messages get no progress bar (they take about a second).
PROGRESS_MIN_MESSAGES = 200_000


class NoBar:
    """A progress bar that shows nothing (counts what it is told)."""

    n = 0

    def update(self, n: int) -> None:
        """Count ``n`` more items."""
        self.n += n

    def close(self) -> None:
        """Nothing to close."""


def progress_bar(total: int, desc: str, enabled: bool) -> Any:
    """A tqdm bar of ``total`` messages, or a :class:`NoBar` when off or the bag is small."""
    if not enabled or total < PROGRESS_MIN_MESSAGES:
        return NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit='msg', unit_scale=True, file=sys.stderr)
