"""The right-hand side of eq. 1 and the explicit discretisations (forward Euler, exact ZOH).

Parameter rows are ``P = [eps, k1, k2, k3, a3, a2, a1]`` (offsets :data:`~..params.PARAM_ROW`).
:func:`euler_substep` is one forward-Euler substep; :func:`zoh_matrices` the exact
zero-order-hold discretisation of the linear case (eq. 5), whose matrices
:func:`~.step.advance_s` caches in a block of layout :data:`EXACT`.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..compiled import JIT, layout
from ..params import PARAM_ROW as PR


@nb.njit(inline='always', **JIT)
def spow(z: float, a: float) -> float:
    """Signed power |z|^a sgn(z) (0 at z = 0)."""
    if z > 0.0:
        return z ** a
    if z < 0.0:
        return -((-z) ** a)
    return 0.0


@nb.njit(inline='always', **JIT)
def dx3(x1: float, x2: float, x3: float, a: float, P: np.ndarray) -> float:  # noqa: N803
    """Right-hand side of eq. 1 for x3 (eq. 5 when a3 = 1)."""
    eps = P[PR.EPS]
    e4 = eps * eps * eps * eps
    if P[PR.AL3] == 1.0:
        return -(P[PR.K1] * eps * x1 + P[PR.K2] * eps * eps * x2 + P[PR.K3] * (x3 - a)) / e4
    return -(P[PR.K1] * spow(eps * x1, P[PR.AL1]) + P[PR.K2] * spow(eps * eps * x2, P[PR.AL2])
             + P[PR.K3] * spow(x3 - a, P[PR.AL3])) / e4


@nb.njit(inline='always', **JIT)
def euler_substep(x1: float, x2: float, x3: float, a: float, h: float,
                  P: np.ndarray) -> tuple[float, float, float]:  # noqa: N803
    """One forward-Euler step of length h with input a: the new (x1, x2, x3)."""
    d3 = dx3(x1, x2, x3, a, P)
    return x1 + h * x2, x2 + h * x3, x3 + h * d3


@nb.njit(**JIT)
def zoh_matrices(P: np.ndarray, dt: float, phi: np.ndarray, gam: np.ndarray) -> None:  # noqa: N803
    """Exact ZOH discretisation of eq. 5 over dt: x' = phi x + gam a (in place).

    expm of the augmented 4x4 matrix [[A, B], [0, 0]] dt by scaling and squaring of a
    degree-18 Taylor polynomial (norm below 1/2 after scaling: truncation < 1e-22).
    """
    eps = P[PR.EPS]
    e4 = eps * eps * eps * eps
    m = np.zeros((4, 4))
    m[0, 1] = dt
    m[1, 2] = dt
    m[2, 0] = -P[PR.K1] * eps / e4 * dt
    m[2, 1] = -P[PR.K2] * eps * eps / e4 * dt
    m[2, 2] = -P[PR.K3] / e4 * dt
    m[2, 3] = P[PR.K3] / e4 * dt
    norm = 0.0
    for i in range(4):
        r = 0.0
        for j in range(4):
            r += abs(m[i, j])
        norm = max(norm, r)
    s = 0
    while norm > 0.5:
        norm *= 0.5
        s += 1
    scale = 0.5 ** s
    for i in range(4):
        for j in range(4):
            m[i, j] *= scale
    e = np.eye(4)
    term = np.eye(4)
    for n in range(1, 19):
        term = term @ m / n
        e += term
    for _ in range(s):
        e = e @ e
    for i in range(3):
        for j in range(3):
            phi[i, j] = e[i, j]
        gam[i] = e[i, 3]


#: The exact method's block ``z``: phi (3x3, row major), gam (3), the cache [dt, valid].
EXACT = layout('ExactBlock', ('PHI', 9), ('GAM', 3), ('DT', 1), ('VALID', 1))
#: Length of the exact method's block ``z``.
EXACT_BLOCK = EXACT.SIZE
