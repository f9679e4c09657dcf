"""The implicit method (backward Euler) on a group of lanes at once: :func:`implicit_lanes`.

The fast path of every caller: the streaming object, the batch, the sweep and the ROS
pipeline advance their lanes (the axes of one sample, or several frequencies) through
:func:`implicit_lanes` and its stages, whose powers come from
:mod:`~double_integrator_ros.core.vecpow`; :func:`_implicit_x3` is the bracketed scalar
solver of the lanes the stages leave open.  :func:`lanes_interval` and :func:`lane_params`
are the pieces :mod:`.lanes` drives directly.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..compiled import JIT, field_names, rows
from ..params import PARAM_ROW as PR
from ..vecpow import padded, pow_rows
from .explicit import spow
from .substeps import substep_count


@nb.njit(**JIT)
def _implicit_x3(x1: float, x2: float, x3: float, a: float, h: float, eps: float, k1: float,
                 k2: float, k3: float, a3: float, a2: float, a1: float) -> float:
    """Solve the backward-Euler equation for the new x3 (nonlinear case).

    With y the new x3, the new x2 = x2 + h y and the new x1 = x1 + h x2 + h^2 y, so y is the
    root of  G(y) = eps^4/h (y - x3) + k1 phi1(eps x1') + k2 phi2(eps^2 x2') + k3 phi3(y - a),
    a sum of strictly increasing functions of y: the root is unique.  It is found in the
    variable u = phi3(y - a) (y = a + |u|^(1/a3) sgn u), in which dG/du >= k3 > 0 is bounded
    away from zero even where phi3 has its infinite slope, by Newton steps safeguarded by
    a bracket (bisection when a step leaves it).
    """
    c = eps * eps * eps * eps / h
    inv3 = 1.0 / a3
    b1 = eps * h * h          # d(eps x1')/dy
    b2 = eps * eps * h        # d(eps^2 x2')/dy
    z1c = eps * (x1 + h * x2)  # eps x1' = z1c + b1 y
    z2c = eps * eps * x2       # eps^2 x2' = z2c + b2 y
    # Bracket in y: below every term's zero all terms are negative, above all positive.
    ylo = min(x3, a, -z1c / b1, -z2c / b2)
    yhi = max(x3, a, -z1c / b1, -z2c / b2)
    ulo = spow(ylo - a, a3)
    uhi = spow(yhi - a, a3)
    if ulo == uhi:
        return ylo
    u = spow(x3 - a, a3)
    for _ in range(100):
        # psi(u) = |u|^(1/a3) sgn u and its derivative psi/(a3 u)
        if u != 0.0:
            pu = spow(u, inv3)
            dpu = inv3 * pu / u
        else:
            pu = 0.0
            dpu = 0.0
        y = a + pu
        z1 = z1c + b1 * y
        z2 = z2c + b2 * y
        f1 = spow(z1, a1)
        f2 = spow(z2, a2)
        g = c * (y - x3) + k1 * f1 + k2 * f2 + k3 * u
        if g == 0.0:
            return y
        if g > 0.0:
            uhi = u
        else:
            ulo = u
        # phi'(z) = a phi(z)/z, infinite at z = 0 (then the bracket takes over)
        s = c
        if z1 != 0.0:
            s += k1 * a1 * f1 / z1 * b1
        else:
            s = math.inf
        if z2 != 0.0:
            s += k2 * a2 * f2 / z2 * b2
        else:
            s = math.inf
        dg = dpu * s + k3
        if math.isfinite(dg):
            un = u - g / dg
        else:
            un = 0.5 * (ulo + uhi)
        if not (ulo < un < uhi):
            un = 0.5 * (ulo + uhi)
        du = abs(un - u)
        u = un
        if du <= 1e-15 * (1.0 + abs(u)) or uhi - ulo <= 4e-16 * (1.0 + abs(u)):
            break
    return a + spow(u, inv3)


# -- implicit method on a group of lanes at once (the fast path of every caller) -----------
# Rows of the work array S (SR.SIZE, >= padded(W)): per lane j (column), its state, the inputs
# at both ends of the interval, its parameters, constants of the substep length and the
# solver's scratch.  The stages take S and nothing else: every array argument of a
# compiled call costs a reference-count update on entry and exit, which was most of a
# lane's time when the stages passed five arrays to each other; helpers take scalars.
# Its parameter rows EPS..AL1 are consecutive, in the order of the parameter row.
#: Rows of the work array of :func:`implicit_lanes` (make it with :func:`work_array`).
SR = rows('WorkRows', 'AP', 'AN', 'Y0', 'U', 'Z1', 'Z2', 'F1', 'F2', 'CL', 'R', 'Q1', 'Q2',
          'UP', 'DL', 'OK', 'X1', 'X2', 'X3', 'A0', 'A1', *field_names(PR), 'H', 'C', 'B1',
          'B2', 'P', 'P3', 'KA', 'IZ1', 'IZ2', 'T', 'PW')


@nb.njit(**JIT)
def work_array(n: int) -> np.ndarray:
    """A work array for :func:`implicit_lanes` on up to n lanes.

    Its columns are padded for :mod:`~double_integrator_ros.core.vecpow` (the spare
    columns hold harmless ones); no lane has parameters or substep constants yet.
    """
    S = np.ones((SR.SIZE, padded(n)))  # noqa: N806
    S[SR.EPS] = math.nan
    S[SR.H] = math.nan
    return S


@nb.njit(inline='always', **JIT)
def _linear_x3s(x1: float, x2: float, x3: float, a: float, h: float, eps: float, k1: float,
                k2: float, k3: float) -> float:
    """Backward-Euler x3 of the linear case (eq. 5): the root of a linear equation."""
    c = eps * eps * eps * eps / h
    k1e = k1 * eps
    k2e = k2 * eps * eps
    return ((c * x3 - k1e * (x1 + h * x2) - k2e * x2 + k3 * a)
            / (c + k1e * h * h + k2e * h + k3))


@nb.njit(inline='always', **JIT)
def _commit(S: np.ndarray, j: int, h: float, y: float) -> None:  # noqa: N803
    """Lane j takes the new x3 = y: x2' = x2 + h y, x1' = x1 + h x2'."""
    x2n = S[SR.X2, j] + h * y
    S[SR.X1, j] = S[SR.X1, j] + h * x2n
    S[SR.X2, j] = x2n
    S[SR.X3, j] = y


@nb.njit(**JIT)
def _halley(u: float, up: float, cl: float, r: float, k3: float,
            p: float) -> tuple[float, float]:
    """One Halley step from u, given up = u^p: (new u, step relative to u).

    The linearised problem is  cl e + k3 |e|^a3 sgn(e) = r; in u = |e|^a3 it is the root of
    g(u) = cl u^(1/a3) + k3 u - |r|, convex and increasing (cl, k3 > 0, 0 < a3 < 1), one
    power per step (g', g'' follow from u^(1/a3); with T = u g' - k3 u and G = u g' the
    relative step is 2 g G / (2 G^2 - g T (p - 1)), one division).  The error is cubed each
    step, so a relative step below 1e-5 leaves ~1e-15, and |e| then follows from the last
    power by :func:`_halley_e`.
    """
    t = cl * p * up
    g = cl * up + k3 * u - abs(r)
    gu = t + k3 * u
    dl = 2.0 * g * gu / (2.0 * gu * gu - g * t * (p - 1.0))
    un = u - dl * u
    if not un > 0.0:
        un = 0.5 * u
        dl = 0.5
    return un, dl


@nb.njit(**JIT)
def _halley_e(up: float, d: float, p: float, p3: float) -> float:
    """|e| after the last Halley step: (1 - d)^p times the last power, to third order.

    p3 = (p - 2) / 3, a constant of the lane.
    """
    return up * (1.0 - p * d * (1.0 - 0.5 * (p - 1.0) * d * (1.0 - p3 * d)))


@nb.njit(**JIT)
def _linearise(iz1: float, iz2: float, f1: float, f2: float, a: float, y0: float, x3: float,
               c: float, b1: float, b2: float, k1: float, k2: float, a2: float,
               a1: float) -> tuple[float, float, float, float]:
    """The k1, k2 terms linearised at y0 (f = phi(z) there, iz = 1/z): (cl, r, q1, q2).

    The slopes q = phi'(z) = a phi(z) / z are kept for the remainder test.
    """
    q1 = a1 * f1 * iz1
    q2 = a2 * f2 * iz2
    d = k1 * q1 * b1 + k2 * q2 * b2
    return c + d, c * (x3 - a) - (k1 * f1 + k2 * f2) + d * (y0 - a), q1, q2


@nb.njit(**JIT)
def _remainder_ok(dy: float, x3: float, y: float, a: float, z1: float, z2: float, iz1: float,
                  iz2: float, q1: float, q2: float, c: float, b1: float, b2: float, k1: float,
                  k2: float, a2: float, a1: float) -> bool:
    """Taylor-remainder test of the linearisation at z1, z2 for a move dy of the root.

    |phi''(z)| = a (1 - a) |phi(z)| / z^2, at most 4x that for |w| <= |z|/2: the remainder
    bound moves the root by at most rem / c (dG/dy >= c = eps^4/h); accepted below 1e-11 of
    the size of y, far below the method's own O(h) error.
    """
    w1 = b1 * dy
    w2 = b2 * dy
    if not (abs(w1) <= 0.5 * abs(z1) and abs(w2) <= 0.5 * abs(z2)):
        return False
    rem = 2.0 * (k1 * q1 * (1.0 - a1) * w1 * w1 * abs(iz1)
                 + k2 * q2 * (1.0 - a2) * w2 * w2 * abs(iz2))
    return rem <= 1e-11 * c * max(abs(y), abs(a), abs(x3))


@nb.njit(inline='always', **JIT)
def _halley_stage(S: np.ndarray, W: int, every: bool) -> None:  # noqa: N803
    """One Halley step on every open lane (or on the open lanes not yet converged).

    The powers are taken for all lanes (one vector pass) when any lane steps.
    """
    due = False
    for j in range(W):
        if S[SR.OK, j] == 1.0 and (every or abs(S[SR.DL, j]) > 1e-5):
            due = True
    if not due:
        return
    pow_rows(S, SR.U, SR.PW, SR.P, W)
    for j in range(W):
        if S[SR.OK, j] == 1.0 and (every or abs(S[SR.DL, j]) > 1e-5):
            up = S[SR.PW, j]
            S[SR.U, j], S[SR.DL, j] = _halley(S[SR.U, j], up, S[SR.CL, j], S[SR.R, j],
                                              S[SR.K3, j], S[SR.P, j])
            S[SR.UP, j] = up


@nb.njit(inline='always', **JIT)
def _k12_stage(S: np.ndarray, W: int, first: bool) -> None:  # noqa: N803
    """The k1, k2 terms of every open lane at S[SR.Y0] (via Z1, Z2), linearised.

    A lane with z1 or z2 at zero, or whose right-hand side r is zero or (on a refresh)
    changed sign, goes to the scalar solver (OK = 2).
    """
    for j in range(W):
        S[SR.T, j] = abs(S[SR.Z1, j])
        S[SR.PW, j] = abs(S[SR.Z2, j])
    pow_rows(S, SR.T, SR.F1, SR.AL1, W)
    pow_rows(S, SR.PW, SR.F2, SR.AL2, W)
    for j in range(W):
        if S[SR.OK, j] != 1.0:
            continue
        z1 = S[SR.Z1, j]
        z2 = S[SR.Z2, j]
        if z1 == 0.0 or z2 == 0.0:
            S[SR.OK, j] = 2.0
            continue
        f1 = S[SR.F1, j] if z1 > 0.0 else -S[SR.F1, j]
        f2 = S[SR.F2, j] if z2 > 0.0 else -S[SR.F2, j]
        iz1 = 1.0 / z1
        iz2 = 1.0 / z2
        S[SR.IZ1, j] = iz1
        S[SR.IZ2, j] = iz2
        cl, r, S[SR.Q1, j], S[SR.Q2, j] = _linearise(
            iz1, iz2, f1, f2, S[SR.AN, j], S[SR.Y0, j], S[SR.X3, j], S[SR.C, j],
            S[SR.B1, j], S[SR.B2, j], S[SR.K1, j], S[SR.K2, j], S[SR.AL2, j], S[SR.AL1, j])
        if first:
            if r == 0.0:
                S[SR.OK, j] = 2.0
            elif (S[SR.Y0, j] - S[SR.AN, j]) * r <= 0.0 or S[SR.U, j] <= 0.0:
                # start from the bound min(|r|/k3, (|r|/cl)^a3), above the root
                big_r = abs(r)
                S[SR.U, j] = min(big_r / S[SR.K3, j], (big_r / cl) ** S[SR.AL3, j])
        elif r == 0.0 or (r > 0.0) != (S[SR.R, j] > 0.0):
            S[SR.OK, j] = 2.0
        S[SR.CL, j] = cl
        S[SR.R, j] = r


@nb.njit(**JIT)
def _lanes_substep(S: np.ndarray, W: int, h: float) -> None:  # noqa: N803
    """One backward-Euler substep of length h of lanes 0..W-1 of S (inputs in AP, AN)."""
    n_open = 0
    for j in range(W):
        if S[SR.AL3, j] == 1.0:
            _commit(S, j, h, _linear_x3s(S[SR.X1, j], S[SR.X2, j], S[SR.X3, j], S[SR.AN, j],
                                         h, S[SR.EPS, j], S[SR.K1, j], S[SR.K2, j],
                                         S[SR.K3, j]))
            S[SR.OK, j] = 0.0
            continue
        S[SR.OK, j] = 1.0
        n_open += 1
        if S[SR.H, j] != h:                 # constants of the substep length
            eps = S[SR.EPS, j]
            p = 1.0 / S[SR.AL3, j]
            S[SR.H, j] = h
            S[SR.C, j] = eps * eps * eps * eps / h
            S[SR.B1, j] = eps * h * h
            S[SR.B2, j] = eps * eps * h
            S[SR.P, j] = p
            S[SR.P3, j] = (p - 2.0) / 3.0
            S[SR.KA, j] = S[SR.K3, j] * S[SR.AL3, j]
        S[SR.T, j] = abs(S[SR.X3, j] - S[SR.AP, j])
    if n_open == 0:
        return
    # stage 1: the prediction's power |e_prev|^a3
    pow_rows(S, SR.T, SR.UP, SR.AL3, W)
    # stage 2: prediction y0 = x3 + lam (a - a_prev) and the start u0
    for j in range(W):
        if S[SR.OK, j] != 1.0:
            continue
        x3 = S[SR.X3, j]
        a = S[SR.AN, j]
        ap = S[SR.AP, j]
        if math.isfinite(ap):
            ep = x3 - ap
            up = S[SR.UP, j]
            if ep != 0.0:
                c = S[SR.C, j]
                iep = 1.0 / abs(ep)
                s3 = S[SR.KA, j] * up * iep
                y0 = x3 + s3 / (c + s3) * (a - ap)
                u = up * (1.0 + S[SR.AL3, j] * (abs(y0 - a) - abs(ep)) * iep)
            else:
                y0 = x3 + (a - ap)
                u = -1.0
        else:
            y0 = x3
            u = -1.0
        S[SR.Y0, j] = y0
        S[SR.U, j] = u
        eps = S[SR.EPS, j]
        S[SR.Z1, j] = eps * (S[SR.X1, j] + h * S[SR.X2, j]) + S[SR.B1, j] * y0
        S[SR.Z2, j] = eps * eps * S[SR.X2, j] + S[SR.B2, j] * y0
    # stages 3-5, in up to three rounds: the k1, k2 terms at y0 linearised (in rounds 2 and
    # 3 refreshed at the new point); Halley steps on the linearised problem, three in the
    # first round and two after, the last only where the one before moved u by more than
    # 1e-5; then a converged lane whose linearisation remainder is small is done.  Lanes
    # still open after three rounds (or flagged) take the scalar solver.  (One call site
    # per stage: numba inlines them, and each site costs compile time.)
    for rnd in range(3):
        _k12_stage(S, W, rnd == 0)
        n_steps = 3 if rnd == 0 else 2
        for step in range(n_steps):
            _halley_stage(S, W, step < n_steps - 1)
        any_open = False
        for j in range(W):
            if S[SR.OK, j] != 1.0:
                continue
            x3 = S[SR.X3, j]
            a = S[SR.AN, j]
            e = _halley_e(S[SR.UP, j], S[SR.DL, j], S[SR.P, j], S[SR.P3, j])
            y1 = a + (e if S[SR.R, j] > 0.0 else -e)
            b1 = S[SR.B1, j]
            b2 = S[SR.B2, j]
            if abs(S[SR.DL, j]) <= 1e-5 and _remainder_ok(
                    y1 - S[SR.Y0, j], x3, y1, a, S[SR.Z1, j], S[SR.Z2, j], S[SR.IZ1, j],
                    S[SR.IZ2, j], S[SR.Q1, j], S[SR.Q2, j], S[SR.C, j], b1, b2, S[SR.K1, j],
                    S[SR.K2, j], S[SR.AL2, j], S[SR.AL1, j]):
                _commit(S, j, h, y1)
                S[SR.OK, j] = 0.0
                continue
            if rnd == 2:
                S[SR.OK, j] = 2.0
                continue
            any_open = True
            eps = S[SR.EPS, j]
            S[SR.Y0, j] = y1
            S[SR.Z1, j] = eps * (S[SR.X1, j] + h * S[SR.X2, j]) + b1 * y1
            S[SR.Z2, j] = eps * eps * S[SR.X2, j] + b2 * y1
        if not any_open:
            break
    for j in range(W):
        if S[SR.OK, j] != 0.0:
            _commit(S, j, h, _implicit_x3(
                S[SR.X1, j], S[SR.X2, j], S[SR.X3, j], S[SR.AN, j], h, S[SR.EPS, j],
                S[SR.K1, j], S[SR.K2, j], S[SR.K3, j], S[SR.AL3, j], S[SR.AL2, j],
                S[SR.AL1, j]))


@nb.njit(**JIT)
def lanes_interval(S: np.ndarray, W: int, dt: float, max_step: float) -> None:  # noqa: N803
    """Advance lanes 0..W-1 of S over one sample interval (inputs in rows A0, A1)."""
    n = substep_count(dt, max_step)
    h = dt / n
    for i in range(n):
        w0 = i / n
        w1 = (i + 1) / n
        for j in range(W):
            a0 = S[SR.A0, j]
            a1 = S[SR.A1, j]
            if n == 1:
                S[SR.AP, j] = a0
                S[SR.AN, j] = a1
            else:
                S[SR.AP, j] = a0 + w0 * (a1 - a0) if i > 0 else a0
                S[SR.AN, j] = a0 + w1 * (a1 - a0)
        _lanes_substep(S, W, h)


@nb.njit(inline='always', **JIT)
def lane_params(S: np.ndarray, j: int, PT: np.ndarray, row: int) -> None:  # noqa: N803
    """Lane j of S takes the parameter row PT[row].

    Its substep constants are redone only if a parameter changed: the node's and the
    streaming object's work arrays keep them from one sample to the next.
    """
    changed = False
    for i in range(PR.SIZE):
        if S[SR.EPS + i, j] != PT[row, i]:
            S[SR.EPS + i, j] = PT[row, i]
            changed = True
    if changed:
        S[SR.H, j] = math.nan


@nb.njit(**JIT)
def implicit_lanes(xs: np.ndarray, ox: int, a0s: np.ndarray, o0: int, a1s: np.ndarray,
                   o1: int, W: int, dt: float, PT: np.ndarray, prow: np.ndarray,  # noqa: N803
                   max_step: float, S: np.ndarray) -> None:  # noqa: N803
    """Advance W lanes by one sample interval with the implicit method, in place.

    Lane j: state ``xs[ox + 3j : ox + 3j + 3]``, inputs ``a0s[o0 + j]`` (start) and
    ``a1s[o1 + j]`` (end), parameters ``PT[prow[j]]``; ``S`` is a :func:`work_array` for at
    least W lanes.  Substeps and input interpolation as :func:`~.step.advance_s`.

    The nonlinear root (see :func:`_implicit_x3` for the equation) is found by one fixed
    sequence of operations for every lane:

    * the prediction y0 = x3 + lam (a - a_prev) of the linearised tracking dynamics
      (lam = s3 / (c + s3), s3 = k3 phi3'(e_prev): ~1 while tracking, ~0 above the cut-off);
    * the k1, k2 terms, which enter only through eps x1' and eps^2 x2' with tiny slopes in
      y, linearised at y0, leaving  cl e + k3 phi3(e) = r  for e = y - a;
    * two or three Halley steps (:func:`_halley`);
    * up to three rounds of: accept a converged lane whose linearisation remainder is small
      (:func:`_remainder_ok`), else refresh the linearisation at the new point and take
      one or two more Halley steps.

    Each stage runs over all lanes before the next, and its powers are one call of
    :func:`~double_integrator_ros.core.vecpow.pow_rows` for all of them (glibc's vector
    power, 4 lanes per instruction stream, where available): one lane alone would wait on
    a chain of about eight dependent powers.  A lane still open after that (a sign change,
    a zero crossing of x1' or x2' within the step, no convergence; <= 2 % of the steps of
    a 100 Hz sine) is solved by the bracketed :func:`_implicit_x3`.  The arithmetic of a
    lane depends neither on W nor on the other lanes nor on their parameters: any
    grouping gives the same bits.
    """
    for j in range(W):
        lane_params(S, j, PT, prow[j])
        S[SR.X1, j] = xs[ox + 3 * j]
        S[SR.X2, j] = xs[ox + 3 * j + 1]
        S[SR.X3, j] = xs[ox + 3 * j + 2]
        S[SR.A0, j] = a0s[o0 + j]
        S[SR.A1, j] = a1s[o1 + j]
    lanes_interval(S, W, dt, max_step)
    for j in range(W):
        xs[ox + 3 * j] = S[SR.X1, j]
        xs[ox + 3 * j + 1] = S[SR.X2, j]
        xs[ox + 3 * j + 2] = S[SR.X3, j]
