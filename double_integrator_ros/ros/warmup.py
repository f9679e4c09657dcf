"""Compile (or load from numba's cache) the node's kernels before the first message.

A throwaway pipeline runs a few samples, so the JIT does not hold up the first IMU message;
with aiding on, a throwaway aided pipeline also fuses a row of every kind, and throwaway
converters convert one message of every configured source (the node's own converters
never see these: they keep the run's datum and barometer reference).
"""

from __future__ import annotations

from .. import msgcodec
from ..core.aiding.measurements import Kind, Measurements, SourceId
from ..core.aiding.pipeline import AidedPipeline
from ..core.estimation.pipeline import ImuPipeline
from ..settings import IntegratorSettings

_G = 9.80665
_ZERO36 = (0.0,) * 36
#: One message of every source, in the named tuples the converters take.
_SAMPLES = {
    'gnss': msgcodec.NavSatFixMsg(1, 'gnss', 0, 1, 45.0, 7.0, 300.0, (0.0,) * 9, 0),
    'gnss_velocity': msgcodec.TwistCovMsg(1, 'enu', (1.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                          _ZERO36),
    'baro': msgcodec.FluidPressureMsg(1, 'baro', 101325.0, 0.0),
    'odometry': msgcodec.OdometryMsg(1, 'odom', 'base_link', (0.0, 0.0, 0.0),
                                     (0.0, 0.0, 0.0, 1.0), _ZERO36, (1.0, 0.0, 0.0),
                                     (0.0, 0.0, 0.0), _ZERO36),
    'pose': msgcodec.PoseCovMsg(1, 'odom', (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), _ZERO36),
}


def warm_up(cfg: IntegratorSettings) -> None:
    """Run every per-message code path of ``cfg`` once on throwaway objects."""
    ImuPipeline(cfg.pipeline).process_one(1, 0.0, 0.0, _G, 0.0, 0.0, 0.0, 1.0, True, True)
    if not cfg.aiding.enabled:
        return
    conv = cfg.aiding.converters()
    for name in cfg.aiding.topics.enabled:
        getattr(conv, name).convert(_SAMPLES[name])
    aided = AidedPipeline(ImuPipeline(cfg.pipeline), cfg.aiding.config)
    step = 10_000_000
    for k, kind in enumerate((Kind.POSITION, Kind.VELOCITY, Kind.VELOCITY_BODY)):
        aided.add(Measurements.rows([(k + 2) * step], SourceId.ODOMETRY, kind,
                                    [[0.0, 0.0, 0.0]], 1.0))
    for k in range(1, 6):
        aided.process_one(k * step, 0.0, 0.0, _G, 0.0, 0.0, 0.0, 1.0, True, True)
