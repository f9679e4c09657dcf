"""Aided navigation over GNSS outages on the shared bags, against the baselines (one run).

For every bag: the IMU pipeline with the node's defaults, the aided observer on the bag's
own GNSS (or GNSS simulated from the truth with ``--simulate-gnss``), the aiding dropped
inside ``--outages`` windows; scored with ``core.evaluation.aided.evaluate_aided`` against
naive integration from the last aided state, the IMU-only node, GNSS alone and a linear
Kalman filter. ``--grid-tc`` adds a leave-one-bag-out choice of the time constant.

    python bench/aided.py ../shared/bags/ansfl_quadrotor --simulate-gnss 5:1.0:2.0:0.1:1 \\
        --outages 10:20:15 --grid-tc 0.5,1,2.5,5
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from double_integrator_ros.bag import read_ground_truth, read_imu  # noqa: E402
from double_integrator_ros.core.aiding import AidingConfig, Measurements  # noqa: E402
from double_integrator_ros.core.aiding.pipeline import AidedPipeline  # noqa: E402
from double_integrator_ros.core.estimation.pipeline import ImuPipeline  # noqa: E402
from double_integrator_ros.core.evaluation.aided import AIDED_ROW, evaluate_aided  # noqa: E402
from double_integrator_ros.core.evaluation.outages import OutageSpec, drop_in_windows  # noqa
from double_integrator_ros.core.evaluation.simulated_gnss import (  # noqa: E402
    GnssSimSpec,
    simulate_gnss,
)
from double_integrator_ros.settings import validate  # noqa: E402


def bags_under(paths: list[str]) -> list[Path]:
    """rosbag2 folders (with metadata.yaml) under the given paths."""
    out: list[Path] = []
    for p in map(Path, paths):
        out += sorted({m.parent for m in p.rglob('metadata.yaml')}) if p.is_dir() else [p]
    return out


def load_rows(bag: Path, world: str, imu_t: np.ndarray, gt, sim: GnssSimSpec | None,
              delay_s: float) -> Measurements:
    """The bag's own GNSS rows (bag.read_aiding) or GNSS simulated from the truth."""
    if sim is not None:
        rows = simulate_gnss(gt.stamp_ns, gt.position_m, sim)
        return dataclasses.replace(rows, delay_ns=np.full(len(rows), int(delay_s * 1e9)))
    from double_integrator_ros.replay.aiding import read_references

    cfg = validate({'world_frame': world, 'gnss_topic': '/gnss/fix',
                    'gnss_velocity_topic': '/gnss/vel'})
    refs = read_references(bag, cfg, gt, None)
    if refs is None:
        msg = f'{bag}: no GNSS topics (use --simulate-gnss)'
        raise SystemExit(msg)
    return refs.rows


def run(bag: Path, tc: float, args: argparse.Namespace, tb: float | None = None) -> dict:
    """One bag at one (T, Tb): the evaluation's rows as a dict of scores."""
    imu = read_imu(bag, '/imu/data')
    gt = read_ground_truth(bag, '/ground_truth/odom')
    world = 'ned' if 'ned' in gt.frame_id.lower() else 'enu'
    cfg = validate({'world_frame': world})
    sim = GnssSimSpec.parse(args.simulate_gnss) if args.simulate_gnss else None
    rows = load_rows(bag, world, imu.stamp_ns, gt, sim, args.delay)
    spec = OutageSpec.parse(args.outages)
    win = spec.windows(int(imu.stamp_ns[0]), int(imu.stamp_ns[-1]))
    kept, dropped = drop_in_windows(rows, win)
    ac = AidingConfig(time_constant_h_s=tc, time_constant_v_s=tc,
                      bias_time_constant_s=args.tb if tb is None else tb,
                      bias_random_walk=args.bias_rw)
    ap = AidedPipeline(ImuPipeline(cfg.pipeline), ac)
    args_imu = (imu.stamp_ns, imu.linear_acceleration_mps2, imu.orientation_xyzw,
                imu.has_orientation, None, imu.angular_velocity_rad_s)
    t = time.perf_counter()
    po, ao = ap.process(*args_imu, kept)
    t_aided = time.perf_counter() - t
    only = ImuPipeline(cfg.pipeline).process(*args_imu)
    ts = imu.stamp_ns
    tp = np.column_stack([np.interp(ts, gt.stamp_ns, gt.position_m[:, i]) for i in range(3)])
    tv = np.column_stack([np.interp(ts, gt.stamp_ns, gt.velocity_world_mps[:, i])
                          for i in range(3)])
    ev = evaluate_aided(ts, po.accel_world_mps2, ao.position_m, ao.velocity_mps,
                        ao.position_variance_m2, only.position_m, kept, win, spec.describe(),
                        dropped, tp, tv, ac, ao.heading_offset_rad)
    return {'eval': ev, 'time_s': t_aided, 'n': len(imu), 'span_s': (ts[-1] - ts[0]) * 1e-9,
            'counters': ap.counters()}


def main() -> int:
    """Print the per-bag table (and the leave-one-bag-out choice with --grid-tc)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('bags', nargs='+')
    ap.add_argument('--simulate-gnss', default='')
    ap.add_argument('--delay', type=float, default=0.1, help='configured GNSS delay, s')
    ap.add_argument('--outages', default='10:20:15')
    ap.add_argument('--tc', type=float, default=1.0)
    ap.add_argument("--tb", type=float, default=30.0, help="bias time constant, s")
    ap.add_argument('--grid-tc', default='')
    ap.add_argument('--grid-tb', default='')
    ap.add_argument('--bias-rw', type=float, default=AidingConfig().bias_random_walk,
                    help='bias random walk of the covariance model, m/s^2/sqrt(s)')
    args = ap.parse_args()
    bags = [b for b in bags_under(args.bags)]
    tcs = [float(v) for v in args.grid_tc.split(',')] if args.grid_tc else [args.tc]
    tbs = [float(v) for v in args.grid_tb.split(',')] if args.grid_tb else [args.tb]
    grid = [(tc, tb) for tc in tcs for tb in tbs]
    res: dict[tuple[str, tuple[float, float]], dict] = {}
    for b in bags:
        for g in grid:
            r = run(b, g[0], args, g[1])
            if r['eval'].complete_windows == 0:
                print(f'{b.name}: shorter than one outage, skipped')
                break
            res[(b.name, g)] = r
    names = sorted({k[0] for k in res})

    def ratio(name: str, tc: tuple[float, float]) -> float:
        ev = res[(name, tc)]['eval']
        return (ev.row(AIDED_ROW).end_drift_h_median_m
                / ev.row('naive from the last aided state').end_drift_h_median_m)

    chosen = {}
    for n in names:   # leave-one-bag-out: the tc with the best mean ratio on the others
        others = [m for m in names if m != n]
        chosen[n] = min(grid, key=lambda tc: np.mean([ratio(m, tc) for m in others])
                        if others else 0.0)
    print(f'outages {args.outages}, GNSS {args.simulate_gnss or "from the bag"}, '
          f'grid (T, Tb) {grid}')
    print('| bag | T, Tb (held out) | aided h median m | naive-from-aided | ratio | Kalman | '
          'aided/KF | 2-sigma (outages) | aided pos h RMS | aided vel h RMS | x real time |')
    print('|---|---|---|---|---|---|---|---|---|---|---|')
    for n in names:
        tc = chosen[n]
        r = res[(n, tc)]
        ev = r['eval']
        a = ev.row(AIDED_ROW)
        nv = ev.row('naive from the last aided state')
        kf = ev.row('Kalman filter (p, v, bias per axis)')
        frac = a.position_2sigma_fraction_outages
        f = ' '.join(f'{v:.2f}' for v in frac) if frac is not None else '-'
        print(f'| {n} | {tc[0]:g}, {tc[1]:g} | {a.end_drift_h_median_m:.2f} | '
              f'{nv.end_drift_h_median_m:.2f} | '
              f'{a.end_drift_h_median_m / nv.end_drift_h_median_m:.2f} | '
              f'{kf.end_drift_h_median_m:.2f} | '
              f'{a.end_drift_h_median_m / kf.end_drift_h_median_m:.2f} | {f} | '
              f'{a.aided_position_h_rms_m:.2f} | {a.aided_velocity_h_rms_mps:.3f} | '
              f'{r["span_s"] / r["time_s"]:.0f} |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
