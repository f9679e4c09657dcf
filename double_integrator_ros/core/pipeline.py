"""The IMU pipeline shared by the live node and the replay tool (ROS-free).

``ImuPipeline`` turns IMU samples (stamp, specific force in the sensor frame, orientation)
into the integrator state of each world axis: it checks every sample, removes gravity in
the world frame (REP-145 / REP-103, :mod:`.frames`), restarts on gaps and backward time
jumps, and advances one double integrator per world axis with the core kernel
(:func:`double_integrator_ros.core.kernels.advance`).

All per-sample logic is one numba function, ``_sample``, called by a batch kernel
(``process``: a whole bag per call) and by a scalar kernel (``process_one``: one message
per call, the live node). The state lives in a few arrays kept between calls, so any split
of the same samples into calls gives bit-identical results (chunk invariance) - that is
why the node and the replay tool agree exactly.

Per-sample checks, in this order (the first that fails decides; a rejected sample leaves
the state untouched):

1. stamp <= 0 (zero/missing)                          -> ``REJECT_STAMP``
2. NaN/Inf acceleration, or orientation when used     -> ``REJECT_NONFINITE``
3. frame_id other than ``imu_frame`` (when set)       -> ``REJECT_FRAME``
4. |specific force| > ``max_accel``                   -> ``REJECT_ABSURD``
5. orientation norm not within 1e-2 of 1              -> ``REJECT_BAD_ORIENTATION``;
   no orientation and ``no_orientation = refuse``     -> ``REJECT_NO_ORIENTATION``
6. same stamp as the last accepted sample             -> ``REJECT_DUPLICATE``;
   older by at most ``max_gap``                       -> ``REJECT_OUT_OF_ORDER``;
   older by more than ``max_gap`` (bag loop, sim time) -> restart, ``RESET_TIME_JUMP``;
   newer by more than ``max_gap``                     -> restart, ``RESET_GAP``
7. orientation appears/disappears without a restart   -> ``REJECT_ORIENTATION_CHANGED``

A restart (gap, time jump, :meth:`ImuPipeline.reset`, or a non-finite state, which cannot
happen with valid parameters but is guarded) puts the state back to the initial state at
the restarting sample and, without orientation, starts a new still period.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum

import numba as nb
import numpy as np
import numpy.typing as npt

from . import kernels
from .compiled import JIT, int_codes, layout, rows
from .config import PipelineConfig
from .errors import InputError
from .frames import QUAT_NORM_TOL, gravity_sign, rotate_scalar
from .params import MAX_SUBSTEPS, MC, METHOD_CODES


class SampleStatus(IntEnum):
    """What the pipeline did with a sample (values < 10: accepted).

    The classes of statuses are :data:`ESTIMATE_STATUSES`, :data:`RESTART_STATUSES` and
    :data:`REJECT_STATUSES` (also as the properties :attr:`is_estimate`, :attr:`is_restart`,
    :attr:`is_reject`); a per-message caller tests the int code's membership in the sets.
    """

    OK = 0                          #: integrated
    START = 1                       #: first sample after start/reset: state = initial state
    RESET_GAP = 2                   #: gap > max_gap: restarted here
    RESET_TIME_JUMP = 3             #: stamp jumped back > max_gap: restarted here
    RESET_NONFINITE = 4             #: the state became non-finite: restarted here
    STILL = 5                       #: collecting the gravity/bias estimate (not integrated)
    REJECT_STAMP = 10               #: zero or negative stamp
    REJECT_NONFINITE = 11           #: NaN/Inf in acceleration or orientation
    REJECT_FRAME = 12               #: frame_id other than imu_frame
    REJECT_ABSURD = 13              #: |specific force| > max_accel
    REJECT_BAD_ORIENTATION = 14     #: orientation quaternion not unit length
    REJECT_NO_ORIENTATION = 15      #: no orientation and no_orientation = refuse
    REJECT_DUPLICATE = 16           #: same stamp as the last accepted sample
    REJECT_OUT_OF_ORDER = 17        #: older than the last accepted sample (by <= max_gap)
    REJECT_ORIENTATION_CHANGED = 18  #: orientation appeared/disappeared without restart

    @property
    def is_estimate(self) -> bool:
        """The state is an estimate at this sample (what the node publishes)."""
        return self in ESTIMATE_STATUSES

    @property
    def is_restart(self) -> bool:
        """The estimate restarted from the initial state at this sample (gap, jump, NaN)."""
        return self in RESTART_STATUSES

    @property
    def is_reject(self) -> bool:
        """The sample was rejected: the state is untouched."""
        return self in REJECT_STATUSES


#: Statuses after which the state is an estimate at this sample (publishable).
ESTIMATE_STATUSES = frozenset({SampleStatus.OK, SampleStatus.START, SampleStatus.RESET_GAP,
                               SampleStatus.RESET_TIME_JUMP, SampleStatus.RESET_NONFINITE})
#: Estimates that restarted from the initial state for a reason the node logs.
RESTART_STATUSES = frozenset({SampleStatus.RESET_GAP, SampleStatus.RESET_TIME_JUMP,
                              SampleStatus.RESET_NONFINITE})
#: Rejected samples (the ``REJECT_`` statuses).
REJECT_STATUSES = frozenset(s for s in SampleStatus if s.name.startswith('REJECT_'))


def _status_table(statuses: frozenset[SampleStatus]) -> npt.NDArray[np.bool_]:
    """``table[code]``: whether status ``code`` is one of ``statuses`` (a numpy lookup)."""
    table = np.zeros(max(SampleStatus) + 1, dtype=np.bool_)
    table[list(statuses)] = True
    return table


_IS_ESTIMATE = _status_table(ESTIMATE_STATUSES)
_IS_REJECT = _status_table(REJECT_STATUSES)
#: :class:`SampleStatus` values as constants for compiled code.
ST = int_codes(SampleStatus)


class Mode(IntEnum):
    """Frame the pipeline integrates in since its last restart."""

    NONE = 0        #: no sample since the restart
    WORLD = 1       #: the world frame of the IMU orientation
    SENSOR = 2      #: the sensor frame (no orientation; estimated gravity/bias)


_MODE = int_codes(Mode)
MODES = tuple(m.name.lower() for m in Mode)

# The pipeline's state and configuration live in a few packed arrays (one cheap compiled
# call per sample); their named layouts:
#: counters: one per SampleStatus value, then events
COUNT = layout('PipelineCounts', ('STATUS', max(SampleStatus) + 1),
               ('GAP', 1),            # restarts because of a gap (also during a still period)
               ('JUMP', 1),           # restarts because of a time jump back
               ('NONFINITE', 1),      # restarts because of a non-finite state
               ('STILL_RESTART', 1),  # still periods discarded as not still
               ('EXTERNAL', 1),       # reset() calls
               ('STILL_DONE', 1))     # gravity/bias estimates completed
#: float state
F = layout('PipelineFloats',
           ('X', 9),                  # (3, 3) state, axes x rows, [x1, x2, x3] columns
           ('APREV', 3),              # previous world acceleration
           ('BIAS', 3),               # sensor-frame gravity/bias estimate
           ('SUM', 3),                # still sums
           ('SUMSQ', 3),              # still sums of squares
           ('EXACT', kernels.EXACT.SIZE),  # exact-method block (phi, gam, cache)
           ('AW', 3),                 # last world acceleration
           ('VB', 3),                 # last velocity in the body frame
           ('Q', 4))                  # last normalised quaternion (x, y, z, w)
#: int state
I = rows('PipelineInts', 'HAS_TIME', 'LAST', 'MODE', 'INTEG', 'STILL_START', 'STILL_N',  # noqa: E741
         'STILL_DONE', 'RESTARTED')
#: float configuration
CFG = layout('PipelineConfigRow', ('METHOD', 1), ('MAXSTEP', 1), ('GZ', 1), ('USEQ', 1),
             ('ESTIMATE', 1), ('STILL_STD', 1), ('MAXACC', 1), ('QTOL', 1), ('X0', 9))
#: int configuration (ns): max_gap, still_period, the longest interval integrated
ICFG = rows('PipelineIntConfig', 'MAXGAP', 'STILL', 'MAX_INTERVAL')


@nb.njit(**JIT)
def _full_reset(fs: np.ndarray, ist: np.ndarray) -> None:
    ist[I.HAS_TIME] = 0
    ist[I.MODE] = _MODE.NONE
    ist[I.INTEG] = 0
    ist[I.STILL_N] = 0
    ist[I.STILL_DONE] = 0
    fs[F.EXACT + kernels.EXACT.VALID] = 0.0


@nb.njit(**JIT)
def _sample(stamp: int, ax: float, ay: float, az: float, qx: float, qy: float, qz: float,
            qw: float, hasq: bool, frame_ok: bool, PT: np.ndarray, cfg: np.ndarray,  # noqa: N803
            icfg: np.ndarray, fs: np.ndarray, ist: np.ndarray,
            counts: np.ndarray, prow: np.ndarray,
            S: np.ndarray) -> tuple[int, bool]:  # noqa: N803
    """Process one sample in place on the state arrays; return (status, restarted).

    ``PT`` is the parameter row as a one-row table (1, 7), ``prow`` three zeros and ``S``
    the work array of :func:`~double_integrator_ros.core.kernels.implicit_lanes` (3 lanes),
    all owned by the :class:`ImuPipeline` (nothing is allocated per sample).
    """
    if stamp <= 0:
        return ST.REJECT_STAMP, False
    if not (np.isfinite(ax) and np.isfinite(ay) and np.isfinite(az)):
        return ST.REJECT_NONFINITE, False
    use_q = hasq and cfg[CFG.USEQ] != 0.0
    if use_q and not (np.isfinite(qx) and np.isfinite(qy) and np.isfinite(qz)
                      and np.isfinite(qw)):
        return ST.REJECT_NONFINITE, False
    if not frame_ok:
        return ST.REJECT_FRAME, False
    if np.sqrt(ax * ax + ay * ay + az * az) > cfg[CFG.MAXACC]:
        return ST.REJECT_ABSURD, False
    qn = 1.0
    if use_q:
        qn = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        if not abs(qn - 1.0) <= cfg[CFG.QTOL]:
            return ST.REJECT_BAD_ORIENTATION, False
    elif cfg[CFG.ESTIMATE] == 0.0:
        return ST.REJECT_NO_ORIENTATION, False
    restart = ST.OK
    prev = ist[I.LAST]
    if ist[I.HAS_TIME] != 0:
        d = stamp - prev
        if d == 0:
            return ST.REJECT_DUPLICATE, False
        if d < 0:
            if -d <= icfg[ICFG.MAXGAP]:
                return ST.REJECT_OUT_OF_ORDER, False
            restart = ST.RESET_TIME_JUMP
        elif d > icfg[ICFG.MAX_INTERVAL]:    # max_gap, or too many substeps
            restart = ST.RESET_GAP
    mode = _MODE.WORLD if use_q else _MODE.SENSOR
    if restart == ST.OK and ist[I.MODE] != _MODE.NONE and ist[I.MODE] != mode:
        return ST.REJECT_ORIENTATION_CHANGED, False
    # accepted from here on
    if restart == ST.RESET_GAP:
        counts[COUNT.GAP] += 1
        _full_reset(fs, ist)
    elif restart == ST.RESET_TIME_JUMP:
        counts[COUNT.JUMP] += 1
        _full_reset(fs, ist)
    ist[I.MODE] = mode
    ist[I.HAS_TIME] = 1
    ist[I.LAST] = stamp
    aw = fs[F.AW:F.AW + 3]
    q = fs[F.Q:F.Q + 4]
    if use_q:
        q[0] = qx / qn
        q[1] = qy / qn
        q[2] = qz / qn
        q[3] = qw / qn
        rotate_scalar(q[0], q[1], q[2], q[3], ax, ay, az, aw)
        aw[2] = aw[2] + cfg[CFG.GZ]
    else:
        q[0] = 0.0
        q[1] = 0.0
        q[2] = 0.0
        q[3] = 1.0
        if ist[I.STILL_DONE] == 0:
            if ist[I.STILL_N] == 0:
                ist[I.STILL_START] = stamp
                for i in range(3):
                    fs[F.SUM + i] = 0.0
                    fs[F.SUMSQ + i] = 0.0
            fs[F.SUM] += ax
            fs[F.SUM + 1] += ay
            fs[F.SUM + 2] += az
            fs[F.SUMSQ] += ax * ax
            fs[F.SUMSQ + 1] += ay * ay
            fs[F.SUMSQ + 2] += az * az
            ist[I.STILL_N] += 1
            n = ist[I.STILL_N]
            if n < 2 or stamp - ist[I.STILL_START] < icfg[ICFG.STILL]:
                for i in range(3):
                    aw[i] = np.nan
                return ST.STILL, restart != ST.OK
            worst = 0.0
            for i in range(3):
                m = fs[F.SUM + i] / n
                var = fs[F.SUMSQ + i] / n - m * m
                sd = np.sqrt(var) if var > 0.0 else 0.0
                worst = max(worst, sd)
            if not worst <= cfg[CFG.STILL_STD]:
                counts[COUNT.STILL_RESTART] += 1
                ist[I.STILL_START] = stamp
                ist[I.STILL_N] = 1
                fs[F.SUM] = ax
                fs[F.SUM + 1] = ay
                fs[F.SUM + 2] = az
                fs[F.SUMSQ] = ax * ax
                fs[F.SUMSQ + 1] = ay * ay
                fs[F.SUMSQ + 2] = az * az
                for i in range(3):
                    aw[i] = np.nan
                return ST.STILL, restart != ST.OK
            for i in range(3):
                fs[F.BIAS + i] = fs[F.SUM + i] / n
            ist[I.STILL_DONE] = 1
            counts[COUNT.STILL_DONE] += 1
        aw[0] = ax - fs[F.BIAS]
        aw[1] = ay - fs[F.BIAS + 1]
        aw[2] = az - fs[F.BIAS + 2]
    status = restart
    if ist[I.INTEG] == 0:
        for i in range(9):
            fs[F.X + i] = cfg[CFG.X0 + i]
        ist[I.INTEG] = 1
        if status == ST.OK:
            status = ST.START
    else:
        dt = (stamp - prev) * 1e-9
        z = fs[F.EXACT:F.EXACT + kernels.EXACT.SIZE]
        method = int(cfg[CFG.METHOD])
        max_step = cfg[CFG.MAXSTEP]
        if method == MC.IMPLICIT:
            # the three axes as one group (the fast path of the implicit method)
            kernels.implicit_lanes(fs, F.X, fs, F.APREV, fs, F.AW, 3, dt, PT, prow,
                                   max_step, S)
        else:
            for i in range(3):
                o = F.X + 3 * i
                fs[o], fs[o + 1], fs[o + 2] = kernels.advance_s(
                    fs[o], fs[o + 1], fs[o + 2], fs[F.APREV + i], fs[F.AW + i], dt, PT[0],
                    method, max_step, z)
        finite = True
        for i in range(9):
            if not np.isfinite(fs[F.X + i]):
                finite = False
        if not finite:
            counts[COUNT.NONFINITE] += 1
            for i in range(9):
                fs[F.X + i] = cfg[CFG.X0 + i]
            fs[F.EXACT + kernels.EXACT.VALID] = 0.0
            status = ST.RESET_NONFINITE
    fs[F.APREV] = fs[F.AW]
    fs[F.APREV + 1] = fs[F.AW + 1]
    fs[F.APREV + 2] = fs[F.AW + 2]
    _body_velocity(fs)
    return status, status != ST.OK


@nb.njit(**JIT)
def _body_velocity(fs: np.ndarray) -> None:
    """v_body = R(q)^T x2 (the nav_msgs twist convention) from the current state."""
    q = fs[F.Q:F.Q + 4]
    x = fs[F.X:F.X + 9]         # rows (x1, x2, x3) of the three axes: x2 at 1, 4, 7
    rotate_scalar(-q[0], -q[1], -q[2], q[3], x[1], x[4], x[7], fs[F.VB:F.VB + 3])


@nb.njit(**JIT)
def _process_batch(stamps: np.ndarray, acc: np.ndarray, quat: np.ndarray, hasq: np.ndarray,
                   frame_ok: np.ndarray, PT: np.ndarray, cfg: np.ndarray,  # noqa: N803
                   icfg: np.ndarray, fs: np.ndarray, ist: np.ndarray, counts: np.ndarray,
                   prow: np.ndarray, S: np.ndarray,  # noqa: N803
                   out_status: np.ndarray, out_reset: np.ndarray, out_aw: np.ndarray,
                   out_vb: np.ndarray, out_x: np.ndarray, out_q: np.ndarray) -> None:
    """Run :func:`_sample` over a batch, writing every per-sample output."""
    for k in range(stamps.shape[0]):
        st, rs = _sample(stamps[k], acc[k, 0], acc[k, 1], acc[k, 2], quat[k, 0], quat[k, 1],
                         quat[k, 2], quat[k, 3], hasq[k], frame_ok[k], PT, cfg, icfg, fs,
                         ist, counts, prow, S)
        counts[COUNT.STATUS + st] += 1
        out_status[k] = st
        out_reset[k] = rs
        reject = _IS_REJECT[st]
        for i in range(3):
            out_aw[k, i] = np.nan if reject else fs[F.AW + i]
            out_vb[k, i] = fs[F.VB + i]
        for i in range(4):
            out_q[k, i] = fs[F.Q + i]
        for i in range(3):
            for j in range(3):
                out_x[k, i, j] = fs[F.X + 3 * i + j]


@nb.njit(**JIT)
def _process_one(stamp: int, ax: float, ay: float, az: float, qx: float, qy: float,
                 qz: float, qw: float, hasq: bool, frame_ok: bool,
                 PT: np.ndarray, cfg: np.ndarray, icfg: np.ndarray,  # noqa: N803
                 fs: np.ndarray, ist: np.ndarray, counts: np.ndarray, prow: np.ndarray,
                 S: np.ndarray) -> int:  # noqa: N803
    """One sample (the live node): results stay in ``fs``; returns the status code.

    Whether the estimate restarted at this sample is kept in ``ist[I.RESTARTED]``.
    """
    st, rs = _sample(stamp, ax, ay, az, qx, qy, qz, qw, hasq, frame_ok, PT, cfg, icfg, fs,
                     ist, counts, prow, S)
    counts[COUNT.STATUS + st] += 1
    ist[I.RESTARTED] = rs
    if _IS_REJECT[st]:
        for i in range(3):
            fs[F.AW + i] = np.nan
    return st


@dataclass(frozen=True)
class PipelineOutput:
    """Per-sample result of :meth:`ImuPipeline.process` (N samples).

    ``state[k, axis, j]``: world axis (x, y, z), j = 0 position x1 (m), 1 velocity x2
    (m/s), 2 tracked acceleration x3 (m/s^2), after sample k (unchanged by a rejected
    sample). ``accel_world_mps2`` is the input of the integrators (gravity removed; NaN for
    rejected samples and during a still period). ``velocity_body_mps`` is x2 rotated into
    the body frame with the sample's orientation (nav_msgs twist convention; equal to x2
    without orientation). ``orientation_xyzw`` is the normalised orientation the node puts
    in Odometry ``pose.orientation`` (identity without orientation; the last accepted one
    for a rejected sample); None when an output was assembled without it.
    """

    stamp_ns: npt.NDArray[np.int64]
    status: npt.NDArray[np.int8]
    reset: npt.NDArray[np.bool_]
    accel_world_mps2: npt.NDArray[np.float64]
    velocity_body_mps: npt.NDArray[np.float64]
    state: npt.NDArray[np.float64]
    orientation_xyzw: npt.NDArray[np.float64] | None = None

    @property
    def position_m(self) -> npt.NDArray[np.float64]:
        """x1 per world axis, shape (N, 3), m."""
        return self.state[:, :, 0]

    @property
    def velocity_mps(self) -> npt.NDArray[np.float64]:
        """x2 per world axis, shape (N, 3), m/s."""
        return self.state[:, :, 1]

    @property
    def accel_tracked_mps2(self) -> npt.NDArray[np.float64]:
        """x3 per world axis (the tracked acceleration), shape (N, 3), m/s^2."""
        return self.state[:, :, 2]

    @property
    def has_estimate(self) -> npt.NDArray[np.bool_]:
        """True where the state is an estimate at this sample (what the node publishes)."""
        return _IS_ESTIMATE[self.status]

    @property
    def accepted(self) -> npt.NDArray[np.bool_]:
        """True where the sample was accepted (estimate or still-period sample)."""
        return ~_IS_REJECT[self.status]


def _config_arrays(cfg: PipelineConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    row = np.ascontiguousarray(cfg.params.as_row()[None, :])   # one-row table (1, 7)
    c = np.zeros(CFG.SIZE)
    code = METHOD_CODES[cfg.method]
    c[CFG.METHOD] = code
    c[CFG.MAXSTEP] = cfg.max_step_s
    c[CFG.GZ] = gravity_sign(cfg.world_frame) * cfg.gravity_mps2
    c[CFG.USEQ] = 1.0 if cfg.use_orientation else 0.0
    c[CFG.ESTIMATE] = 1.0 if cfg.no_orientation == 'estimate' else 0.0
    c[CFG.STILL_STD] = cfg.still_max_std_mps2
    c[CFG.MAXACC] = cfg.max_accel_mps2
    c[CFG.QTOL] = QUAT_NORM_TOL
    c[CFG.X0:CFG.X0 + 9] = np.asarray(cfg.x0, dtype=np.float64).reshape(9)
    k = np.zeros(ICFG.SIZE, dtype=np.int64)
    k[ICFG.MAXGAP] = int(round(cfg.max_gap_s * 1e9))
    k[ICFG.STILL] = int(round(cfg.still_period_s * 1e9))
    k[ICFG.MAX_INTERVAL] = k[ICFG.MAXGAP]
    if code != MC.EXACT:   # a longer interval would need more than MAX_SUBSTEPS substeps
        k[ICFG.MAX_INTERVAL] = min(k[ICFG.MAXGAP], int(MAX_SUBSTEPS * cfg.max_step_s * 1e9))
    return row, c, k


#: Fields of :class:`PipelineConfig` whose change restarts the estimate (the meaning of the
#: state changes).
RESTART_FIELDS = ('world_frame', 'use_orientation', 'no_orientation', 'still_period_s',
                  'still_max_std_mps2')


class ImuPipeline:
    """Validated IMU samples -> gravity-free world acceleration -> one integrator per axis.

    Parameters
    ----------
    config
        The validated configuration (:class:`~double_integrator_ros.core.config.
        PipelineConfig`); None: its defaults.
    """

    def __init__(self, config: PipelineConfig | None = None) -> None:
        self._fs = np.zeros(F.SIZE)
        self._ist = np.zeros(I.SIZE, dtype=np.int64)
        self._counts = np.zeros(COUNT.SIZE, dtype=np.int64)
        self._cfg = PipelineConfig() if config is None else _checked(config)
        self._P, self._c, self._k = _config_arrays(self._cfg)
        # implicit_lanes' lane rows and scratch for the three axes, reused by every sample
        self._prow = np.zeros(3, dtype=np.int64)
        self._scratch = kernels.work_array(3)
        self._fs[F.Q + 3] = 1.0                      # identity (x, y, z, w)
        self._x_view = self._fs[F.X:F.X + 9].reshape(3, 3)
        self._aw_view = self._fs[F.AW:F.AW + 3]
        self._vb_view = self._fs[F.VB:F.VB + 3]
        self._q_view = self._fs[F.Q:F.Q + 4]
        self.reset(count=False)

    # --- configuration -------------------------------------------------------------
    @property
    def config(self) -> PipelineConfig:
        """The current validated configuration."""
        return self._cfg

    def configure(self, config: PipelineConfig) -> bool:
        """Apply a new configuration; return True if it restarted the estimate.

        Gains, method, max_step, gravity, limits and the initial state apply to the next
        sample with the state kept (the initial state is used at the next restart); a
        change of any of :data:`RESTART_FIELDS` restarts the estimate.
        """
        new = _checked(config)
        restart = any(getattr(new, n) != getattr(self._cfg, n) for n in RESTART_FIELDS)
        self._cfg = new
        self._P, self._c, self._k = _config_arrays(new)
        self._fs[F.EXACT + kernels.EXACT.VALID] = 0.0
        if restart:
            self.reset()
        return restart

    def reset(self, *, count: bool = True) -> None:
        """Restart: the next accepted sample starts from the initial state (new time base)."""
        _full_reset(self._fs, self._ist)
        self._x_view[:] = np.asarray(self._cfg.x0)
        self._aw_view[:] = np.nan
        if count:
            self._counts[COUNT.EXTERNAL] += 1

    # --- processing ----------------------------------------------------------------
    def frame_ok(self, frame_ids: Sequence[str]) -> npt.NDArray[np.bool_]:
        """Per-sample frame check against ``imu_frame`` (all True when it is empty)."""
        want = self._cfg.imu_frame
        if not want:
            return np.ones(len(frame_ids), dtype=np.bool_)
        return np.array([f == want for f in frame_ids], dtype=np.bool_)

    def process(self, stamp_ns: npt.ArrayLike, accel_body: npt.ArrayLike,
                orientation_xyzw: npt.ArrayLike | None = None,
                has_orientation: npt.ArrayLike | None = None,
                frame_ok: npt.ArrayLike | None = None) -> PipelineOutput:
        """Process N samples in order (continuing from the previous call).

        Parameters
        ----------
        stamp_ns
            ``(N,)`` int64 header stamps in ns.
        accel_body
            ``(N, 3)`` specific force in the sensor frame, m/s^2 (REP-145, gravity
            included). NaN/Inf are allowed (those samples are rejected).
        orientation_xyzw
            ``(N, 4)`` orientation quaternions (body -> world); None: no orientation.
        has_orientation
            ``(N,)`` bool, orientation present (``orientation_covariance[0] != -1``);
            default: True where ``orientation_xyzw`` is given.
        frame_ok
            ``(N,)`` bool from :meth:`frame_ok`; default all True.
        """
        stamps = np.asarray(stamp_ns)
        if stamps.ndim != 1 or not (stamps.dtype.kind in 'iu' or stamps.size == 0):
            msg = f'stamp_ns must be a 1-D integer array of ns, got {stamps.dtype} {stamps.shape}'
            raise InputError(msg)
        n = stamps.shape[0]
        stamps = np.ascontiguousarray(stamps, dtype=np.int64)
        acc = np.ascontiguousarray(accel_body, dtype=np.float64)
        if acc.shape != (n, 3):
            msg = f'accel_body must have shape ({n}, 3), got {acc.shape}'
            raise InputError(msg)
        if orientation_xyzw is None:
            quat = np.zeros((n, 4))
            quat[:, 3] = 1.0
            hq_default = False
        else:
            quat = np.ascontiguousarray(orientation_xyzw, dtype=np.float64)
            hq_default = True
            if quat.shape != (n, 4):
                msg = f'orientation_xyzw must have shape ({n}, 4), got {quat.shape}'
                raise InputError(msg)
        hasq = _bool_array('has_orientation', has_orientation, n, hq_default)
        fok = _bool_array('frame_ok', frame_ok, n, True)
        status = np.empty(n, dtype=np.int8)
        reset = np.empty(n, dtype=np.bool_)
        aw = np.empty((n, 3))
        vb = np.empty((n, 3))
        x = np.empty((n, 3, 3))
        qo = np.empty((n, 4))
        _process_batch(stamps, acc, quat, hasq, fok, self._P, self._c, self._k, self._fs,
                       self._ist, self._counts, self._prow, self._scratch, status, reset, aw,
                       vb, x, qo)
        return PipelineOutput(stamp_ns=stamps, status=status, reset=reset,
                              accel_world_mps2=aw, velocity_body_mps=vb, state=x,
                              orientation_xyzw=qo)

    def process_one(self, stamp_ns: int, ax: float, ay: float, az: float,
                    qx: float = 0.0, qy: float = 0.0, qz: float = 0.0, qw: float = 1.0,
                    has_orientation: bool = False, frame_ok: bool = True) -> int:
        """Process one sample (cheap per call); same numbers as :meth:`process`.

        Returns the :class:`SampleStatus` value (an int; test it against
        :data:`ESTIMATE_STATUSES` etc.); :attr:`restarted` tells whether the estimate
        restarted at this sample.  The results are then in :attr:`state`,
        :attr:`accel_world`, :attr:`velocity_body` and :attr:`orientation` (views,
        overwritten by the next call).
        """
        return _process_one(stamp_ns, ax, ay, az, qx, qy, qz, qw, has_orientation, frame_ok,
                            self._P, self._c, self._k, self._fs, self._ist, self._counts,
                            self._prow, self._scratch)

    # --- results -------------------------------------------------------------------
    @property
    def state(self) -> npt.NDArray[np.float64]:
        """View of the state, (3 world axes, [x1 m, x2 m/s, x3 m/s^2])."""
        return self._x_view

    @property
    def accel_world(self) -> npt.NDArray[np.float64]:
        """View of the last world acceleration input (m/s^2, gravity removed)."""
        return self._aw_view

    @property
    def velocity_body(self) -> npt.NDArray[np.float64]:
        """View of the last velocity rotated into the body frame (m/s)."""
        return self._vb_view

    @property
    def orientation(self) -> npt.NDArray[np.float64]:
        """View of the last normalised orientation (x, y, z, w); identity without one."""
        return self._q_view

    @property
    def restarted(self) -> bool:
        """Whether the estimate restarted at the last :meth:`process_one` sample."""
        return bool(self._ist[I.RESTARTED])

    @property
    def max_interval_s(self) -> float:
        """Longest stamp interval integrated (s); a longer one restarts (a gap).

        ``max_gap``, or less where it would take more than :data:`~.params.MAX_SUBSTEPS`
        substeps of ``max_step``.
        """
        return int(self._k[ICFG.MAX_INTERVAL]) * 1e-9

    @property
    def mode(self) -> str:
        """'none' (no sample since the restart), 'world' or 'sensor' (no orientation)."""
        return MODES[int(self._ist[I.MODE])]

    @property
    def last_stamp_ns(self) -> int | None:
        """Stamp of the last accepted sample, None since the last restart."""
        return int(self._ist[I.LAST]) if self._ist[I.HAS_TIME] else None

    @property
    def gravity_estimate(self) -> npt.NDArray[np.float64] | None:
        """Sensor-frame gravity/bias vector of the still period (m/s^2), None if none."""
        if self._ist[I.MODE] != Mode.SENSOR or not self._ist[I.STILL_DONE]:
            return None
        return self._fs[F.BIAS:F.BIAS + 3].copy()

    @property
    def integrating(self) -> bool:
        """True once the integrators run (after the first sample or still period)."""
        return bool(self._ist[I.INTEG])

    def counters(self) -> dict[str, int]:
        """Counts since construction: one per :class:`SampleStatus` name, plus events."""
        out = {s.name.lower(): int(self._counts[COUNT.STATUS + s]) for s in SampleStatus}
        out.update(gap_restarts=int(self._counts[COUNT.GAP]),
                   time_jump_restarts=int(self._counts[COUNT.JUMP]),
                   nonfinite_restarts=int(self._counts[COUNT.NONFINITE]),
                   still_restarts=int(self._counts[COUNT.STILL_RESTART]),
                   still_estimates=int(self._counts[COUNT.STILL_DONE]),
                   external_resets=int(self._counts[COUNT.EXTERNAL]))
        out['accepted'] = sum(out[s.name.lower()] for s in SampleStatus if not s.is_reject)
        out['rejected'] = sum(out[s.name.lower()] for s in SampleStatus if s.is_reject)
        return out


def _checked(config: PipelineConfig) -> PipelineConfig:
    if not isinstance(config, PipelineConfig):
        msg = f'ImuPipeline needs a core.config.PipelineConfig, got {type(config).__name__}'
        raise TypeError(msg)
    return config


def _bool_array(name: str, value: npt.ArrayLike | None, n: int,
                default: bool) -> npt.NDArray[np.bool_]:
    if value is None:
        return np.full(n, default, dtype=np.bool_)
    arr = np.ascontiguousarray(value, dtype=np.bool_)
    if arr.shape != (n,):
        msg = f'{name} must have shape ({n},), got {arr.shape}'
        raise InputError(msg)
    return arr
