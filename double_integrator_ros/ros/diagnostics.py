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


@dataclass(frozen=True)
class AidedWindow:
    """The aided estimate now and what its sources did in one diagnostics period.

    ``refused``: ``(count, source, label)`` of the aiding messages refused in the window;
    ``gated`` / ``late``: reference rows the observer rejected at its innovation gate or
    found older than its history, ``(count, source)``; ``started``: an IMU estimate exists;
    ``aligned``: the heading is known; ``valid``: ``AidedObserver.valid()``;
    ``no_reference_s``: seconds of IMU stamps since a row of a horizontal position source
    was last fused (or since the start); ``position_source``: some configured source
    measures the horizontal position (else the estimate is never valid);
    ``position_sigma_m``: the horizontal position sigma; ``heading_speed_mps``: the speed
    above which the heading aligns to the GNSS course.
    """

    seconds: float
    refused: tuple[tuple[int, str, str], ...] = ()
    gated: tuple[tuple[int, str], ...] = ()
    late: tuple[tuple[int, str], ...] = ()
    started: bool = True
    aligned: bool = True
    valid: bool = True
    no_reference_s: float = 0.0
    position_source: bool = True
    position_sigma_m: float = 0.0
    heading_speed_mps: float = 0.0


def aided_level_and_text(w: AidedWindow) -> tuple[bytes, str]:
    """``DiagnosticStatus`` level and message of the aided estimate for the window ``w``.

    The estimate is published whatever its state; the first WARN that applies says why it
    is not to be trusted yet (not aligned, not valid), then refused messages, then rows the
    observer did not fuse.
    """
    since = f'in the last {w.seconds:.3g} s'
    if not w.started:
        return DiagnosticStatus.WARN, 'no IMU estimate yet'
    if not w.aligned:
        return DiagnosticStatus.WARN, (
            f'not aligned: no heading yet (aligned to the GNSS course once faster than '
            f'heading_speed {w.heading_speed_mps:.3g} m/s)')
    if not w.valid:
        why = (f'no reference for {w.no_reference_s:.3g} s' if w.position_source else
               'no horizontal position reference configured')
        return DiagnosticStatus.WARN, (
            f'aided estimate not valid ({why}, position sigma {w.position_sigma_m:.3g} m)')
    if w.refused:
        n = sum(c for c, _, _ in w.refused)
        what = ', '.join(f'{c} {src} {label}' for c, src, label in w.refused)
        return DiagnosticStatus.WARN, f'{n} aiding messages refused {since}: {what}'
    if w.gated or w.late:
        parts = [f'{c} {src} rejected by the gate' for c, src in w.gated]
        parts += [f'{c} {src} late' for c, src in w.late]
        n = sum(c for c, _ in w.gated) + sum(c for c, _ in w.late)
        return DiagnosticStatus.WARN, f'{n} reference rows not fused {since}: {", ".join(parts)}'
    return DiagnosticStatus.OK, 'aided'
