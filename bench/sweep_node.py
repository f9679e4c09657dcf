"""Benchmark: the paper's Fig. 1 sweep measured end to end over ROS 2, vs the offline sweep.

For each Fig. 1 parameter set (alpha3 in {0.3, 0.5, 1} x R in {3, 4, 5}, k = (0.1, 0.1, 1),
A_m = 1, the paper's procedure: explicit Euler at dt = max_step = 1 ms, ``paper``
estimator, 50,000 samples per frequency) an ``integrator_node`` is started with those
parameters and ``sweep_node`` sweeps it in lockstep on a coarse grid; both are the
installed executables in separate processes on a random ROS domain (localhost).  The
baseline, measured in the same run, is the offline ``run_sweep`` of the same settings
(one batched simulation); the script prints both times, their ratio, the sample and
message rates achieved, and checks that every end-to-end CSV equals the offline one.

Usage::

    .venv/bin/python bench/sweep_node.py [--freqs 0.1:25:100] [--n-samples 50000]
        [--window 4] [--sets 9] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

from double_integrator_ros.core.analysis.sweep_plan import SweepPlan, offline_sweep
from double_integrator_ros.core.params import IntegratorParams
from double_integrator_ros.csvio import write_sweep_csv

BIN = Path(sys.executable).parent
FIG1 = [(a3, r) for a3 in (0.3, 0.5, 1.0) for r in (3.0, 4.0, 5.0)]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(101, 232))   # tests use 1..100
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def _end_to_end(params: IntegratorParams, args: argparse.Namespace, out: Path) -> dict:
    env = _env()
    node_cmd = [str(BIN / 'integrator_node'), '--ros-args',
                '-p', f'epsilon:={params.epsilon!r}', '-p', f'alpha3:={params.alpha3!r}',
                '-p', 'method:=euler', '-p', 'max_step:=0.001']
    sweep_cmd = [str(BIN / 'sweep_node'), '--ros-args', '-p', f'freqs:={args.freqs}',
                 '-p', f'n_samples:={args.n_samples}', '-p', 'estimator:=paper',
                 '-p', f'window:={args.window}', '-p', 'plot:=false',
                 '-p', f'output_dir:={out}', '-p', 'sample_period_ns:=1000000']
    with open(out.with_suffix('.node.log'), 'wb') as nlog:
        node = subprocess.Popen(node_cmd, env=env, stdout=nlog, stderr=subprocess.STDOUT)
        try:
            t0 = time.perf_counter()
            done = subprocess.run(sweep_cmd, env=env, capture_output=True, text=True,
                                  check=False, timeout=7200)
            wall = time.perf_counter() - t0
        finally:
            node.send_signal(2)
            node.wait(timeout=30)
    if done.returncode != 0:
        msg = f'sweep_node failed ({done.returncode}):\n{done.stdout}\n{done.stderr}'
        raise RuntimeError(msg)
    summary = json.loads((out / 'summary.json').read_text())
    summary['process_wall_s'] = wall
    return summary


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--freqs', default='0.1:25:100', help='frequency grid (Hz)')
    ap.add_argument('--n-samples', type=int, default=50000, help='samples per frequency')
    ap.add_argument('--window', type=int, default=4, help='lockstep window')
    ap.add_argument('--sets', type=int, default=9, help='first N of the 9 Fig. 1 sets')
    ap.add_argument('--out', type=Path, default=None, help='keep outputs here')
    args = ap.parse_args(argv)
    out_root = args.out or Path(tempfile.mkdtemp(prefix='bench_sweep_node_'))
    out_root.mkdir(parents=True, exist_ok=True)
    sets = [IntegratorParams.from_R(r, k1=0.1, k2=0.1, k3=1.0, alpha3=a3)
            for a3, r in FIG1[:args.sets]]
    plan = SweepPlan(args.freqs, 1.0, 1_000_000, args.n_samples)
    print(f'Fig. 1 sets: {len(sets)}, grid {plan.freq_hz.tolist()} Hz, '
          f'{args.n_samples} samples/frequency, euler, dt = max_step = 1 ms, paper estimator, '
          f'lockstep window {args.window}')
    # baseline: the offline sweep of the same settings, same run
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)
        offline_sweep(sets[0], SweepPlan(plan.freq_hz[:1], 1.0, 1_000_000, 64),
                      method='euler', estimator='paper')                  # compile
        t0 = time.perf_counter()
        refs = [offline_sweep(p, plan, method='euler', max_step=1e-3, estimator='paper',
                              start='zero') for p in sets]
        t_off = time.perf_counter() - t0
    e2e_wall = 0.0
    e2e_sweep = 0.0
    samples = 0
    msgs = 0
    lost = 0
    identical = 0
    for p, ref in zip(sets, refs, strict=True):
        out = out_root / f'a{p.alpha3:g}_R{p.R:g}'
        s = _end_to_end(p, args, out)
        ref_csv = out / 'offline.csv'
        write_sweep_csv(ref, ref_csv)
        same = (out / 'sweep.csv').read_bytes() == ref_csv.read_bytes()
        identical += same
        e2e_wall += s['process_wall_s']
        e2e_sweep += s['wall_s']
        samples += s['samples_complete']
        msgs += s['samples_sent'] + 3 * s['samples_complete']
        lost += s['lost']
        print(f'  alpha3={p.alpha3:g} R={p.R:g}: {s["samples_complete"]} samples in '
              f'{s["wall_s"]:.1f} s ({s["sample_rate_hz"]:.0f} samples/s), lost {s["lost"]}, '
              f'CSV identical to offline: {same}')
    print(f'offline run_sweep (baseline): {t_off:.2f} s for {len(sets)} sets')
    print(f'end to end: sweeping {e2e_sweep:.1f} s, with process start/fit/write '
          f'{e2e_wall:.1f} s; ratio sweeping/offline = {e2e_sweep / t_off:.1f}x')
    print(f'rate: {samples / e2e_sweep:.0f} IMU samples/s, '
          f'{msgs / e2e_sweep:.0f} messages/s (1 Imu out + 3 outputs in per sample); '
          f'lost {lost}; identical CSVs {identical}/{len(sets)}; outputs in {out_root}')
    return 0 if identical == len(sets) else 1


if __name__ == '__main__':
    raise SystemExit(main())
