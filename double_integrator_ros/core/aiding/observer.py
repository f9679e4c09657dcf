"""``AidedObserver``: the complementary observer of :mod:`.gains`, stateful, ROS-free.

One object per run. :meth:`step` advances it on an IMU sample's world acceleration (the
IMU pipeline's, gravity and the sensor-frame bias removed); :meth:`fuse` takes reference
rows (:class:`~.measurements.Measurements`). Both are compiled (:mod:`.kernels`); the batch
form :meth:`step_batch` runs the same per-sample code, so any split of the same inputs
gives the same bits (the node and the replay agree exactly).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from scipy.special import chdtri

from ..params import IntegratorParams
from . import kernels as K
from .config import AidingConfig
from .gains import ChannelGains, channel_gains
from .measurements import Kind, Measurements, SourceId

__all__ = ['AidedObserver', 'FuseStatus', 'OUT']

FuseStatus = K.FuseStatus
OUT = K.OUT
#: exponents of eq. 3 for the position and velocity innovations, from alpha (= alpha3)
_N_STATUS = len(FuseStatus)


def gate_thresholds(gate_sigma: float) -> tuple[float, float, float]:
    """Chi-square bounds for 1, 2, 3 measured axes at the two-sided ``gate_sigma`` level."""
    # chdtri(dof, q): the chi-square bound exceeded with probability q (scipy.special, a
    # light import: scipy.stats costs the node's start-up ~0.5 s)
    q = math.erfc(gate_sigma / math.sqrt(2.0))
    return tuple(float(chdtri(dof, q)) for dof in (1, 2, 3))  # type: ignore[return-value]


class AidedObserver:
    """Position, velocity and accelerometer bias per world axis, pulled to references.

    Parameters
    ----------
    config
        :class:`AidingConfig` (time constants, gate, outages, covariance model).
    params
        The integrator's parameters: epsilon and k3 set the x3 lag eps^4 / k3.
    """

    def __init__(self, config: AidingConfig | None = None,
                 params: IntegratorParams | None = None) -> None:
        self.config = AidingConfig() if config is None else config
        self.params = IntegratorParams() if params is None else params
        cfg = self.config
        tb = cfg.bias_time_constant_s
        self.gains_h: ChannelGains = channel_gains(cfg.time_constant_h_s, tb)
        self.gains_v: ChannelGains = channel_gains(cfg.time_constant_v_s, tb)
        c = np.zeros(K.C.SIZE)
        for i, g in enumerate((self.gains_h, self.gains_h, self.gains_v)):
            c[K.C.G + 6 * i:K.C.G + 6 * i + 6] = g.as_row()
        c[K.C.TAU3] = self.params.epsilon ** 4 / self.params.k3
        a = cfg.alpha
        c[K.C.ALPHA1] = a / (3.0 - 2.0 * a)
        c[K.C.ALPHA2] = a / (2.0 - a)
        c[K.C.QA] = cfg.accel_noise_density
        c[K.C.QB] = cfg.bias_random_walk
        c[K.C.MAXB] = cfg.max_bias_mps2
        c[K.C.GATE1:K.C.GATE1 + 3] = gate_thresholds(cfg.gate_sigma)
        c[K.C.ZSIG] = cfg.zupt_sigma_mps
        c[K.C.ZPERIOD] = cfg.zupt_period_s
        c[K.C.SIGB0] = cfg.bias_sigma_initial_mps2
        self._c = c
        ic = np.zeros(K.CI.SIZE, dtype=np.int64)
        ic[K.CI.TIMEOUT] = int(round(cfg.timeout_s * 1e9))
        ic[K.CI.HISTORY] = int(round(cfg.history_s * 1e9))
        ic[K.CI.RESET_AFTER] = int(round(cfg.reset_after_s * 1e9))
        self._ic = ic
        self._x = np.zeros(K.X.SIZE)
        self._xi = np.zeros(K.XI.SIZE, dtype=np.int64)
        self._ht = np.zeros(K.HISTORY_CAPACITY, dtype=np.int64)
        self._hx = np.zeros((K.HISTORY_CAPACITY, K.HCOLS))
        self._out = np.zeros(K.OUT.SIZE)
        self._counts = np.zeros((len(SourceId), _N_STATUS), dtype=np.int64)
        self._last_row_ns = np.zeros((len(SourceId), 2), dtype=np.int64)
        self.reset()

    def reset(self) -> None:
        """Forget everything but the configuration (counters are kept)."""
        K.init_state(self._x, self._xi, self._c)
        self._last_row_ns[:] = 0

    # --- the IMU side ------------------------------------------------------------------
    def step(self, stamp_ns: int, ax: float, ay: float, az: float, still: bool = False) -> None:
        """Advance to ``stamp_ns`` with this sample's world acceleration (m/s^2)."""
        K.step(stamp_ns, ax, ay, az, self._x, self._xi, self._c, self._ic, self._ht, self._hx)
        if still:
            st = K.zero_velocity(stamp_ns, self._x, self._xi, self._c, self._ic, self._ht,
                                 self._hx)
            if st >= 0:
                self._counts[SourceId.ZUPT, st] += 1
        K.outputs(self._x, self._out)

    def step_batch(self, stamp_ns: npt.NDArray[np.int64], accel_world: npt.NDArray[np.float64],
                   ok: npt.NDArray[np.bool_], still: npt.NDArray[np.bool_]
                   ) -> npt.NDArray[np.float64]:
        """:meth:`step` for every sample where ``ok``; returns ``(N, OUT.SIZE)`` outputs."""
        n = stamp_ns.shape[0]
        out = np.empty((n, K.OUT.SIZE))
        K.step_batch(np.ascontiguousarray(stamp_ns, dtype=np.int64),
                     np.ascontiguousarray(accel_world, dtype=np.float64),
                     np.ascontiguousarray(ok, dtype=np.bool_),
                     np.ascontiguousarray(still, dtype=np.bool_), self._x, self._xi,
                     self._c, self._ic, self._ht, self._hx, out, self._counts)
        if n:
            self._out[:] = out[-1]
        return out

    # --- the reference side ------------------------------------------------------------
    def fuse_row(self, time_ns: int, source: int, kind: int, value: npt.ArrayLike,
                 sigma: npt.ArrayLike) -> int:
        """Fuse one world-frame row (kind POSITION or VELOCITY); returns a FuseStatus."""
        z = value if isinstance(value, np.ndarray) else np.asarray(value, dtype=np.float64)
        s = sigma if isinstance(sigma, np.ndarray) else np.asarray(sigma, dtype=np.float64)
        slot = 0 if kind == Kind.POSITION else 1
        prev = int(self._last_row_ns[source, slot])
        period = self.config.timeout_s
        if prev > 0 and time_ns > prev:
            period = min(period, (time_ns - prev) * 1e-9)
        z0, z1, z2 = z.tolist()
        s0, s1, s2 = s.tolist()
        st = K.fuse(int(time_ns), int(source), 0 if kind == Kind.POSITION else 1,
                    z0, z1, z2, s0, s1, s2, self._x, self._xi, self._c, self._ic,
                    self._ht, self._hx, period)
        self._counts[source, st] += 1
        if st <= FuseStatus.RESET:
            self._last_row_ns[source, slot] = time_ns
        K.outputs(self._x, self._out)
        return st

    def set_heading(self, psi_rad: float) -> None:
        """Turn the horizontal input by ``psi`` (the heading alignment), rad."""
        self._x[K.X.COSPSI] = math.cos(psi_rad)
        self._x[K.X.SINPSI] = math.sin(psi_rad)

    def reset_horizontal(self, velocity_xy: tuple[float, float], sigma: float) -> None:
        """Set the horizontal velocity (and zero the horizontal bias): a heading change."""
        x = self._x
        for i in range(2):
            x[K.X.V + i] = velocity_xy[i]
            x[K.X.B + i] = 0.0
            for s in range(K.N_SOURCES):
                x[K.X.EV + 3 * s + i] = 0.0
            o = K.X.COV + 9 * i
            x[o + 4] = sigma * sigma
            x[o + 1] = x[o + 3] = x[o + 5] = x[o + 7] = 0.0
            x[o + 8] = self.config.bias_sigma_initial_mps2 ** 2
            x[o + 2] = x[o + 6] = 0.0
        K.outputs(self._x, self._out)

    # --- results -----------------------------------------------------------------------
    @property
    def outputs(self) -> npt.NDArray[np.float64]:
        """The published values after the last call (:data:`OUT` layout, a view)."""
        return self._out

    @property
    def last_stamp_ns(self) -> int | None:
        """Stamp of the last IMU step, None before the first."""
        return int(self._xi[K.XI.LAST]) if self._xi[K.XI.HAS_TIME] else None

    def aided_axes(self, stamp_ns: int | None = None) -> tuple[bool, bool, bool]:
        """Per axis: a position or velocity reference pulls at ``stamp_ns`` (default now)."""
        now = self._xi[K.XI.LAST] if stamp_ns is None else stamp_ns
        to = self._ic[K.CI.TIMEOUT]
        out = []
        for i in range(3):
            ts = [self._xi[o + 3 * s + i] for o in (K.XI.TP, K.XI.TV) for s in range(
                K.N_SOURCES)]
            out.append(any(t > 0 and now - t <= to for t in ts))
        return tuple(out)  # type: ignore[return-value]

    @property
    def position_initialised(self) -> tuple[bool, bool, bool]:
        """Per axis: a position reference has set the position."""
        b = int(self._xi[K.XI.INITP])
        return tuple(bool((b >> i) & 1) for i in range(3))  # type: ignore[return-value]

    def valid(self) -> bool:
        """Aided and trustworthy: horizontal position initialised, sigma below the bound."""
        o = self._out
        if not all(self.position_initialised[:2]):
            return False
        sig = math.sqrt(o[K.OUT.PVAR] + o[K.OUT.PVAR + 1])
        return sig < self.config.valid_position_sigma_m

    def counters(self) -> dict[str, int]:
        """Per source and status: ``'<source>_<status>'`` counts since construction."""
        out = {}
        for s in SourceId:
            for f in FuseStatus:
                out[f'{s.name.lower()}_{f.name.lower()}'] = int(self._counts[s, f])
        return out

    def fuse(self, rows: Measurements, rotate_body: npt.NDArray[np.float64] | None = None
             ) -> npt.NDArray[np.int8]:
        """Fuse every row in order; ``VELOCITY_BODY`` rows are turned by ``rotate_body``.

        ``rotate_body``: the 3x3 body -> world rotation for those rows (the attitude in use
        now); without it such rows count as ``EMPTY``.
        """
        st = np.empty(len(rows), dtype=np.int8)
        t = rows.time_ns
        for k in range(len(rows)):
            kind = int(rows.kind[k])
            value, sigma = rows.value[k], rows.sigma[k]
            if kind == Kind.VELOCITY_BODY:
                if rotate_body is None:
                    st[k] = FuseStatus.EMPTY
                    self._counts[rows.source[k], FuseStatus.EMPTY] += 1
                    continue
                value = rotate_body @ np.nan_to_num(value)
                # the body axes' sigmas mix: take the largest for every world axis measured
                smax = float(np.nanmax(sigma)) if np.isfinite(sigma).any() else np.nan
                sigma = np.full(3, smax)
                kind = Kind.VELOCITY
            st[k] = self.fuse_row(int(t[k]), int(rows.source[k]), kind, value, sigma)
        return st
