"""Stillness detector margins and bias refusals on real bags, and the detector's cost.

Run: .venv/bin/python bench/stillness.py [BAG ...]
(default: every bag under ../shared/bags, see bench/_shared.py, plus bags/synthetic_section4)

Per bag the IMU samples go through the pipeline (``ImuPipeline``, stillness on, the
orientation it uses: the message's, or imufusion's where the messages have none; world frame
NED where the ground truth's frame id says so, as the replay does), and the detector is re-run
in batch with that orientation (``detect_still``; the bench checks that its still flags are
the pipeline's, bit for bit). Each test's ratio is its window statistic over its threshold;
the margin of a window is the largest ratio (still exactly when < 1):

    std  = std(|a|) / still_accel_std_max          gyro  = mean(|w|) / still_gyro_max
    norm = |mean(|a|) - g| / still_gravity_tol     world = mean(|a_world|) / still_world_accel_max

Printed: samples, rate, fraction still, the smallest margin over the full windows and the test
that sets it there (the flights must stay above 1 with room), the largest margin over the
still windows and its test (rest: how close to the edge the still windows are), the world
test's own smallest ratio, and the bias estimator's accepted / refused runs. Where the bag has
a velocity truth (foot bags), truth-still = speed < 0.1 m/s: its fraction, the detector's
precision and recall against it, and the truth stances (runs >= the window) that get at least
one still sample. Then the detector's cost per sample inside a compiled loop and per call
from Python, against a compiled no-op call with the same arguments.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numba as nb
import numpy as np

from double_integrator_ros.bag.reader import read_ground_truth, read_imu
from double_integrator_ros.core.estimation import stillness as S
from double_integrator_ros.core.estimation.config import PipelineConfig
from double_integrator_ros.core.estimation.pipeline import ImuPipeline

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/, also when imported
from _shared import shared_bags  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SHARED = shared_bags()
TESTS = ('std', 'gyro', 'norm', 'world')
#: Truth-still: speed below this (m/s), as the research prototype of issue 12.
TRUTH_STILL_MPS = 0.1


@nb.njit(cache=True)
def _noop(state: np.ndarray, dt: float, ax: float, ay: float, az: float, wx: float, wy: float,
          wz: float, qx: float, qy: float, qz: float, qw: float) -> bool:
    state[0] = dt + ax
    return False


def _ratios(res: S.StillnessResult, p: S.StillnessParams, g: float) -> np.ndarray:
    """(N, 4) ratio of each test (NaN where the window is not full)."""
    return np.stack([res.accel_norm_std_mps2 / p.accel_std_max_mps2,
                     res.gyro_norm_mean_rad_s / p.gyro_mean_max_rad_s,
                     np.abs(res.accel_norm_mean_mps2 - g) / p.gravity_tol_mps2,
                     res.world_accel_mean_mps2 / p.world_accel_max_mps2], axis=1)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    d = np.diff(mask.astype(np.int8), prepend=0, append=0)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(),
                    strict=True))


def measure(bag: Path) -> dict:
    """The detector's statistics on one bag (see the module docstring)."""
    imu = read_imu(bag)
    gt = read_ground_truth(bag)
    world = 'ned' if gt is not None and 'ned' in str(gt.frame_id).lower() else 'enu'
    cfg = PipelineConfig(world_frame=world, stillness=True)
    pipe = ImuPipeline(cfg)
    acc, gyr = imu.linear_acceleration_mps2, imu.angular_velocity_rad_s
    out = pipe.process(imu.stamp_ns, acc, imu.orientation_xyzw, imu.has_orientation, None, gyr)
    if not out.accepted.all():
        msg = f'{bag}: {int((~out.accepted).sum())} samples rejected; the bench needs all'
        raise SystemExit(msg)
    dt = np.diff(imu.stamp_ns, prepend=imu.stamp_ns[0]) * 1e-9
    p = cfg.still
    res = S.detect_still(dt, acc, gyr, p, out.orientation_xyzw, world, cfg.gravity_mps2)
    same = bool(np.array_equal(res.still, out.still))
    ratios = _ratios(res, p, cfg.gravity_mps2)
    full = ~np.isnan(res.margin)
    k_min = int(np.nanargmin(res.margin))
    row = {'bag': f'{bag.parent.name}/{bag.name}', 'n': len(dt),
           'rate_hz': 1.0 / float(np.median(dt[1:])), 'still': float(res.still.mean()),
           'min_margin': float(res.margin[k_min]),
           'min_by': TESTS[int(np.argmax(ratios[k_min]))],
           'world_min': float(np.nanmin(ratios[full, 3])), 'same_as_pipeline': same}
    if res.still.any():
        ks = np.flatnonzero(res.still)
        k_max = int(ks[np.argmax(res.margin[ks])])
        row |= {'max_still_margin': float(res.margin[k_max]),
                'max_by': TESTS[int(np.argmax(ratios[k_max]))]}
    c = pipe.counters()
    row['bias'] = (f"{c['bias_accepted']} accepted, {c['bias_refused']} refused"
                   + (f' (last: {pipe.last_bias_refusal})' if c['bias_refused'] else ''))
    if gt is not None and gt.velocity_world_mps is not None and 'gaitmap' in str(bag):
        speed = np.interp(imu.stamp_ns, gt.stamp_ns, np.linalg.norm(gt.velocity_world_mps,
                                                                     axis=1))
        truth = speed < TRUTH_STILL_MPS
        n_win = int(round(p.window_s / float(np.median(dt[1:]))))
        stances = [r for r in _runs(truth) if r[1] - r[0] >= n_win]
        row |= {'truth_still': float(truth.mean()),
                'precision': float(truth[res.still].mean()),
                'recall': float(res.still[truth].mean()),
                'stances': f'{sum(bool(res.still[a:b].any()) for a, b in stances)}'
                           f'/{len(stances)}'}
    return row


def _fmt(v: object, spec: str) -> str:
    return '-' if v is None else format(v, spec)


def cost() -> None:
    """The detector's cost per sample, compiled and called from Python."""
    n = 200_000
    rng = np.random.default_rng(0)
    acc = rng.normal(0.0, 0.1, (n, 3)) + [0.0, 0.0, 9.81]
    gyr = rng.normal(0.0, 0.05, (n, 3))
    dts = np.full(n, 0.005)
    S.detect_still(dts[:10], acc[:10], gyr[:10])
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        S.detect_still(dts, acc, gyr)
        best = min(best, (time.perf_counter() - t0) / n)
    state = S.new_detector_state(S.StillnessParams())
    rows = [(0.005, *a, *g, 0.0, 0.0, 0.0, 1.0) for a, g in zip(
        acc[:20000].tolist(), gyr[:20000].tolist(), strict=True)]
    calls = {}
    for name, fn in (('noop', _noop), ('detector', S.detector_update)):
        fn(state, *rows[0])
        calls[name] = math.inf
        for _ in range(5):
            t0 = time.perf_counter()
            for r in rows:
                fn(state, *r)
            calls[name] = min(calls[name], (time.perf_counter() - t0) / len(rows))
    print(f'detector in a compiled loop (detect_still): {best * 1e9:6.1f} ns/sample')
    print(f'detector_update called from Python:         {calls["detector"] * 1e6:6.2f} us/call '
          f'= {calls["detector"] / calls["noop"]:4.2f}x a compiled no-op call '
          f'({calls["noop"] * 1e6:.2f} us)')


def main() -> None:
    """Print the margin table of the bags given (default: the shared and synthetic bags)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('bags', nargs='*', type=Path,
                    help=f'bags (default: every bag under {SHARED} and the synthetic one)')
    bags = ap.parse_args().bags
    if not bags:
        bags = sorted(p.parent for p in SHARED.glob('*/*/metadata.yaml'))
        bags.append(REPO / 'bags' / 'synthetic_section4')
    missing = [b for b in bags if not b.exists()]
    if missing:
        sys.exit(f'stillness bench: no such bag: {str(missing[0])!r}')
    p = S.StillnessParams()
    print(f'thresholds: window {p.window_s} s, std(|a|) {p.accel_std_max_mps2}, mean|w| '
          f'{p.gyro_mean_max_rad_s}, ||a|-g| {p.gravity_tol_mps2}, mean|a_world| '
          f'{p.world_accel_max_mps2} (m/s^2, rad/s)')
    print(f'{"bag":36s} {"n":>6s} {"Hz":>6s} {"still":>6s} {"min margin":>14s} '
          f'{"max still margin":>17s} {"world min":>9s}  truth-still prec. recall stances'
          '  bias runs')
    for bag in bags:
        r = measure(bag)
        line = (f'{r["bag"]:36s} {r["n"]:6d} {r["rate_hz"]:6.1f} {r["still"]:6.3f} '
                f'{r["min_margin"]:7.3f} {r["min_by"]:>6s} '
                f'{_fmt(r.get("max_still_margin"), "7.3f"):>7s} {r.get("max_by", "-"):>9s} '
                f'{r["world_min"]:9.3f}  ')
        if 'truth_still' in r:
            line += (f'{r["truth_still"]:11.3f} {r["precision"]:5.3f} {r["recall"]:6.3f} '
                     f'{r["stances"]:>7s}  ')
        else:
            line += f'{"":32s}'
        line += r['bias'] + ('' if r['same_as_pipeline'] else '  PIPELINE DIFFERS')
        print(line, flush=True)
    cost()


if __name__ == '__main__':
    main()
