"""Foot-mounted walk: the package's replay next to gaitmap's own offline reconstruction.

    .venv/bin/python bench/foot.py [--gaitmap-python PY] [--replay-out DIR] [--param N=V]

For each foot bag (``--left`` default ``bags/gaitmap_foot/left``, ``--right`` default
``shared/bags/gaitmap_foot/right`` when it exists):

1. gaitmap: ``RegionLevelTrajectory(trajectory_method=RtsKalman())`` with gaitmap's defaults
   over the whole walk (``bench/foot_gaitmap.py``; an offline forward-backward smoother,
   the anchor of issue 12).  gaitmap 2.6.0 needs numpy < 2.1, so it lives in its own
   environment (``bench/requirements-foot.txt``) and runs as a subprocess of
   ``--gaitmap-python`` (in-process if this interpreter has gaitmap).
2. The package: ``replay_bag`` in-process (``--param`` / ``--params-file`` as ``replay``;
   default ``orientation_source=estimate``), or the output of an earlier replay,
   ``--replay-out DIR`` holding ``DIR/left`` and ``DIR/right`` (``metrics.json``,
   ``estimate.tum``).
3. Both are scored the same way, with the replay's own trajectory metrics
   (:func:`double_integrator_ros.replay.trajectory.trajectory_row`): yaw + translation
   alignment over the whole walk, horizontal ATE (RMS) and horizontal end-point error, in m
   and in % of the truth's horizontal path length (41.6 m); the truth interpolated at the
   IMU stamps.  The package's numbers are the replay's metrics.json values when it used the
   same alignment, else they are recomputed from ``estimate.tum``.

Prints one table; a replay that refuses the bag (no orientation estimation yet) is a row
that says why.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/, also when imported
from _shared import shared_bags  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SHARED_RIGHT = shared_bags() / 'gaitmap_foot' / 'right'
WORKER = Path(__file__).with_name('foot_gaitmap.py')
NODE_ROW = 'node (as configured)'
STAMP_SLACK_S = 1e-6
DEFAULT_PARAMS = ('orientation_source=estimate', 'stillness=true')
INSTALL_HINT = ('gaitmap is missing: python3.11 -m venv .venv-foot && .venv-foot/bin/pip '
                'install -r bench/requirements-foot.txt, then pass --gaitmap-python '
                '.venv-foot/bin/python (gaitmap 2.6.0 needs numpy<2.1: not the project venv)')


@dataclass(frozen=True)
class FootScore:
    """Horizontal ATE and end-point error after yaw + translation alignment."""

    ate_m: float
    end_m: float
    distance_m: float     #: horizontal path length of the truth over the scored span
    samples: int
    source: str           #: where the numbers come from

    @property
    def ate_pct(self) -> float:
        """ATE in % of the distance."""
        return 100.0 * self.ate_m / self.distance_m

    @property
    def end_pct(self) -> float:
        """End-point error in % of the distance."""
        return 100.0 * self.end_m / self.distance_m


def score_positions(t_s: np.ndarray, position_m: np.ndarray, truth: Any,
                    source: str) -> FootScore:
    """Score a trajectory (stamps from the first IMU sample, s) exactly as the replay does."""
    from double_integrator_ros.core.errors import InputError
    from double_integrator_ros.core.evaluation.timeseries import interp3
    from double_integrator_ros.replay.trajectory import path_length, trajectory_row

    # 1 us of slack: TUM's absolute float stamps carry ~0.2 us of rounding at 1.7e9 s
    inside = (t_s >= truth.t_s[0] - STAMP_SLACK_S) & (t_s <= truth.t_s[-1] + STAMP_SLACK_S)
    t = np.asarray(t_s, dtype=np.float64)[inside]
    ref = interp3(t, truth.t_s, truth.position_m)
    row = trajectory_row(source, t, np.asarray(position_m, dtype=np.float64)[inside], ref,
                         'yaw_translation', None, ())
    if row.absolute is None:
        raise InputError(row.error)
    _, dist_h = path_length(t, truth)
    return FootScore(row.absolute.rms_horizontal_m, row.absolute.end_point_horizontal_m,
                     dist_h, int(t.size), source)


def score_replay_out(out: Path, truth: Any, t0_ns: int) -> FootScore:
    """The package's score from a replay output directory (metrics.json or estimate.tum)."""
    metrics = json.loads((out / 'metrics.json').read_text(encoding='utf-8'))
    tr = metrics.get('evaluation', {}).get('trajectory')
    if tr and tr.get('align') == 'yaw' and tr.get('align_span_s') is None:
        row = next((r for r in tr['rows'] if r['name'] == NODE_ROW), None)
        if row is not None and row['metrics']:
            m = row['metrics']
            return FootScore(m['ate_rms_horizontal_m'], m['end_point_horizontal_m'],
                             tr['truth_distance_horizontal_m'], int(tr['samples']),
                             f'{out}/metrics.json')
    tum = np.loadtxt(out / 'estimate.tum', ndmin=2)
    # TUM stamps are absolute seconds: back to the replay's time base (first IMU stamp)
    t = tum[:, 0] - t0_ns * 1e-9
    return score_positions(t, tum[:, 1:4], truth, f'{out}/estimate.tum')


def read_foot(bag: Path) -> tuple[Any, Any, int]:
    """``(imu, truth, t0_ns)`` of a foot bag (truth as the replay's TruthArrays)."""
    from double_integrator_ros.replay.evaluation import truth_arrays
    from double_integrator_ros.replay.inputs import read_input

    inp = read_input(bag, None, None)
    if inp.gt is None:
        msg = f'{bag} has no ground truth'
        raise SystemExit(msg)
    return inp.imu, truth_arrays(inp.gt, inp.t0_ns), inp.t0_ns


def gaitmap_positions(imu: Any, gaitmap_python: str | None) -> tuple[np.ndarray, str]:
    """gaitmap's positions at every IMU sample and its version (in-process or subprocess)."""
    stamps = np.asarray(imu.stamp_ns, dtype=np.int64)
    rate = (stamps.size - 1) / ((stamps[-1] - stamps[0]) * 1e-9)
    acc = np.asarray(imu.linear_acceleration_mps2, dtype=np.float64)
    gyr = np.asarray(imu.angular_velocity_rad_s, dtype=np.float64)
    if gaitmap_python is None:
        if importlib.util.find_spec('gaitmap') is None:
            raise LookupError(INSTALL_HINT)
        sys.path.insert(0, str(WORKER.parent))
        import foot_gaitmap

        return foot_gaitmap.reconstruct(acc, gyr, rate), foot_gaitmap.version()
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / 'in.npz', Path(tmp) / 'out.npz'
        np.savez(src, acc_mps2=acc, gyr_rad_s=gyr, rate_hz=rate)
        res = subprocess.run([gaitmap_python, str(WORKER), str(src), str(dst)],
                             capture_output=True, text=True, check=False)
        if res.returncode != 0:
            tail = (res.stderr.strip().splitlines() or [''])[-1]
            if 'No module named' in tail and 'gaitmap' in tail:
                raise LookupError(INSTALL_HINT)
            msg = f'{gaitmap_python} {WORKER.name} failed: {tail}'
            raise RuntimeError(msg)
        d = np.load(dst)
        return d['position_m'], str(d['gaitmap_version'])


def replay_foot(bag: Path, out: Path, params: dict[str, Any]) -> Path:
    """Run the package's replay on a foot bag into ``out`` (in-process)."""
    from double_integrator_ros import replay as rp

    rp.replay_bag(bag, out, params, rp.ReplayOptions(force=True, plots=False))
    return out


def format_rows(rows: list[tuple[str, str, FootScore | str]]) -> str:
    """The side-by-side table: (foot, estimator, score or why there is none)."""
    w = max([len(r[1]) for r in rows] + [9]) + 2
    head = (f'{"foot":<6}{"estimator":<{w}}{"ATE xy [m]":>11}{"ATE %":>10}{"end [m]":>10}'
            f'{"end %":>10}{"dist [m]":>10}')
    lines = ['horizontal error after yaw + translation alignment over the whole walk; % of '
             "the truth's horizontal path length", head]
    for foot, name, s in rows:
        if isinstance(s, str):
            lines.append(f'{foot:<6}{name:<{w}}  {s}')
        else:
            lines.append(f'{foot:<6}{name:<{w}}{s.ate_m:>11.3f}{s.ate_pct:>10.3f}'
                         f'{s.end_m:>10.3f}{s.end_pct:>10.3f}{s.distance_m:>10.2f}')
    return '\n'.join(lines)


def node_params(args: argparse.Namespace) -> dict[str, Any]:
    """Node parameters for the in-process replay (``replay``'s own parsing)."""
    from double_integrator_ros.cli.replay import node_parameters

    return node_parameters(args.params_file, list(args.param or DEFAULT_PARAMS))


def build_parser() -> argparse.ArgumentParser:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--left', type=Path, default=REPO / 'bags' / 'gaitmap_foot' / 'left')
    p.add_argument('--right', type=Path, default=SHARED_RIGHT if SHARED_RIGHT.exists() else None,
                   help='right-foot bag (default: the shared one when present)')
    p.add_argument('--gaitmap-python', default=None,
                   help="python with gaitmap (bench/requirements-foot.txt); default: this "
                        "interpreter if it has gaitmap")
    p.add_argument('--replay-out', type=Path, default=None,
                   help='read DIR/left and DIR/right of earlier replays instead of replaying')
    p.add_argument('--work', type=Path, default=None,
                   help='where the in-process replays write (default: a temporary directory)')
    p.add_argument('--params-file', type=Path, default=None)
    p.add_argument('--param', action='append', default=[], metavar='NAME=VALUE',
                   help=f'node parameter of the replay (default {" ".join(DEFAULT_PARAMS)})')
    return p


def main(argv: list[str] | None = None) -> int:
    """Run both halves on each foot and print the table."""
    from double_integrator_ros.core.errors import IntegratorError

    args = build_parser().parse_args(argv)
    feet = [('left', args.left)] + ([('right', args.right)] if args.right else [])
    rows: list[tuple[str, str, FootScore | str]] = []
    hint = ''
    with tempfile.TemporaryDirectory() as tmp:
        work = args.work or Path(tmp)
        for foot, bag in feet:
            imu, truth, t0 = read_foot(bag)
            t = (np.asarray(imu.stamp_ns, dtype=np.int64) - t0) * 1e-9
            try:
                pos, ver = gaitmap_positions(imu, args.gaitmap_python)
                rows.append((foot, f'gaitmap {ver} RegionLevelTrajectory(RtsKalman())',
                             score_positions(t, pos, truth, 'gaitmap')))
            except LookupError as err:
                hint = str(err)
                rows.append((foot, 'gaitmap RegionLevelTrajectory(RtsKalman())',
                             'not run: gaitmap missing'))
            try:
                out = (args.replay_out / foot if args.replay_out is not None
                       else replay_foot(bag, work / foot, node_params(args)))
                rows.append((foot, 'package replay (node as configured)',
                             score_replay_out(out, truth, t0)))
            except (IntegratorError, OSError) as err:
                rows.append((foot, 'package replay (node as configured)',
                             f'replay refused the bag: {type(err).__name__}: {err}'))
    print(format_rows(rows))
    if hint:
        print(hint)
    return 0


if __name__ == '__main__':
    sys.exit(main())
