"""Consistency of the published covariance on real bags, per bag (docs/node.md's table).

    .venv/bin/python bench/covariance.py [--param N=V ...] [--bags DIR ...] [--lobo]

Each bag is read once and run through the replay's pipeline (``replay.run_pipeline``, the
node's code) with the node parameters ``--param`` (default ``stillness=true``); the table
gives, per bag, the fraction of samples whose velocity and position (displacement since the
start) errors lie inside 2 sigma of the published covariance on x, y, z, and the mean NEES
per degree of freedom (``replay.evaluation.node_consistency``, the numbers the replay puts
in ``metrics.json``; a lab-frame truth is compared after the replay's default yaw
alignment).

``--lobo`` picks the noise-model parameters (``velocity_sigma_initial``, ``tilt_sigma``,
``dynamic_error_fraction``; the bias and noise densities stay at their datasheet values)
by leave-one-bag-out over a grid: for each bag, the grid point with the smallest loss on
the other bags, then its fractions on the held-out bag.  ``--fit-exclude`` bags (default
the foot bags: their truth is a heel marker ~0.09 m from the IMU, whose omega x r velocity
the IMU's covariance does not describe) are held out of every loss and only reported.
The loss counts a fraction below 0.95 ten times as much as one above (overconfidence is
the dangerous side).

Defaults: the 11 ANSFL flights, the PX4 board at rest and the two gaitmap foot bags under
``../shared/bags`` (relative to the repository's parent, as ``bench/foot.py``).
"""

from __future__ import annotations

import argparse
import itertools
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from double_integrator_ros.core.evaluation.compare import NODE_ROW
from double_integrator_ros.core.evaluation.consistency import (
    NORMAL_INSIDE_2SIGMA,
    Consistency,
)
from double_integrator_ros.replay.evaluation import (
    node_consistency,
    node_rotation,
    select_samples,
    truth_arrays,
)
from double_integrator_ros.replay.inputs import ReplayInput, read_input
from double_integrator_ros.replay.run import run_pipeline
from double_integrator_ros.replay.trajectory import TrajectoryOptions, evaluate_trajectories
from double_integrator_ros.settings import validate
from double_integrator_ros.settings.yamlio import parse_value

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/, also when imported
from _shared import shared_bags  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SHARED = shared_bags()
DEFAULT_BAGS = (sorted(p for p in (SHARED / 'ansfl_quadrotor').glob('*') if p.is_dir())
                + [SHARED / 'px4_rest' / 'cubeorange_rest_6s', SHARED / 'gaitmap_foot' / 'left',
                   SHARED / 'gaitmap_foot' / 'right'])
#: --lobo grid
GRID: dict[str, tuple[float, ...]] = {'velocity_sigma_initial': (1.0, 2.0, 3.0, 4.0),
                                      'tilt_sigma': (0.0, 0.01, 0.02, 0.035, 0.05),
                                      'dynamic_error_fraction': (0.0, 0.05, 0.1, 0.2)}
TARGET = 0.95


@dataclass
class Bag:
    """A bag read once, with its truth and the yaw alignment (the estimate's, not the noise's)."""

    name: str
    inp: ReplayInput
    user: dict[str, object]


def load(path: Path, params: dict[str, object]) -> Bag:
    """Read a bag; ``world_frame=ned`` from a NED truth frame, as the replay does."""
    inp = read_input(path, None, None)
    user = dict(params)
    if 'world_frame' not in user and inp.gt is not None and 'ned' in str(
            inp.gt.frame_id).lower():
        user['world_frame'] = 'ned'
    return Bag(path.name, inp, user)


def consistency(bag: Bag, overrides: dict[str, object],
                cache: dict[str, object]) -> Consistency | None:
    """The replay's consistency of one bag with ``overrides`` on its parameters.

    The trajectory alignment depends on the estimate only, so it is computed once per bag
    (``cache``) with the first parameters and reused while only noise parameters change.
    """
    cfg = validate({**bag.user, **overrides})
    run = run_pipeline(bag.inp.imu, cfg)
    truth = truth_arrays(bag.inp.gt, bag.inp.t0_ns)
    sel = select_samples(run)
    t = (run.output.stamp_ns[sel.index] - bag.inp.t0_ns) * 1e-9
    if 'rotation' not in cache:
        traj = evaluate_trajectories({NODE_ROW: (t, run.output.position_m[sel.index])}, truth,
                                     str(bag.inp.gt.frame_id), cfg.odom_frame,
                                     TrajectoryOptions(rpe_deltas=()))
        cache['rotation'] = node_rotation(traj)
    rot = cache['rotation']
    if rot is False:
        return None
    return node_consistency(run, sel, truth, t, rot)  # type: ignore[arg-type]


def fractions(c: Consistency) -> list[float]:
    """Velocity x, y, z then position x, y, z fractions inside 2 sigma."""
    return list(c.velocity.inside_2sigma) + list(c.position.inside_2sigma)


def loss(cs: list[Consistency]) -> float:
    """Asymmetric distance of every fraction from :data:`TARGET`."""
    f = np.array([fractions(c) for c in cs])
    return float(np.sum(np.where(f < TARGET, 10.0 * (TARGET - f), f - TARGET)))


def row(name: str, c: Consistency | None, extra: str = '') -> str:
    """One line of the table."""
    if c is None:
        return f'| {name} | - | - | - | - |{extra}'
    v = ' '.join(f'{x:.2f}' for x in c.velocity.inside_2sigma)
    p = ' '.join(f'{x:.2f}' for x in c.position.inside_2sigma)
    return (f'| {name} | {v} | {p} | {c.velocity.nees_mean_per_dof:.3g} | '
            f'{c.position.nees_mean_per_dof:.3g} |{extra}')


def main(argv: list[str] | None = None) -> int:
    """Print the per-bag table (and the leave-one-bag-out choice with ``--lobo``)."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--param', action='append', default=[], metavar='NAME=VALUE')
    ap.add_argument('--bags', nargs='*', type=Path, default=None)
    ap.add_argument('--lobo', action='store_true')
    ap.add_argument('--fit-exclude', default='left,right',
                    help='bags left out of every loss (only reported): default the foot bags, '
                         'whose truth is a heel marker ~0.09 m from the IMU (omega x r)')
    a = ap.parse_args(argv)
    params: dict[str, object] = {'stillness': True}
    for item in a.param:
        k, _, v = item.partition('=')
        params[k.strip()] = parse_value(v)
    bags = [load(p, params) for p in (a.bags or DEFAULT_BAGS)]
    caches: list[dict[str, object]] = [{} for _ in bags]
    print(f'parameters: {params}; consistent: {NORMAL_INSIDE_2SIGMA:.3f} inside 2 sigma, '
          'NEES/dof 1')
    print('| bag | velocity x y z inside 2 sigma | position x y z | NEES/dof v | NEES/dof p |')
    print('|---|---|---|---|---|')
    base = [consistency(b, {}, c) for b, c in zip(bags, caches, strict=True)]
    for b, c in zip(bags, base, strict=True):
        print(row(b.name, c))
    if not a.lobo:
        return 0
    points = [dict(zip(GRID, vals, strict=True)) for vals in itertools.product(*GRID.values())]
    table = [[consistency(b, {**params, **pt}, c) for b, c in zip(bags, caches, strict=True)]
             for pt in points]
    print(f'\nleave-one-bag-out over {len(points)} grid points {dict(GRID)}')
    print('| held-out bag | velocity x y z | position x y z | NEES/dof v | NEES/dof p | chosen |')
    print('|---|---|---|---|---|---|')
    chosen = []
    ok = [j for j in range(len(points)) if all(c is not None for c in table[j])]
    fit = [k for k, b in enumerate(bags) if b.name not in a.fit_exclude.split(',')]
    for i, b in enumerate(bags):
        j = min(ok, key=lambda j: loss([table[j][k] for k in fit if k != i]))  # type: ignore
        chosen.append(j)
        print(row(b.name, table[j][i], f' {points[j]} |'))
    j = min(ok, key=lambda j: loss([table[j][k] for k in fit]))  # type: ignore[misc]
    print(f'\nall fitted bags: {points[j]} (chosen in {chosen.count(j)} of {len(bags)} folds)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
