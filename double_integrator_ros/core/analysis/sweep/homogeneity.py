"""The homogeneity law of the nonlinear integrator: its amplitude dependence (Fig. 2).

With eps and k fixed, scale eq. 1 by ``a -> lam a``, ``x3 -> lam x3``, ``x2 -> (lam/mu) x2``,
``x1 -> (lam/mu^2) x1`` and time ``t -> t/mu`` (frequency ``w -> mu w``).  The x3 equation
``eps^4 x3' = ... - k3 |x3 - a|^a3 sgn`` keeps its form iff ``mu lam = lam^a3``, i.e.
``mu = lam^(a3 - 1)``; then the x2 term scales as ``(lam/mu)^a2 = lam^((2 - a3) a2)`` and the
x1 term as ``(lam/mu^2)^a1 = lam^((3 - 2 a3) a1)``, both equal to ``lam^a3`` exactly because
of eq. 3 (``a2 = a3/(2 - a3)``, ``a1 = a3/(3 - 2 a3)``).  So the response to
``(lam A, lam^(a3-1) w)`` is the scaled response to ``(A, w)``: the gains and phases relative
to the ideal operators (x3/A, x2 w/A, x1 w^2/A) depend on ``w A^(1 - a3)`` only
(:func:`homogeneous_frequency`; a larger amplitude moves the cut-off down, as Fig. 2 shows).
Backward Euler inherits the law exactly when the step scales with ``1/mu`` too; at a fixed
sample rate it holds to discretisation and fit accuracy (tests in test/core/test_sweep.py).
The linear case (a3 = 1) is amplitude independent.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def homogeneous_frequency(freq_hz: npt.ArrayLike, amplitude: npt.ArrayLike,
                          alpha3: float) -> FloatArray:
    """The homogeneity variable ``f A^(1 - alpha3)`` (Hz times input unit^(1 - alpha3)).

    Relative gains and phases of the nonlinear integrator (eps, k fixed) are functions of
    this one number (module docstring); for alpha3 = 1 it is the frequency itself.
    """
    f = np.asarray(freq_hz, dtype=np.float64)
    a = np.asarray(amplitude, dtype=np.float64)
    return np.asarray(f * a ** (1.0 - float(alpha3)), dtype=np.float64)


def homogeneity_scale(alpha3: float, lam: float) -> float:
    """Frequency factor ``mu = lam^(alpha3 - 1)`` that goes with amplitude factor ``lam``."""
    return float(lam) ** (float(alpha3) - 1.0)
