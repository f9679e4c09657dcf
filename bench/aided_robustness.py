"""Glitches and delay on a bag with real GNSS (the comma2k19 drive by default), one run.

* glitches: 5 % of the fixes replaced by 10-50 m jumps in a random direction (seeded); the
  aided horizontal position / velocity RMS against the reference, relative to the clean run;
* delay: the fixes and velocities stamped D late (a driver stamping on reception) with
  ``gnss_delay`` / ``gnss_velocity_delay`` set to D, D = 0, 0.1, 0.2, 0.3 s, relative to D = 0.

    python bench/aided_robustness.py [BAG] [--params-file config/car_gnss.yaml]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from double_integrator_ros.cli.replay import node_parameters
from double_integrator_ros.core.aiding import Kind, Measurements, SourceId
from double_integrator_ros.replay.aiding import References, read_references, run_aided
from double_integrator_ros.replay.inputs import read_input
from double_integrator_ros.settings import validate

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _shared import shared_bags  # noqa: E402


def rms_against(inp, ar, settle_s: float = 5.0) -> tuple[float, float]:
    """Horizontal position and velocity RMS of the valid aided samples after settling."""
    gt = inp.gt
    t = ar.output.stamp_ns
    tp = np.column_stack([np.interp(t, gt.stamp_ns, gt.position_m[:, i]) for i in range(2)])
    tv = np.column_stack([np.interp(t, gt.stamp_ns, gt.velocity_world_mps[:, i])
                          for i in range(2)])
    m = ar.aided.valid & (t > t[0] + settle_s * 1e9)
    ep = ar.aided.position_m[m, :2] - tp[m]
    ev = ar.aided.velocity_mps[m, :2] - tv[m]
    return float(np.sqrt(np.mean(np.sum(ep ** 2, 1)))), float(np.sqrt(np.mean(np.sum(ev ** 2, 1))))


def main() -> int:
    """Print the glitch and delay tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('bag', nargs='?', type=Path,
                    default=shared_bags() / 'comma2k19' / 'highway_280_seg40')
    ap.add_argument('--params-file', type=Path, default=HERE.parent / 'config' / 'car_gnss.yaml')
    ap.add_argument('--seed', type=int, default=1)
    args = ap.parse_args()
    inp = read_input(args.bag, None, None)
    params = node_parameters(args.params_file, [])
    cfg = validate(params)
    refs = read_references(args.bag, cfg, inp.gt, None)
    base = rms_against(inp, run_aided(inp.imu, cfg, refs, None, None))
    print(f'{args.bag.name}, {args.params_file.name}: clean aided h RMS {base[0]:.3f} m, '
          f'{base[1]:.3f} m/s')
    rng = np.random.default_rng(args.seed)
    rows = refs.rows
    fix = np.flatnonzero((rows.source == SourceId.GNSS) & (rows.kind == Kind.POSITION))
    bad = rng.choice(fix, size=max(1, len(fix) // 20), replace=False)
    value = rows.value.copy()
    ang = rng.uniform(0, 2 * np.pi, len(bad))
    r = rng.uniform(10, 50, len(bad))
    value[bad, 0] += r * np.cos(ang)
    value[bad, 1] += r * np.sin(ang)
    glitched = dataclasses.replace(refs, rows=dataclasses.replace(rows, value=value))
    ar = run_aided(inp.imu, cfg, glitched, None, None)
    g = rms_against(inp, ar)
    c = ar.counters
    print(f'glitches: {len(bad)} of {len(fix)} fixes moved 10-50 m: h RMS {g[0]:.3f} m '
          f'({g[0] / base[0]:.3f}x), {g[1]:.3f} m/s ({g[1] / base[1]:.3f}x); rejected '
          f"{c.get('gnss_rejected', 0)}, resets {c.get('gnss_reset', 0)}")
    print('| injected delay | h RMS m | ratio | vel h RMS m/s | ratio |')
    print('|---|---|---|---|---|')
    d0 = None
    for d in (0.0, 0.1, 0.2, 0.3):
        cd = validate({**params, 'gnss_delay': d, 'gnss_velocity_delay': d})
        late = Measurements(rows.stamp_ns + int(d * 1e9),
                            np.full(len(rows), int(d * 1e9), np.int64), rows.source,
                            rows.kind, rows.value, rows.sigma)
        res = rms_against(inp, run_aided(inp.imu, cd, References(
            late, refs.counts, refs.dropped, refs.datum), None, None))
        d0 = d0 or res
        print(f'| {d:.1f} s | {res[0]:.3f} | {res[0] / d0[0]:.3f} | {res[1]:.3f} | '
              f'{res[1] / d0[1]:.3f} |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
