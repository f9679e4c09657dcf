"""Simulated GNSS position fixes from a ground truth, for bags that have no receiver.

A bag with only an RTK or motion-capture truth gets position rows as a standalone receiver
would give them: the truth at ``RATE`` Hz, plus per axis

    e[k] = w[k] + m[k],   w[k] ~ N(0, (1 - s) sigma^2)   (white),
    m[k + 1] = phi m[k] + sqrt(1 - phi^2) sqrt(s) sigma n[k],   phi = exp(-dt / tau),

a first-order Gauss-Markov process ``m`` (time constant ``tau``, default
:data:`MARKOV_TIME_CONSTANT_S` = 60 s, started in its stationary distribution) standing
for the slowly wandering atmospheric and multipath errors of a receiver, and white noise
``w`` for the rest; ``s`` (:data:`MARKOV_SHARE`, 0.5) is the share of the variance in the
slow part. Each axis's total error has sigma ``sigma`` (``SIGMA_H`` on x and y,
``SIGMA_V`` on z), which the rows report as their sigma, as a receiver reports its
accuracy; the errors are correlated over ``tau``, as a real receiver's are (a filter that
takes them for white noise will be somewhat overconfident, as it is on real data).

Rows are stamped ``DELAY`` after their true time (``stamp_ns = t_true + DELAY``, a driver
stamping on reception) with ``delay_ns = 0``: the replay sets the source's configured delay
with ``dataclasses.replace``, so a mis-set delay shows in the results. Draws come from one
``numpy.random.Generator(PCG64(SEED))``, white noise first, then the Gauss-Markov start
and increments, so a seed gives the same rows on every machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.signal import lfilter

from ..aiding.measurements import UNMEASURED_SIGMA, Kind, Measurements, SourceId
from ..arrays import as_vectors
from ..errors import ConfigError, InputError
from ..params import Range, check_fields
from .outages import check_stamps
from .timeseries import interp3

__all__ = ['GnssSimSpec', 'MARKOV_SHARE', 'MARKOV_TIME_CONSTANT_S', 'simulate_gnss']

FloatArray = npt.NDArray[np.float64]

#: Time constant of the slow (Gauss-Markov) part of the simulated error, s.
MARKOV_TIME_CONSTANT_S = 60.0
#: Share of each axis's error variance in the slow part (the rest is white).
MARKOV_SHARE = 0.5

_RANGES = {'rate_hz': Range(0.0, 1000.0, unit='Hz'),
           'sigma_h_m': Range(0.0, UNMEASURED_SIGMA, unit='m'),
           'sigma_v_m': Range(0.0, UNMEASURED_SIGMA, unit='m'),
           'delay_s': Range(0.0, 10.0, True, 's'),
           'markov_time_constant_s': Range(0.0, 1e6, unit='s'),
           'markov_share': Range(0.0, 1.0, True)}


@dataclass(frozen=True)
class GnssSimSpec:
    """How :func:`simulate_gnss` makes fixes: ``RATE:SIGMA_H:SIGMA_V:DELAY[:SEED]``.

    Attributes
    ----------
    rate_hz
        Fix rate, Hz, in (0, 1000].
    sigma_h_m, sigma_v_m
        Total error sigma per horizontal axis and of the vertical one, m (below
        ``UNMEASURED_SIGMA``).
    delay_s
        Stamp after the true measurement time, s, in [0, 10].
    seed
        Seed of the generator (an integer >= 0).
    markov_time_constant_s, markov_share
        Time constant and variance share of the slow error (module doc).
    """

    rate_hz: float
    sigma_h_m: float
    sigma_v_m: float
    delay_s: float = 0.0
    seed: int = 0
    markov_time_constant_s: float = MARKOV_TIME_CONSTANT_S
    markov_share: float = MARKOV_SHARE

    def __post_init__(self) -> None:
        """Range checks (ConfigError naming the field and the value)."""
        check_fields(self, _RANGES)
        s = self.seed
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
            msg = f'GNSS simulation seed must be an integer >= 0, got {s!r}'
            raise ConfigError(msg)
        object.__setattr__(self, 'seed', int(s))

    @classmethod
    def parse(cls, text: str) -> GnssSimSpec:
        """``'RATE:SIGMA_H:SIGMA_V:DELAY[:SEED]'`` (Hz, m, m, s), e.g. ``'5:1.5:3:0.1:7'``."""
        parts = str(text).split(':')
        try:
            if len(parts) not in (4, 5):
                raise ValueError('four or five fields')
            rate, sh, sv, delay = (float(x) for x in parts[:4])
            seed = int(parts[4]) if len(parts) == 5 else 0
            return cls(rate, sh, sv, delay, seed)
        except (ValueError, ConfigError) as err:
            msg = f'GNSS simulation {text!r} (RATE:SIGMA_H:SIGMA_V:DELAY[:SEED]): {err}'
            raise ConfigError(msg) from err

    @property
    def sigma_m(self) -> FloatArray:
        """``(3,)`` per-axis sigma: ``(sigma_h, sigma_h, sigma_v)``."""
        return np.array([self.sigma_h_m, self.sigma_h_m, self.sigma_v_m])

    def describe(self) -> str:
        """The spec as parse() reads it."""
        return (f'{self.rate_hz:g}:{self.sigma_h_m:g}:{self.sigma_v_m:g}:{self.delay_s:g}:'
                f'{self.seed}')


def simulate_gnss(t_ns: npt.ArrayLike, truth_position_m: npt.ArrayLike,
                  spec: GnssSimSpec) -> Measurements:
    """GNSS position rows (``SourceId.GNSS``, ``Kind.POSITION``) from a truth (module doc).

    Parameters
    ----------
    t_ns
        ``(M,)`` int64 truth stamps, strictly increasing, ns (>= 2).
    truth_position_m
        ``(M, 3)`` world-frame truth position, m (finite).
    spec
        Rate, sigmas, delay, seed.

    Returns
    -------
    Measurements
        One row per fix at ``t_ns[0] + k / rate_hz`` up to ``t_ns[-1]``: the truth
        linearly interpolated there plus the error; ``sigma`` = (sigma_h, sigma_h,
        sigma_v); ``stamp_ns`` = true time + delay; ``delay_ns`` = 0.
    """
    t = check_stamps('simulate_gnss t_ns', t_ns)
    if t.size < 2:
        msg = f'simulate_gnss t_ns needs >= 2 truth samples, got {t.size}'
        raise InputError(msg)
    p = as_vectors('truth_position_m', truth_position_m, t.size, finite=True)
    span_s = (int(t[-1]) - int(t[0])) * 1e-9
    n = int(math.floor(span_s * spec.rate_hz + 1e-9)) + 1
    k = np.arange(n)
    offset_ns = np.round(k * (1e9 / spec.rate_hz)).astype(np.int64)
    t_fix = int(t[0]) + np.minimum(offset_ns, int(t[-1]) - int(t[0]))
    rel = (t - t[0]).astype(np.float64) * 1e-9
    truth = interp3((t_fix - t[0]).astype(np.float64) * 1e-9, rel, p)
    rng = np.random.Generator(np.random.PCG64(spec.seed))
    sigma = spec.sigma_m
    share = spec.markov_share
    white = rng.standard_normal((n, 3)) * (math.sqrt(1.0 - share) * sigma)
    phi = math.exp(-1.0 / (spec.rate_hz * spec.markov_time_constant_s))
    drive = rng.standard_normal((n, 3))
    slow = np.empty((n, 3))     # unit-variance AR(1): m[i] = phi m[i-1] + sqrt(1-phi^2) n[i]
    slow[0] = drive[0]
    slow[1:] = lfilter([math.sqrt(1.0 - phi * phi)], [1.0, -phi], drive[1:], axis=0,
                       zi=phi * slow[:1])[0]
    value = truth + white + slow * (math.sqrt(share) * sigma)
    stamp = t_fix + int(round(spec.delay_s * 1e9))
    return Measurements.rows(stamp, SourceId.GNSS, Kind.POSITION, value, sigma)
