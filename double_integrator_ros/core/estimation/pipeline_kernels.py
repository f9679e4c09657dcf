"""The compiled per-sample step of :class:`~.pipeline.ImuPipeline` (numba, ROS-free).

One sample is :func:`check` (the per-sample checks: a rejected sample leaves the state
untouched) then :func:`sample` (orientation, stillness detector, sensor-frame bias, gravity
removal, zero-velocity update, integrator, covariance). The Python layer calls the AHRS
(imufusion, which cannot run inside numba) between the two, only for a sample that
:func:`check` accepts and that needs an estimated orientation; without estimation the whole
batch runs in :func:`process_batch`. Both paths execute the same :func:`sample`, so any split
of the same samples into calls gives the same bits.

The state lives in packed arrays (layouts below) owned by the pipeline: ``fs`` floats,
``ist`` ints, ``counts`` counters, ``det`` the :mod:`.stillness` detector state, ``bst`` the
:mod:`.bias` state.
"""

from __future__ import annotations

from enum import IntEnum

import numba as nb
import numpy as np

from .. import kernels
from ..compiled import JIT, int_codes, layout, rows
from ..frames import rotate_scalar
from ..params import MC
from .bias import (
    B_BIAS,
    B_COUNT,
    B_HAVE,
    B_SIZE,
    BIAS_ACCEPTED,
    BIAS_REFUSED_LARGE,
    BIAS_REFUSED_NOISY,
    bias_update,
)
from .noise_model import position_variance, velocity_variance
from .stillness import detector_reset, detector_update


class SampleStatus(IntEnum):
    """What the pipeline did with a sample (values < 10: accepted).

    The classes of statuses are :data:`ESTIMATE_STATUSES`, :data:`RESTART_STATUSES` and
    :data:`REJECT_STATUSES` (also as the properties :attr:`is_estimate`, :attr:`is_restart`,
    :attr:`is_reject`); a per-message caller tests the int code's membership in the sets.
    """

    OK = 0                          #: integrated (or held at zero velocity while still)
    START = 1                       #: first sample after start/reset: state = initial state
    RESET_GAP = 2                   #: gap > max_gap: restarted here
    RESET_TIME_JUMP = 3             #: stamp jumped back > max_gap: restarted here
    RESET_NONFINITE = 4             #: the state became non-finite: restarted here
    REJECT_STAMP = 10               #: zero or negative stamp
    REJECT_NONFINITE = 11           #: NaN/Inf in acceleration, orientation or angular rate
    REJECT_FRAME = 12               #: frame_id other than imu_frame
    REJECT_ABSURD = 13              #: |specific force| > max_accel (or 0 when estimating)
    REJECT_BAD_ORIENTATION = 14     #: orientation quaternion not unit length
    REJECT_NO_ORIENTATION = 15      #: no orientation and orientation_source = message
    REJECT_DUPLICATE = 16           #: same stamp as the last accepted sample
    REJECT_OUT_OF_ORDER = 17        #: older than the last accepted sample (by <= max_gap)
    REJECT_ORIENTATION_CHANGED = 18  #: orientation source changed without a restart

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
ESTIMATE_STATUSES = frozenset(s for s in SampleStatus if s < 10)
#: Estimates that restarted from the initial state for a reason the node logs.
RESTART_STATUSES = frozenset({SampleStatus.RESET_GAP, SampleStatus.RESET_TIME_JUMP,
                              SampleStatus.RESET_NONFINITE})
#: Rejected samples (the ``REJECT_`` statuses).
REJECT_STATUSES = frozenset(s for s in SampleStatus if s.name.startswith('REJECT_'))


def _status_table(statuses: frozenset[SampleStatus]) -> np.ndarray:
    """``table[code]``: whether status ``code`` is one of ``statuses`` (a numpy lookup)."""
    table = np.zeros(max(SampleStatus) + 1, dtype=np.bool_)
    table[list(statuses)] = True
    return table


IS_ESTIMATE = _status_table(ESTIMATE_STATUSES)
IS_REJECT = _status_table(REJECT_STATUSES)
#: :class:`SampleStatus` values as constants for compiled code.
ST = int_codes(SampleStatus)


class Mode(IntEnum):
    """Where the orientation comes from since the last restart."""

    NONE = 0        #: no sample since the restart
    WORLD = 1       #: the messages' orientation
    ESTIMATED = 2   #: the AHRS estimate (gyro + accelerometer)


class Source(IntEnum):
    """``orientation_source`` as a code."""

    MESSAGE = 0
    ESTIMATE = 1
    AUTO = 2


#: ``cfg[CFG.PCORR]``: 0 none, > 0 the detector window T (s), this code: T = the segment.
PCORR_SEGMENT = -1.0
MODE = int_codes(Mode)
SRC = int_codes(Source)
MODES = tuple(m.name.lower() for m in Mode)

#: counters: one per SampleStatus value, then events
COUNT = layout('PipelineCounts', ('STATUS', max(SampleStatus) + 1),
               ('GAP', 1),            # restarts because of a gap
               ('JUMP', 1),           # restarts because of a time jump back
               ('NONFINITE', 1),      # restarts because of a non-finite state
               ('EXTERNAL', 1),       # reset() calls
               ('STILL', 1),          # samples detected still
               ('ZUPT', 1),           # zero-velocity updates (still onsets)
               ('BIAS_ACCEPTED', 1),  # still runs whose bias estimate was accepted
               ('BIAS_REFUSED', 1),   # still runs whose bias estimate was refused
               ('BIAS_REFUSED_LARGE', 1),  # of which: |mean residual| > max_bias
               ('BIAS_REFUSED_NOISY', 1),  # of which: residual std > max_std (not still)
               ('STILL_VETOED', 1))  # detected still while an aiding source said moving
#: float state
F = layout('PipelineFloats',
           ('X', 9),                  # integrator (3, 3): axes x [x1 since anchor, x2, x3]
           ('APREV', 3),              # previous world acceleration
           ('EXACT', kernels.EXACT.SIZE),  # exact-method block (phi, gam, cache)
           ('AW', 3),                 # last world acceleration
           ('ANCHOR', 3),             # position at the last zero-velocity update
           ('ANCHOR_VAR', 1),         # its variance, m^2
           ('SV0', 1),                # velocity sigma at the reference (update or start), m/s
           ('DYN_V', 3),              # integral of a_world dt since the reference, m/s
           ('DYN_P', 3),              # integral of DYN_V dt, m
           # what the node publishes, contiguous (one tolist() per message):
           ('OUT', 9),                # published state: [anchor + x1, x2, x3] per axis
           ('Q', 4),                  # last normalised quaternion (x, y, z, w)
           ('VB', 3),                 # last velocity in the body frame
           ('PVAR', 1),               # position variance per axis, m^2
           ('VVAR', 1))               # velocity variance per axis, (m/s)^2
#: int state
I = rows('PipelineInts', 'HAS_TIME', 'LAST', 'MODE', 'INTEG', 'RESTARTED',  # noqa: E741
         'STILL', 'T_REF', 'BIAS_STATUS', 'MOVING_UNTIL')
#: float configuration
CFG = layout('PipelineConfigRow', ('METHOD', 1), ('MAXSTEP', 1), ('GZ', 1), ('SOURCE', 1),
             ('STILLNESS', 1), ('PCORR', 1), ('MAXACC', 1), ('QTOL', 1), ('N', 1),
             ('BSIG', 1), ('BSIG_CAL', 1), ('SV0', 1), ('SV_INIT', 1), ('GTILT', 1),
             ('KAPPA', 1), ('X0', 9))
#: int configuration (ns): max_gap, the longest interval integrated
ICFG = rows('PipelineIntConfig', 'MAXGAP', 'MAX_INTERVAL')


@nb.njit(**JIT)
def full_reset(fs: np.ndarray, ist: np.ndarray, aux: np.ndarray) -> None:
    """Restart: new time base, detector emptied; the accepted bias estimate is kept."""
    bst, det = aux[:B_SIZE], aux[B_SIZE:]
    ist[I.HAS_TIME] = 0
    ist[I.MODE] = MODE.NONE
    ist[I.INTEG] = 0
    ist[I.STILL] = 0
    fs[F.EXACT + kernels.EXACT.VALID] = 0.0
    detector_reset(det)
    bst[B_COUNT] = 0.0


@nb.njit(**JIT)
def uses_message(hasq: bool, cfg: np.ndarray) -> bool:
    """Whether the message's orientation is used for this sample (else estimated/refused)."""
    return hasq and cfg[CFG.SOURCE] != SRC.ESTIMATE


@nb.njit(**JIT)
def check(stamp: int, ax: float, ay: float, az: float, qx: float, qy: float, qz: float,
          qw: float, hasq: bool, frame_ok: bool, wx: float, wy: float, wz: float,
          cfg: np.ndarray, icfg: np.ndarray, ist: np.ndarray) -> int:
    """The per-sample checks; the state is not changed.

    Returns a ``REJECT_`` code, or for an accepted sample ``OK``, ``RESET_GAP`` or
    ``RESET_TIME_JUMP`` (the restart it causes). Without the message's orientation the
    quaternion is not looked at (the caller passes the estimate).
    """
    if stamp <= 0:
        return ST.REJECT_STAMP
    if not (np.isfinite(ax) and np.isfinite(ay) and np.isfinite(az)):
        return ST.REJECT_NONFINITE
    use_q = uses_message(hasq, cfg)
    if use_q and not (np.isfinite(qx) and np.isfinite(qy) and np.isfinite(qz)
                      and np.isfinite(qw)):
        return ST.REJECT_NONFINITE
    estimate = not use_q and cfg[CFG.SOURCE] != SRC.MESSAGE
    if (estimate or cfg[CFG.STILLNESS] != 0.0) and not (
            np.isfinite(wx) and np.isfinite(wy) and np.isfinite(wz)):
        return ST.REJECT_NONFINITE
    if not frame_ok:
        return ST.REJECT_FRAME
    an = np.sqrt(ax * ax + ay * ay + az * az)
    if an > cfg[CFG.MAXACC] or (estimate and not an > 0.0):
        return ST.REJECT_ABSURD
    if use_q:
        qn = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        if not abs(qn - 1.0) <= cfg[CFG.QTOL]:
            return ST.REJECT_BAD_ORIENTATION
    elif not estimate:
        return ST.REJECT_NO_ORIENTATION
    restart = ST.OK
    if ist[I.HAS_TIME] != 0:
        d = stamp - ist[I.LAST]
        if d == 0:
            return ST.REJECT_DUPLICATE
        if d < 0:
            if -d <= icfg[ICFG.MAXGAP]:
                return ST.REJECT_OUT_OF_ORDER
            restart = ST.RESET_TIME_JUMP
        elif d > icfg[ICFG.MAX_INTERVAL]:    # max_gap, or too many substeps
            restart = ST.RESET_GAP
    mode = MODE.WORLD if use_q else MODE.ESTIMATED
    if restart == ST.OK and ist[I.MODE] != MODE.NONE and ist[I.MODE] != mode:
        return ST.REJECT_ORIENTATION_CHANGED
    return restart


@nb.njit(**JIT)
def _accel_sigma(bst: np.ndarray, cfg: np.ndarray) -> float:
    """sigma_a = sqrt(b_sigma^2 + (g delta)^2): calibrated b once a bias was accepted."""
    bsig = cfg[CFG.BSIG_CAL] if bst[B_HAVE] > 0.0 else cfg[CFG.BSIG]
    return np.sqrt(bsig * bsig + cfg[CFG.GTILT] * cfg[CFG.GTILT])


@nb.njit(**JIT)
def _norm3(fs: np.ndarray, o: int) -> float:
    """Length of the 3-vector at ``fs[o:o + 3]``."""
    return np.sqrt(fs[o] * fs[o] + fs[o + 1] * fs[o + 1] + fs[o + 2] * fs[o + 2])


@nb.njit(**JIT)
def _segment_position_variance(fs: np.ndarray, bst: np.ndarray, cfg: np.ndarray,
                               t_s: float) -> float:
    """Position variance of the displacement over ``t_s`` since the reference."""
    return position_variance(t_s, fs[F.SV0], cfg[CFG.N], _accel_sigma(bst, cfg),
                             cfg[CFG.KAPPA] * _norm3(fs, F.DYN_P))


@nb.njit(**JIT)
def _covariance(fs: np.ndarray, ist: np.ndarray, bst: np.ndarray, cfg: np.ndarray,
                stamp: int) -> None:
    """Velocity / position variance per axis since the last zero-velocity update."""
    tau = (stamp - ist[I.T_REF]) * 1e-9
    fs[F.VVAR] = velocity_variance(tau, fs[F.SV0], cfg[CFG.N], _accel_sigma(bst, cfg),
                                   cfg[CFG.KAPPA] * _norm3(fs, F.DYN_V))
    fs[F.PVAR] = fs[F.ANCHOR_VAR] + _segment_position_variance(fs, bst, cfg, tau)


@nb.njit(**JIT)
def _new_reference(fs: np.ndarray, ist: np.ndarray, stamp: int, sigma_v0: float) -> None:
    """Count tau and the dynamic integrals from ``stamp``, velocity sigma ``sigma_v0`` there."""
    ist[I.T_REF] = stamp
    fs[F.SV0] = sigma_v0
    for i in range(3):
        fs[F.DYN_V + i] = 0.0
        fs[F.DYN_P + i] = 0.0


@nb.njit(**JIT)
def _initial_state(fs: np.ndarray, ist: np.ndarray, cfg: np.ndarray, stamp: int) -> None:
    """The initial state x0, the anchor at the origin, tau counted from ``stamp``."""
    for i in range(9):
        fs[F.X + i] = cfg[CFG.X0 + i]
    for i in range(3):
        fs[F.ANCHOR + i] = 0.0
    fs[F.ANCHOR_VAR] = 0.0
    _new_reference(fs, ist, stamp, cfg[CFG.SV_INIT])


@nb.njit(**JIT)
def sample(stamp: int, ax: float, ay: float, az: float, qx: float, qy: float, qz: float,
           qw: float, hasq: bool, frame_ok: bool, wx: float, wy: float, wz: float,
           PT: np.ndarray, cfg: np.ndarray, icfg: np.ndarray,  # noqa: N803
           fs: np.ndarray, ist: np.ndarray, counts: np.ndarray, aux: np.ndarray,
           prow: np.ndarray, S: np.ndarray) -> int:  # noqa: N803
    """Process one sample in place on the state arrays; return its status code.

    ``q`` is the message's orientation, or the AHRS estimate when the message's is not used
    (:func:`uses_message`). ``PT`` is the parameter row as a one-row table (1, 7), ``prow``
    three zeros and ``S`` the work array of :func:`~.kernels.implicit_lanes` (3 lanes);
    ``aux`` holds the :mod:`.bias` state (``B_SIZE``) then the :mod:`.stillness` state.
    Whether the estimate restarted is left in ``ist[I.RESTARTED]``.
    """
    restart = check(stamp, ax, ay, az, qx, qy, qz, qw, hasq, frame_ok, wx, wy, wz, cfg, icfg,
                    ist)
    if restart >= 10:
        counts[COUNT.STATUS + restart] += 1
        ist[I.RESTARTED] = 0
        return restart
    # accepted from here on
    bst, det = aux[:B_SIZE], aux[B_SIZE:]
    if restart == ST.RESET_GAP:
        counts[COUNT.GAP] += 1
        full_reset(fs, ist, aux)
    elif restart == ST.RESET_TIME_JUMP:
        counts[COUNT.JUMP] += 1
        full_reset(fs, ist, aux)
    prev = ist[I.LAST]
    first = ist[I.INTEG] == 0
    dt = 0.0 if first else (stamp - prev) * 1e-9
    ist[I.MODE] = MODE.WORLD if uses_message(hasq, cfg) else MODE.ESTIMATED
    ist[I.HAS_TIME] = 1
    ist[I.LAST] = stamp
    aw = fs[F.AW:F.AW + 3]
    q = fs[F.Q:F.Q + 4]
    qn = np.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    q[0] = qx / qn
    q[1] = qy / qn
    q[2] = qz / qn
    q[3] = qw / qn
    still = False
    if cfg[CFG.STILLNESS] != 0.0:
        # on the raw specific force, with the orientation of this sample (world test)
        still = detector_update(det, dt, ax, ay, az, wx, wy, wz, q[0], q[1], q[2], q[3])
        if still and stamp <= ist[I.MOVING_UNTIL]:   # an aiding source says it moves
            still = False
            counts[COUNT.STILL_VETOED] += 1
        old = ist[I.BIAS_STATUS]
        bs = bias_update(bst, still, dt, q[0], q[1], q[2], q[3], ax, ay, az)
        if bs != old:
            if bs == BIAS_ACCEPTED:
                counts[COUNT.BIAS_ACCEPTED] += 1
            elif bs == BIAS_REFUSED_LARGE:
                counts[COUNT.BIAS_REFUSED] += 1
                counts[COUNT.BIAS_REFUSED_LARGE] += 1
            elif bs == BIAS_REFUSED_NOISY:
                counts[COUNT.BIAS_REFUSED] += 1
                counts[COUNT.BIAS_REFUSED_NOISY] += 1
        ist[I.BIAS_STATUS] = bs
        # the sensor-frame bias (zero before any accepted estimate) off the specific force
        ax = ax - bst[B_BIAS]
        ay = ay - bst[B_BIAS + 1]
        az = az - bst[B_BIAS + 2]
    rotate_scalar(q[0], q[1], q[2], q[3], ax, ay, az, aw)
    aw[2] = aw[2] + cfg[CFG.GZ]
    status = restart
    x = fs[F.X:F.X + 9]
    if first:
        _initial_state(fs, ist, cfg, stamp)
        ist[I.INTEG] = 1
        if status == ST.OK:
            status = ST.START
    elif not (still and ist[I.STILL] != 0):   # held at zero while still
        method = int(cfg[CFG.METHOD])
        if method == MC.IMPLICIT:
            # the three axes as one group (the fast path of the implicit method)
            kernels.implicit_lanes(fs, F.X, fs, F.APREV, fs, F.AW, 3, dt, PT, prow,
                                   cfg[CFG.MAXSTEP], S)
        else:
            z = fs[F.EXACT:F.EXACT + kernels.EXACT.SIZE]
            for i in range(3):
                o = F.X + 3 * i
                fs[o], fs[o + 1], fs[o + 2] = kernels.advance_s(
                    fs[o], fs[o + 1], fs[o + 2], fs[F.APREV + i], fs[F.AW + i], dt, PT[0],
                    method, cfg[CFG.MAXSTEP], z)
        finite = True
        for i in range(9):
            if not np.isfinite(x[i]):
                finite = False
        # the dynamic error's integrals: the velocity change and the displacement of plain
        # integration since the reference (not the integrator's, whose gains leak)
        for i in range(3):
            fs[F.DYN_P + i] += (fs[F.DYN_V + i] + 0.5 * aw[i] * dt) * dt
            fs[F.DYN_V + i] += aw[i] * dt
        if not finite:
            counts[COUNT.NONFINITE] += 1
            _initial_state(fs, ist, cfg, stamp)
            fs[F.EXACT + kernels.EXACT.VALID] = 0.0
            status = ST.RESET_NONFINITE
        elif still:
            # zero-velocity update at the onset of a still period: the displacement since
            # the last one goes into the anchor (so k1 never pulls towards the origin),
            # corrected by -v_end T / 2 (what a Kalman ZUPT does through the p-v covariance;
            # T the detector window or the time since the last still sample)
            seg = (stamp - ist[I.T_REF]) * 1e-9
            pc = cfg[CFG.PCORR]
            corr = 0.5 * (seg if pc == PCORR_SEGMENT else pc)
            for i in range(3):
                fs[F.ANCHOR + i] += x[3 * i] - corr * x[3 * i + 1]
            fs[F.ANCHOR_VAR] += _segment_position_variance(fs, bst, cfg, seg)
            counts[COUNT.ZUPT] += 1
    if still and status == ST.OK:
        for i in range(9):
            x[i] = 0.0
        _new_reference(fs, ist, stamp, cfg[CFG.SV0])
        counts[COUNT.STILL] += 1
    ist[I.STILL] = 1 if still else 0
    for i in range(3):
        fs[F.APREV + i] = fs[F.AW + i]
        fs[F.OUT + 3 * i] = fs[F.ANCHOR + i] + x[3 * i]
        fs[F.OUT + 3 * i + 1] = x[3 * i + 1]
        fs[F.OUT + 3 * i + 2] = x[3 * i + 2]
    # v_body = R(q)^T x2 (the nav_msgs twist convention)
    rotate_scalar(-q[0], -q[1], -q[2], q[3], x[1], x[4], x[7], fs[F.VB:F.VB + 3])
    _covariance(fs, ist, bst, cfg, stamp)
    counts[COUNT.STATUS + status] += 1
    ist[I.RESTARTED] = 1 if status != ST.OK else 0
    return status


@nb.njit(**JIT)
def process_one(stamp: int, ax: float, ay: float, az: float, qx: float, qy: float,
                qz: float, qw: float, hasq: bool, frame_ok: bool, wx: float, wy: float,
                wz: float, PT: np.ndarray, cfg: np.ndarray, icfg: np.ndarray,  # noqa: N803
                fs: np.ndarray, ist: np.ndarray, counts: np.ndarray, aux: np.ndarray,
                prow: np.ndarray, S: np.ndarray) -> int:  # noqa: N803
    """One sample (the live node): results stay in ``fs``; returns the status code."""
    st = sample(stamp, ax, ay, az, qx, qy, qz, qw, hasq, frame_ok, wx, wy, wz, PT, cfg, icfg,
                fs, ist, counts, aux, prow, S)
    if st >= 10:
        for i in range(3):
            fs[F.AW + i] = np.nan
    return st


@nb.njit(**JIT)
def store(k: int, st: int, fs: np.ndarray, ist: np.ndarray, bst: np.ndarray,
          out_status: np.ndarray, out_reset: np.ndarray, out_aw: np.ndarray,
          out_vb: np.ndarray, out_x: np.ndarray, out_q: np.ndarray, out_f: np.ndarray,
          out_still: np.ndarray) -> None:
    """Copy sample k's results into the batch outputs."""
    out_status[k] = st
    out_reset[k] = ist[I.RESTARTED] != 0
    reject = st >= 10
    for i in range(3):
        out_aw[k, i] = np.nan if reject else fs[F.AW + i]
        out_vb[k, i] = fs[F.VB + i]
        out_f[k, 2 + i] = bst[B_BIAS + i]
    for i in range(4):
        out_q[k, i] = fs[F.Q + i]
    for i in range(3):
        for j in range(3):
            out_x[k, i, j] = fs[F.OUT + 3 * i + j]
    out_f[k, 0] = fs[F.PVAR]
    out_f[k, 1] = fs[F.VVAR]
    out_still[k] = ist[I.STILL] != 0 and not reject


@nb.njit(**JIT)
def process_batch(stamps: np.ndarray, acc: np.ndarray, quat: np.ndarray, hasq: np.ndarray,
                  fok: np.ndarray, gyro: np.ndarray, PT: np.ndarray,  # noqa: N803
                  cfg: np.ndarray, icfg: np.ndarray, fs: np.ndarray, ist: np.ndarray,
                  counts: np.ndarray, aux: np.ndarray, prow: np.ndarray,
                  S: np.ndarray, out_status: np.ndarray, out_reset: np.ndarray,  # noqa: N803
                  out_aw: np.ndarray, out_vb: np.ndarray, out_x: np.ndarray,
                  out_q: np.ndarray, out_f: np.ndarray, out_still: np.ndarray) -> None:
    """Every sample in order (no estimated orientation): the same steps as process_one."""
    for k in range(stamps.shape[0]):
        st = sample(stamps[k], acc[k, 0], acc[k, 1], acc[k, 2], quat[k, 0], quat[k, 1],
                    quat[k, 2], quat[k, 3], hasq[k], fok[k], gyro[k, 0], gyro[k, 1],
                    gyro[k, 2], PT, cfg, icfg, fs, ist, counts, aux, prow, S)
        store(k, st, fs, ist, aux, out_status, out_reset, out_aw, out_vb, out_x, out_q,
              out_f, out_still)
