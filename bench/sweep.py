"""Benchmark of the frequency sweep on the paper's whole Fig. 1 grid.

Grid: alpha3 in {0.3, 0.5, 1} x R in {3, 4, 5}, k = (0.1, 0.1, 1), A = 1,
f = 0.1:0.5:100 Hz (200 frequencies), 50000 samples at dt = 1 ms: 1800 lanes, 9e7 samples.

Prints
  1. the time of the whole grid with the package (``run_sweep``, implicit, steady) at each
     requested ``max_step`` and, between consecutive steps (each half the previous), the
     largest change of gain and phase per signal: convergence evidence (first order:
     the change on halving is about the remaining error);
  2. the issue-2 goal: the package's implicit batch (``kernels.run_lanes``) against a
     compiled explicit-Euler loop written here (numba, parallel over the same lanes, same
     input array, same output array), both at dt = max_step = 1 ms; ratio (goal <= 3x).
     For reference also an Euler loop that uses the package's vector power
     (``core.vecpow``) 4 lanes at a time, to show what part of the speed that power is.

Times are wall-clock on whatever the machine is doing; only the ratios measured in the
same run mean something.  Usage: ``.venv/bin/python bench/sweep.py [--max-steps 1e-3,5e-4]
[--reduced N]`` (``--reduced N`` takes every N-th frequency, for a quick look).
"""

from __future__ import annotations

import argparse
import math
import time

import numba as nb
import numpy as np

from double_integrator_ros.core import IntegratorParams, kernels, vecpow
from double_integrator_ros.core.analysis import analytic
from double_integrator_ros.core.analysis.sweep import SIGNALS, parse_freq_grid, run_sweep, wrap_deg
from double_integrator_ros.core.params import MIN_MAX_STEP_S, params_table


@nb.njit(inline='always', cache=True)
def _sp(z: float, a: float) -> float:
    if z > 0.0:
        return z ** a
    if z < 0.0:
        return -((-z) ** a)
    return 0.0


@nb.njit(parallel=True, cache=True)
def euler_baseline(table: np.ndarray, lane_param: np.ndarray, h: float, a: np.ndarray,
                   out: np.ndarray) -> None:
    """Paper's recursion x[k+1] = x[k] + h f(x[k], a[k]) of eq. 1, written directly."""
    for lane in nb.prange(a.shape[0]):
        p = table[lane_param[lane]]
        eps, k1, k2, k3, a3, a2, a1 = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
        e4 = eps ** 4
        x1 = 0.0
        x2 = 0.0
        x3 = 0.0
        out[lane, 0, 0] = 0.0
        out[lane, 0, 1] = 0.0
        out[lane, 0, 2] = 0.0
        for k in range(1, a.shape[1]):
            d3 = -(k1 * _sp(eps * x1, a1) + k2 * _sp(eps * eps * x2, a2)
                   + k3 * _sp(x3 - a[lane, k - 1], a3)) / e4
            x1, x2, x3 = x1 + h * x2, x2 + h * x3, x3 + h * d3
            out[lane, k, 0] = x1
            out[lane, k, 1] = x2
            out[lane, k, 2] = x3


@nb.njit(parallel=True, cache=True)
def euler_vector_baseline(table: np.ndarray, lane_param: np.ndarray, h: float, a: np.ndarray,
                          out: np.ndarray) -> None:
    """The same recursion with the package's vector power, 4 lanes per call (a reference).

    Not the issue's baseline: it shows how much of the implicit method's speed is the
    vector power, which an explicit loop written for it could use as well.
    """
    n_lanes = a.shape[0]
    g = vecpow.WIDTH
    for grp in nb.prange((n_lanes + g - 1) // g):
        l0 = grp * g
        w = min(g, n_lanes - l0)
        # rows: |eps x1|, |eps^2 x2|, |x3 - a|, a1, a2, a3, and their powers
        s = np.ones((9, g))
        x = np.zeros((3, g))
        pr = np.zeros((5, g))                       # eps, k1, k2, k3, eps^4
        for j in range(w):
            p = table[lane_param[l0 + j]]
            pr[0, j], pr[1, j], pr[2, j], pr[3, j] = p[0], p[1], p[2], p[3]
            pr[4, j] = p[0] ** 4
            s[3, j], s[4, j], s[5, j] = p[6], p[5], p[4]
            out[l0 + j, 0, 0] = 0.0
            out[l0 + j, 0, 1] = 0.0
            out[l0 + j, 0, 2] = 0.0
        for k in range(1, a.shape[1]):
            for j in range(w):
                s[0, j] = abs(pr[0, j] * x[0, j])
                s[1, j] = abs(pr[0, j] * pr[0, j] * x[1, j])
                s[2, j] = abs(x[2, j] - a[l0 + j, k - 1])
            vecpow.pow_rows(s, 0, 6, 3, w)
            vecpow.pow_rows(s, 1, 7, 4, w)
            vecpow.pow_rows(s, 2, 8, 5, w)
            for j in range(w):
                eps = pr[0, j]
                f1 = math.copysign(s[6, j], eps * x[0, j]) if x[0, j] != 0.0 else 0.0
                f2 = math.copysign(s[7, j], x[1, j]) if x[1, j] != 0.0 else 0.0
                e = x[2, j] - a[l0 + j, k - 1]
                f3 = math.copysign(s[8, j], e) if e != 0.0 else 0.0
                d3 = -(pr[1, j] * f1 + pr[2, j] * f2 + pr[3, j] * f3) / pr[4, j]
                x1, x2, x3 = x[0, j], x[1, j], x[2, j]
                x[0, j], x[1, j], x[2, j] = x1 + h * x2, x2 + h * x3, x3 + h * d3
                out[l0 + j, k, 0] = x[0, j]
                out[l0 + j, k, 1] = x[1, j]
                out[l0 + j, k, 2] = x[2, j]


def fig1_params() -> list[IntegratorParams]:
    """The nine parameter sets of the paper's Fig. 1."""
    return [IntegratorParams.from_R(r, k1=0.1, k2=0.1, k3=1.0, alpha3=a3)
            for a3 in (0.3, 0.5, 1.0) for r in (3.0, 4.0, 5.0)]


def _complex(res: object) -> np.ndarray:
    return 10.0 ** (res.gain_db / 20.0) * np.exp(1j * np.radians(res.phase_deg))


def _db_deg_err(h: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r = h / ref
    return (np.abs(20.0 * np.log10(np.abs(r))).max(axis=(0, 1, 2)),
            np.abs(np.degrees(np.angle(r))).max(axis=(0, 1, 2)))


def _fmt(g: np.ndarray, p: np.ndarray) -> str:
    return ', '.join(f'{s} {a:.3f} dB/{b:.2f} deg' for s, a, b in zip(SIGNALS, g, p,
                                                                       strict=True))


def bench_sweeps(freqs: np.ndarray, steps: list[float], n: int) -> None:
    """Whole-grid sweeps at each max_step; changes between consecutive steps.

    Also the Richardson extrapolation ``2 H(h/2) - H(h)`` of consecutive steps (backward
    Euler is first order), and for the linear sets the distance of raw and extrapolated
    responses to the ``max_step -> 0`` limit of the discrete response (the response to the
    linearly interpolated 1 kHz samples), computed analytically at the smallest max_step the
    package accepts (core.params.MIN_MAX_STEP_S, 1 us).
    """
    plist = fig1_params()
    lin = [i for i, p in enumerate(plist) if p.is_linear]
    limit = np.stack([analytic.discrete_response(plist[i], freqs, 1e-3, 'implicit', MIN_MAX_STEP_S)
                      for i in lin])[:, None]
    prev = None
    prev_rich = None
    base_t = None
    for h in steps:
        t0 = time.perf_counter()
        res = run_sweep(plist, [1.0], freqs, n_samples=n, method='implicit', max_step=h,
                        progress=None)
        el = time.perf_counter() - t0
        base_t = base_t or el
        print(f'run_sweep Fig. 1 grid ({len(plist)} sets x {freqs.size} freqs x {n} samples),'
              f' implicit, max_step={h:g} s: {el:.1f} s  (x{el / base_t:.2f} of the first)')
        lin = [i for i, p in enumerate(plist) if p.is_linear]
        dev = np.abs(res.gain_db[lin] - res.analytic_gain_db[lin]).max()
        print(f'    linear sets: max |steady fit - discrete eq. 12| = {dev:.2g} dB')
        cont = np.abs(res.gain_db[lin] - res.eq12_gain_db[lin]).max(axis=(0, 1, 2))
        contp = np.abs(wrap_deg(res.phase_deg[lin] - res.eq12_phase_deg[lin])).max(
            axis=(0, 1, 2))
        print('    linear sets vs continuous eq. 12 (discretisation + 1 kHz sampling): '
              + ', '.join(f'{s} {g:.3f} dB/{p:.2f} deg' for s, g, p in zip(SIGNALS, cont, contp,
                                                                         strict=True)))
        r2min = np.nanmin(res.r2, axis=(0, 1, 2))
        trmax = np.nanmax(np.abs(res.transient_db), axis=(0, 1, 2))
        print('    min R^2 ' + ', '.join(f'{s} {v:.3f}' for s, v in zip(SIGNALS, r2min,
                                                                    strict=True))
              + ';  max |transient| ' + ', '.join(f'{s} {v:.3f} dB' for s, v in
                                                   zip(SIGNALS, trmax, strict=True)))
        print('    linear sets vs h -> 0 limit (raw): '
              + _fmt(*_db_deg_err(_complex(res)[lin], limit)))
        if prev is not None:
            rich = 2.0 * _complex(res) - _complex(prev)
            print(f'    Richardson (max_step {prev.max_step:g}, {h:g}), linear sets vs limit: '
                  + _fmt(*_db_deg_err(rich[lin], limit)))
            if prev_rich is not None:
                print('    Richardson change from the previous pair (all sets, all f): '
                      + _fmt(*_db_deg_err(rich, prev_rich)))
            prev_rich = rich
            dg = np.abs(res.gain_db - prev.gain_db)
            dp = np.abs(wrap_deg(res.phase_deg - prev.phase_deg))
            for band, sel in (('f <= 20 Hz', freqs <= 20.0), ('all f', freqs > 0)):
                print(f'    change from max_step={prev.max_step:g} ({band}): '
                      + ', '.join(f'{s} {dg[:, :, sel, j].max():.3f} dB/'
                                  f'{dp[:, :, sel, j].max():.2f} deg'
                                  for j, s in enumerate(SIGNALS)))
        prev = res


def bench_issue2(freqs: np.ndarray, n: int, repeats: int) -> None:
    """Package implicit batch vs the explicit-Euler loop above, same lanes, 1 ms step."""
    plist = fig1_params()
    table = params_table(plist)
    n_f = freqs.size
    lane_p = np.repeat(np.arange(len(plist), dtype=np.int64), n_f)
    lane_f = np.tile(freqs, len(plist))
    chunk = 160                                   # as run_sweep: bounded memory per chunk
    t = np.arange(n) * 1e-3
    dts = np.full(n, 1e-3)
    # compile both outside the timing
    a0 = np.zeros((2, 16))
    o0 = np.empty((2, 16, 3))
    kernels.run_lanes(table, lane_p[:2], dts[:16], a0, np.zeros((2, 3)), 0, 1e-3, o0)
    euler_baseline(table, lane_p[:2], 1e-3, a0, o0)
    euler_vector_baseline(table, lane_p[:2], 1e-3, a0, o0)
    ref = np.empty_like(o0)
    euler_baseline(table, lane_p[:2], 1e-3, a0 + 1.0, ref)
    euler_vector_baseline(table, lane_p[:2], 1e-3, a0 + 1.0, o0)
    if not np.allclose(o0, ref, rtol=1e-12, atol=0.0):
        raise SystemExit('the two Euler loops disagree')
    t_imp = []
    t_eul = []
    t_vec = []
    for _ in range(repeats):
        ti = 0.0
        te = 0.0
        tv = 0.0
        for c0 in range(0, lane_p.size, chunk):
            sl = slice(c0, min(lane_p.size, c0 + chunk))
            a = np.ascontiguousarray(np.sin(2 * np.pi * lane_f[sl, None] * t[None, :]))
            out = np.empty(a.shape + (3,))
            s = time.perf_counter()
            kernels.run_lanes(table, np.ascontiguousarray(lane_p[sl]), dts, a,
                              np.zeros((a.shape[0], 3)), 0, 1e-3, out)
            ti += time.perf_counter() - s
            s = time.perf_counter()
            euler_baseline(table, np.ascontiguousarray(lane_p[sl]), 1e-3, a, out)
            te += time.perf_counter() - s
            s = time.perf_counter()
            euler_vector_baseline(table, np.ascontiguousarray(lane_p[sl]), 1e-3, a, out)
            tv += time.perf_counter() - s
        t_imp.append(ti)
        t_eul.append(te)
        t_vec.append(tv)
    ti, te, tv = min(t_imp), min(t_eul), min(t_vec)
    print(f'issue 2: Fig. 1 grid simulation only ({lane_p.size} lanes x {n} samples, '
          f'dt = max_step = 1 ms), best of {repeats}:')
    print(f'    explicit-Euler numba loop (baseline): {te:.2f} s '
          f'({te / (lane_p.size * n) * 1e9:.0f} ns/sample)')
    print(f'    package implicit run_lanes:           {ti:.2f} s '
          f'({ti / (lane_p.size * n) * 1e9:.0f} ns/sample)')
    print(f'    ratio implicit / explicit Euler = {ti / te:.2f}x  (goal <= 3x: '
          f'{"met" if ti / te <= 3.0 else "NOT met"})')
    pw = 'glibc vector pow' if vecpow.VECTOR else f'scalar pow ({vecpow.FALLBACK_REASON})'
    print(f'    for reference, explicit Euler with the same power ({pw}, {vecpow.WIDTH} lanes'
          f' per call): {tv:.2f} s; implicit / that = {ti / tv:.2f}x')


def main() -> None:
    """Run the benchmark."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--max-steps', default='1e-3,5e-4',
                    help='comma list of max_step values for the sweep timing (s)')
    ap.add_argument('--reduced', type=int, default=1, help='take every N-th frequency')
    ap.add_argument('--samples', type=int, default=50000)
    ap.add_argument('--repeats', type=int, default=2)
    ap.add_argument('--skip-sweep', action='store_true')
    args = ap.parse_args()
    freqs = parse_freq_grid('0.1:0.5:100')[::args.reduced]
    print(f'numba threads: {nb.get_num_threads()}; {freqs.size} frequencies')
    bench_issue2(freqs, args.samples, args.repeats)
    if not args.skip_sweep:
        steps = [float(s) for s in args.max_steps.split(',')]
        if any(not (math.isfinite(h) and h > 0) for h in steps):
            raise SystemExit(f'bad --max-steps {args.max_steps!r}')
        bench_sweeps(freqs, steps, args.samples)


if __name__ == '__main__':
    main()
