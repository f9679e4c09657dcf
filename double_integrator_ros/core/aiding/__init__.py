"""Aided navigation: the integrator's leak terms pulled towards references (ROS-free).

* :mod:`.measurements` - the typed rows every source becomes (:class:`Measurements`);
* :mod:`.sources` - GNSS fix / velocity, barometer, odometry, pose -> rows (their
  parameters in :mod:`.source_params`, the WGS-84 tangent plane and the standard
  atmosphere in :mod:`.geodesy`);
* :mod:`.config` - :class:`AidingConfig`, the observer's settings;
* :mod:`.gains` - the paper's k's from a crossover time constant;
* :mod:`.observer` - :class:`AidedObserver`, the complementary observer with a bias
  state, delayed fusion, gating and outages.
"""

from .config import AIDING_RANGES, AidingConfig
from .geodesy import LocalTangentPlane
from .measurements import UNMEASURED_SIGMA, Kind, Measurements, SourceId
from .source_params import (
    AXES,
    ODOMETRY_USES,
    BaroParams,
    GnssFixParams,
    GnssVelocityParams,
    OdometryParams,
    PoseParams,
)
from .sources import (
    BaroConverter,
    Converted,
    GnssFixConverter,
    GnssVelocityConverter,
    OdometryConverter,
    PoseConverter,
    SourceConverters,
)

__all__ = ['AIDING_RANGES', 'AXES', 'ODOMETRY_USES', 'AidingConfig', 'BaroConverter',
           'BaroParams', 'Converted', 'GnssFixConverter', 'GnssFixParams',
           'GnssVelocityConverter', 'GnssVelocityParams', 'Kind', 'LocalTangentPlane',
           'Measurements', 'OdometryConverter', 'OdometryParams', 'PoseConverter',
           'PoseParams', 'SourceConverters', 'SourceId', 'UNMEASURED_SIGMA']
