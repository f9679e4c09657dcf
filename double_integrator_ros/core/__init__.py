"""Numerical core: numpy/scipy/numba only, no ROS import."""

from .errors import BagError, ConfigError, InputError, IntegratorError
from .integrator import DEFAULT_MAX_STEP_S, DoubleIntegrator, Trajectory, simulate
from .params import METHODS, IntegratorParams

__all__ = ['BagError', 'ConfigError', 'DEFAULT_MAX_STEP_S', 'DoubleIntegrator', 'InputError',
           'IntegratorError', 'IntegratorParams', 'METHODS', 'Trajectory', 'simulate']
