"""Every baseline and integrator row on the same world acceleration, with every metric.

:func:`evaluate` runs the baselines (:mod:`.baselines`), fixed integrator rows and a
parameter grid (one batched :func:`~.integrator.simulate` per window) and collects the
metrics of :mod:`.metrics` for each; the result is an :class:`Evaluation` whose
``to_json()`` is the body of the replay tool's ``metrics.json`` evaluation.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..integrator import simulate
from ..params import IntegratorParams
from .baselines import DEFAULT_HIGHPASS_HZ, highpass_integration, naive_integration
from .metrics import (
    DEFAULT_BAND_HZ,
    DEFAULT_HORIZONS_S,
    DEFAULT_WINDOW_STEP_S,
    Band,
    TruthArrays,
    WindowEstimator,
    bandpass_errors,
    best_per_metric,
    boundedness,
    dead_reckoning_errors,
    full_run_errors,
)
from .timeseries import FloatArray, check_series

#: The name of the row of the pipeline's own estimate.
NODE_ROW = 'node (as configured)'


@dataclass(frozen=True)
class Estimator:
    """One row of the comparison: a baseline or an integrator parameter set."""

    name: str
    kind: str                            #: 'naive', 'highpass', 'integrator' or 'node'
    params: IntegratorParams | None = None
    cutoff_hz: float | None = None

    def describe(self) -> dict[str, object]:
        """JSON-able description (parameters by the node's names)."""
        out: dict[str, object] = {'name': self.name, 'kind': self.kind}
        if self.params is not None:
            p = self.params
            out['params'] = {'epsilon': p.epsilon, 'k1': p.k1, 'k2': p.k2, 'k3': p.k3,
                             'alpha3': p.alpha3}
        if self.cutoff_hz is not None:
            out['cutoff_hz'] = self.cutoff_hz
        return out


@dataclass(frozen=True)
class RowResult:
    """Metrics of one estimator plus its full-run estimate (for plots)."""

    estimator: Estimator
    metrics: dict[str, float]
    t_s: FloatArray
    position_m: FloatArray
    velocity_mps: FloatArray


@dataclass(frozen=True)
class Evaluation:
    """Everything :func:`evaluate` computed; ``to_json()`` gives ``metrics.json``'s body."""

    rows: list[RowResult]
    grid: list[RowResult]
    best_per_metric: dict[str, int]
    tuned: dict[str, int]
    settings: dict[str, object]

    def to_json(self) -> dict[str, object]:
        """JSON-able summary (no arrays)."""
        def row(r: RowResult) -> dict[str, object]:
            d = r.estimator.describe()
            d['metrics'] = {k: _json_float(v) for k, v in r.metrics.items()}
            return d
        best = {m: {'index': i, 'name': self.grid[i].estimator.name,
                    'value': _json_float(self.grid[i].metrics[m]),
                    **{k: v for k, v in self.grid[i].estimator.describe().items()
                       if k == 'params'}}
                for m, i in self.best_per_metric.items()}
        tuned = {k: self.grid[i].estimator.describe() for k, i in self.tuned.items()}
        return {'settings': self.settings, 'rows': [row(r) for r in self.rows],
                'grid': [row(r) for r in self.grid], 'best_per_metric': best,
                'tuned': tuned}


def _json_float(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def ranked_metrics(horizons_s: Sequence[float] = DEFAULT_HORIZONS_S) -> tuple[str, ...]:
    """Metrics where smaller is better (the grid's best-per-metric ranking) for these horizons."""
    out = ['band_velocity_rms_mps', 'band_position_rms_m']
    out += [f'dr{float(h):g}_position_median_m' for h in horizons_s]
    out += [f'dr{float(h):g}_velocity_median_mps' for h in horizons_s]
    out += ['full_velocity_rms_mps', 'full_position_rms_m']
    return tuple(out)


#: :func:`ranked_metrics` of the default horizons.
RANKED_METRICS: tuple[str, ...] = ranked_metrics()


def default_tune_metric(horizons_s: Sequence[float] = DEFAULT_HORIZONS_S) -> str:
    """``dr10_position_median_m`` when 10 s is a horizon, else the middle horizon's."""
    hs = sorted(float(h) for h in horizons_s)
    h = 10.0 if 10.0 in hs else hs[len(hs) // 2]
    return f'dr{h:g}_position_median_m'


def row_method(method: str, params: IntegratorParams) -> str:
    """Discretisation of an integrator row.

    The node's method, except that 'exact' (linear only) becomes 'implicit' for the
    nonlinear rows.
    """
    return 'implicit' if method == 'exact' and not params.is_linear else method


def _integrator_runner(plist: list[IntegratorParams], method: str,
                       max_step: float) -> WindowEstimator:
    groups: dict[str, list[int]] = {}
    for i, p in enumerate(plist):
        groups.setdefault(row_method(method, p), []).append(i)

    def run(ts: FloatArray, a: FloatArray, p0: FloatArray,
            v0: FloatArray) -> tuple[FloatArray, FloatArray]:
        # displacement form: x1 starts at 0 and is offset by the true start position,
        # x2 starts at the true velocity, x3 at the first acceleration sample
        x0 = np.stack([np.zeros(3), v0, a[0]], axis=-1)  # (3 axes, 3)
        pos = np.empty((len(plist), ts.size, 3))
        vel = np.empty((len(plist), ts.size, 3))
        for m, idx in groups.items():
            # explicit leading parameter axis: (P, 3 axes, n) is never ambiguous
            a_p = np.broadcast_to(a.T, (len(idx),) + a.T.shape)
            tr = simulate([plist[i] for i in idx], ts, a_p, method=m, max_step=max_step,
                          x0=x0, per_set=True)
            pos[idx] = np.swapaxes(tr.x1, -1, -2) + p0  # (P, n, 3)
            vel[idx] = np.swapaxes(tr.x2, -1, -2)
        return pos, vel
    return run


def _baseline_runner(est: Estimator) -> WindowEstimator:
    def run(ts: FloatArray, a: FloatArray, p0: FloatArray,
            v0: FloatArray) -> tuple[FloatArray, FloatArray]:
        if est.kind == 'naive':
            return naive_integration(ts, a, p0, v0)
        return highpass_integration(ts, a, float(est.cutoff_hz or DEFAULT_HIGHPASS_HZ), p0, v0)
    return run


def _dr_flat(row: dict[str, float]) -> dict[str, float]:
    return {'dr' + k[1:]: v for k, v in row.items()}


def dead_reckoning_rows(t_s: npt.ArrayLike, accel_world_mps2: npt.ArrayLike, truth: TruthArrays,
                        sets: Sequence[IntegratorParams], *, method: str = 'implicit',
                        max_step: float = 1e-3,
                        horizons_s: Sequence[float] = DEFAULT_HORIZONS_S,
                        step_s: float = DEFAULT_WINDOW_STEP_S) -> list[dict[str, float]]:
    """The dead-reckoning metrics (``dr{h}_...``) of each parameter set, nothing else.

    The same windows and the same batched integration as the rows of :func:`evaluate`
    (the same bits: a lane's arithmetic does not depend on the other lanes), without the
    full-run estimate and its band, full-run and boundedness metrics: for a caller that
    takes those from another estimate (``tune-bags`` takes them from the node's output).
    """
    t = np.asarray(t_s, dtype=np.float64)
    a = np.ascontiguousarray(accel_world_mps2, dtype=np.float64)
    check_series('dead_reckoning_rows', t, a)
    plist = list(sets)
    if not plist:
        return []
    dr = dead_reckoning_errors(t, a, truth, {'sets': _integrator_runner(plist, method, max_step)},
                               horizons_s=horizons_s, step_s=step_s)
    return [_dr_flat(row) for row in dr['sets']]


def estimate_metrics(t_s: FloatArray, position_m: FloatArray, velocity_mps: FloatArray,
                     truth: TruthArrays, band: Band,
                     dr_metrics: Mapping[str, float] | None = None) -> dict[str, float]:
    """The metrics of one row of :func:`evaluate` for a full-run estimate.

    Band, full-run and boundedness metrics of ``(t_s, position_m, velocity_mps)``, with the
    row's dead-reckoning metrics ``dr_metrics`` (``dr{h}_...``, as
    :func:`dead_reckoning_rows` gives them) between the band and full-run ones.
    """
    m: dict[str, float] = {f'band_{k}': v for k, v in
                           bandpass_errors(t_s, position_m, velocity_mps, truth, band).items()
                           if k not in ('lo_hz', 'hi_hz', 'span_s')}
    if dr_metrics is not None:
        m.update(dr_metrics)
    m.update({f'full_{k}': v for k, v in
              full_run_errors(t_s, position_m, velocity_mps, truth).items()})
    m.update(boundedness(t_s, position_m, velocity_mps))
    return m


def evaluate(t_s: npt.ArrayLike, accel_world_mps2: npt.ArrayLike, truth: TruthArrays, *,
             baselines: Sequence[Estimator], integrators: Sequence[Estimator],
             grid: Sequence[IntegratorParams] = (), method: str = 'implicit',
             max_step: float = 1e-3, node: tuple[FloatArray, FloatArray, FloatArray] | None = None,
             node_params: IntegratorParams | None = None,
             band: Band | None = None, horizons_s: Sequence[float] = DEFAULT_HORIZONS_S,
             step_s: float = DEFAULT_WINDOW_STEP_S,
             tune_metric: str | None = None) -> Evaluation:
    """Run every estimator on the same world acceleration and compute every metric.

    Parameters
    ----------
    t_s, accel_world_mps2
        (N,) times (s) and (N, 3) gravity-removed world acceleration of the accepted samples
        (the pipeline's integrator input).
    truth
        World-frame ground truth in the same frame and time base.
    baselines
        ``naive`` / ``highpass`` estimators.
    integrators
        Integrator rows with fixed parameters (e.g. the paper's linear and nonlinear).
    grid
        Parameter sets searched: each gets all metrics; the best linear (alpha3 = 1) and
        nonlinear set by ``tune_metric`` become the rows ``linear (tuned)`` and
        ``nonlinear (tuned)``.
    method, max_step
        Discretisation of every integrator row (the node's).
    node, node_params
        The pipeline's own estimate ``(t_s, position, velocity)`` as published (initial
        state from the node's parameters) and its parameters (windows are run with them).
    band, horizons_s, step_s
        Evaluation band (default :data:`DEFAULT_BAND_HZ` capped below 0.8 x the truth's
        Nyquist frequency), dead-reckoning horizons and window spacing, s.
    tune_metric
        One of :func:`ranked_metrics` (default :func:`default_tune_metric`); picks the
        tuned rows.  When no grid row has a finite value of it (data shorter than the
        horizon) ``band_velocity_rms_mps`` is used instead, recorded in ``settings``.

    All rows except ``node`` start from the truth at the first sample (displacement form
    for position, see :func:`dead_reckoning_errors`).
    """
    t = np.asarray(t_s, dtype=np.float64)
    a = np.ascontiguousarray(accel_world_mps2, dtype=np.float64)
    check_series('evaluate', t, a)
    ranked = ranked_metrics(horizons_s)
    tune_metric = default_tune_metric(horizons_s) if tune_metric is None else tune_metric
    if tune_metric not in ranked:
        msg = f'tune_metric must be one of {", ".join(ranked)}, got {tune_metric!r}'
        raise ConfigError(msg)
    if band is None:
        nyq = 0.5 / float(np.median(np.diff(truth.t_s)))
        lo, hi = DEFAULT_BAND_HZ
        band = Band(lo, min(hi, 0.8 * nyq))
    # every integrator parameter set, deduplicated, in one batched run
    sets: list[IntegratorParams] = []
    for p in [e.params for e in integrators] + list(grid) + (
            [node_params] if node_params is not None else []):
        if p is not None and p not in sets:
            sets.append(p)
    runners: dict[str, WindowEstimator] = {e.name: _baseline_runner(e) for e in baselines}
    if sets:
        runners['__integrators__'] = _integrator_runner(sets, method, max_step)
    dr = dead_reckoning_errors(t, a, truth, runners, horizons_s=horizons_s, step_s=step_s)
    p0, v0 = truth.at(t[:1])
    full: dict[str, tuple[FloatArray, FloatArray]] = {}
    for name, fn in runners.items():
        pos, vel = fn(t, a, p0[0], v0[0])
        if name == '__integrators__':
            for i in range(len(sets)):
                full[f'__set{i}'] = (pos[i], vel[i])
        else:
            full[name] = (pos, vel)

    def metrics_of(pos: FloatArray, vel: FloatArray, dr_row: dict[str, float] | None,
                   tt: FloatArray = t) -> dict[str, float]:
        return estimate_metrics(tt, pos, vel, truth, band,
                                None if dr_row is None else _dr_flat(dr_row))

    def set_row(est: Estimator) -> RowResult:
        i = sets.index(est.params)  # type: ignore[arg-type]
        pos, vel = full[f'__set{i}']
        return RowResult(est, metrics_of(pos, vel, dr['__integrators__'][i]), t, pos, vel)

    rows: list[RowResult] = []
    if node is not None:
        nt, npos, nvel = (np.asarray(x, dtype=np.float64) for x in node)
        ndr = dr['__integrators__'][sets.index(node_params)] if node_params else None
        rows.append(RowResult(Estimator(NODE_ROW, 'node', node_params),
                              metrics_of(npos, nvel, ndr, nt), nt, npos, nvel))
    for e in baselines:
        pos, vel = full[e.name]
        rows.append(RowResult(e, metrics_of(pos, vel, dr[e.name][0]), t, pos, vel))
    rows.extend(set_row(e) for e in integrators)
    grid_rows = [set_row(Estimator(_set_name(p), 'integrator', p)) for p in grid]
    best = best_per_metric([r.metrics for r in grid_rows], ranked)
    if grid_rows and tune_metric not in best:
        tune_metric = 'band_velocity_rms_mps'
    tuned: dict[str, int] = {}
    for label, linear in (('linear', True), ('nonlinear', False)):
        idx = [i for i, r in enumerate(grid_rows)
               if r.estimator.params is not None and r.estimator.params.is_linear == linear]
        sub = best_per_metric([grid_rows[i].metrics for i in idx], [tune_metric])
        if tune_metric in sub:
            k = idx[sub[tune_metric]]
            tuned[label] = k
            g = grid_rows[k]
            est = Estimator(f'{label} (tuned: {_set_name(g.estimator.params)})', 'integrator',
                            g.estimator.params)
            rows.append(RowResult(est, g.metrics, g.t_s, g.position_m, g.velocity_mps))
    settings: dict[str, object] = {
        'band_hz': [band.lo_hz, band.hi_hz], 'horizons_s': [float(h) for h in horizons_s],
        'window_step_s': float(step_s), 'method': method, 'max_step_s': float(max_step),
        'tune_metric': tune_metric, 'n_samples': int(t.size),
        'duration_s': float(t[-1] - t[0]), 'truth_samples': int(truth.t_s.size)}
    return Evaluation(rows, grid_rows, best, tuned, settings)


def _set_name(p: IntegratorParams | None) -> str:
    if p is None:
        return ''
    return f'eps={p.epsilon:g} k1={p.k1:g} k2={p.k2:g} k3={p.k3:g} a3={p.alpha3:g}'
