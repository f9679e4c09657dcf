"""The ``orbit`` estimator: the periodic steady state itself, by shooting, refined to h -> 0.

The steady response of eq. 1 to ``a(t) = A sin(w t)`` is a periodic orbit: a start state
``x*`` that the period map ``Phi_T`` (one period of the integrator) returns to itself.
Waiting for it is slow - the slow pair of the integrator (and its nonlinear counterpart)
takes hundreds to thousands of seconds to settle, so a fit of any practical record still
carries its transient, mostly in x1.  This estimator computes ``x*`` instead:

1. **Shooting.**  Newton on ``Phi_T(x) - x = 0`` for the package's own implicit method at
   ``N`` samples per period (``dt = max_step = T/N``), every lane of a sweep batched
   (:func:`~double_integrator_ros.core.kernels.period_lanes`, which returns the end state,
   the monodromy matrix from the variational equation of backward Euler and the period's
   Fourier sums).  Steps are damped by backtracking on the scaled residual (the map is
   not smooth where ``|e|^a3`` or the k1/k2 powers pass through zero, and a full Newton
   step can cycle).  A lane is done when the Newton step would change its fundamental by
   less than ``newton_tol`` (relative, known from the tangent's Fourier sums); the
   fundamental is then corrected by that step.  Linear sets start at each level from their
   exact periodic state (:func:`~..analytic.periodic_state`), nonlinear ones at the first
   level from the periodic state of the linear set with the same eps and k, then from
   their orbits of the levels before, extrapolated linearly in h (the orbit's start
   state moves by O(h) with the step).
2. **The harmonic over one period.**  With a whole period of N samples the sine/cosine
   fit is the discrete Fourier coefficient; no transient, no window.
3. **Step refinement.**  Levels ``N = samples0 * 2^i``; the complex fundamentals of
   consecutive levels form a Richardson (Romberg) table in ``h = T/N`` (backward Euler's
   error has the expansion c1 h + c2 h^2 + ...); the estimate of a level is the table's
   highest entry (order <= ``order``), and a lane stops when that estimate moved by less
   than ``tol_db`` and ``tol_deg`` (every signal, x1 included) from the level before, after
   at least ``min_levels`` levels.  That last move is the reported check.

Also reported: the Floquet multipliers' largest modulus (> 1: the orbit is unstable and a
long simulation leaves it), the plain halving change of the un-extrapolated harmonics,
THD, R^2 and offset of the finest level's period.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ... import kernels
from ...errors import ConfigError
from ...params import IntegratorParams, params_table
from .. import analytic
from .grid import parse_freq_grid
from .orbit_result import OrbitSweep

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Smallest damping factor of a Newton step before a level gives the lane up.
_MIN_LAMBDA = 2.0 ** -12


@dataclass(frozen=True)
class OrbitOptions:
    """Settings of the orbit estimator (checked on construction).

    Attributes
    ----------
    samples0, levels
        Samples per period of the coarsest level and the number of levels (each doubles
        N): N runs from ``samples0`` to ``samples0 * 2^(levels - 1)``.
    order, min_levels
        Highest Richardson order, and the fewest levels a lane takes before its move may
        stop it.
    tol_db, tol_deg
        Stop when the estimate moves by less than these (gain dB, phase deg) on every
        signal.
    newton_tol, max_newton
        A level's shooting is done when the Newton step changes the fundamental by less
        than ``newton_tol`` of its amplitude; at most ``max_newton`` period maps per level.
    harmonics
        Harmonics of the period's Fourier sums (THD), below N/2.
    """

    samples0: int = 32
    levels: int = 10
    order: int = 3
    min_levels: int = 3
    tol_db: float = 1e-3
    tol_deg: float = 1e-2
    newton_tol: float = 1e-6
    max_newton: int = 60
    harmonics: int = 5

    def __post_init__(self) -> None:
        for name, lo in (('samples0', 8), ('levels', 1), ('order', 0), ('min_levels', 1),
                         ('max_newton', 1), ('harmonics', 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v or v < lo:
                msg = f'{name} must be an integer >= {lo}, got {v!r}'
                raise ConfigError(msg)
            object.__setattr__(self, name, int(v))
        if 2 * self.harmonics >= self.samples0:
            msg = (f'harmonics must be below samples0/2 = {self.samples0 // 2}, '
                   f'got {self.harmonics!r}')
            raise ConfigError(msg)
        for name in ('tol_db', 'tol_deg', 'newton_tol'):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0.0):
                msg = f'{name} must be finite and > 0, got {getattr(self, name)!r}'
                raise ConfigError(msg)
            object.__setattr__(self, name, v)

    def samples(self, level: int) -> int:
        """Samples per period at ``level`` (0-based)."""
        return self.samples0 * 2 ** level

    def refined(self) -> OrbitOptions:
        """The cross-check of these settings: another step sequence, ten times tighter.

        N starts at 1.5 ``samples0``, the tolerances are a tenth, two more levels.
        """
        return dataclasses.replace(self, samples0=self.samples0 * 3 // 2,
                                   tol_db=self.tol_db / 10.0, tol_deg=self.tol_deg / 10.0,
                                   levels=self.levels + 2)


@dataclass
class _Lanes:
    """The lanes of an orbit sweep: parameters, inputs, scales and the groups' order."""

    table: FloatArray
    lane_param: IntArray
    amp: FloatArray
    freq: FloatArray
    linear: npt.NDArray[np.bool_]
    scale: FloatArray          # (L, 3): A/w^2, A/w, A (the ideal sizes of x1, x2, x3)
    harmonics: int

    def period(self, sel: IntArray, x0: FloatArray, n: int
               ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """One period of the lanes ``sel`` from ``x0`` at n samples per period."""
        f = self.freq[sel]
        key = np.lexsort((self.linear[sel], f))
        fs, lin = f[key], self.linear[sel][key]
        cut = np.flatnonzero((np.diff(fs) != 0.0) | (np.diff(lin) != 0)) + 1
        starts: list[int] = []
        for a, b in zip(np.r_[0, cut], np.r_[cut, fs.size], strict=True):
            starts.extend(range(int(a), int(b), kernels.LANE_GROUP))
        gstart = np.array(starts + [fs.size], dtype=np.int64)
        m = sel.size
        x_end = np.empty((m, 3))
        mono = np.empty((m, 3, 3))
        sums = np.empty((m, 3, 2 * self.harmonics + 2))
        dfund = np.empty((m, 3, 3, 2))
        kernels.period_lanes(self.table, np.ascontiguousarray(self.lane_param[sel]), gstart,
                             key.astype(np.int64), np.full(gstart.size - 1, n, np.int64),
                             np.ascontiguousarray(self.amp[sel]), np.ascontiguousarray(x0),
                             np.ascontiguousarray(f), self.harmonics, x_end, mono, sums,
                             dfund)
        return x_end, mono, sums, dfund


@dataclass
class _Level:
    """What one level's shooting gave for its lanes (NaN / False where it failed)."""

    ok: npt.NDArray[np.bool_]
    x: FloatArray              # the orbit's start state (Newton-corrected)
    fund: npt.NDArray[np.complex128]   # (m, 3) corrected fundamental s1 + i c1 (absolute)
    sums: FloatArray
    floquet: FloatArray
    periods: IntArray


def _shoot(lanes: _Lanes, sel: IntArray, x_start: FloatArray, n: int,
           opt: OrbitOptions) -> _Level:
    """Damped Newton on the period map of the lanes ``sel`` at n samples per period."""
    m = sel.size
    scale = lanes.scale[sel]
    x = np.array(x_start, dtype=np.float64)
    d = np.zeros((m, 3))
    lam = np.ones(m)
    phi = np.full(m, np.inf)
    out = _Level(ok=np.zeros(m, dtype=np.bool_), x=x.copy(),
                 fund=np.full((m, 3), np.nan, dtype=np.complex128),
                 sums=np.full((m, 3, 2 * lanes.harmonics + 2), np.nan),
                 floquet=np.full(m, np.nan), periods=np.zeros(m, dtype=np.int64))
    act = np.arange(m)
    eye = np.eye(3)
    for _ in range(opt.max_newton):
        if act.size == 0:
            break
        xt = x[act] + lam[act, None] * d[act]
        x_end, mono, sums, dfund = lanes.period(sel[act], xt, n)
        out.periods[act] += 1
        r = x_end - xt
        with np.errstate(invalid='ignore', over='ignore'):
            ph = np.sqrt(np.sum((r / scale[act]) ** 2, axis=1))
        good = np.isfinite(ph) & (ph <= (1.0 - 1e-4 * lam[act]) * phi[act])
        stop = np.zeros(act.size, dtype=np.bool_)   # given up or done
        lam[act[~good]] *= 0.5
        stop[~good] = lam[act[~good]] < _MIN_LAMBDA
        g = np.flatnonzero(good)
        acc = act[g]
        x[acc] = xt[g]
        phi[acc] = ph[g]
        lam[acc] = 1.0
        a_mat = eye[None] - mono[g]
        solvable = np.isfinite(a_mat).all(axis=(1, 2)) & (np.abs(np.linalg.det(a_mat)) > 0.0)
        dn = np.zeros((g.size, 3))
        if np.any(solvable):
            dn[solvable] = np.linalg.solve(a_mat[solvable], r[g][solvable][..., None])[..., 0]
        stop[g[~solvable]] = True
        d[acc] = dn
        fund = sums[g, :, 2] + 1j * sums[g, :, 3]
        dfd = (np.einsum('lic,lc->li', dfund[g, :, :, 0], dn)
               + 1j * np.einsum('lic,lc->li', dfund[g, :, :, 1], dn))
        small = (np.all(np.abs(dfd) <= opt.newton_tol * np.abs(fund), axis=1)
                 & np.all(np.abs(dn) <= 1e-3 * scale[acc], axis=1) & solvable)
        done = acc[small]
        gs = g[small]
        out.ok[done] = True
        out.x[done] = xt[gs] + dn[small]
        out.fund[done] = fund[small] + dfd[small]
        out.sums[done] = sums[gs]
        out.floquet[done] = np.max(np.abs(np.linalg.eigvals(mono[gs])), axis=1)
        stop[gs] = True
        act = act[~stop]
    return out


def _start_states(lanes: _Lanes, plist: Sequence[IntegratorParams], sel: IntArray,
                  n: int) -> FloatArray:
    """Periodic states at n samples per period of the linear set of each lane's eps, k."""
    x = np.zeros((sel.size, 3))
    for ip, p in enumerate(plist):
        lin = IntegratorParams(epsilon=p.epsilon, k1=p.k1, k2=p.k2, k3=p.k3, alpha3=1.0)
        mine = np.flatnonzero(lanes.lane_param[sel] == ip)
        for f in np.unique(lanes.freq[sel[mine]]):
            at = mine[lanes.freq[sel[mine]] == f]
            h = 1.0 / (f * n)
            x[at] = analytic.periodic_state(lin, f, lanes.amp[sel[at]], h, 'implicit', h)
    return x


def _db_deg(ratio: npt.NDArray[np.complex128]) -> tuple[FloatArray, FloatArray]:
    with np.errstate(divide='ignore', invalid='ignore'):
        return 20.0 * np.log10(np.abs(ratio)), np.degrees(np.angle(ratio))


def orbit_sweep(params_list: IntegratorParams | Sequence[IntegratorParams],
                amplitudes: npt.ArrayLike, freqs_hz: str | npt.ArrayLike,
                options: OrbitOptions | None = None) -> OrbitSweep:
    """The periodic steady state of every (parameter set, amplitude, frequency), h -> 0.

    Parameters
    ----------
    params_list
        One or more parameter sets (P).
    amplitudes
        Input amplitudes A_m (A values, > 0).
    freqs_hz
        Frequencies (F values, Hz) or a spec for :func:`~.grid.parse_freq_grid`.
    options
        :class:`OrbitOptions` (default ``OrbitOptions()``).

    Returns
    -------
    OrbitSweep
        Arrays of shape ``(P, A, F, 3)`` (see the module docstring for the method).
    """
    opt = options or OrbitOptions()
    plist = ((params_list,) if isinstance(params_list, IntegratorParams)
             else tuple(params_list))
    if not plist or not all(isinstance(p, IntegratorParams) for p in plist):
        msg = f'orbit_sweep needs IntegratorParams, got {params_list!r}'
        raise ConfigError(msg)
    amps = np.atleast_1d(np.asarray(amplitudes, dtype=np.float64))
    if amps.ndim != 1 or amps.size == 0 or not np.all(np.isfinite(amps) & (amps > 0.0)):
        msg = f'amplitudes must be a non-empty list of finite values > 0, got {amplitudes!r}'
        raise ConfigError(msg)
    freqs = parse_freq_grid(freqs_hz)
    n_p, n_a, n_f = len(plist), amps.size, freqs.size
    lp = np.repeat(np.arange(n_p, dtype=np.int64), n_a * n_f)
    amp = np.tile(np.repeat(amps, n_f), n_p)
    freq = np.tile(freqs, n_p * n_a)
    w = 2.0 * np.pi * freq
    linear = np.array([plist[i].is_linear for i in lp], dtype=np.bool_)
    lanes = _Lanes(table=params_table(list(plist)), lane_param=lp, amp=amp, freq=freq,
                   linear=linear, scale=np.stack([amp / w ** 2, amp / w, amp], axis=1),
                   harmonics=opt.harmonics)
    n_lanes = lp.size
    nan3 = np.full((n_lanes, 3), np.nan)
    best = np.full((n_lanes, 3), np.nan, dtype=np.complex128)
    check_db, check_deg = nan3.copy(), nan3.copy()
    halving_db, halving_deg = nan3.copy(), nan3.copy()
    sums = np.full((n_lanes, 3, 2 * opt.harmonics + 2), np.nan)
    floquet = np.full(n_lanes, np.nan)
    samples = np.zeros(n_lanes, dtype=np.int64)
    periods = np.zeros(n_lanes, dtype=np.int64)
    steps = np.zeros(n_lanes, dtype=np.int64)
    depth = np.zeros(n_lanes, dtype=np.int64)
    table = np.full((n_lanes, opt.order + 1, 3), np.nan, dtype=np.complex128)
    all_lanes = np.arange(n_lanes)
    x = _start_states(lanes, plist, all_lanes, opt.samples0)
    x_before = np.full((n_lanes, 3), np.nan)      # the orbit of the level before x's
    act = all_lanes
    for level in range(opt.levels):
        n = opt.samples(level)
        lin = act[linear[act]]
        if lin.size:
            x[lin] = _start_states(lanes, plist, lin, n)
        start = x[act].copy()
        two = ~linear[act] & (depth[act] >= 2)
        start[two] += 0.5 * (x[act[two]] - x_before[act[two]])
        r = _shoot(lanes, act, start, n, opt)
        periods[act] += r.periods
        steps[act] += r.periods * n
        depth[act[~r.ok]] = 0
        ok = act[r.ok]
        x_before[ok] = x[ok]
        x[ok] = r.x[r.ok]
        g0 = r.fund[r.ok] / amp[ok, None]
        row = np.full((ok.size, opt.order + 1, 3), np.nan, dtype=np.complex128)
        row[:, 0] = g0
        for o in range(1, opt.order + 1):
            has = depth[ok] >= o
            fac = 2.0 ** o
            row[has, o] = (fac * row[has, o - 1] - table[ok[has], o - 1]) / (fac - 1.0)
        depth[ok] += 1
        top = np.minimum(depth[ok] - 1, opt.order)
        est = row[np.arange(ok.size), top]
        again = depth[ok] >= 2
        dg, dp = _db_deg(est[again] / best[ok[again]])
        check_db[ok[again]], check_deg[ok[again]] = dg, dp
        hg, hp = _db_deg(g0[again] / table[ok[again], 0])
        halving_db[ok[again]], halving_deg[ok[again]] = hg, hp
        table[ok] = row
        best[ok] = est
        sums[ok] = r.sums[r.ok]
        floquet[ok] = r.floquet[r.ok]
        samples[ok] = n
        moved = (np.abs(check_db[ok]) < opt.tol_db) & (np.abs(check_deg[ok]) < opt.tol_deg)
        stop = np.zeros(n_lanes, dtype=np.bool_)
        stop[ok] = (depth[ok] >= max(opt.min_levels, 2)) & np.all(moved, axis=1)
        act = act[~stop[act]]
        if act.size == 0:
            break
    return OrbitSweep.build(params=plist, amplitudes=amps, freq_hz=freqs, options=opt,
                            harmonic=best, check_db=check_db, check_deg=check_deg,
                            halving_db=halving_db, halving_deg=halving_deg, sums=sums,
                            floquet=floquet, samples=samples, periods=periods, steps=steps,
                            x0=x)
