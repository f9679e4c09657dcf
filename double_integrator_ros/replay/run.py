"""The replay's pipeline run: every IMU sample through the live node's ImuPipeline."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..core.errors import InputError
from ..core.estimation.pipeline import ImuPipeline, PipelineOutput
from ..msgcodec import ImuBatch
from .progress import progress_bar

if TYPE_CHECKING:
    from ..settings import IntegratorSettings
    from .aiding import AidedRun, References

#: Samples per ImuPipeline.process call (the result does not depend on it).
CHUNK = 65536


@dataclass(frozen=True)
class ReplayRun:
    """The pipeline's per-sample output over the whole bag."""

    output: PipelineOutput       #: concatenated over the chunks
    counters: dict[str, int]     #: :meth:`ImuPipeline.counters` at the end
    config: IntegratorSettings   #: the node parameters (``.pipeline`` drives the pipeline)
    #: :attr:`ImuPipeline.last_bias_refusal` at the end (None: no bias estimate refused)
    bias_refusal: str | None = None
    #: the aided stage (None without references): ``output`` is then its published state
    aided: AidedRun | None = None


def run_pipeline(imu: ImuBatch, config: IntegratorSettings, progress: bool = False,
                 references: References | None = None, outages: str | None = None
                 ) -> ReplayRun:
    """Feed every IMU sample through :class:`ImuPipeline` (chunked; chunk-invariant).

    With ``references``, the live node's aided pipeline runs instead (one call,
    :func:`.aiding.run_aided`), the rows inside the ``outages`` windows dropped.
    """
    pc = config.pipeline
    n = len(imu)
    fok = imu.frame_ok(pc.imu_frame)     # the node's frame rule, message by message
    if references is not None:
        from .aiding import run_aided

        ar = run_aided(imu, config, references, fok, outages)
        return ReplayRun(ar.output, ar.pipeline_counters, config, None, ar)
    pipe = ImuPipeline(pc)
    parts = []
    bar = progress_bar(n, 'integrate', progress)
    for s in range(0, n, CHUNK):
        e = min(n, s + CHUNK)
        parts.append(pipe.process(imu.stamp_ns[s:e], imu.linear_acceleration_mps2[s:e],
                                  imu.orientation_xyzw[s:e], imu.has_orientation[s:e],
                                  fok[s:e],
                                  imu.angular_velocity_rad_s[s:e]))
        bar.update(e - s)
    bar.close()
    out = PipelineOutput.concatenate(parts)
    return ReplayRun(out, pipe.counters(), config, pipe.last_bias_refusal)


def require_estimates(run: ReplayRun, imu_topic: str) -> int:
    """The number of samples with an estimate; :class:`InputError` (with a hint) if none."""
    n_est = int(np.count_nonzero(run.output.has_estimate))
    if n_est == 0:
        worst = max(((k, v) for k, v in run.counters.items()
                     if k.startswith('reject') and v), key=lambda kv: kv[1], default=None)
        why = f'; most rejected as {worst[0]} ({worst[1]})' if worst else ''
        hint = (" (the IMU has no orientation: use --param orientation_source=auto to "
                "estimate it)" if worst and worst[0] == 'reject_no_orientation' else '')
        msg = f'no IMU sample of {imu_topic!r} gave an estimate{why}{hint}'
        raise InputError(msg)
    return n_est
