"""Compiled step and fusion of the aided observer (numba; layouts named once).

Per world axis the state is position p (= x1), velocity v (= x2), the tracked acceleration
x3 and the bias b, with the held innovations (the error of the last accepted position and
velocity rows, applied at every IMU step until the next row, as AP_InertialNav did) and a
3x3 error covariance of (p, v, b). See :mod:`.gains` for the equations.

A row is fused with its innovation against the state at its own measurement time (the
IMU-rate history of p and v, interpolated), and the correction it would have applied since
then is added at once (the closed-form re-propagation of a held innovation; the history is
corrected alike), so a late row biases nothing.
"""

from __future__ import annotations

from enum import IntEnum

import numba as nb
import numpy as np

from ..compiled import JIT, int_codes, layout, rows
from .measurements import SourceId


class FuseStatus(IntEnum):
    """What :func:`fuse` did with a row."""

    ACCEPTED = 0
    INITIALISED = 1     #: the first row of an axis: the state was set to it
    RESET = 2           #: persistent rejection: the state was reset to it (glitch recovery)
    REJECTED = 3        #: outside the innovation gate
    LATE = 4            #: older than the history
    EMPTY = 5           #: no measured axis


FS = int_codes(FuseStatus)
N_SOURCES = len(SourceId)
ZUPT = int(SourceId.ZUPT)

#: float state
X = layout('AidedFloats',
           ('P', 3), ('V', 3), ('A3', 3), ('B', 3),
           # held innovations (estimate - reference) per source and axis, [source * 3 + axis]
           ('EP', 3 * N_SOURCES), ('EV', 3 * N_SOURCES),
           ('SP', 3 * N_SOURCES), ('SV', 3 * N_SOURCES),   # their sigmas (weights, scales)
           ('COV', 27),                     # per axis 3x3 (p, v, b), row-major
           ('COSPSI', 1), ('SINPSI', 1))    # heading alignment of the input
#: int state (ns stamps)
XI = layout('AidedInts', ('LAST', 1), ('HAS_TIME', 1),
            ('TP', 3 * N_SOURCES), ('TV', 3 * N_SOURCES),   # time of the held innovations
            ('HP', 3 * N_SOURCES), ('HV', 3 * N_SOURCES),   # how long they are held, ns
            ('INITP', 1), ('INITV', 1), ('HEAD', 1), ('COUNT', 1), ('LAST_ZUPT', 1),
            ('REJ', N_SOURCES))     # start of a run of rejected rows per source
#: float configuration: per axis [l1, c1, c2, c0, c2v, c0v], then scalars
C = layout('AidedConfig', ('G', 18), ('TAU3', 1), ('ALPHA1', 1), ('ALPHA2', 1), ('QA', 1),
           ('QB', 1), ('MAXB', 1), ('GATE1', 1), ('GATE2', 1), ('GATE3', 1),
           ('ZSIG', 1), ('ZPERIOD', 1), ('SIGB0', 1))
#: int configuration (ns)
CI = rows('AidedIntConfig', 'TIMEOUT', 'HISTORY', 'RESET_AFTER')
#: history ring columns: stamp is separate (int64); floats p(3), v(3)
HCOLS = 6
HISTORY_CAPACITY = 8192


@nb.njit(**JIT)
def power(e: float, scale: float, alpha: float) -> float:
    """``scale |e/scale|^alpha sign(e)``: the innovation's power law (e when alpha = 1)."""
    if alpha == 1.0 or e == 0.0:
        return e
    r = abs(e) / scale
    out = scale * r ** alpha
    return out if e > 0.0 else -out


@nb.njit(**JIT)
def init_state(x: np.ndarray, xi: np.ndarray, cfg: np.ndarray) -> None:
    """Empty state: no time, no reference, bias 0 with its initial sigma."""
    for i in range(X.SIZE):
        x[i] = 0.0
    for i in range(XI.SIZE):
        xi[i] = 0
    x[X.COSPSI] = 1.0
    for j in range(3 * N_SOURCES):
        x[X.SP + j] = 1.0
        x[X.SV + j] = 1.0
    for i in range(3):
        o = X.COV + 9 * i
        x[o + 8] = cfg[C.SIGB0] * cfg[C.SIGB0]


@nb.njit(**JIT)
def _active(t: int, stamp: int, timeout: int) -> bool:
    return t > 0 and stamp - t <= timeout


@nb.njit(**JIT)
def _still(xi: np.ndarray, axis: int, stamp: int, cfg: np.ndarray) -> bool:
    """A zero-velocity row on ``axis`` within the last two ZPERIODs."""
    t = xi[XI.TV + 3 * ZUPT + axis]
    return t > 0 and stamp - t <= 2.0 * cfg[C.ZPERIOD] * 1e9


@nb.njit(**JIT)
def _combined(x: np.ndarray, xi: np.ndarray, oe: int, os_: int, ot: int, axis: int,
              stamp: int, alpha: float) -> tuple[float, float]:
    """Inverse-variance mean of the active sources' held innovations on ``axis``.

    Each source's innovation goes through the power law first; returns (mean, total
    weight), (0, 0) when no source is active.
    """
    num = 0.0
    wsum = 0.0
    for src in range(N_SOURCES):
        j = 3 * src + axis
        # held for two of the source's intervals (within the timeout): a stale innovation
        # must not keep pulling once the rows stop (an outage)
        if _active(xi[ot + j], stamp, xi[ot + 6 * N_SOURCES + j]):
            sg = x[os_ + j]
            w = 1.0 / (sg * sg)
            num += w * power(x[oe + j], sg, alpha)
            wsum += w
    if wsum == 0.0:
        return 0.0, 0.0
    return num / wsum, wsum


@nb.njit(**JIT)
def _push_history(stamp: int, x: np.ndarray, xi: np.ndarray, ht: np.ndarray,
                  hx: np.ndarray) -> None:
    n = ht.shape[0]
    k = (xi[XI.HEAD] + 1) % n
    xi[XI.HEAD] = k
    if xi[XI.COUNT] < n:
        xi[XI.COUNT] += 1
    ht[k] = stamp
    for i in range(3):
        hx[k, i] = x[X.P + i]
        hx[k, 3 + i] = x[X.V + i]


@nb.njit(**JIT)
def step(stamp: int, ax: float, ay: float, az: float, x: np.ndarray, xi: np.ndarray,
         cfg: np.ndarray, icfg: np.ndarray, ht: np.ndarray, hx: np.ndarray) -> None:
    """Advance the observer to ``stamp`` with the world acceleration (gravity removed).

    The horizontal input is turned by the heading alignment (COSPSI, SINPSI).
    """
    c, s = x[X.COSPSI], x[X.SINPSI]
    a = (c * ax - s * ay, s * ax + c * ay, az)
    if xi[XI.HAS_TIME] == 0:
        xi[XI.HAS_TIME] = 1
        xi[XI.LAST] = stamp
        for i in range(3):
            x[X.A3 + i] = a[i] - x[X.B + i]
        _push_history(stamp, x, xi, ht, hx)
        return
    h = (stamp - xi[XI.LAST]) * 1e-9
    tau3 = cfg[C.TAU3]
    r = h / tau3
    qa, qb = cfg[C.QA], cfg[C.QB]
    for i in range(3):
        g = C.G + 6 * i
        ep, wp = _combined(x, xi, X.EP, X.SP, XI.TP, i, stamp,
                           cfg[C.ALPHA1])
        ev, wv = _combined(x, xi, X.EV, X.SV, XI.TV, i, stamp,
                           cfg[C.ALPHA2])
        act_p = wp > 0.0
        act_v = wv > 0.0
        leak = 0.0
        inj = 0.0
        db = 0.0
        if _still(xi, i, stamp, cfg):
            # zero-velocity rows: the velocity and the bias come from them alone, a position
            # reference moves x1 only (its noise must not pump the velocity)
            leak = cfg[g + 4] * ev
            db = cfg[g + 5] * ev
            inj = cfg[g] * ep
        elif act_p and act_v:
            leak = cfg[g + 1] * ep + cfg[g + 2] * ev
            db = cfg[g + 3] * ep
        elif act_p:
            leak = cfg[g + 1] * ep
            inj = cfg[g] * ep
            db = cfg[g + 3] * ep
        elif act_v:
            leak = cfg[g + 4] * ev
            db = cfg[g + 5] * ev
        u = a[i] - x[X.B + i]
        # eps^4 x3' = -k1 eps e1 - k2 eps^2 e2 - k3 (x3 - u), backward Euler (stiff)
        x3 = (x[X.A3 + i] + r * (u - leak)) / (1.0 + r)
        x[X.A3 + i] = x3
        x[X.V + i] += h * x3
        x[X.P + i] += h * x[X.V + i] - h * inj
        b = x[X.B + i] + h * db
        mb = cfg[C.MAXB]
        x[X.B + i] = min(mb, max(-mb, b))
        # covariance of (p, v, b): F P F^T + Q, F = [[1, h, 0], [0, 1, -h], [0, 0, 1]]
        o = X.COV + 9 * i
        p00, p01, p02 = x[o], x[o + 1], x[o + 2]
        p11, p12, p22 = x[o + 4], x[o + 5], x[o + 8]
        n00 = p00 + 2.0 * h * p01 + h * h * p11
        n01 = p01 + h * p11 - h * (p02 + h * p12)
        n02 = p02 + h * p12
        n11 = p11 - 2.0 * h * p12 + h * h * p22
        n12 = p12 - h * p22
        qah = qa * qa * h
        n00 += qah * h * h / 3.0
        n01 += qah * h / 2.0
        n11 += qah
        n22 = p22 + qb * qb * h
        x[o], x[o + 1], x[o + 2] = n00, n01, n02
        x[o + 3], x[o + 4], x[o + 5] = n01, n11, n12
        x[o + 6], x[o + 7], x[o + 8] = n02, n12, n22
    xi[XI.LAST] = stamp
    _push_history(stamp, x, xi, ht, hx)


@nb.njit(**JIT)
def _at_time(t: int, kind: int, axis: int, x: np.ndarray, xi: np.ndarray, ht: np.ndarray,
             hx: np.ndarray) -> float:
    """The position (kind 0) or velocity (kind 1) of ``axis`` at ``t``; NaN if too old."""
    n = ht.shape[0]
    head = xi[XI.HEAD]
    col = axis if kind == 0 else 3 + axis
    t_new = ht[head]
    if t >= t_new:   # after the newest sample: extrapolate with v (x3)
        dt = (t - t_new) * 1e-9
        if kind == 0:
            return hx[head, col] + hx[head, 3 + axis] * dt
        return hx[head, col] + x[X.A3 + axis] * dt
    k = head
    for _ in range(xi[XI.COUNT] - 1):
        j = (k - 1) % n
        if ht[j] <= t:
            w = (t - ht[j]) / (ht[k] - ht[j])
            return hx[j, col] + w * (hx[k, col] - hx[j, col])
        k = j
    return np.nan


@nb.njit(**JIT)
def _correct_history(t: int, axis: int, dp: float, dv: float, ddp: float, xi: np.ndarray,
                     ht: np.ndarray, hx: np.ndarray) -> None:
    """Add the re-propagated correction to the history entries after ``t``."""
    n = ht.shape[0]
    k = xi[XI.HEAD]
    for _ in range(xi[XI.COUNT]):
        if ht[k] <= t:
            break
        tau = (ht[k] - t) * 1e-9
        hx[k, axis] += dp * tau + ddp * tau * tau
        hx[k, 3 + axis] += dv * tau
        k = (k - 1) % n


@nb.njit(**JIT)
def fuse(t: int, src: int, kind: int, z0: float, z1: float, z2: float, s0: float,
         s1: float, s2: float, x: np.ndarray, xi: np.ndarray, cfg: np.ndarray,
         icfg: np.ndarray, ht: np.ndarray, hx: np.ndarray, period_s: float) -> int:
    """Fuse one row measured at ``t`` (kind 0 position, 1 velocity; NaN = unmeasured axis).

    ``period_s``: the source's interval, over which the held innovation acts (the
    covariance update's equivalent gain). Returns a :class:`FuseStatus` code.
    """
    if xi[XI.HAS_TIME] == 0:
        return FS.LATE
    now = xi[XI.LAST]
    if t < now - icfg[CI.HISTORY]:
        return FS.LATE
    z = (z0, z1, z2)
    sg = (s0, s1, s2)
    e = np.full(3, np.nan)
    d2 = 0.0
    dof = 0
    init_bit = XI.INITP if kind == 0 else XI.INITV
    fresh = False
    for i in range(3):
        if np.isfinite(z[i]) and np.isfinite(sg[i]):
            val = _at_time(t, kind, i, x, xi, ht, hx)
            if not np.isfinite(val):
                return FS.LATE
            e[i] = val - z[i]
            if (xi[init_bit] >> i) & 1 == 0:
                fresh = True
            o = X.COV + 9 * i + (0 if kind == 0 else 4)
            d2 += e[i] * e[i] / (x[o] + sg[i] * sg[i])
            dof += 1
    if dof == 0:
        return FS.EMPTY
    gate = cfg[C.GATE1] if dof == 1 else (cfg[C.GATE2] if dof == 2 else cfg[C.GATE3])
    status = FS.ACCEPTED
    # back after an outage (no accepted row of this source on these axes within the
    # timeout): reset to it, as ArduPilot reset to GPS on recovery; the covariance, grown
    # by a model that does not know the drift it missed, would gate the return out
    back = src != ZUPT
    ot = XI.TP if kind == 0 else XI.TV
    for i in range(3):
        if np.isfinite(e[i]):
            tl = xi[ot + 3 * src + i]
            if tl == 0 or now - tl <= icfg[CI.TIMEOUT]:
                back = False
    if fresh:
        status = FS.INITIALISED
    elif back and d2 > gate:
        status = FS.RESET
    elif d2 > gate:
        if xi[XI.REJ + src] == 0:
            xi[XI.REJ + src] = t
        if t - xi[XI.REJ + src] < icfg[CI.RESET_AFTER]:
            return FS.REJECTED
        status = FS.RESET
    xi[XI.REJ + src] = 0
    hold = min(icfg[CI.TIMEOUT], int(2.0 * period_s * 1e9) + (now - t))
    # the later rows measured since t, not yet due, will replace this one: re-propagate
    # its correction over one source interval at most (a held innovation applied over the
    # whole delay would over-correct)
    tau = min((now - t) * 1e-9, period_s)
    for i in range(3):
        if not np.isfinite(e[i]):
            continue
        g = C.G + 6 * i
        o = X.COV + 9 * i
        if status != FS.ACCEPTED:
            # set the state to the reference (at t, shifted to now) and restart the axis
            if kind == 0:
                x[X.P + i] -= e[i]
                p11, p22 = x[o + 4], x[o + 8]
                for k in range(9):
                    x[o + k] = 0.0
                x[o] = sg[i] * sg[i]
                x[o + 4] = p11
                x[o + 8] = p22
                for src2 in range(N_SOURCES):
                    x[X.EP + 3 * src2 + i] = 0.0
                xi[XI.TP + 3 * src + i] = t
                xi[XI.HP + 3 * src + i] = hold
                x[X.SP + 3 * src + i] = sg[i]
                xi[XI.INITP] |= 1 << i
            else:
                x[X.V + i] -= e[i]
                x[o + 4] = sg[i] * sg[i]
                x[o + 1] = x[o + 3] = x[o + 5] = x[o + 7] = 0.0
                for src2 in range(N_SOURCES):
                    x[X.EV + 3 * src2 + i] = 0.0
                xi[XI.TV + 3 * src + i] = t
                xi[XI.HV + 3 * src + i] = hold
                x[X.SV + 3 * src + i] = sg[i]
                xi[XI.INITV] |= 1 << i
            _shift_history(t, i, kind, -e[i], xi, ht, hx)
            continue
        j = 3 * src + i
        if kind == 0:
            ep_old, wp_old = _combined(x, xi, X.EP, X.SP, XI.TP, i, now,
                                       cfg[C.ALPHA1])
            x[X.EP + j] = e[i]
            x[X.SP + j] = sg[i]
            xi[XI.TP + j] = t
            xi[XI.HP + j] = hold
            ep_new, wp_new = _combined(x, xi, X.EP, X.SP, XI.TP, i, now,
                                       cfg[C.ALPHA1])
            d = ep_new - ep_old
            with_v = _combined(x, xi, X.EV, X.SV, XI.TV, i, now,
                               cfg[C.ALPHA2])[1] > 0.0
            c1 = cfg[g + 1]
            inj = 0.0 if with_v else cfg[g]
            if _still(xi, i, now, cfg):
                c1 = 0.0
                inj = cfg[g]
            dv = -c1 * d
            dp = -inj * d
            db = cfg[g + 3] * d if c1 != 0.0 else 0.0
            # equivalent discrete gain of the held innovation over the source's interval,
            # this source's share of the weight
            share = (1.0 / (sg[i] * sg[i])) / wp_new
            k0 = share * (inj * period_s + 0.5 * c1 * period_s * period_s)
            k1 = share * c1 * period_s
            k2 = -share * cfg[g + 3] * period_s if c1 != 0.0 else 0.0
            hrow = 0
        else:
            ev_old, wv_old = _combined(x, xi, X.EV, X.SV, XI.TV, i, now,
                                       cfg[C.ALPHA2])
            x[X.EV + j] = e[i]
            x[X.SV + j] = sg[i]
            xi[XI.TV + j] = t
            xi[XI.HV + j] = hold
            ev_new, wv_new = _combined(x, xi, X.EV, X.SV, XI.TV, i, now,
                                       cfg[C.ALPHA2])
            d = ev_new - ev_old
            with_p = _combined(x, xi, X.EP, X.SP, XI.TP, i, now,
                               cfg[C.ALPHA1])[1] > 0.0
            with_p = with_p and not _still(xi, i, now, cfg)
            c2 = cfg[g + 2] if with_p else cfg[g + 4]
            dv = -c2 * d
            dp = 0.0
            db = 0.0 if with_p else cfg[g + 5] * d
            share = (1.0 / (sg[i] * sg[i])) / wv_new
            k0 = share * 0.5 * c2 * period_s * period_s
            k1 = share * c2 * period_s
            k2 = 0.0 if with_p else -share * cfg[g + 5] * period_s
            hrow = 1
        # the correction this row would have applied since t (closed-form re-propagation)
        x[X.B + i] += db * tau
        x[X.V + i] += dv * tau
        x[X.P + i] += dp * tau + 0.5 * dv * tau * tau
        _correct_history(t, i, dp, dv, 0.5 * dv, xi, ht, hx)
        _joseph(x, o, hrow, k0, k1, k2, sg[i] * sg[i])
    return status


@nb.njit(**JIT)
def _shift_history(t: int, axis: int, kind: int, d: float, xi: np.ndarray, ht: np.ndarray,
                   hx: np.ndarray) -> None:
    """Shift p (kind 0) or v (kind 1) of the whole history by ``d`` (a reset)."""
    n = ht.shape[0]
    k = xi[XI.HEAD]
    col = axis if kind == 0 else 3 + axis
    for _ in range(xi[XI.COUNT]):
        hx[k, col] += d
        k = (k - 1) % n


@nb.njit(**JIT)
def _joseph(x: np.ndarray, o: int, hrow: int, k0: float, k1: float, k2: float,
            r: float) -> None:
    """P = (I - K H) P (I - K H)^T + K r K^T for the row measuring state ``hrow``."""
    p = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            p[a, b] = x[o + 3 * a + b]
    kv = (k0, k1, k2)
    m = np.eye(3)
    for a in range(3):
        m[a, hrow] -= kv[a]
    q = m @ p @ m.T
    for a in range(3):
        for b in range(3):
            x[o + 3 * a + b] = q[a, b] + kv[a] * r * kv[b]


@nb.njit(**JIT)
def zero_velocity(stamp: int, x: np.ndarray, xi: np.ndarray, cfg: np.ndarray,
                  icfg: np.ndarray, ht: np.ndarray, hx: np.ndarray) -> int:
    """The stillness detector's zero-velocity pseudo-row (every ZPERIOD while still)."""
    if stamp - xi[XI.LAST_ZUPT] < cfg[C.ZPERIOD] * 1e9:
        return -1
    xi[XI.LAST_ZUPT] = stamp
    s = cfg[C.ZSIG]
    return fuse(stamp, 5, 1, 0.0, 0.0, 0.0, s, s, s, x, xi, cfg, icfg, ht, hx,
                cfg[C.ZPERIOD])


@nb.njit(**JIT)
def step_batch(stamps: np.ndarray, aw: np.ndarray, ok: np.ndarray, still: np.ndarray,
               x: np.ndarray, xi: np.ndarray, cfg: np.ndarray, icfg: np.ndarray,
               ht: np.ndarray, hx: np.ndarray, out: np.ndarray, counts: np.ndarray) -> None:
    """:func:`step` (and the zero-velocity row while still) for every sample with ``ok``.

    ``out[k]`` gets the published values (:data:`OUT` layout) after sample k.
    """
    for k in range(stamps.shape[0]):
        if ok[k]:
            step(stamps[k], aw[k, 0], aw[k, 1], aw[k, 2], x, xi, cfg, icfg, ht, hx)
            if still[k]:
                st = zero_velocity(stamps[k], x, xi, cfg, icfg, ht, hx)
                if st >= 0:
                    counts[5, st] += 1
        outputs(x, out[k])


#: what is published per sample: p, v, x3, b (3 each), then the variances of p, v, b
OUT = layout('AidedOut', ('P', 3), ('V', 3), ('A3', 3), ('B', 3), ('PVAR', 3), ('VVAR', 3),
             ('BVAR', 3))


@nb.njit(**JIT)
def outputs(x: np.ndarray, o: np.ndarray) -> None:
    """Copy the published values of the state into ``o`` (:data:`OUT`)."""
    for i in range(3):
        o[OUT.P + i] = x[X.P + i]
        o[OUT.V + i] = x[X.V + i]
        o[OUT.A3 + i] = x[X.A3 + i]
        o[OUT.B + i] = x[X.B + i]
        c = X.COV + 9 * i
        o[OUT.PVAR + i] = x[c]
        o[OUT.VVAR + i] = x[c + 4]
        o[OUT.BVAR + i] = x[c + 8]
