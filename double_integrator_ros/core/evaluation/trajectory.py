"""Trajectory alignment and the standard odometry metrics (ATE, RPE, end point), TUM export.

When the truth is in a frame that is not the estimate's world frame (a motion-capture lab,
z up but not north-referenced), the estimate is first aligned to it:

* ``'yaw_translation'``: the rotation about z and the 3-D translation that minimise the
  squared horizontal error (closed-form 2-D Umeyama / Kabsch on x, y; the translation's z
  makes the mean heights equal). The right choice when gravity fixes roll and pitch.
* ``'se3'``: Umeyama's least-squares rotation and translation in 3-D (no scale), as
  ``evo``'s ``PoseTrajectory3D.align(ref, correct_scale=False)`` (``evo_ape --align``).

Either is fitted over a stated time span and applied to the whole trajectory. Absolute
trajectory error (ATE) is the RMS of the aligned position errors, 3-D (evo's
``APE(PoseRelation.translation_part)`` RMSE) and horizontal. The relative position error
(RPE) compares displacements over a distance travelled (m, along the truth) or a time (s):
for every i, j is the first sample at least ``delta`` further on (within
:data:`DELTA_RTOL`), and the error is
|(p_est[j] - p_est[i]) - (p_ref[j] - p_ref[i])| in the world frame. (evo's RPE compares
relative poses in the frame of pose i and picks pairs differently; with identity
orientations and the same pairs it is this number.) numpy only.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..arrays import as_vectors
from ..errors import ConfigError, InputError

FloatArray = npt.NDArray[np.float64]
ALIGNMENTS: tuple[str, ...] = ('yaw_translation', 'se3')
RPE_UNITS: tuple[str, ...] = ('m', 's')
#: RPE pairs are ``delta`` apart within this relative tolerance (float stamps, path sums).
DELTA_RTOL = 1e-6


@dataclass(frozen=True, eq=False)
class Alignment:
    """A rigid transform p_ref ~ R p_est + t found by :func:`align`."""

    rotation: FloatArray        # (3, 3)
    translation_m: FloatArray   # (3,)
    method: str
    span_s: tuple[float, float]  # the stamps the fit used (first, last), s
    samples: int

    @property
    def yaw_rad(self) -> float:
        """Rotation about z (rad); exactly the rotation for ``'yaw_translation'``."""
        return float(np.arctan2(self.rotation[1, 0], self.rotation[0, 0]))

    def apply(self, positions_m: npt.ArrayLike) -> FloatArray:
        """Positions (N, 3) of the estimate moved into the truth's frame."""
        p = as_vectors('positions_m', positions_m, finite=True)
        return p @ self.rotation.T + self.translation_m


@dataclass(frozen=True)
class AbsoluteError:
    """ATE and end-point error of aligned positions (m)."""

    rms_m: float
    rms_horizontal_m: float
    max_m: float
    end_point_m: float
    end_point_horizontal_m: float


@dataclass(frozen=True)
class RelativeError:
    """RPE statistics over the pairs (m); ``pairs`` = how many (i, j) there were."""

    delta: float
    unit: str
    pairs: int
    rms_m: float
    mean_m: float
    median_m: float
    max_m: float


def _stamps(stamps_s: npt.ArrayLike, n: int) -> FloatArray:
    t = np.asarray(stamps_s, dtype=np.float64)
    if t.shape != (n,):
        msg = f'stamps_s must have shape ({n},), got {t.shape}'
        raise InputError(msg)
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0.0):
        msg = 'stamps_s must be finite and non-decreasing'
        raise InputError(msg)
    return t


def _pair(stamps_s: npt.ArrayLike, est_m: npt.ArrayLike,
          ref_m: npt.ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    est = as_vectors('est_m', est_m, finite=True)
    ref = as_vectors('ref_m', ref_m, est.shape[0], finite=True)
    return _stamps(stamps_s, est.shape[0]), est, ref


def umeyama(est_m: npt.ArrayLike, ref_m: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Least-squares rotation R (d, d) and translation t (d,) with ref ~ R est + t.

    Umeyama (1991) without scale, for points (N, d) of any dimension d: the SVD of the
    cross-covariance, with the sign fix that keeps R a proper rotation.
    """
    x = np.asarray(est_m, dtype=np.float64)
    y = np.asarray(ref_m, dtype=np.float64)
    mx, my = x.mean(axis=0), y.mean(axis=0)
    cov = (y - my).T @ (x - mx) / x.shape[0]
    u, d, vt = np.linalg.svd(cov)
    if np.count_nonzero(d > np.finfo(np.float64).eps) < x.shape[1] - 1:
        msg = 'the points are degenerate (all on one point or line): no unique alignment'
        raise InputError(msg)
    s = np.eye(x.shape[1])
    if np.linalg.det(u) * np.linalg.det(vt) < 0.0:
        s[-1, -1] = -1.0
    r = u @ s @ vt
    return r, my - r @ mx


def align(stamps_s: npt.ArrayLike, est_m: npt.ArrayLike, ref_m: npt.ArrayLike,
          method: str = 'yaw_translation',
          span_s: tuple[float, float] | None = None) -> Alignment:
    """Fit the alignment of ``est_m`` onto ``ref_m`` (both (N, 3), same stamps) over a span.

    ``span_s = (t0, t1)`` selects the samples with t0 <= stamp <= t1 (s); ``None`` uses all.
    """
    t, est, ref = _pair(stamps_s, est_m, ref_m)
    if method not in ALIGNMENTS:
        msg = f'method must be one of {", ".join(ALIGNMENTS)}, got {method!r}'
        raise ConfigError(msg)
    sel = np.ones(t.shape, dtype=bool)
    if span_s is not None:
        t0, t1 = (float(v) for v in span_s)
        if not t0 <= t1:
            msg = f'span_s must be (start, end) with start <= end, got {span_s!r}'
            raise ConfigError(msg)
        sel = (t >= t0) & (t <= t1)
    need = 3 if method == 'se3' else 2
    if np.count_nonzero(sel) < need:
        msg = (f'{method} alignment needs at least {need} samples in span_s, got '
               f'{int(np.count_nonzero(sel))} in {span_s!r}')
        raise InputError(msg)
    e, r = est[sel], ref[sel]
    if method == 'se3':
        rot, trans = umeyama(e, r)
    else:
        r2, _ = umeyama(e[:, :2], r[:, :2])
        rot = np.eye(3)
        rot[:2, :2] = r2
        trans = r.mean(axis=0) - rot @ e.mean(axis=0)
    ts = t[sel]
    return Alignment(rot, trans, method, (float(ts[0]), float(ts[-1])), int(ts.shape[0]))


def absolute_error(est_aligned_m: npt.ArrayLike, ref_m: npt.ArrayLike) -> AbsoluteError:
    """ATE (RMS, 3-D and horizontal), largest error and end-point errors, in metres."""
    est = as_vectors('est_aligned_m', est_aligned_m, finite=True)
    ref = as_vectors('ref_m', ref_m, est.shape[0], finite=True)
    if est.shape[0] == 0:
        msg = 'absolute_error needs at least one sample, got 0'
        raise InputError(msg)
    diff = est - ref
    e3 = np.sqrt(np.sum(diff * diff, axis=1))
    e2 = np.sqrt(np.sum(diff[:, :2] * diff[:, :2], axis=1))
    return AbsoluteError(float(np.sqrt(np.mean(e3 * e3))), float(np.sqrt(np.mean(e2 * e2))),
                         float(e3.max()), float(e3[-1]), float(e2[-1]))


def relative_error(stamps_s: npt.ArrayLike, est_m: npt.ArrayLike, ref_m: npt.ArrayLike,
                   delta: float, unit: str = 'm') -> RelativeError:
    """RPE of positions over ``delta`` metres travelled (along ``ref_m``) or seconds."""
    t, est, ref = _pair(stamps_s, est_m, ref_m)
    if unit not in RPE_UNITS:
        msg = f'unit must be one of {", ".join(RPE_UNITS)}, got {unit!r}'
        raise ConfigError(msg)
    if not float(delta) > 0.0:
        msg = f'delta must be > 0 {unit}, got {delta!r}'
        raise ConfigError(msg)
    if unit == 's':
        along = t
    else:
        steps = np.sqrt(np.sum(np.diff(ref, axis=0) ** 2, axis=1))
        along = np.concatenate([[0.0], np.cumsum(steps)])
    j = np.searchsorted(along, along + float(delta) * (1.0 - DELTA_RTOL), side='left')
    i = np.flatnonzero(j < along.shape[0])
    if i.shape[0] == 0:
        msg = f'no pair of samples is {delta!r} {unit} apart (the run spans {along[-1]:g} {unit})'
        raise InputError(msg)
    j = j[i]
    diff = (est[j] - est[i]) - (ref[j] - ref[i])
    e = np.sqrt(np.sum(diff * diff, axis=1))
    return RelativeError(float(delta), unit, int(i.shape[0]), float(np.sqrt(np.mean(e * e))),
                         float(e.mean()), float(np.median(e)), float(e.max()))


def write_tum(path: str | os.PathLike[str], stamps_s: npt.ArrayLike,
              positions_m: npt.ArrayLike, quats_xyzw: npt.ArrayLike) -> None:
    """Write a TUM trajectory file: ``timestamp tx ty tz qx qy qz qw`` per line (s, m).

    Numbers are written with 17 significant digits, so ``evo`` (and numpy) read back the
    same float64 values.
    """
    p = as_vectors('positions_m', positions_m, finite=True)
    t = _stamps(stamps_s, p.shape[0])
    q = np.asarray(quats_xyzw, dtype=np.float64)
    if q.shape != (p.shape[0], 4) or not np.all(np.isfinite(q)):
        msg = f'quats_xyzw must be finite with shape ({p.shape[0]}, 4), got {q.shape}'
        raise InputError(msg)
    np.savetxt(os.fspath(path), np.column_stack([t, p, q]), fmt='%.17g', delimiter=' ')
