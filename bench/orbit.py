"""Independent check and speed of the orbit estimator (the ``figures`` converged column).

Prints

1. **the independent check**: at every Fig. 1 point (9 sets x the converged grid of
   ``figures``) the converged column (``orbit_sweep``) minus the periodic orbit found by
   shooting on scipy's Radau (``radau_orbit``, rtol 1e-8, eq. 1 in plain Python), per
   signal in dB and deg, beside the same difference of the previous converged column
   (Richardson-extrapolated ``steady`` sweeps at h = 0.5, 0.25, 0.125 ms over 40/10/2 s
   records, kept here as the baseline).  Radau stalls on the |e|^0.3 law, so the alpha3 =
   0.3 sets show the estimator's own refinement check instead; the Floquet column is the
   orbit's largest multiplier modulus (> 1: unstable);
2. **the refinement check of every Fig. 1 and Fig. 2 curve**: the converged column
   against an orbit sweep on another step sequence (N from 48 instead of 32) refined ten
   times tighter: the only check of the alpha3 = 0.3 curves (Fig. 2 is all alpha3 = 0.3);
3. **the time of the converged column** of Figs. 1 and 2, the orbit estimator against
   that previous procedure, alternated in one run (ratio new/old per repeat);
4. with ``--figures REV``: the whole ``figures --only freq`` as the CLI process a user
   runs, of git revision REV (extracted with ``git archive`` into a temporary folder) and
   of this tree, alternated, after one warm-up run each (numba compiles once per source).

Times are wall clock on a shared machine; only ratios of the same run mean something.
Usage: ``.venv/bin/python bench/orbit.py [--quick] [--workers 2] [--cache radau.json]
[--radau-start orbit|eq12] [--skip-radau] [--skip-refinement] [--repeats 3]
[--figures 5bbcd31]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from double_integrator_ros.core import IntegratorParams
from double_integrator_ros.core.analysis.reproduction import (
    FIG2_AMPS,
    fig1_params,
    fig2_params,
    freq_plan,
)
from double_integrator_ros.core.analysis.sweep import (
    SIGNALS,
    orbit_sweep,
    radau_orbit,
    run_sweep,
    wrap_deg,
)

REPO = Path(__file__).resolve().parents[1]
#: The previous converged column: (f_lo, f_hi, record s) bands and the three steps.
OLD_BANDS = {False: ((0.0, 1.0, 40.0), (1.0, 10.0, 10.0), (10.0, np.inf, 2.0)),
             True: ((0.0, 1.0, 20.0), (1.0, 10.0, 4.0), (10.0, np.inf, 1.0))}
OLD_LEVELS = {False: (5e-4, 2.5e-4, 1.25e-4), True: (1e-3, 5e-4, 2.5e-4)}


def old_converged(params: list[IntegratorParams], amps: list[float], freqs: np.ndarray,
                  quick: bool) -> tuple[np.ndarray, np.ndarray]:
    """The previous converged column: ``2 G(h/4) - G(h/2)`` of steady implicit sweeps."""
    shape = (len(params), len(amps), freqs.size, 3)
    levels = []
    for h in OLD_LEVELS[quick]:
        g = np.full(shape, np.nan)
        ph = np.full(shape, np.nan)
        for lo, hi, rec in OLD_BANDS[quick]:
            sel = (freqs >= lo) & (freqs < hi)
            if np.any(sel):
                r = run_sweep(params, amps, freqs[sel], dt_s=h, max_step=h,
                              n_samples=int(round(rec / h)), method='implicit',
                              estimator='steady')
                g[:, :, sel], ph[:, :, sel] = r.gain_db, r.phase_deg
        levels.append((g, ph))
    (g1, p1), (g2, p2) = levels[1], levels[2]
    return 2.0 * g2 - g1, wrap_deg(p2 + wrap_deg(p2 - p1))


def _radau_point(args: tuple[float, float, float, list[float] | None]) -> dict[str, object]:
    a3, r, f, x_start = args
    p = IntegratorParams.from_R(r, alpha3=a3, k1=0.1, k2=0.1, k3=1.0)
    t0 = time.perf_counter()
    try:
        o = radau_orbit(p, f, x_start=x_start)
    except Exception as err:    # noqa: BLE001 - a failed reference is reported, not fatal
        return {'key': [a3, r, f], 'error': str(err), 'seconds': time.perf_counter() - t0}
    return {'key': [a3, r, f], 'gain_db': o.gain_db.tolist(), 'phase_deg': o.phase_deg.tolist(),
            'floquet': o.floquet_max, 'newton': o.newton_steps,
            'seconds': time.perf_counter() - t0}


def radau_table(points: list[tuple[float, float, float]],
                starts: dict[tuple[float, float, float], list[float] | None], workers: int,
                cache: Path | None) -> dict[tuple[float, float, float], dict[str, object]]:
    """Radau shooting at every point from ``starts`` (cached in ``cache`` between runs)."""
    done: dict[tuple[float, float, float], dict[str, object]] = {}
    if cache is not None and cache.exists():
        for row in json.loads(cache.read_text()):
            done[tuple(row['key'])] = row
    todo = [pt for pt in points if pt not in done]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        jobs = [(*pt, starts.get(pt)) for pt in todo]
        for k, row in enumerate(pool.map(_radau_point, jobs), 1):
            done[tuple(row['key'])] = row
            if cache is not None:
                cache.write_text(json.dumps(list(done.values())))
            print(f'  radau {k}/{len(todo)} {row["key"]} {row["seconds"]:.1f} s'
                  f'{" FAILED: " + str(row["error"]) if "error" in row else ""}', flush=True)
    if todo:
        print(f'radau: {len(todo)} points in {time.perf_counter() - t0:.0f} s')
    return done


def check_table(quick: bool, workers: int, cache: Path | None, start: str) -> None:
    """Converged (orbit) and the previous column minus Radau at every Fig. 1 point.

    ``start``: Radau's Newton starts from the package's orbit state (``orbit``: 2-3 Newton
    steps on Radau's own map, whose fixed point does not depend on the start) or from the
    periodic state of eq. 12 of the linear set (``eq12``: ~5 steps, 2.5x the time).
    """
    params = fig1_params()
    freqs = freq_plan(quick).conv_freqs_hz
    orb = orbit_sweep(params, [1.0], freqs, freq_plan(quick).orbit)
    old_g, old_p = old_converged(params, [1.0], freqs, quick)
    pts = [(p.alpha3, p.R, float(f)) for p in params if p.alpha3 >= 0.5 for f in freqs]
    starts = {(p.alpha3, p.R, float(f)): (orb.x0[ip, 0, jf].tolist() if start == 'orbit'
                                          else None)
              for ip, p in enumerate(params) for jf, f in enumerate(freqs)}
    ref = radau_table(pts, starts, workers, cache)
    print('\nconverged (orbit) minus Radau orbit, gain dB / phase deg; old = the previous '
          'converged column minus Radau; check = the orbit estimator\'s last refinement move')
    print(f'{"a3":>4} {"R":>2} {"f Hz":>8} | ' + ' | '.join(f'{s:^19}' for s in SIGNALS)
          + f' | {"old x1":^19} | {"N":>5} {"Floquet":>7}')
    worst = np.zeros((2, 3))
    worst_old = np.zeros((2, 3))
    n_ref = 0
    for ip, p in enumerate(params):
        for jf, f in enumerate(freqs):
            g, ph = orb.gain_db[ip, 0, jf], orb.phase_deg[ip, 0, jf]
            row = ref.get((p.alpha3, p.R, float(f)))
            if row is not None and 'error' not in row:
                dg = g - np.array(row['gain_db'])
                dp = wrap_deg(ph - np.array(row['phase_deg']))
                og = old_g[ip, 0, jf] - np.array(row['gain_db'])
                op = wrap_deg(old_p[ip, 0, jf] - np.array(row['phase_deg']))
                worst = np.maximum(worst, np.abs([dg, dp]))
                worst_old = np.maximum(worst_old, np.abs([og, op]))
                n_ref += 1
                cells = [f'{dg[j]:+9.5f}/{dp[j]:+9.4f}' for j in range(3)]
                old = f'{og[0]:+9.4f}/{op[0]:+9.3f}'
            else:
                why = 'no Radau (a3 0.3)' if p.alpha3 < 0.5 else 'Radau failed'
                cells = [f'check {orb.check_db[ip, 0, jf, j]:+.0e}/'
                         f'{orb.check_deg[ip, 0, jf, j]:+.0e}'[:19] for j in range(3)]
                old = f'{why:^19}'
            print(f'{p.alpha3:4.1f} {p.R:2.0f} {f:8.3f} | ' + ' | '.join(cells) + f' | {old} '
                  f'| {orb.samples_per_period[ip, 0, jf]:5d} {orb.floquet_max[ip, 0, jf]:7.4f}')
    print(f'\nmax |converged - Radau| over {n_ref} points: '
          + ', '.join(f'{s} {worst[0, j]:.5f} dB / {worst[1, j]:.4f} deg'
                      for j, s in enumerate(SIGNALS)))
    print('max |previous converged - Radau| over the same points: '
          + ', '.join(f'{s} {worst_old[0, j]:.4f} dB / {worst_old[1, j]:.3f} deg'
                      for j, s in enumerate(SIGNALS)))
    nl03 = [ip for ip, p in enumerate(params) if p.alpha3 < 0.5]
    print('alpha3 = 0.3 (no Radau): max |refinement check| '
          f'{np.nanmax(np.abs(orb.check_db[nl03])):.5f} dB / '
          f'{np.nanmax(np.abs(orb.check_deg[nl03])):.4f} deg; unstable orbits (Floquet > 1) '
          f'in Fig. 1: {int(np.count_nonzero(orb.unstable))} of {orb.unstable.size}')


def refinement_table(quick: bool) -> None:
    """Converged column minus a tighter orbit sweep on another step sequence, per curve."""
    plan = freq_plan(quick)
    o = plan.orbit
    tight = o.refined()
    print(f'\nconverged minus a tighter orbit sweep (N from {tight.samples0}, tolerance '
          f'{tight.tol_db:g} dB / {tight.tol_deg:g} deg), max over the converged grid:')
    worst = np.zeros(2)
    for name, params, amps in (('fig1', fig1_params(), [1.0]),
                               ('fig2', fig2_params(), list(FIG2_AMPS))):
        a = orbit_sweep(params, amps, plan.conv_freqs_hz, o)
        t0 = time.perf_counter()
        b = orbit_sweep(params, amps, plan.conv_freqs_hz, tight)
        el = time.perf_counter() - t0
        for ip, p in enumerate(params):
            for ia, amp in enumerate(amps):
                dg = np.abs(a.gain_db[ip, ia] - b.gain_db[ip, ia]).max(axis=0)
                dp = np.abs(wrap_deg(a.phase_deg[ip, ia] - b.phase_deg[ip, ia])).max(axis=0)
                worst = np.maximum(worst, [dg.max(), dp.max()])
                print(f'  {name} a3={p.alpha3:g} R={p.R:g} A={amp:g}: ' + ', '.join(
                    f'{s} {dg[j]:.5f} dB / {dp[j]:.4f} deg' for j, s in enumerate(SIGNALS))
                    + f'  (tight: N up to {b.samples_per_period[ip, ia].max()}, '
                    f'{int(np.count_nonzero(~b.converged[ip, ia]))} not converged)')
        print(f'  ({name} tight sweep {el:.1f} s)')
    print(f'max |converged - tighter|: {worst[0]:.5f} dB / {worst[1]:.4f} deg')


def time_columns(quick: bool, repeats: int) -> None:
    """The converged column of Figs. 1-2: orbit estimator vs the previous procedure."""
    plan = freq_plan(quick)
    figs = ((fig1_params(), [1.0]), (fig2_params(), list(FIG2_AMPS)))

    def new() -> None:
        for params, amps in figs:
            orbit_sweep(params, amps, plan.conv_freqs_hz, plan.orbit)

    def old() -> None:
        for params, amps in figs:
            old_converged(params, amps, plan.conv_freqs_hz, quick)

    new()   # warm-up (compiles)
    old()
    ratios = []
    for rep in range(repeats):
        t0 = time.perf_counter()
        old()
        t_old = time.perf_counter() - t0
        t0 = time.perf_counter()
        new()
        t_new = time.perf_counter() - t0
        ratios.append(t_new / t_old)
        print(f'converged column of Figs. 1-2 ({"quick" if quick else "full"}), repeat '
              f'{rep + 1}: previous {t_old:.1f} s, orbit {t_new:.1f} s, new/old '
              f'{t_new / t_old:.2f}', flush=True)
    print(f'new/old median {statistics.median(ratios):.2f}')


def time_figures(rev: str, repeats: int, quick: bool) -> None:
    """``figures --only freq`` of revision ``rev`` and of this tree, as CLI processes."""
    with tempfile.TemporaryDirectory(prefix='bench_orbit_') as tmp:
        old_tree = Path(tmp) / 'old'
        old_tree.mkdir()
        blob = subprocess.run(['git', 'archive', rev, 'double_integrator_ros'], cwd=REPO,
                              check=True, capture_output=True).stdout
        tar_path = Path(tmp) / 'old.tar'
        tar_path.write_bytes(blob)
        with tarfile.open(tar_path) as tar:
            tar.extractall(old_tree, filter='data')

        def run(tree: Path, out: str) -> float:
            env = dict(os.environ, PYTHONPATH=str(tree))
            cmd = [sys.executable, '-m', 'double_integrator_ros', 'figures', '--only', 'freq',
                   '--out', str(Path(tmp) / out)] + (['--quick'] if quick else [])
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, capture_output=True)
            return time.perf_counter() - t0

        print(f'figures --only freq{" --quick" if quick else ""}: warm-up '
              f'{rev} {run(old_tree, "w_old"):.1f} s, this tree {run(REPO, "w_new"):.1f} s')
        ratios = []
        for rep in range(repeats):
            t_old = run(old_tree, f'old{rep}')
            t_new = run(REPO, f'new{rep}')
            ratios.append(t_new / t_old)
            print(f'  repeat {rep + 1}: {rev} {t_old:.1f} s, this tree {t_new:.1f} s, '
                  f'new/old {t_new / t_old:.2f}', flush=True)
        print(f'figures new/old median {statistics.median(ratios):.2f}')


def main() -> None:
    """Run the parts asked for."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true', help="the --quick plan's grid")
    ap.add_argument('--workers', type=int, default=1, help='processes for the Radau table')
    ap.add_argument('--cache', type=Path, default=None,
                    help='JSON file keeping the Radau results between runs')
    ap.add_argument('--skip-radau', action='store_true', help='no independent check')
    ap.add_argument('--radau-start', choices=('orbit', 'eq12'), default='orbit',
                    help="Radau's Newton start: the package's orbit state or eq. 12's "
                         'periodic state (slower); the fixed point is Radau\'s either way')
    ap.add_argument('--skip-refinement', action='store_true', help='no refinement table')
    ap.add_argument('--repeats', type=int, default=3, help='timing repeats')
    ap.add_argument('--figures', metavar='REV', default=None,
                    help='also time `figures --only freq` of git revision REV vs this tree')
    args = ap.parse_args()
    if not args.skip_radau:
        check_table(args.quick, args.workers, args.cache, args.radau_start)
    if not args.skip_refinement:
        refinement_table(args.quick)
    if args.repeats > 0:
        time_columns(args.quick, args.repeats)
    if args.figures and args.repeats > 0:
        time_figures(args.figures, args.repeats, args.quick)


if __name__ == '__main__':
    main()
