"""Level and text of the integrator node's ``/diagnostics`` status, from one period's counts.

The level and the text follow the window since the previous status (one
``diagnostics_period``), so they recover as soon as the input is clean again; the node's
key/values keep the totals since start.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticStatus

from ..core.estimation.pipeline import SampleStatus

#: Short names of the rejection classes in the diagnostics text.
LABELS = {
    SampleStatus.REJECT_STAMP: 'bad stamp',
    SampleStatus.REJECT_NONFINITE: 'non-finite',
    SampleStatus.REJECT_FRAME: 'wrong frame',
    SampleStatus.REJECT_ABSURD: 'absurd acceleration',
    SampleStatus.REJECT_BAD_ORIENTATION: 'bad quaternion',
    SampleStatus.REJECT_NO_ORIENTATION: 'no orientation (orientation_source=message)',
    SampleStatus.REJECT_DUPLICATE: 'duplicate stamp',
    SampleStatus.REJECT_OUT_OF_ORDER: 'out of order',
    SampleStatus.REJECT_ORIENTATION_CHANGED: 'orientation changed',
}


@dataclass(frozen=True)
class Window:
    """What happened in one diagnostics period.

    ``counts`` is the difference of two :meth:`ImuPipeline.counters` snapshots; the other
    counts are the node's own (messages decoded, undecodable, internal errors, message-lost
    events of the subscription); ``bias_refusal`` the pipeline's last refused bias estimate
    (:attr:`ImuPipeline.last_bias_refusal`, reason, value and bound).
    """

    seconds: float
    received: int
    counts: Mapping[str, int]
    undecodable: int = 0
    internal: int = 0
    lost: int = 0
    bias_refusal: str | None = None

    @property
    def rejected(self) -> int:
        """Messages rejected in the window, undecodable ones included."""
        return sum(n for n, _ in self.classes())

    def classes(self) -> list[tuple[int, str]]:
        """``(count, label)`` of every rejection class seen in the window."""
        out = [(self.undecodable, 'undecodable')] if self.undecodable else []
        out += [(n, LABELS[s]) for s in SampleStatus if s >= 10
                if (n := self.counts[s.name.lower()])]
        return out


def level_and_text(w: Window) -> tuple[bytes, str]:
    """``DiagnosticStatus`` level and message for the window ``w``."""
    classes = ', '.join(f'{n} {label}' for n, label in w.classes())
    since = f'in the last {w.seconds:.3g} s'
    level, text = DiagnosticStatus.OK, 'integrating'
    if w.received + w.undecodable == 0:
        level, text = DiagnosticStatus.WARN, 'no IMU messages'
    elif w.counts['accepted'] == 0:
        level, text = DiagnosticStatus.ERROR, f'every IMU message rejected {since}: {classes}'
    elif w.rejected:
        level, text = DiagnosticStatus.WARN, f'{w.rejected} messages rejected {since}: {classes}'
    if w.internal:
        level, text = DiagnosticStatus.ERROR, f'{w.internal} internal errors {since} (see the log)'
    restarts = w.counts['gap_restarts'] + w.counts['time_jump_restarts']
    if restarts and level == DiagnosticStatus.OK:
        level, text = DiagnosticStatus.WARN, f'{restarts} automatic restarts {since}'
    if w.lost and level == DiagnosticStatus.OK:
        level, text = DiagnosticStatus.WARN, f'{w.lost} messages lost in the middleware {since}'
    refused = w.counts['bias_refused']
    if refused and level == DiagnosticStatus.OK:
        level, text = DiagnosticStatus.WARN, (
            f'{refused} bias estimates refused {since}, the previous one stays in use: '
            f'{w.bias_refusal}')
    return level, text
