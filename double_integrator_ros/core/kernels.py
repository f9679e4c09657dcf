"""Compiled (numba) kernels of the double integrator: one set of equations for every use.

Everything that advances the state lives here, once: the streaming object, the batch
function, the sweep and the ROS pipeline all call :func:`advance` or, for the implicit
method, :func:`implicit_lanes` on a group of lanes (the axes of one sample, or several
frequencies; :func:`advance` uses it with one lane), so they produce the same
floating-point numbers for the same input.  No ``fastmath``: results are IEEE
reproducible between the scalar (streaming) and the batched/parallel paths.

Parameter rows are ``P = [eps, k1, k2, k3, a3, a2, a1]`` (see ``IntegratorParams.as_row``).

Input hold between two samples ``(t0, a0)`` and ``(t1, a1)`` (dt = t1 - t0):

* ``implicit`` (code 0): backward Euler on substeps of at most ``max_step``; the input at
  the end of each substep is linearly interpolated between a0 and a1 (so with one substep
  it uses a1).
* ``euler`` (code 1): forward Euler on substeps; the input is held at a0 (zero-order
  hold), which is the paper's recursion x[k+1] = x[k] + h f(x[k], a[k]).
* ``exact`` (code 2, linear only): the exact solution for the input held at a0 over the
  whole interval (zero-order hold); no substeps are needed.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

_JIT = {'cache': True, 'nogil': True, 'error_model': 'numpy'}


@nb.njit(inline='always', **_JIT)
def spow(z: float, a: float) -> float:
    """Signed power |z|^a sgn(z) (0 at z = 0)."""
    if z > 0.0:
        return z ** a
    if z < 0.0:
        return -((-z) ** a)
    return 0.0


@nb.njit(inline='always', **_JIT)
def dx3(x1: float, x2: float, x3: float, a: float, P: np.ndarray) -> float:  # noqa: N803
    """Right-hand side of eq. 1 for x3 (eq. 5 when a3 = 1)."""
    eps = P[0]
    e4 = eps * eps * eps * eps
    if P[4] == 1.0:
        return -(P[1] * eps * x1 + P[2] * eps * eps * x2 + P[3] * (x3 - a)) / e4
    return -(P[1] * spow(eps * x1, P[6]) + P[2] * spow(eps * eps * x2, P[5])
             + P[3] * spow(x3 - a, P[4])) / e4


@nb.njit(inline='always', **_JIT)
def euler_substep(x1: float, x2: float, x3: float, a: float, h: float,
                  P: np.ndarray) -> tuple[float, float, float]:  # noqa: N803
    """One forward-Euler step of length h with input a: the new (x1, x2, x3)."""
    d3 = dx3(x1, x2, x3, a, P)
    return x1 + h * x2, x2 + h * x3, x3 + h * d3


@nb.njit(**_JIT)
def _implicit_x3(x1: float, x2: float, x3: float, a: float, h: float,
                 P: np.ndarray) -> float:  # noqa: N803
    """Solve the backward-Euler equation for the new x3 (nonlinear case).

    With y the new x3, the new x2 = x2 + h y and the new x1 = x1 + h x2 + h^2 y, so y is the
    root of  G(y) = eps^4/h (y - x3) + k1 phi1(eps x1') + k2 phi2(eps^2 x2') + k3 phi3(y - a),
    a sum of strictly increasing functions of y: the root is unique.  It is found in the
    variable u = phi3(y - a) (y = a + |u|^(1/a3) sgn u), in which dG/du >= k3 > 0 is bounded
    away from zero even where phi3 has its infinite slope, by Newton steps safeguarded by
    a bracket (bisection when a step leaves it).
    """
    eps = P[0]
    k1 = P[1]
    k2 = P[2]
    k3 = P[3]
    a3 = P[4]
    a2 = P[5]
    a1 = P[6]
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


@nb.njit(**_JIT)
def zoh_matrices(P: np.ndarray, dt: float, phi: np.ndarray, gam: np.ndarray) -> None:  # noqa: N803
    """Exact ZOH discretisation of eq. 5 over dt: x' = phi x + gam a (in place).

    expm of the augmented 4x4 matrix [[A, B], [0, 0]] dt by scaling and squaring of a
    degree-18 Taylor polynomial (norm below 1/2 after scaling: truncation < 1e-22).
    """
    eps = P[0]
    e4 = eps * eps * eps * eps
    m = np.zeros((4, 4))
    m[0, 1] = dt
    m[1, 2] = dt
    m[2, 0] = -P[1] * eps / e4 * dt
    m[2, 1] = -P[2] * eps * eps / e4 * dt
    m[2, 2] = -P[3] / e4 * dt
    m[2, 3] = P[3] / e4 * dt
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


#: Length of the exact method's block ``z``: phi (3x3, row major), gam (3), cache [dt, valid].
EXACT_BLOCK = 14


@nb.njit(inline='always', **_JIT)
def substep_count(dt: float, max_step: float) -> int:
    """Substeps over one sample interval: ceil(dt / max_step), at least 1.

    An interval within 1e-6 of a multiple of max_step is not split further: float stamps
    (k*h) jitter in their last bits, and the count must not depend on that rounding.
    """
    n = int(math.ceil(dt / max_step * (1.0 - 1e-6)))
    return n if n > 1 else 1


# -- implicit method on a group of lanes at once (the fast path of every caller) -----------
# Rows of the scratch array S (NS, W) of :func:`implicit_lanes`.
(_S_AP, _S_AN, _S_Y0, _S_U, _S_Z1, _S_Z2, _S_F1, _S_F2, _S_CL, _S_R, _S_Q1, _S_Q2, _S_UP,
 _S_DL, _S_OK) = range(15)
#: Rows of the scratch array of :func:`implicit_lanes` (allocate ``np.empty((NS, W))``).
NS = 15
#: Lanes per :func:`implicit_lanes` call in :func:`run_lanes` (enough to hide the latency
#: of one lane's chain of power evaluations; more gives nothing on this machine).
LANE_GROUP = 4


@nb.njit(inline='always', **_JIT)
def _linear_x3s(x1: float, x2: float, x3: float, a: float, h: float, eps: float, k1: float,
                k2: float, k3: float) -> float:
    """Backward-Euler x3 of the linear case (eq. 5): the root of a linear equation."""
    c = eps * eps * eps * eps / h
    k1e = k1 * eps
    k2e = k2 * eps * eps
    return ((c * x3 - k1e * (x1 + h * x2) - k2e * x2 + k3 * a)
            / (c + k1e * h * h + k2e * h + k3))



@nb.njit(inline='always', **_JIT)
def _halley(S: np.ndarray, j: int, k3: float, p: float) -> None:  # noqa: N803
    """One Halley step on lane j (u, power, relative step in S).

    The linearised problem is  cl e + k3 |e|^a3 sgn(e) = r; in u = |e|^a3 it is the root of
    g(u) = cl u^(1/a3) + k3 u - |r|, convex and increasing (cl, k3 > 0, 0 < a3 < 1), one
    pow per step (g', g'' follow from u^(1/a3)).  The error is cubed each step, so a
    relative step below 1e-5 leaves ~1e-15, and |e| then follows from the last power by
    :func:`_halley_e`.
    """
    u = S[_S_U, j]
    up = u ** p
    iu = 1.0 / u
    cl = S[_S_CL, j]
    g = cl * up + k3 * u - abs(S[_S_R, j])
    t = cl * p * up * iu
    g1 = t + k3
    g2 = t * (p - 1.0) * iu
    du = 2.0 * g * g1 / (2.0 * g1 * g1 - g * g2)
    un = u - du
    if not un > 0.0:
        un = 0.5 * u
        du = u - un
    S[_S_DL, j] = du * iu
    S[_S_UP, j] = up
    S[_S_U, j] = un


@nb.njit(**_JIT)
def _halley_pass(S: np.ndarray, j0: int, j1: int, k3: float, p: float,  # noqa: N803
                 unconverged_only: bool) -> None:
    """One Halley step on every open lane of j0..j1-1 (or on those not yet converged)."""
    for j in range(j0, j1):
        if S[_S_OK, j] == 1.0 and (not unconverged_only or abs(S[_S_DL, j]) > 1e-5):
            _halley(S, j, k3, p)


@nb.njit(**_JIT)
def _spow_pass(S: np.ndarray, j0: int, j1: int, src: int, dst: int, a: float,  # noqa: N803
               open_only: bool) -> bool:
    """S[dst] = spow(S[src], a) on lanes j0..j1-1 (open lanes only); True if any was."""
    any_open = False
    for j in range(j0, j1):
        if not open_only or S[_S_OK, j] == 1.0:
            any_open = True
            S[dst, j] = spow(S[src, j], a)
    return any_open


@nb.njit(inline='always', **_JIT)
def _halley_e(S: np.ndarray, j: int, p: float) -> float:  # noqa: N803
    """|e| after the last Halley step: (1 - d)^p times the last power, to third order."""
    d = S[_S_DL, j]
    return S[_S_UP, j] * (1.0 - p * d * (1.0 - 0.5 * (p - 1.0) * d
                                         * (1.0 - (p - 2.0) / 3.0 * d)))


@nb.njit(inline='always', **_JIT)
def _linearise(S: np.ndarray, j: int, x3: float, c: float, b1: float, b2: float,  # noqa: N803
               k1: float, k2: float, a2: float, a1: float) -> tuple[float, float]:
    """The k1, k2 terms of lane j linearised at S[_S_Y0] (values in S): (cl, r).

    The slopes phi'(z) = a phi(z) / z go to S[_S_Q1], S[_S_Q2] (for the remainder test).
    """
    z1 = S[_S_Z1, j]
    z2 = S[_S_Z2, j]
    f1 = S[_S_F1, j]
    f2 = S[_S_F2, j]
    a = S[_S_AN, j]
    q1 = a1 * f1 / z1
    q2 = a2 * f2 / z2
    S[_S_Q1, j] = q1
    S[_S_Q2, j] = q2
    d = k1 * q1 * b1 + k2 * q2 * b2
    return c + d, c * (x3 - a) - (k1 * f1 + k2 * f2) + d * (S[_S_Y0, j] - a)


@nb.njit(inline='always', **_JIT)
def _remainder_ok(S: np.ndarray, j: int, dy: float, x3: float, y: float, c: float,  # noqa: N803
                  b1: float, b2: float, k1: float, k2: float, a2: float, a1: float) -> bool:
    """Taylor-remainder test of the linearisation of lane j (values in S).

    |phi''(z)| = a (1 - a) |phi(z)| / z^2, at most 4x that for |w| <= |z|/2: the remainder
    bound moves the root by at most rem / c (dG/dy >= c = eps^4/h); accepted below 1e-11 of
    the size of y, far below the method's own O(h) error.
    """
    w1 = b1 * dy
    w2 = b2 * dy
    z1 = S[_S_Z1, j]
    z2 = S[_S_Z2, j]
    if not (abs(w1) <= 0.5 * abs(z1) and abs(w2) <= 0.5 * abs(z2)):
        return False
    rem = 2.0 * (k1 * S[_S_Q1, j] * (1.0 - a1) * w1 * w1 / abs(z1)
                 + k2 * S[_S_Q2, j] * (1.0 - a2) * w2 * w2 / abs(z2))
    return rem <= 1e-11 * c * max(abs(y), abs(S[_S_AN, j]), abs(x3))


@nb.njit(**_JIT)
def implicit_lanes(xs: np.ndarray, ox: int, a0s: np.ndarray, o0: int, a1s: np.ndarray,
                   o1: int, W: int, dt: float, PT: np.ndarray, prow: np.ndarray,  # noqa: N803
                   max_step: float, S: np.ndarray) -> None:  # noqa: N803
    """Advance W lanes by one sample interval with the implicit method, in place.

    Lane j: state ``xs[ox + 3j : ox + 3j + 3]``, inputs ``a0s[o0 + j]`` (start) and
    ``a1s[o1 + j]`` (end), parameters ``PT[prow[j]]``; ``S`` is scratch of shape (NS, >= W).
    Substeps and input interpolation as :func:`advance_s`.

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

    Each stage runs over all lanes before the next, so the power evaluations of different
    lanes are independent and overlap in the processor (one lane alone waits on a chain
    of about eight dependent ``pow`` calls).  A lane still open after that (a sign change,
    a zero crossing of x1' or x2' within the step, no convergence; <= 2 % of the steps of
    a 100 Hz sine) is solved by the bracketed :func:`_implicit_x3`.  The arithmetic of a
    lane depends neither on W nor on the other lanes: any grouping gives the same bits.
    Lanes with different parameter rows are taken one at a time.
    """
    n = substep_count(dt, max_step)
    h = dt / n
    r0 = prow[0]
    shared = True
    for j in range(1, W):
        if prow[j] != r0:
            shared = False
    for i in range(n):
        w0 = i / n
        w1 = (i + 1) / n
        for j in range(W):
            a0 = a0s[o0 + j]
            a1 = a1s[o1 + j]
            if n == 1:
                S[_S_AP, j] = a0
                S[_S_AN, j] = a1
            else:
                S[_S_AP, j] = a0 + w0 * (a1 - a0) if i > 0 else a0
                S[_S_AN, j] = a0 + w1 * (a1 - a0)
        if shared:
            _implicit_lanes_substep(xs, ox, 0, W, h, PT, r0, S)
        else:
            for j in range(W):
                _implicit_lanes_substep(xs, ox, j, j + 1, h, PT, prow[j], S)


@nb.njit(**_JIT)
def _implicit_lanes_substep(xs: np.ndarray, ox: int, j0: int, j1: int, h: float,
                            PT: np.ndarray, row: int, S: np.ndarray) -> None:  # noqa: N803
    """One backward-Euler substep of lanes j0..j1-1 sharing the row PT[row] (inputs in S)."""
    eps = PT[row, 0]
    k1 = PT[row, 1]
    k2 = PT[row, 2]
    k3 = PT[row, 3]
    a3 = PT[row, 4]
    a2 = PT[row, 5]
    a1 = PT[row, 6]
    if a3 == 1.0:
        for j in range(j0, j1):
            o = ox + 3 * j
            y = _linear_x3s(xs[o], xs[o + 1], xs[o + 2], S[_S_AN, j], h, eps, k1, k2, k3)
            x2n = xs[o + 1] + h * y
            xs[o] = xs[o] + h * x2n
            xs[o + 1] = x2n
            xs[o + 2] = y
        return
    p = 1.0 / a3
    c = eps * eps * eps * eps / h
    b1 = eps * h * h
    b2 = eps * eps * h
    # stage 1: the prediction's power |e_prev|^a3 (independent across lanes)
    for j in range(j0, j1):
        S[_S_UP, j] = abs(xs[ox + 3 * j + 2] - S[_S_AP, j]) ** a3
    # stage 2: prediction y0 = x3 + lam (a - a_prev) and the start u0
    for j in range(j0, j1):
        o = ox + 3 * j
        x3 = xs[o + 2]
        a = S[_S_AN, j]
        ap = S[_S_AP, j]
        S[_S_OK, j] = 1.0
        if math.isfinite(ap):
            ep = x3 - ap
            up = S[_S_UP, j]
            if ep != 0.0:
                iep = 1.0 / abs(ep)
                s3 = k3 * a3 * up * iep
                y0 = x3 + s3 / (c + s3) * (a - ap)
                u = up * (1.0 + a3 * (abs(y0 - a) - abs(ep)) * iep)
            else:
                y0 = x3 + (a - ap)
                u = -1.0
        else:
            y0 = x3
            u = -1.0
        S[_S_Y0, j] = y0
        S[_S_U, j] = u
        S[_S_Z1, j] = eps * (xs[o] + h * xs[o + 1]) + b1 * y0
        S[_S_Z2, j] = eps * eps * xs[o + 1] + b2 * y0
    # stage 3: the k1, k2 terms at y0, linearised
    _spow_pass(S, j0, j1, _S_Z1, _S_F1, a1, False)
    _spow_pass(S, j0, j1, _S_Z2, _S_F2, a2, False)
    for j in range(j0, j1):
        z1 = S[_S_Z1, j]
        z2 = S[_S_Z2, j]
        if z1 == 0.0 or z2 == 0.0:
            S[_S_OK, j] = 2.0          # the scalar solver
            continue
        cl, r = _linearise(S, j, xs[ox + 3 * j + 2], c, b1, b2, k1, k2, a2, a1)
        S[_S_CL, j] = cl
        S[_S_R, j] = r
        if r == 0.0:
            S[_S_OK, j] = 2.0
        elif (S[_S_Y0, j] - S[_S_AN, j]) * r <= 0.0 or S[_S_U, j] <= 0.0:
            # start from the bound min(|r|/k3, (|r|/cl)^a3), above the root
            big_r = abs(r)
            S[_S_U, j] = min(big_r / k3, (big_r / cl) ** a3)
    # stage 4: two Halley steps on the linearised problem, a third where the second moved
    # u by more than 1e-5 (so that y1 is close enough to the root for the refresh below)
    _halley_pass(S, j0, j1, k3, p, False)
    _halley_pass(S, j0, j1, k3, p, False)
    _halley_pass(S, j0, j1, k3, p, True)
    # stage 5, up to three times: a converged lane whose linearisation remainder is small is
    # done; the others get the k1, k2 terms refreshed at the new point and one or two more
    # Halley steps.  Lanes still open after that (or flagged) take the scalar solver.
    for rnd in range(3):
        for j in range(j0, j1):
            if S[_S_OK, j] != 1.0:
                continue
            o = ox + 3 * j
            e = _halley_e(S, j, p)
            y1 = S[_S_AN, j] + (e if S[_S_R, j] > 0.0 else -e)
            if abs(S[_S_DL, j]) <= 1e-5 and _remainder_ok(
                    S, j, y1 - S[_S_Y0, j], xs[o + 2], y1, c, b1, b2, k1, k2, a2, a1):
                x2n = xs[o + 1] + h * y1
                xs[o] = xs[o] + h * x2n
                xs[o + 1] = x2n
                xs[o + 2] = y1
                S[_S_OK, j] = 0.0
                continue
            if rnd == 2:
                S[_S_OK, j] = 2.0
                continue
            S[_S_Y0, j] = y1
            S[_S_Z1, j] = eps * (xs[o] + h * xs[o + 1]) + b1 * y1
            S[_S_Z2, j] = eps * eps * xs[o + 1] + b2 * y1
        if rnd == 2:
            break
        if not _spow_pass(S, j0, j1, _S_Z1, _S_F1, a1, True):
            break
        _spow_pass(S, j0, j1, _S_Z2, _S_F2, a2, True)
        for j in range(j0, j1):
            if S[_S_OK, j] != 1.0:
                continue
            z1 = S[_S_Z1, j]
            z2 = S[_S_Z2, j]
            if z1 == 0.0 or z2 == 0.0:
                S[_S_OK, j] = 2.0
                continue
            cl, r = _linearise(S, j, xs[ox + 3 * j + 2], c, b1, b2, k1, k2, a2, a1)
            if r == 0.0 or (r > 0.0) != (S[_S_R, j] > 0.0):
                S[_S_OK, j] = 2.0
            S[_S_CL, j] = cl
            S[_S_R, j] = r
        _halley_pass(S, j0, j1, k3, p, False)
        _halley_pass(S, j0, j1, k3, p, True)
    for j in range(j0, j1):
        if S[_S_OK, j] == 0.0:
            continue
        o = ox + 3 * j
        x1 = xs[o]
        x2 = xs[o + 1]
        x3 = xs[o + 2]
        y = _implicit_x3(x1, x2, x3, S[_S_AN, j], h, PT[row])
        x2n = x2 + h * y
        xs[o] = x1 + h * x2n
        xs[o + 1] = x2n
        xs[o + 2] = y


@nb.njit(inline='always', **_JIT)
def advance_s(x1: float, x2: float, x3: float, a0: float, a1: float, dt: float,
              P: np.ndarray, method: int, max_step: float,  # noqa: N803
              z: np.ndarray) -> tuple[float, float, float]:
    """Advance (x1, x2, x3) from a sample (t0, a0) to the next (t0 + dt, a1); return it.

    ``z`` (length :data:`EXACT_BLOCK`) holds the exact method's matrices for the last dt, so
    that a steady sample rate costs no matrix exponential per step.  Scalars in and out.
    The implicit method goes through :func:`implicit_lanes` as a group of one lane (small
    allocations); the per-sample paths (pipeline, streaming, batch) call that directly.
    """
    if dt <= 0.0:
        return x1, x2, x3
    if method == 2:
        # reuse the matrices while dt stays within rounding of the cached one (1e-10
        # relative = 0.1 ps at 1 kHz): float stamps such as k*h jitter in the last bits
        if z[13] == 0.0 or abs(dt - z[12]) > 1e-10 * dt:
            phi = np.empty((3, 3))
            gam = np.empty(3)
            zoh_matrices(P, dt, phi, gam)
            for i in range(3):
                for j in range(3):
                    z[3 * i + j] = phi[i, j]
                z[9 + i] = gam[i]
            z[12] = dt
            z[13] = 1.0
        y0 = z[0] * x1 + z[1] * x2 + z[2] * x3 + z[9] * a0
        y1 = z[3] * x1 + z[4] * x2 + z[5] * x3 + z[10] * a0
        y2 = z[6] * x1 + z[7] * x2 + z[8] * x3 + z[11] * a0
        return y0, y1, y2
    if method == 0:
        # the implicit step of every caller, here on one lane: the same bits
        xs = np.empty(3)
        xs[0] = x1
        xs[1] = x2
        xs[2] = x3
        a0s = np.empty(2)
        a0s[0] = a0
        a0s[1] = a1
        pt = np.empty((1, 7))
        for i in range(7):
            pt[0, i] = P[i]
        implicit_lanes(xs, 0, a0s, 0, a0s, 1, 1, dt, pt, np.zeros(1, np.int64), max_step,
                       np.empty((NS, 1)))
        return xs[0], xs[1], xs[2]
    n = substep_count(dt, max_step)
    h = dt / n
    for _ in range(n):
        x1, x2, x3 = euler_substep(x1, x2, x3, a0, h, P)
    return x1, x2, x3


@nb.njit(inline='always', **_JIT)
def advance(x: np.ndarray, a0: float, a1: float, dt: float, P: np.ndarray,  # noqa: N803
            method: int, max_step: float, z: np.ndarray) -> None:
    """:func:`advance_s` in place on x = [x1, x2, x3]."""
    x[0], x[1], x[2] = advance_s(x[0], x[1], x[2], a0, a1, dt, P, method, max_step, z)


@nb.njit(**_JIT)
def _run_group(P: np.ndarray, lane_param: np.ndarray, dts: np.ndarray,  # noqa: N803
               a: np.ndarray, x0: np.ndarray, max_step: float, out: np.ndarray, l0: int,
               w: int) -> None:
    """Lanes l0..l0+w-1 of :func:`run_lanes` with the implicit method, as one group."""
    xs = np.empty(3 * w)
    a0s = np.empty(w)
    a1s = np.empty(w)
    prow = np.empty(w, np.int64)
    S = np.empty((NS, w))  # noqa: N806
    for j in range(w):
        prow[j] = lane_param[l0 + j]
        for i in range(3):
            xs[3 * j + i] = x0[l0 + j, i]
            out[l0 + j, 0, i] = x0[l0 + j, i]
    for k in range(1, a.shape[1]):
        for j in range(w):
            a0s[j] = a[l0 + j, k - 1]
            a1s[j] = a[l0 + j, k]
        implicit_lanes(xs, 0, a0s, 0, a1s, 0, w, dts[k], P, prow, max_step, S)
        for j in range(w):
            out[l0 + j, k, 0] = xs[3 * j]
            out[l0 + j, k, 1] = xs[3 * j + 1]
            out[l0 + j, k, 2] = xs[3 * j + 2]


@nb.njit(**_JIT)
def _run_lane(P: np.ndarray, dts: np.ndarray, a: np.ndarray,  # noqa: N803
              x0: np.ndarray, method: int, max_step: float, out: np.ndarray, lane: int) -> None:
    """Lane ``lane`` of :func:`run_lanes` with the method ``method``, one sample at a time."""
    x = x0[lane].copy()
    z = np.zeros(EXACT_BLOCK)
    out[lane, 0, 0] = x[0]
    out[lane, 0, 1] = x[1]
    out[lane, 0, 2] = x[2]
    for k in range(1, a.shape[1]):
        advance(x, a[lane, k - 1], a[lane, k], dts[k], P, method, max_step, z)
        out[lane, k, 0] = x[0]
        out[lane, k, 1] = x[1]
        out[lane, k, 2] = x[2]


@nb.njit(parallel=True, **_JIT)
def run_lanes(P: np.ndarray, lane_param: np.ndarray, dts: np.ndarray,  # noqa: N803
              a: np.ndarray, x0: np.ndarray, method: int, max_step: float,
              out: np.ndarray) -> None:
    """Integrate L independent lanes over N samples (parallel over lanes).

    P: (M, 7) parameter table; lane_param: (L,) row of P for each lane; dts: (N,) sample
    intervals (dts[0] unused); a: (L, N) input; x0: (L, 3); out: (L, N, 3) states, with
    out[:, 0] = x0 (the state at the first sample).  The implicit method takes groups of
    :data:`LANE_GROUP` lanes per :func:`implicit_lanes` call (the same bits as one lane at
    a time).
    """
    L = a.shape[0]  # noqa: N806
    if method == 0:
        G = LANE_GROUP  # noqa: N806
        for g in nb.prange((L + G - 1) // G):
            _run_group(P, lane_param, dts, a, x0, max_step, out, g * G, min(G, L - g * G))
        return
    for lane in nb.prange(L):
        _run_lane(P[lane_param[lane]], dts, a, x0, method, max_step, out, lane)


@nb.njit(**_JIT)
def step_axes(x: np.ndarray, P: np.ndarray, a0: np.ndarray, a1: np.ndarray,  # noqa: N803
              dt: float, method: int, max_step: float, z: np.ndarray) -> None:
    """Advance every axis (row of x, shape (n, 3)) by one sample interval, in place.

    All axes share the parameter row P and so the exact method's matrices.
    """
    n = x.shape[0]
    if method == 0 and dt > 0.0:
        xs = np.empty(3 * n)
        for i in range(n):
            for j in range(3):
                xs[3 * i + j] = x[i, j]
        pt = np.empty((1, 7))
        for i in range(7):
            pt[0, i] = P[i]
        implicit_lanes(xs, 0, a0, 0, a1, 0, n, dt, pt, np.zeros(n, np.int64), max_step,
                       np.empty((NS, n)))
        for i in range(n):
            for j in range(3):
                x[i, j] = xs[3 * i + j]
        return
    for i in range(n):
        advance(x[i], a0[i], a1[i], dt, P, method, max_step, z)


# -- streaming state in one flat buffer (one cheap call per sample from Python) -----------
# layout: [0] n axes, [1] method code, [2] max_step, [3] t_prev (s), [4] has_prev,
#         [5:12] parameter row, [12:26] exact-method block (phi, gam, cache),
#         [26:26+3n] state rows (x1, x2, x3) per axis, then [.. + n] previous input.
STREAM_HEADER = 26


@nb.njit(**_JIT)
def stream_step(buf: np.ndarray, a: np.ndarray, stamp_s: float, prow: np.ndarray,
                S: np.ndarray) -> int:  # noqa: N803
    """Take one sample for every axis; return 0 if taken, 1 non-finite, 2 stamp not increasing.

    ``prow`` (n zeros, int64) and ``S`` (NS, n) are the caller's scratch for
    :func:`implicit_lanes`.  On a non-zero return nothing in ``buf`` changes.
    """
    n = int(buf[0])
    if not math.isfinite(stamp_s):
        return 1
    for i in range(n):
        if not math.isfinite(a[i]):
            return 1
    xs = buf[STREAM_HEADER:STREAM_HEADER + 3 * n].reshape((n, 3))
    ap = buf[STREAM_HEADER + 3 * n:STREAM_HEADER + 4 * n]
    if buf[4] != 0.0:
        dt = stamp_s - buf[3]
        if not dt > 0.0:
            return 2
        p = buf[5:12]
        z = buf[12:26]
        if int(buf[1]) == 0:
            implicit_lanes(buf, STREAM_HEADER, buf, STREAM_HEADER + 3 * n, a, 0, n, dt,
                           p.reshape((1, 7)), prow, buf[2], S)
        else:
            for i in range(n):
                advance(xs[i], ap[i], a[i], dt, p, int(buf[1]), buf[2], z)
    for i in range(n):
        ap[i] = a[i]
    buf[3] = stamp_s
    buf[4] = 1.0
    return 0
