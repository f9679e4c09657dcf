"""Consistency of the published covariance with the errors (issue 12, item 4).

For an estimate with per-axis variances ``sigma^2`` (the odometry covariance diagonal of
:mod:`.noise_model`) and its errors ``e`` against ground truth, a consistent covariance has
``e / sigma`` distributed as N(0, 1): about 95.45 % of the samples inside 2 sigma on every
axis, and a mean normalised estimation error squared (NEES) of 1 per degree of freedom.
Fewer inside 2 sigma (a NEES above 1) is an overconfident covariance, the dangerous side for
a fusion filter that weighs the estimate by it; more inside (a NEES below 1) is a
conservative one.

Errors (world axes):

* velocity: ``R v_est - v_true``;
* position: the displacement since the (re)start of the estimate, the odometry frame's
  origin (REP-105 ``odom``): ``R (p_est - p_est[k0]) - (p_true - p_true[k0])``, ``k0`` the
  first sample of the restart segment (the covariance counts from there).

``R`` rotates the estimate's world frame into the truth's (identity when they are the same;
the replay passes the yaw of its trajectory alignment when the truth is in a lab frame).
Samples whose variance is not positive (the position at a restart: error and variance are
both 0) are left out of that quantity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from .metrics import TruthArrays
from .timeseries import check_series

#: The fraction of a normal distribution inside +-2 sigma (erf(sqrt(2))).
NORMAL_INSIDE_2SIGMA = math.erf(math.sqrt(2.0))


@dataclass(frozen=True)
class AxisConsistency:
    """One quantity (velocity or position): per world axis x, y, z."""

    inside_2sigma: tuple[float, float, float]   #: fraction of samples with |e| <= 2 sigma
    nees_per_dof: tuple[float, float, float]    #: mean of e^2 / sigma^2
    samples: int                                #: samples with a positive variance

    @property
    def nees_mean_per_dof(self) -> float:
        """Mean NEES of the 3-D error divided by its 3 degrees of freedom."""
        return float(np.mean(self.nees_per_dof))

    def to_json(self) -> dict[str, object]:
        """JSON form (NaN: None)."""
        return {'inside_2sigma': [_j(v) for v in self.inside_2sigma],
                'nees_per_dof': [_j(v) for v in self.nees_per_dof],
                'nees_mean_per_dof': _j(self.nees_mean_per_dof), 'samples': self.samples}


@dataclass(frozen=True)
class Consistency:
    """:func:`covariance_consistency` of one run."""

    velocity: AxisConsistency
    position: AxisConsistency
    samples: int                  #: estimate samples inside the truth's time range

    def to_json(self) -> dict[str, object]:
        """``metrics.json``'s ``evaluation.consistency``."""
        return {'expected_inside_2sigma': NORMAL_INSIDE_2SIGMA, 'samples': self.samples,
                'velocity': self.velocity.to_json(), 'position': self.position.to_json()}


def _j(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def normalised_errors(error: npt.ArrayLike, variance: npt.ArrayLike) -> AxisConsistency:
    """Fractions inside 2 sigma and mean NEES per axis of errors (N, 3), variances (N,)/(N, 3).

    Samples whose variance is not positive are left out (all NaN if none is left).
    """
    e = np.asarray(error, dtype=np.float64)
    var = np.broadcast_to(np.asarray(variance, dtype=np.float64).reshape(e.shape[0], -1),
                          e.shape)
    ok = var > 0.0
    n = int(np.count_nonzero(np.all(ok, axis=1)))
    inside, nees = [], []
    for i in range(3):
        k = ok[:, i]
        if not np.any(k):
            inside.append(math.nan)
            nees.append(math.nan)
            continue
        z2 = e[k, i] ** 2 / var[k, i]
        inside.append(float(np.mean(z2 <= 4.0)))
        nees.append(float(np.mean(z2)))
    return AxisConsistency(tuple(inside), tuple(nees), n)  # type: ignore[arg-type]


def covariance_consistency(t_s: npt.ArrayLike, position_m: npt.ArrayLike,
                           velocity_mps: npt.ArrayLike, position_variance_m2: npt.ArrayLike,
                           velocity_variance_m2ps2: npt.ArrayLike, truth: TruthArrays, *,
                           segment_start: npt.ArrayLike | None = None,
                           rotation: npt.ArrayLike | None = None) -> Consistency:
    """Fraction inside 2 sigma and NEES of the velocity and position errors (module doc).

    Parameters
    ----------
    t_s, position_m, velocity_mps
        (N,) increasing times (s, the truth's time base) and (N, 3) world-frame estimates.
    position_variance_m2, velocity_variance_m2ps2
        (N,) per-axis variances (the same on every axis) or (N, 3).
    truth
        Ground truth; only samples inside its time range are used.
    segment_start
        (N,) bool: where a restart segment begins (default: sample 0 only).
    rotation
        (3, 3) estimate-world -> truth-world rotation (default identity).
    """
    t = np.asarray(t_s, dtype=np.float64)
    p = np.asarray(position_m, dtype=np.float64)
    v = np.asarray(velocity_mps, dtype=np.float64)
    check_series('covariance_consistency', t, p, v)
    pv = np.asarray(position_variance_m2, dtype=np.float64)
    vv = np.asarray(velocity_variance_m2ps2, dtype=np.float64)
    for name, var in (('position_variance_m2', pv), ('velocity_variance_m2ps2', vv)):
        if var.shape not in ((t.size,), (t.size, 3)):
            msg = f'{name} must have shape ({t.size},) or ({t.size}, 3), got {var.shape}'
            raise InputError(msg)
    r = np.eye(3) if rotation is None else np.asarray(rotation, dtype=np.float64)
    if r.shape != (3, 3):
        msg = f'rotation must have shape (3, 3), got {r.shape}'
        raise InputError(msg)
    starts = np.zeros(t.size, dtype=np.bool_) if segment_start is None else np.array(
        segment_start, dtype=np.bool_)
    if starts.shape != t.shape:
        msg = f'segment_start must have shape {t.shape}, got {starts.shape}'
        raise InputError(msg)
    starts[0] = True
    inside = (t >= truth.t_s[0]) & (t <= truth.t_s[-1])
    if np.count_nonzero(inside) < 2:
        msg = 'estimate and ground truth do not overlap in time'
        raise InputError(msg)
    tp, tv = truth.at(t)
    # the first sample of each sample's segment (a restart inside the truth's span, or the
    # first sample inside it)
    starts |= inside & ~np.r_[False, inside[:-1]]
    k0 = np.maximum.accumulate(np.where(starts, np.arange(t.size), 0))
    ep = (p - p[k0]) @ r.T - (tp - tp[k0])
    ev = v @ r.T - tv
    return Consistency(normalised_errors(ev[inside], vv[inside]),
                       normalised_errors(ep[inside], pv[inside]), int(np.count_nonzero(inside)))
