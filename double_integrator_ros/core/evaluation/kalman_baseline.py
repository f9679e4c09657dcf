"""The standard loosely coupled linear Kalman filter, as the baseline of aided navigation.

The filter an INS/GNSS user reaches for first (the loosely coupled position/velocity
filter of Groves' *Principles of GNSS, Inertial, and Multisensor Integrated Navigation Systems*,
ch. 14, reduced to a given attitude), run with filterpy's :class:`KalmanFilter`. Per world
axis the state is ``[p, v, b]`` (position m, velocity m/s, accelerometer bias m/s^2); the
gravity-removed world acceleration ``a`` is the input:

    dp/dt = v,   dv/dt = a - b + w_a,   db/dt = w_b,

``w_a`` white with density ``accel_noise_density`` N_a (m/s^2/sqrt(Hz)), ``w_b`` white with
density ``bias_random_walk`` N_b (m/s^2/sqrt(s)). Over a step ``dt`` with the input held
at ``u`` (the mean of the step's two acceleration samples, so that without measurements
the filter is the trapezoid integration of :func:`.baselines.naive_integration`):

    F = [[1, dt, -dt^2/2], [0, 1, -dt], [0, 0, 1]],   B = [dt^2/2, dt, 0]^T,
    Q = N_a^2 [[dt^3/3, dt^2/2, 0], [dt^2/2, dt, 0], [0, 0, 0]]
      + N_b^2 [[dt^5/20, dt^4/8, -dt^3/6], [dt^4/8, dt^3/3, -dt^2/2], [-dt^3/6, -dt^2/2, dt]]

(the exact discretisation of the continuous model). Position and world-velocity rows of a
:class:`~..aiding.measurements.Measurements` batch are fused at their measurement time
``time_ns`` (the batch knows the future: the state is propagated to that instant inside
the IMU step, updated, and propagated on), the row's measured axes with ``R =
diag(sigma^2)``; a row whose normalised innovation squared exceeds the chi-square quantile
of its measured axes at the two-sided probability of ``gate_sigma`` for one axis (5: PX4
EKF2's default position and velocity gates) is rejected.

The filter starts at the first position row (its value and sigma per measured axis, the
other axes at 0 with ``position_sigma_initial_m``), the velocity from the last velocity
row measured by then (else 0 with ``velocity_sigma_initial_mps``), the bias at 0 with
``bias_sigma_initial_mps2``; samples before that are NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from filterpy.kalman import KalmanFilter
from scipy.stats import chi2

from ..aiding.config import AidingConfig
from ..aiding.measurements import Kind, Measurements
from ..arrays import as_vectors
from ..errors import ConfigError
from ..params import Range, check_fields
from .aided_baselines import Track
from .outages import check_stamps

__all__ = ['KalmanBaseline', 'KalmanBaselineConfig', 'gate_threshold', 'kalman_baseline',
           'step_matrices']

FloatArray = npt.NDArray[np.float64]

_RANGES = {'accel_noise_density': Range(0.0, 10.0, True), 'bias_random_walk':
           Range(0.0, 10.0, True), 'bias_sigma_initial_mps2': Range(0.0, 100.0, True),
           'velocity_sigma_initial_mps': Range(0.0, 1e4), 'position_sigma_initial_m':
           Range(0.0, 1e7)}


@dataclass(frozen=True)
class KalmanBaselineConfig:
    """Noise model, initial sigmas and gate of :func:`kalman_baseline` (module doc).

    ``gate_sigma=None`` fuses every row. :meth:`from_aiding` takes the observer's own noise
    model and gate, so that both see the same assumptions.
    """

    accel_noise_density: float = 0.01
    bias_random_walk: float = 1e-3
    bias_sigma_initial_mps2: float = 0.2
    velocity_sigma_initial_mps: float = 5.0
    position_sigma_initial_m: float = 1e3
    gate_sigma: float | None = 5.0

    def __post_init__(self) -> None:
        """Range checks (ConfigError naming the field and the value)."""
        check_fields(self, _RANGES)
        g = self.gate_sigma
        if g is not None:
            if isinstance(g, bool) or not isinstance(g, (int, float)) or not (
                    math.isfinite(g) and 1.0 <= g <= 1e6):
                msg = f'gate_sigma must be None or in [1, 1e6], got {g!r}'
                raise ConfigError(msg)
            object.__setattr__(self, 'gate_sigma', float(g))

    @classmethod
    def from_aiding(cls, cfg: AidingConfig, **overrides: float | None) -> KalmanBaselineConfig:
        """The observer's noise densities, initial bias sigma and gate (plus ``overrides``)."""
        fields: dict[str, float | None] = {
            'accel_noise_density': cfg.accel_noise_density,
            'bias_random_walk': cfg.bias_random_walk,
            'bias_sigma_initial_mps2': cfg.bias_sigma_initial_mps2,
            'gate_sigma': cfg.gate_sigma}
        fields.update(overrides)
        return cls(**fields)  # type: ignore[arg-type]


@dataclass(frozen=True)
class KalmanBaseline:
    """:func:`kalman_baseline`: the filter's state and variances at the IMU-sample stamps.

    Every array is ``(N, 3)`` per world axis, NaN before ``start_ns``. ``fused`` counts the
    rows fused (the initialising ones included), ``gated`` the rows the gate rejected,
    ``unused`` the rest (other kinds, measured before the start or after the last stamp).
    """

    position_m: FloatArray
    velocity_mps: FloatArray
    bias_mps2: FloatArray
    position_variance_m2: FloatArray
    velocity_variance_m2ps2: FloatArray
    bias_variance_m2ps4: FloatArray
    start_ns: int | None
    fused: int
    gated: int
    unused: int

    @property
    def track(self) -> Track:
        """Position and velocity, as the other baselines give them."""
        return Track(self.position_m, self.velocity_mps)


def step_matrices(dt_s: float, accel_noise_density: float,
                  bias_random_walk: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``F`` (9, 9), ``B`` (9, 3), ``Q`` (9, 9) of one step of ``dt_s`` (module doc).

    The state is axis-major: ``[p_x, v_x, b_x, p_y, v_y, b_y, p_z, v_z, b_z]``.
    """
    dt = float(dt_s)
    qa, qb = accel_noise_density ** 2, bias_random_walk ** 2
    d2, d3, d4, d5 = dt * dt, dt ** 3, dt ** 4, dt ** 5
    phi = np.array([[1.0, dt, -0.5 * d2], [0.0, 1.0, -dt], [0.0, 0.0, 1.0]])
    b = np.array([[0.5 * d2], [dt], [0.0]])
    q = (qa * np.array([[d3 / 3.0, d2 / 2.0, 0.0], [d2 / 2.0, dt, 0.0], [0.0, 0.0, 0.0]])
         + qb * np.array([[d5 / 20.0, d4 / 8.0, -d3 / 6.0], [d4 / 8.0, d3 / 3.0, -d2 / 2.0],
                          [-d3 / 6.0, -d2 / 2.0, dt]]))
    eye = np.eye(3)
    return np.kron(eye, phi), np.kron(eye, b), np.kron(eye, q)


def gate_threshold(gate_sigma: float | None, dof: int) -> float:
    """Chi-square quantile of ``dof`` axes at the two-sided probability of ``gate_sigma``."""
    if gate_sigma is None:
        return math.inf
    return float(chi2.isf(math.erfc(gate_sigma / math.sqrt(2.0)), dof))


class _Filter:
    """filterpy's KalmanFilter with the step matrices cached per step length."""

    def __init__(self, cfg: KalmanBaselineConfig, x0: FloatArray, p0: FloatArray) -> None:
        self.cfg = cfg
        self.kf = KalmanFilter(dim_x=9, dim_z=3, dim_u=3)
        self.kf.x = x0.reshape(9, 1).copy()
        self.kf.P = np.diag(p0)
        self._steps: dict[int, tuple[FloatArray, FloatArray, FloatArray]] = {}
        self._h: dict[tuple[int, int], FloatArray] = {}
        self.thresholds = [gate_threshold(cfg.gate_sigma, m) for m in range(4)]

    def predict(self, dt_ns: int, u: FloatArray) -> None:
        if dt_ns <= 0:
            return
        mats = self._steps.get(dt_ns)
        if mats is None:
            mats = step_matrices(dt_ns * 1e-9, self.cfg.accel_noise_density,
                                 self.cfg.bias_random_walk)
            if len(self._steps) < 4096:
                self._steps[dt_ns] = mats
        f, b, q = mats
        self.kf.predict(u=u.reshape(3, 1), B=b, F=f, Q=q)

    def fuse(self, kind: int, measured: npt.NDArray[np.bool_], value: FloatArray,
             sigma: FloatArray) -> bool:
        """Fuse one row's measured axes; False if the gate rejects it."""
        mask = int(measured[0]) | int(measured[1]) << 1 | int(measured[2]) << 2
        h = self._h.get((kind, mask))
        if h is None:
            offset = 0 if kind == Kind.POSITION else 1
            h = np.zeros((int(np.count_nonzero(measured)), 9))
            h[np.arange(h.shape[0]), 3 * np.flatnonzero(measured) + offset] = 1.0
            self._h[(kind, mask)] = h
        z = value[measured].reshape(-1, 1)
        r = np.diag(sigma[measured] ** 2)
        y = z - h @ self.kf.x
        s = h @ self.kf.P @ h.T + r
        if (y.T @ np.linalg.solve(s, y)).item() > self.thresholds[h.shape[0]]:
            return False
        self.kf.update(z, R=r, H=h)
        return True


def _initial_state(meas: Measurements, order: npt.NDArray[np.intp],
                   cfg: KalmanBaselineConfig) -> tuple[int, FloatArray, FloatArray, set[int]]:
    """Start time, state, diagonal covariance and the rows used, from the first rows."""
    kind, tm = meas.kind[order], meas.time_ns[order]
    first = int(order[np.flatnonzero(kind == Kind.POSITION)[0]])
    t0 = int(meas.time_ns[first])
    x = np.zeros(9)
    var = np.empty(9)
    ok = meas.measured[first]
    x[0::3] = np.where(ok, meas.value[first], 0.0)
    var[0::3] = np.where(ok, meas.sigma[first], cfg.position_sigma_initial_m) ** 2
    used = {first}
    vel = np.flatnonzero((kind == Kind.VELOCITY) & (tm <= t0))
    var[1::3] = cfg.velocity_sigma_initial_mps ** 2
    if vel.size:
        j = int(order[vel[-1]])
        ok = meas.measured[j]
        x[1::3] = np.where(ok, meas.value[j], 0.0)
        var[1::3] = np.where(ok, meas.sigma[j], cfg.velocity_sigma_initial_mps) ** 2
        used.add(j)
    var[2::3] = cfg.bias_sigma_initial_mps2 ** 2
    return t0, x, var, used


def kalman_baseline(t_ns: npt.ArrayLike, accel_mps2: npt.ArrayLike, meas: Measurements,
                    config: KalmanBaselineConfig | None = None) -> KalmanBaseline:
    """Run the loosely coupled Kalman filter over one bag (module doc).

    Parameters
    ----------
    t_ns
        ``(N,)`` int64 IMU-sample stamps, strictly increasing, ns.
    accel_mps2
        ``(N, 3)`` gravity-removed world acceleration at those stamps, m/s^2 (finite).
    meas
        The references (already cut by :func:`.outages.drop_in_windows` for an outage run);
        its position and ``VELOCITY`` rows are fused, in order of ``time_ns``.
    config
        Noise model, initial sigmas, gate (default :class:`KalmanBaselineConfig`).
    """
    cfg = KalmanBaselineConfig() if config is None else config
    t = check_stamps('kalman_baseline t_ns', t_ns)
    n = t.size
    a = as_vectors('accel_mps2', accel_mps2, n, finite=True)
    xs = np.full((n, 9), np.nan)      # the state after each sample, axis-major
    ps = np.full((n, 9), np.nan)      # its variances
    order = np.argsort(meas.time_ns, kind='stable')
    usable = (meas.kind == Kind.POSITION) | (meas.kind == Kind.VELOCITY)
    if not np.any(meas.kind == Kind.POSITION):
        return _result(xs, ps, None, 0, 0, len(meas))
    t0, x0, p0, used = _initial_state(meas, order, cfg)
    rows = [int(j) for j in order if usable[j] and int(j) not in used
            and t0 <= meas.time_ns[j] <= t[-1]]
    kf = _Filter(cfg, x0, p0)
    # the input held over the step ending at sample k (before the first sample: a[0])
    u = np.vstack([a[:1], 0.5 * (a[1:] + a[:-1])])
    tm, measured = meas.time_ns, meas.measured
    fused, gated = len(used), 0
    t_cur, j = t0, 0
    for k in range(int(np.searchsorted(t, t0)), n):
        tk = int(t[k])
        while j < len(rows) and tm[rows[j]] <= tk:
            r = rows[j]
            kf.predict(int(tm[r]) - t_cur, u[k])
            t_cur = int(tm[r])
            if kf.fuse(int(meas.kind[r]), measured[r], meas.value[r], meas.sigma[r]):
                fused += 1
            else:
                gated += 1
            j += 1
        kf.predict(tk - t_cur, u[k])
        t_cur = tk
        xs[k] = kf.kf.x[:, 0]
        ps[k] = np.diagonal(kf.kf.P)
    return _result(xs, ps, t0, fused, gated, len(meas) - fused - gated)


def _result(xs: FloatArray, ps: FloatArray, t0: int | None, fused: int, gated: int,
            unused: int) -> KalmanBaseline:
    arrs = [np.ascontiguousarray(m[:, q::3]) for m in (xs, ps) for q in range(3)]
    return KalmanBaseline(*arrs, start_ns=t0, fused=fused, gated=gated, unused=unused)
