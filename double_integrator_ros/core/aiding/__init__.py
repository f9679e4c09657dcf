"""Aided navigation: the integrator's leak terms pulled towards references (ROS-free).

* :mod:`.measurements` - the typed rows every source becomes (:class:`Measurements`);
* :mod:`.sources` - GNSS fix / velocity, barometer, odometry, pose -> rows;
* :mod:`.config` - :class:`AidingConfig`, the observer's settings;
* :mod:`.gains` - the paper's k's from a crossover time constant;
* :mod:`.observer` - :class:`AidedObserver`, the complementary observer with a bias
  state, delayed fusion, gating and outages.
"""

from .config import AidingConfig
from .measurements import UNMEASURED_SIGMA, Kind, Measurements, SourceId

__all__ = ['AidingConfig', 'Kind', 'Measurements', 'SourceId', 'UNMEASURED_SIGMA']
