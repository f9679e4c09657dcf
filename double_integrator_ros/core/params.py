"""Parameters of the double integrators and their conditions (paper eqs. 3, 4 and 7).

The nonlinear double integrator (eq. 1) is

    dx1/dt = x2,   dx2/dt = x3,
    eps^4 dx3/dt = -k1 |eps x1|^a1 sgn(x1) - k2 |eps^2 x2|^a2 sgn(x2)
                   - k3 |x3 - a|^a3 sgn(x3 - a)

with a3 in (0, 1), a2 = a3 / (2 - a3), a1 = a3 / (3 - 2 a3) (eq. 3) and
k1, k3 > 0, k2 > eps^(3 a3) k1 / k3 (eq. 4).  With a3 = 1 all exponents are 1 and eq. 1
becomes the linear double integrator of eq. 5, whose condition eq. 7 is eq. 4 at a3 = 1.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from .compiled import int_codes, rows
from .errors import ConfigError


class MethodCode(IntEnum):
    """Integer codes of the discretisations inside the compiled kernels."""

    IMPLICIT = 0    #: backward Euler on substeps
    EULER = 1       #: forward Euler on substeps (the paper's recursion)
    EXACT = 2       #: zero-order hold of the linear integrator


#: Discretisations accepted by name (see :mod:`double_integrator_ros.core.integrator`).
METHODS: tuple[str, ...] = tuple(m.name.lower() for m in MethodCode)
#: Integer codes of :data:`METHODS` used inside the compiled kernels.
METHOD_CODES: dict[str, int] = {m.name.lower(): int(m) for m in MethodCode}
#: :class:`MethodCode` as constants for compiled code.
MC = int_codes(MethodCode)
#: The kernels' parameter row (:meth:`IntegratorParams.as_row`): named offsets.
PARAM_ROW = rows('ParamRow', 'EPS', 'K1', 'K2', 'K3', 'AL3', 'AL2', 'AL1')

# The substep bound's floor and the cap on substeps per sample interval.  Eq. 1's fastest
# time scale is its fast pole k3/eps^4 (625 rad/s at the paper's gains, a 1.6 ms time
# constant; 1.6e5 rad/s, 6 us, even at eps = 0.05): 1 us is >1000 substeps per fast time
# constant at the paper's gains and still several at eps = 0.05, far finer than the
# method's O(h) error needs.  The cost sets the rest: an implicit substep of three axes
# takes ~0.5 us, so 1 us substeps already cost ~0.5 ms per message of a 1 kHz IMU (half a
# core); 1e-7 s could not keep up, and 1e-300 made dt/max_step overflow.  The cap bounds
# one interval's work (~50 ms implicit): a longer interval is refused (simulate, the
# streaming object) or a gap (the pipeline), never minutes of looping.
#: Smallest accepted ``max_step`` in s.
MIN_MAX_STEP_S = 1e-6
#: Most substeps one sample interval may take (:func:`~.kernels.substep_count`).
MAX_SUBSTEPS = 100_000


class Range(NamedTuple):
    """An accepted interval of a real parameter: ``(lo, hi]``, or ``[lo, hi]`` if lo_closed."""

    lo: float
    hi: float
    lo_closed: bool = False
    unit: str = ''


def check_range(name: str, value: object, r: Range) -> float:
    """``finite_float(name, value)`` inside ``r``, or a :class:`ConfigError` naming both."""
    v = finite_float(name, value)
    if not ((v >= r.lo if r.lo_closed else v > r.lo) and v <= r.hi):
        unit = f' {r.unit}' if r.unit else ''
        msg = (f'{name} must be in {"[" if r.lo_closed else "("}{r.lo:g}, {r.hi:g}]{unit}, '
               f'got {value!r}')
        raise ConfigError(msg)
    return v


def check_fields(obj: object, ranges: Mapping[str, Range]) -> None:
    """:func:`check_range` every field of the frozen dataclass ``obj`` named in ``ranges``.

    Each is stored back as a float; the first one out of range raises :class:`ConfigError`.
    """
    for name, r in ranges.items():
        object.__setattr__(obj, name, check_range(name, getattr(obj, name), r))


def finite_float(name: str, value: object) -> float:
    """``float(value)``, or a :class:`ConfigError` naming ``name`` if not a finite real."""
    try:
        out = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as err:
        msg = f'{name} must be a real number, got {value!r}'
        raise ConfigError(msg) from err
    if not math.isfinite(out):
        msg = f'{name} must be finite, got {value!r}'
        raise ConfigError(msg)
    return out


@dataclass(frozen=True)
class IntegratorParams:
    """One parameter set of the double integrator (dimensionless gains, ``epsilon``).

    ``alpha3 = 1`` selects the linear integrator of eq. 5.  The defaults are the paper's
    Section IV choice (R = 1/eps = 5, k = (0.1, 0.1, 1), alpha3 = 0.3).
    """

    epsilon: float = 0.2
    k1: float = 0.1
    k2: float = 0.1
    k3: float = 1.0
    alpha3: float = 0.3

    def __post_init__(self) -> None:
        for name in ('epsilon', 'k1', 'k2', 'k3', 'alpha3'):
            object.__setattr__(self, name, finite_float(name, getattr(self, name)))
        eps, k1, k2, k3, a3 = self.epsilon, self.k1, self.k2, self.k3, self.alpha3
        if not 0.0 < eps < 1.0:
            msg = f'epsilon must be in (0, 1) (R = 1/epsilon > 1), got epsilon={eps!r}'
            raise ConfigError(msg)
        if not 0.0 < a3 <= 1.0:
            msg = f'alpha3 must be in (0, 1] (eq. 3; 1 = linear eq. 5), got alpha3={a3!r}'
            raise ConfigError(msg)
        if not k1 > 0.0:
            msg = f'k1 must be > 0 (eq. 4), got k1={k1!r}'
            raise ConfigError(msg)
        if not k3 > 0.0:
            msg = f'k3 must be > 0 (eq. 4), got k3={k3!r}'
            raise ConfigError(msg)
        bound = eps ** (3.0 * a3) * k1 / k3
        if not k2 > bound:
            eq = 'eq. 7' if a3 == 1.0 else 'eq. 4'
            msg = (f'k2 must be > epsilon^(3*alpha3)*k1/k3 = {bound:.6g} ({eq}), '
                   f'got k2={k2!r} (epsilon={eps!r}, alpha3={a3!r}, k1={k1!r}, k3={k3!r})')
            raise ConfigError(msg)

    @classmethod
    def from_R(cls, R: float, **kwargs: float) -> IntegratorParams:  # noqa: N802
        """Build from the paper's R = 1/epsilon (R > 1)."""
        r = finite_float('R', R)
        if not r > 1.0:
            msg = f'R = 1/epsilon must be > 1, got R={R!r}'
            raise ConfigError(msg)
        return cls(epsilon=1.0 / r, **kwargs)

    @property
    def R(self) -> float:  # noqa: N802
        """The paper's R = 1/epsilon."""
        return 1.0 / self.epsilon

    @property
    def alpha2(self) -> float:
        """alpha2 = alpha3 / (2 - alpha3) (eq. 3)."""
        return self.alpha3 / (2.0 - self.alpha3)

    @property
    def alpha1(self) -> float:
        """alpha1 = alpha3 / (3 - 2 alpha3) (eq. 3)."""
        return self.alpha3 / (3.0 - 2.0 * self.alpha3)

    @property
    def is_linear(self) -> bool:
        """True for the linear integrator of eq. 5 (alpha3 = 1)."""
        return self.alpha3 == 1.0

    @property
    def fast_pole_rad_s(self) -> float:
        """k3/eps^4: the fast (stiff) pole of the linearised x3 dynamics in rad/s."""
        return self.k3 / self.epsilon ** 4

    def euler_stability_limit_s(self) -> float:
        """Step above which explicit Euler is unstable on the fast pole: 2 eps^4 / k3."""
        return 2.0 * self.epsilon ** 4 / self.k3

    def as_row(self) -> np.ndarray:
        """The kernel row ``[eps, k1, k2, k3, alpha3, alpha2, alpha1]`` (:data:`PARAM_ROW`)."""
        return np.array([self.epsilon, self.k1, self.k2, self.k3,
                         self.alpha3, self.alpha2, self.alpha1], dtype=np.float64)


def params_table(params: IntegratorParams | Iterable[IntegratorParams]) -> np.ndarray:
    """Stack parameter sets into the ``(L, 7)`` float64 table the kernels take."""
    if isinstance(params, IntegratorParams):
        return params.as_row()[None, :]
    rows = [p.as_row() for p in params]
    if not rows:
        msg = 'at least one parameter set is needed, got none'
        raise ConfigError(msg)
    return np.ascontiguousarray(np.stack(rows))


def check_method(method: str, params: Iterable[IntegratorParams] | IntegratorParams) -> int:
    """Validate a discretisation name for these parameters and return its kernel code."""
    if method not in METHOD_CODES:
        msg = f'method must be one of {", ".join(METHODS)}, got {method!r}'
        raise ConfigError(msg)
    plist = [params] if isinstance(params, IntegratorParams) else list(params)
    if method == 'exact':
        bad = [p.alpha3 for p in plist if not p.is_linear]
        if bad:
            msg = (f"method 'exact' is the zero-order-hold discretisation of the linear "
                   f'integrator and needs alpha3 = 1, got alpha3={bad[0]!r}')
            raise ConfigError(msg)
    return METHOD_CODES[method]


def check_max_step(max_step: float) -> float:
    """Validate the substep bound ``max_step`` in seconds (>= :data:`MIN_MAX_STEP_S`)."""
    h = finite_float('max_step', max_step)
    if not h >= MIN_MAX_STEP_S:
        msg = (f'max_step must be >= {MIN_MAX_STEP_S!r} s (the substeps of one interval cost '
               f'~0.5 us each and are capped at MAX_SUBSTEPS={MAX_SUBSTEPS}), '
               f'got max_step={max_step!r}')
        raise ConfigError(msg)
    return h
