"""Small exception hierarchy of the package; every class subclasses a built-in."""

from __future__ import annotations


class IntegratorError(Exception):
    """Base class of every error raised on purpose by double_integrator_ros."""


class ConfigError(IntegratorError, ValueError):
    """A parameter or option has an invalid value (the message names it)."""


class InputError(IntegratorError, ValueError):
    """Input data (time stamps, samples, arrays) cannot be processed as given."""


class BagError(IntegratorError, OSError):
    """A bag or log file cannot be read or written (missing topic, wrong type, corrupt)."""
