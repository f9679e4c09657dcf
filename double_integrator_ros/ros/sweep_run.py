"""One attempt at one frequency of a sweep: its messages, its bookkeeping, its record.

The sweep node sends a frequency's ``n_samples`` synthetic Imu messages (:func:`run_messages`:
identity orientation, the plan's specific force) and collects the node under test's three
outputs per sample; :func:`run_record` turns the collected CDR buffers into the
``(n_samples, 3)`` record of x1, x2, x3 on the swept axis that the offline fit takes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import msgcodec
from ..core.analysis.sweep_plan import SampleTracker, SweepPlan

__all__ = ['OUTPUT_TOPICS', 'Run', 'run_messages', 'run_record']

#: Output topics, in the order of the state columns x1, x2, x3.
OUTPUT_TOPICS: tuple[str, ...] = ('integrator/position', 'integrator/velocity',
                                  'integrator/acceleration')


@dataclass
class Run:
    """One attempt at one frequency."""

    freq_index: int
    attempt: int
    block: int
    tracker: SampleTracker
    msgs: list[bytes]
    bufs: tuple[list[bytes], ...] = field(default_factory=lambda: ([], [], []))
    t_start: float = 0.0
    t_progress: float = 0.0
    late_sends: int = 0
    begun: bool = False
    closed: bool = False


def run_messages(plan: SweepPlan, encoder: msgcodec.ImuEncoder, freq_index: int,
                 block: int) -> list[bytes]:
    """The CDR Imu messages of frequency ``freq_index`` in stamp block ``block``."""
    n = plan.n_samples
    return encoder.encode_many(  # type: ignore[return-value]
        plan.stamps_ns(block), np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)), np.zeros(9),
        np.zeros((n, 3)), np.zeros(9), plan.specific_force(freq_index), np.zeros(9))


def run_record(plan: SweepPlan, run: Run) -> np.ndarray:
    """``(n_samples, 3)``: x1, x2, x3 on the swept axis per sample (NaN where none came)."""
    rec = np.full((plan.n_samples, 3), np.nan)
    ax = plan.axis_index
    for j, bufs in enumerate(run.bufs):
        if not bufs:
            continue
        if j == 0:
            b = msgcodec.decode_point_stamped_many(bufs)
            stamps, vals = b.stamp_ns, b.position_m
        else:
            v = msgcodec.decode_vector3_stamped_many(bufs)
            stamps, vals = v.stamp_ns, v.xyz
        idx = (np.asarray(stamps, dtype=np.int64) - plan.start_ns(run.block)) // plan.dt_ns
        rec[idx, j] = vals[:, ax]
    return rec
