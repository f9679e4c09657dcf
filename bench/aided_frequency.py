"""The aided observer's frequency response: closed form vs simulation, dt, nonlinear form.

Prints (markdown tables, the numbers of docs/aiding_frequency.md)

  1. ``--part dt``: the deviation of the simulated linear observer from the closed form
     against the IMU step: per (regime, path) the largest ``|H_sim / H_closed - 1| / (w dt)``
     over 0.02-8 Hz (T = 1 s, Tb = 2 s, eps 0.2) and the largest gain and phase deviation at
     each dt (10, 5, 2.5 ms and, with ``--fine``, 1 ms). A constant ratio across dt is a
     first-order error;
  2. ``--part defaults``: closed form and simulation side by side at a few frequencies for
     the default time constants (T 2.5 s, Tb 30 s, the node's eps 0.1), x1 of the
     acceleration and reference paths in each regime, with the crossover;
  3. ``--part nonlinear``: the nonlinear form (alpha 0.5) as a describing function at
     three amplitudes of the reference and of the acceleration (sigma 1), with THD and R^2,
     and the linear closed form for comparison.

``--out DIR`` also writes the describing-function and Bode PNGs of parts 2 and 3.
Usage: ``.venv/bin/python bench/aided_frequency.py [--part dt,defaults,nonlinear] [--fine]
[--out DIR]``. Minutes of CPU at 1 ms (``--fine``); seconds to a minute otherwise.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from double_integrator_ros.core import IntegratorParams
from double_integrator_ros.core.aiding import AidingConfig
from double_integrator_ros.core.analysis.aided import (
    PATHS,
    REGIMES,
    AidedSweepOptions,
    model_from_config,
    sweep_aided,
)

P_TEST = IntegratorParams(epsilon=0.2, k3=1.0, alpha3=1.0)
P_NODE = IntegratorParams(epsilon=0.1, k1=1e-6, k2=1e-3, k3=1.0, alpha3=1.0)
FREQS_DT = np.array([0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0, 2.0, 4.0, 8.0])


def _rel_err(r) -> np.ndarray:
    return np.abs(10.0 ** (r.dev_gain_db / 20.0) * np.exp(1j * np.radians(r.dev_phase_deg))
                  - 1.0)


def part_dt(fine: bool) -> None:
    """Deviation vs dt (first order)."""
    dts = [0.01, 0.005, 0.0025] + ([0.001] if fine else [])
    print('\n## 1. simulated - closed form vs dt (T 1 s, Tb 2 s, eps 0.2, 0.02-8 Hz)\n')
    print('| regime | path | ' + ' | '.join(f'dt {d * 1e3:g} ms: max err/(w dt), |dG| dB, '
                                          f'|dphi| deg' for d in dts) + ' |')
    print('|---|---|' + '---|' * len(dts))
    worst = 0.0
    for reg in REGIMES:
        for pth in PATHS:
            cells = []
            for dt in dts:
                f = FREQS_DT[FREQS_DT < 0.1 / dt]
                r = sweep_aided(reg, pth, f, 1.0, time_constant_s=1.0,
                                bias_time_constant_s=2.0, params=P_TEST,
                                options=AidedSweepOptions(dt_s=dt))
                wdt = 2.0 * np.pi * r.freq_hz[:, None] * dt
                ratio = float(np.max(_rel_err(r) / wdt))
                worst = max(worst, ratio)
                cells.append(f'{ratio:.2f}, {np.max(np.abs(r.dev_gain_db)):.3f}, '
                             f'{np.max(np.abs(r.dev_phase_deg)):.2f}')
            print(f'| {reg} | {pth} | ' + ' | '.join(cells) + ' |')
    print(f'\nlargest |H_sim/H_closed - 1| / (w dt): {worst:.2f}')


def part_defaults(out: Path | None) -> list:
    """Closed form vs simulation at the default time constants."""
    cfg = AidingConfig()
    freqs = [0.01, 0.05, 0.136, 0.5, 2.0]
    print(f'\n## 2. default time constants (T {cfg.time_constant_h_s:g} s, Tb '
          f'{cfg.bias_time_constant_s:g} s, eps 0.1, k3 1, dt 5 ms): x1\n')
    print('| regime | path | f Hz | closed gain dB | sim gain dB | closed phase deg | '
          'sim phase deg |')
    print('|---|---|---|---|---|---|---|')
    results = []
    for reg in REGIMES:
        for pth in ('accel', 'reference', 'sum'):
            r = sweep_aided(reg, pth, freqs, 1.0, time_constant_s=cfg.time_constant_h_s,
                            bias_time_constant_s=cfg.bias_time_constant_s, params=P_NODE)
            results.append(r)
            if pth == 'sum':
                continue
            for i, f in enumerate(r.freq_hz):
                print(f'| {reg} | {pth} | {f:g} | {r.closed_gain_db[i, 0]:.3f} | '
                      f'{r.gain_db[i, 0]:.3f} | {r.closed_phase_deg[i, 0]:.2f} | '
                      f'{r.phase_deg[i, 0]:.2f} |')
    print('\n| regime | crossover Hz | 1/(2 pi T) Hz | each path dB | poles rad/s |')
    print('|---|---|---|---|---|')
    for reg in REGIMES:
        for ch, t in (('h', cfg.time_constant_h_s), ('v', cfg.time_constant_v_s)):
            m = model_from_config(cfg, P_NODE, reg, ch)
            c = m.crossover()
            poles = ', '.join(f'{p.real:.4g}' + (f'{p.imag:+.3g}j' if abs(p.imag) > 1e-9
                                                 else '') for p in m.poles())
            print(f'| {reg} (T {t:g} s) | {c.freq_hz:.4f} | {c.nominal_freq_hz:.4f} | '
                  f'{c.path_gain_db:+.2f} | {poles} |')
    if out is not None:
        from double_integrator_ros.plots.aided_bode import (
            plot_aided_bode,
            plot_aided_complementary,
        )
        pv = [r for r in results if r.regime == 'pv']
        print(f'wrote {plot_aided_bode(pv, out / "bode_aided_defaults.png")}')
        print(f'wrote {plot_aided_complementary(results, out / "complementary_defaults.png")}')
    return results


def part_nonlinear(out: Path | None) -> None:
    """The describing function of the nonlinear form."""
    cfg = AidingConfig()
    freqs = [0.01, 0.03, 0.1, 0.3, 1.0]
    print('\n## 3. nonlinear form, alpha 0.5 (pv, T 2.5 s, Tb 30 s, eps 0.1, sigma 1 m, '
          'dt 5 ms): x1 per unit of the true motion\n')
    print('| path | A | f Hz | linear gain dB | gain dB | linear phase | phase deg | THD | '
          'R^2 |')
    print('|---|---|---|---|---|---|---|---|---|')
    res = []
    for pth, amps in (('reference', (0.1, 1.0, 10.0)), ('accel', (0.01, 0.1, 1.0))):
        for a in amps:
            r = sweep_aided('pv', pth, freqs, a, time_constant_s=cfg.time_constant_h_s,
                            bias_time_constant_s=cfg.bias_time_constant_s, alpha=0.5,
                            params=P_NODE)
            res.append(r)
            for i, f in enumerate(r.freq_hz):
                print(f'| {pth} | {a:g} | {f:g} | {r.closed_gain_rel_db[i, 0]:.2f} | '
                      f'{r.gain_rel_db[i, 0]:.2f} | {r.closed_phase_rel_deg[i, 0]:.1f} | '
                      f'{r.phase_rel_deg[i, 0]:.1f} | {r.thd[i, 0]:.3f} | {r.r2[i, 0]:.4f} |')
    if out is not None:
        from double_integrator_ros.plots.aided_bode import plot_aided_describing
        print(f'wrote {plot_aided_describing(res, out / "describing_aided.png")}')


def main() -> None:
    """Run the requested parts."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--part', default='dt,defaults,nonlinear')
    ap.add_argument('--fine', action='store_true', help='also dt = 1 ms in part 1')
    ap.add_argument('--out', type=Path, default=None)
    args = ap.parse_args()
    parts = args.part.split(',')
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if 'dt' in parts:
        part_dt(args.fine)
    if 'defaults' in parts:
        part_defaults(args.out)
    if 'nonlinear' in parts:
        part_nonlinear(args.out)
    print(f'\n{time.perf_counter() - t0:.0f} s')


if __name__ == '__main__':
    main()
