"""Compiled (numba) kernels of the double integrator: one set of equations for every use.

Everything that advances the state lives here, once: the streaming object, the batch
function, the sweep and the ROS pipeline all call :func:`advance`, so they produce the
same floating-point numbers for the same input.  No ``fastmath``: results are IEEE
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


@nb.njit(inline='always', **_JIT)
def _solve_lin_pow(cl: float, k3: float, a3: float, r: float, u: float) -> tuple[float, float]:
    """Return (u, |e|) for the root e of  cl e + k3 |e|^a3 sgn(e) = r, u = |e|^a3.

    Halley's method on g(u) = cl u^(1/a3) + k3 u - |r|, convex and increasing in u (cl,
    k3 > 0, 0 < a3 < 1), one pow per iteration (g', g'' follow from u^(1/a3)); its error
    is cubed each iteration, so a relative step below 1e-5 leaves ~1e-15, and |e| = u^(1/a3)
    then follows from the last power by a third-order expansion (error ~ step^4).
    ``u`` is the start; a value <= 0 asks for the bound min(|r|/k3, (|r|/cl)^a3), which is
    above the root.
    """
    big_r = abs(r)
    if big_r == 0.0:
        return 0.0, 0.0
    p = 1.0 / a3
    if u <= 0.0:
        u = min(big_r / k3, (big_r / cl) ** a3)
    for _ in range(60):
        up = u ** p
        g = cl * up + k3 * u - big_r
        g1 = cl * p * up / u + k3
        g2 = cl * p * (p - 1.0) * up / (u * u)
        du = 2.0 * g * g1 / (2.0 * g1 * g1 - g * g2)
        un = u - du
        if not un > 0.0:
            un = 0.5 * u
            du = u - un
        d = du / u
        u = un
        if abs(d) <= 1e-5:
            # (1 - d)^p to third order
            e = up * (1.0 - p * d * (1.0 - 0.5 * (p - 1.0) * d
                                     * (1.0 - (p - 2.0) / 3.0 * d)))
            return u, e
    return u, u ** p


@nb.njit(**_JIT)
def implicit_x3(x1: float, x2: float, x3: float, a: float, h: float,
                P: np.ndarray, a_prev: float = math.nan) -> float:  # noqa: N803
    """Backward-Euler x3 for the nonlinear case: fast path with a checked fallback.

    The k1, k2 terms enter G(y) only through eps x1' = z1c + eps h^2 y and
    eps^2 x2' = z2c + eps^2 h y, whose slopes in y are tiny.  Linearised about the current
    iterate they leave the one-dimensional problem  C e + k3 phi3(e) = r  (e = y - a),
    solved by :func:`_solve_lin_pow`; the linearisation is refreshed until its Taylor
    remainder, bounded from values already computed, moves the root by less than 1e-11
    of the size of y (dG/dy >= eps^4/h bounds the move; far below the method's own O(h)
    error).  Where that fails (a zero crossing of x1' or x2' within the step, a huge
    jump) the bracketed solver :func:`_implicit_x3` is used.

    ``a_prev`` (the input of the previous step, optional) gives the prediction
    y0 = x3 + lam (a - a_prev) of the linearised tracking dynamics, so that for a smooth
    input the first linearisation is usually already within rounding.
    """
    eps = P[0]
    k1 = P[1]
    k2 = P[2]
    k3 = P[3]
    a3 = P[4]
    a2 = P[5]
    a1 = P[6]
    c = eps * eps * eps * eps / h
    b1 = eps * h * h
    b2 = eps * eps * h
    z1c = eps * (x1 + h * x2)
    z2c = eps * eps * x2
    if math.isfinite(a_prev):
        # linearised response of the tracking error to the input step: x3 follows the
        # input by the fraction lam = s3 / (c + s3), s3 = k3 phi3'(e_prev) (tracking: lam ~ 1;
        # above the cut-off, where eps^4/h dominates: lam ~ 0)
        ep = x3 - a_prev
        up = abs(ep) ** a3
        lam = 1.0
        if ep != 0.0:
            s3 = k3 * a3 * up / abs(ep)
            lam = s3 / (c + s3)
        y0 = x3 + lam * (a - a_prev)
        e0 = y0 - a
        u = up * (1.0 + a3 * (abs(e0) - abs(ep)) / abs(ep)) if ep != 0.0 else -1.0
    else:
        y0 = x3
        u = -1.0
    for _ in range(4):
        z1 = z1c + b1 * y0
        z2 = z2c + b2 * y0
        if z1 == 0.0 or z2 == 0.0:
            break
        f1 = spow(z1, a1)
        f2 = spow(z2, a2)
        q1 = a1 * f1 / z1          # phi1'(z1) > 0
        q2 = a2 * f2 / z2
        d = k1 * q1 * b1 + k2 * q2 * b2
        r = c * (x3 - a) - (k1 * f1 + k2 * f2) + d * (y0 - a)
        if (y0 - a) * r <= 0.0:
            u = -1.0            # the prediction has the wrong sign: start from the bound
        u, e = _solve_lin_pow(c + d, k3, a3, r, u)
        if r < 0.0:
            e = -e
        y = a + e
        dy = y - y0
        w1 = b1 * dy
        w2 = b2 * dy
        # |phi''(z)| = a (1 - a) |phi(z)| / z^2 (x4 for |w| <= |z|/2): Taylor remainder bound
        if abs(w1) <= 0.5 * abs(z1) and abs(w2) <= 0.5 * abs(z2):
            rem = 2.0 * (k1 * q1 * (1.0 - a1) * w1 * w1 / abs(z1)
                         + k2 * q2 * (1.0 - a2) * w2 * w2 / abs(z2))
            # dG/dy >= c: the root of the exact equation is within rem / c of y
            if rem <= 1e-11 * c * max(abs(y), abs(a), abs(x3)):
                return y
        y0 = y
    return _implicit_x3(x1, x2, x3, a, h, P)


@nb.njit(inline='always', **_JIT)
def implicit_substep(x1: float, x2: float, x3: float, a: float, h: float, P: np.ndarray,  # noqa: N803
                     a_prev: float) -> tuple[float, float, float]:
    """One backward-Euler step of length h with end-point input a: the new (x1, x2, x3).

    ``a_prev`` is the input at the start of the step (used only as the solver's start).
    """
    if P[4] == 1.0:
        eps = P[0]
        c = eps * eps * eps * eps / h
        k1e = P[1] * eps
        k2e = P[2] * eps * eps
        y = ((c * x3 - k1e * (x1 + h * x2) - k2e * x2 + P[3] * a)
             / (c + k1e * h * h + k2e * h + P[3]))
    else:
        y = implicit_x3(x1, x2, x3, a, h, P, a_prev)
    x2n = x2 + h * y
    return x1 + h * x2n, x2n, y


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


@nb.njit(**_JIT)
def substep_count(dt: float, max_step: float) -> int:
    """Substeps over one sample interval: ceil(dt / max_step), at least 1.

    An interval within 1e-6 of a multiple of max_step is not split further: float stamps
    (k*h) jitter in their last bits, and the count must not depend on that rounding.
    """
    n = int(math.ceil(dt / max_step * (1.0 - 1e-6)))
    return n if n > 1 else 1


@nb.njit(inline='always', **_JIT)
def advance_s(x1: float, x2: float, x3: float, a0: float, a1: float, dt: float,
              P: np.ndarray, method: int, max_step: float,  # noqa: N803
              z: np.ndarray) -> tuple[float, float, float]:
    """Advance (x1, x2, x3) from a sample (t0, a0) to the next (t0 + dt, a1); return it.

    ``z`` (length :data:`EXACT_BLOCK`) holds the exact method's matrices for the last dt, so
    that a steady sample rate costs no matrix exponential per step.  Scalars in and out: no
    array views on the per-sample path.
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
    n = substep_count(dt, max_step)
    h = dt / n
    if method == 1:
        for _ in range(n):
            x1, x2, x3 = euler_substep(x1, x2, x3, a0, h, P)
    elif n == 1:
        x1, x2, x3 = implicit_substep(x1, x2, x3, a1, h, P, a0)
    else:
        ap = a0
        for j in range(1, n + 1):
            w = j / n
            an = a0 + w * (a1 - a0)
            x1, x2, x3 = implicit_substep(x1, x2, x3, an, h, P, ap)
            ap = an
    return x1, x2, x3


@nb.njit(inline='always', **_JIT)
def advance(x: np.ndarray, a0: float, a1: float, dt: float, P: np.ndarray,  # noqa: N803
            method: int, max_step: float, z: np.ndarray) -> None:
    """:func:`advance_s` in place on x = [x1, x2, x3]."""
    x[0], x[1], x[2] = advance_s(x[0], x[1], x[2], a0, a1, dt, P, method, max_step, z)


@nb.njit(parallel=True, **_JIT)
def run_lanes(P: np.ndarray, lane_param: np.ndarray, dts: np.ndarray,  # noqa: N803
              a: np.ndarray, x0: np.ndarray, method: int, max_step: float,
              out: np.ndarray) -> None:
    """Integrate L independent lanes over N samples (parallel over lanes).

    P: (M, 7) parameter table; lane_param: (L,) row of P for each lane; dts: (N,) sample
    intervals (dts[0] unused); a: (L, N) input; x0: (L, 3); out: (L, N, 3) states, with
    out[:, 0] = x0 (the state at the first sample).
    """
    L = a.shape[0]  # noqa: N806
    N = a.shape[1]  # noqa: N806
    for lane in nb.prange(L):
        p = P[lane_param[lane]]
        x = x0[lane].copy()
        z = np.zeros(EXACT_BLOCK)
        out[lane, 0, 0] = x[0]
        out[lane, 0, 1] = x[1]
        out[lane, 0, 2] = x[2]
        for k in range(1, N):
            advance(x, a[lane, k - 1], a[lane, k], dts[k], p, method, max_step, z)
            out[lane, k, 0] = x[0]
            out[lane, k, 1] = x[1]
            out[lane, k, 2] = x[2]


@nb.njit(**_JIT)
def step_axes(x: np.ndarray, P: np.ndarray, a0: np.ndarray, a1: np.ndarray,  # noqa: N803
              dt: float, method: int, max_step: float, z: np.ndarray) -> None:
    """Advance every axis (row of x, shape (n, 3)) by one sample interval, in place.

    All axes share the parameter row P and so the exact method's matrices.
    """
    for i in range(x.shape[0]):
        advance(x[i], a0[i], a1[i], dt, P, method, max_step, z)


# -- streaming state in one flat buffer (one cheap call per sample from Python) -----------
# layout: [0] n axes, [1] method code, [2] max_step, [3] t_prev (s), [4] has_prev,
#         [5:12] parameter row, [12:26] exact-method block (phi, gam, cache),
#         [26:26+3n] state rows (x1, x2, x3) per axis, then [.. + n] previous input.
STREAM_HEADER = 26


@nb.njit(**_JIT)
def stream_step(buf: np.ndarray, a: np.ndarray, stamp_s: float) -> int:
    """Take one sample for every axis; return 0 if taken, 1 non-finite, 2 stamp not increasing.

    On a non-zero return nothing in ``buf`` changes.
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
        for i in range(n):
            advance(xs[i], ap[i], a[i], dt, p, int(buf[1]), buf[2], z)
    for i in range(n):
        ap[i] = a[i]
    buf[3] = stamp_s
    buf[4] = 1.0
    return 0
