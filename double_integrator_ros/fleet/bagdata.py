"""The one adapter between ``tune-bags`` and the replay pipeline: load a bag, score a setting.

Everything the fleet tuning knows about reading bags, running the node's pipeline and
computing metrics goes through this module (the :mod:`double_integrator_ros.replay` package's
``read_input``, ``run_pipeline`` and ``truth_arrays`` and :func:`core.evaluation.evaluate`,
the same calls ``replay`` makes), so re-pointing it to another replay implementation touches
this file only.

* :func:`load_bag` decodes a bag once: IMU arrays, world-frame truth and the bag's
  :data:`KINDS` (``moving``, ``stationary``: truth ``p = v = 0`` as in
  ``/work/shared/bags/px4_rest``; ``no_truth``: no truth topic, scored at rest when the IMU
  is still, refused otherwise).
* :func:`score` (:func:`score_many`: several settings at once, batched) runs the node's
  pipeline with a mapping of ``integrator_node`` parameter
  values and returns flat metrics: the setting's own (``dr5_position_median_m``, ...), the
  baselines' with a ``naive.`` / ``highpass.`` prefix (same pipeline input), and for a bag at
  rest :data:`REST_VELOCITY` and :data:`REST_DRIFT`.
* With ``outages`` / ``simulate_gnss`` (``tune-bags --outages``, ``--simulate-gnss``: the
  meaning of ``replay``'s flags), every setting runs the aided pipeline instead
  (:func:`replay.aiding.read_references`, once per bag and aiding configuration and cached
  on the :class:`PreparedBag`; :func:`replay.aiding.run_aided` through ``run_pipeline``;
  :func:`replay.aiding.outage_evaluation`): the metrics above are then those of the aided
  run, as ``replay`` reports them with the same flags, and :func:`outage_metrics` adds the
  outage rows as ``outage.<row>.<metric>`` (rows :data:`OUTAGE_ROWS`) and
  ``outage.windows`` (complete windows scored; 0, every other outage metric NaN, on a bag
  too short for one).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..core.errors import ConfigError, InputError
from ..core.evaluation.aided import AIDED_ROW, AidedEvaluation
from ..core.evaluation.baselines import DEFAULT_HIGHPASS_HZ
from ..core.evaluation.compare import Estimator, dead_reckoning_rows, estimate_metrics, evaluate
from ..core.evaluation.metrics import (
    DEFAULT_HORIZONS_S,
    DEFAULT_WINDOW_STEP_S,
    Band,
    TruthArrays,
)

KINDS = ('moving', 'stationary', 'no_truth')
#: Dead-reckoning horizons of :func:`score` by default, and the window spacing of every
#: score (s): the replay's defaults (``tune-bags`` passes its own horizons, see
#: :func:`.run.default_horizons`).
HORIZONS_S: tuple[float, ...] = DEFAULT_HORIZONS_S
WINDOW_STEP_S = DEFAULT_WINDOW_STEP_S
#: Truth with every |p| and |v| at most this is "stationary" (m, m/s).
STATIONARY_TOL = 1e-6
#: A bag without truth counts as at rest when its specific-force norm has at most this
#: standard deviation (m/s^2); the ANSFL flights have 3-7 m/s^2 in 1 s windows.
REST_MAX_STD_MPS2 = 0.3
REST_VELOCITY = 'rest_velocity_rms_mps'
REST_DRIFT = 'rest_position_drift_m'
#: Row of :class:`core.evaluation.aided.AidedEvaluation` -> its name in ``outage.<row>.``.
OUTAGE_ROWS = {AIDED_ROW: 'aided', 'naive from the last aided state': 'naive',
               'IMU-only node (aligned at each outage start)': 'imu_only',
               'GNSS alone, last fix held': 'gnss_held',
               'GNSS alone, interpolated': 'gnss_interpolated',
               'Kalman filter (p, v, bias per axis)': 'kalman'}
#: Metrics of every outage row (``OutageScore`` fields; ``position_2sigma_overall``: the
#: mean over x, y, z of the fraction inside 2 sigma over the outages, rows with a variance).
OUTAGE_FIELDS = ('end_drift_h_median_m', 'end_drift_h_p95_m', 'end_drift_v_median_m',
                 'end_drift_v_p95_m', 'count', 'aided_position_h_rms_m',
                 'aided_position_v_rms_m', 'aided_velocity_h_rms_mps')
OUTAGE_WINDOWS = 'outage.windows'


@dataclass(frozen=True, eq=False)
class PreparedBag:
    """A decoded bag, ready to be scored with any parameter setting."""

    path: str
    kind: str                       #: one of :data:`KINDS`
    imu_topic: str
    gt_topic: str | None
    imu: Any                        #: msgcodec.ImuBatch
    truth: TruthArrays              #: world-frame truth (zeros for a still bag without truth)
    t0_ns: int
    base_values: Mapping[str, Any]  #: parameters taken from the bag (world_frame=ned)
    notes: tuple[str, ...] = ()
    gt: Any = None                  #: bag.GroundTruth (None: no truth topic)
    #: replay.aiding.References by (aiding inputs, --simulate-gnss): see :func:`references`
    references: dict[Any, Any] = field(default_factory=dict, repr=False)

    def summary(self) -> dict[str, Any]:
        """JSON-able description (no arrays)."""
        stamps = np.asarray(self.imu.stamp_ns)
        return {'path': self.path, 'kind': self.kind, 'imu_topic': self.imu_topic,
                'gt_topic': self.gt_topic, 'imu_messages': len(self.imu),
                'duration_s': float((stamps[-1] - stamps[0]) * 1e-9),
                'base_values': dict(self.base_values), 'notes': list(self.notes)}


def load_bag(path: str | Path, imu_topic: str | None = None,
             gt_topic: str | None = None) -> PreparedBag:
    """Decode ``path`` once (IMU and truth topics found as ``replay`` finds them).

    Raises
    ------
    BagError
        The bag cannot be read (missing, corrupt, no IMU topic, truth too short).
    InputError
        No truth and the IMU is not still: nothing to score the bag against.
    """
    from ..replay.evaluation import truth_arrays
    from ..replay.inputs import read_input

    inp = read_input(Path(path), imu_topic, gt_topic, progress=False)
    base: dict[str, Any] = {}
    notes: list[str] = []
    if inp.gt is not None and 'ned' in str(getattr(inp.gt, 'frame_id', '')).lower():
        base['world_frame'] = 'ned'       # the replay's rule, from the truth's frame id
        notes.append(f'world_frame=ned from the truth frame {inp.gt.frame_id!r}')
    if inp.gt is not None:
        truth = truth_arrays(inp.gt, inp.t0_ns)
        still = (np.all(np.abs(truth.position_m) <= STATIONARY_TOL)
                 and np.all(np.abs(truth.velocity_mps) <= STATIONARY_TOL))
        kind = 'stationary' if still else 'moving'
    else:
        norm = np.linalg.norm(np.asarray(inp.imu.linear_acceleration_mps2), axis=1)
        std = float(np.std(norm))
        if std > REST_MAX_STD_MPS2:
            msg = (f'bag {str(path)!r} has no ground truth and its IMU is not still '
                   f'(specific-force norm std {std:.3g} m/s^2 > {REST_MAX_STD_MPS2:g}); '
                   f'nothing to score it against')
            raise InputError(msg)
        t = (np.asarray(inp.imu.stamp_ns, dtype=np.int64) - inp.t0_ns) * 1e-9
        t = np.unique(t)
        truth = TruthArrays(t, np.zeros((t.size, 3)), np.zeros((t.size, 3)))
        kind = 'no_truth'
        notes.append(f'no ground truth: scored at rest (norm std {std:.3g} m/s^2)')
    return PreparedBag(str(path), kind, inp.imu_topic, inp.gt_topic, inp.imu, truth,
                       inp.t0_ns, base, tuple(notes), inp.gt)


def at_rest(prepared: PreparedBag) -> bool:
    """True for a bag scored by the at-rest metrics (stationary truth or none)."""
    return prepared.kind != 'moving'


def references(prepared: PreparedBag, cfg: Any, simulate_gnss: str | None) -> Any:
    """:func:`replay.aiding.read_references` of ``cfg``'s aiding inputs, cached on the bag.

    The rows depend on the topics, the sources' parameters (sigmas, delays, datum), the
    world frame and ``simulate_gnss``, not on the observer (``cfg.aiding.config``): every
    setting that varies only the observer's gains or time constants reads the bag once.
    """
    from ..replay.aiding import read_references

    key = (replace(cfg.aiding, config=None), simulate_gnss or None)
    if key not in prepared.references:
        prepared.references[key] = read_references(Path(prepared.path), cfg, prepared.gt,
                                                   simulate_gnss or None)
    return prepared.references[key]


def _slug(name: str) -> str:
    return ''.join(c if c.isalnum() else '_' for c in name.lower()).strip('_')


def outage_metrics(ev: AidedEvaluation | None) -> dict[str, float]:
    """The flat ``outage.*`` metrics of an outage evaluation (None: no complete window).

    ``outage.<row>.<field>`` for every row of :data:`OUTAGE_ROWS` and field of
    :data:`OUTAGE_FIELDS`, ``outage.<row>.position_2sigma_overall``,
    ``outage.windows`` (complete windows) and ``outage.dropped_rows``; NaN where a row or
    a value is missing, so that every bag has the same keys.
    """
    out = {OUTAGE_WINDOWS: float(ev.complete_windows) if ev is not None else 0.0,
           'outage.dropped_rows': float(ev.dropped_rows) if ev is not None else math.nan}
    rows = dict(ev.rows) if ev is not None else {}
    names = {**OUTAGE_ROWS, **{n: _slug(n) for n in rows if n not in OUTAGE_ROWS}}
    for name, short in names.items():
        sc = rows.get(name)
        for f in OUTAGE_FIELDS:
            out[f'outage.{short}.{f}'] = math.nan if sc is None else float(getattr(sc, f))
        two = None if sc is None else sc.position_2sigma_fraction_outages_overall
        out[f'outage.{short}.position_2sigma_overall'] = math.nan if two is None else two
    return out


def score(prepared: PreparedBag, values: Mapping[str, Any],
          horizons_s: Sequence[float] = HORIZONS_S, outages: str | None = None,
          simulate_gnss: str | None = None) -> dict[str, float]:
    """Every metric of one setting on one bag (NaN where a metric does not apply).

    ``values`` are ``integrator_node`` parameters by table name, over the bag's own
    :attr:`PreparedBag.base_values`; they are validated by
    :func:`double_integrator_ros.settings.validate` (ConfigError when invalid).  The
    metrics are those ``replay`` reports for the setting with ``--horizons`` =
    ``horizons_s``, ``--outages`` = ``outages`` and ``--simulate-gnss`` = ``simulate_gnss``
    (the same bits; a horizon's metrics do not depend on the others).
    """
    return score_many(prepared, [values], horizons_s, outages, simulate_gnss)[0]


def score_many(prepared: PreparedBag, settings: Sequence[Mapping[str, Any]],
               horizons_s: Sequence[float] = HORIZONS_S, outages: str | None = None,
               simulate_gnss: str | None = None) -> list[dict[str, float]]:
    """:func:`score` of several settings on one bag, the same numbers as one at a time.

    The node's pipeline runs once per setting (the aided one when the setting has an
    aiding topic or ``simulate_gnss`` is set, as in ``replay``); the dead-reckoning windows
    of every setting that sees the same pipeline input (same world acceleration, method and
    substep) run as one batched :func:`core.evaluation.dead_reckoning_rows` (the
    integrator's lanes give the same bits batched or alone), and the baselines
    (:func:`core.evaluation.evaluate`) once per such group.  With ``outages``, each
    setting's aided run is scored over the outages (:func:`outage_metrics`).
    """
    from ..replay.aiding import outage_evaluation
    from ..replay.run import run_pipeline
    from ..settings import validate

    runs = []
    for values in settings:
        cfg = validate({**prepared.base_values, **values})
        refs = references(prepared, cfg, simulate_gnss)
        if outages and refs is None:
            msg = (f'--outages {outages!r} needs aiding: set gnss_topic (or another aiding '
                   f'topic) with --param, or --simulate-gnss')
            raise ConfigError(msg)
        run = run_pipeline(prepared.imu, cfg, False, refs, outages or None)
        keep = np.asarray(run.output.has_estimate)
        if np.count_nonzero(keep) < 2:
            msg = f'fewer than 2 IMU samples of {prepared.path!r} gave an estimate'
            raise InputError(msg)
        runs.append((cfg.pipeline, run, keep))
    groups: dict[bytes, list[int]] = {}
    for i, (pc, run, keep) in enumerate(runs):
        a = np.ascontiguousarray(run.output.accel_world_mps2[keep])
        key = hashlib.sha1(a.tobytes() + run.output.stamp_ns[keep].tobytes()
                           + f'{pc.method}|{pc.max_step_s!r}'.encode()).digest()
        groups.setdefault(key, []).append(i)
    out: list[dict[str, float]] = [{} for _ in runs]
    for idx in groups.values():
        pc, run, keep = runs[idx[0]]
        o = run.output
        t = (o.stamp_ns[keep] - prepared.t0_ns) * 1e-9
        plist = list(dict.fromkeys(runs[i][0].params for i in idx))
        a = o.accel_world_mps2[keep]
        ev = evaluate(t, a, prepared.truth, baselines=[
            Estimator('naive', 'naive'),
            Estimator('highpass', 'highpass', cutoff_hz=DEFAULT_HIGHPASS_HZ)],
            integrators=[], method=pc.method, max_step=pc.max_step_s,
            horizons_s=horizons_s, step_s=WINDOW_STEP_S)
        # the settings' windows only: their band, full-run and boundedness metrics are
        # the node's own (estimate_metrics), as replay's "node" row
        dr_rows = dead_reckoning_rows(t, a, prepared.truth, plist, method=pc.method,
                                      max_step=pc.max_step_s, horizons_s=horizons_s,
                                      step_s=WINDOW_STEP_S)
        band = Band(*ev.settings['band_hz'])  # type: ignore[misc]
        base: dict[str, float] = {}
        for row in ev.rows:
            _flatten(base, row.metrics, row.estimator.name + '.', at_rest(prepared))
        for i in idx:
            ipc, irun, ikeep = runs[i]
            io = irun.output
            it = (io.stamp_ns[ikeep] - prepared.t0_ns) * 1e-9
            grid_row = dr_rows[plist.index(ipc.params)]
            mine = estimate_metrics(it, io.position_m[ikeep], io.velocity_mps[ikeep],
                                    prepared.truth, band, grid_row)
            _flatten(out[i], mine, '', at_rest(prepared))
            out[i].update(base)
            out[i]['accepted'] = float(irun.counters.get('accepted', 0))
    if outages:
        for i, (_, run, _) in enumerate(runs):
            oev = None
            if prepared.gt is not None and run.aided is not None:
                oev = outage_evaluation(run.aided, run.aided.imu_only.position_m,
                                        _truth_at(prepared), run.config)
            out[i].update(outage_metrics(oev))
    return [{k: (v if math.isfinite(v) else float('nan')) for k, v in m.items()} for m in out]


def _truth_at(prepared: PreparedBag) -> Any:
    """The replay's ``truth_at`` of the outage evaluation: truth at IMU stamps (ns)."""
    def at(t_ns: Any) -> Any:
        return prepared.truth.at((t_ns - prepared.t0_ns) * 1e-9)
    return at


def _flatten(into: dict[str, float], metrics: Mapping[str, float], prefix: str,
             rest: bool) -> None:
    for name, value in metrics.items():
        into[prefix + name] = float(value)
    if rest:
        into[prefix + REST_VELOCITY] = float(metrics['full_velocity_rms_mps'])
        into[prefix + REST_DRIFT] = float(metrics['full_position_final_m'])
