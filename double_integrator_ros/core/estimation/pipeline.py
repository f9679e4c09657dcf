"""The IMU pipeline shared by the live node and the replay tool (ROS-free).

``ImuPipeline`` turns IMU samples (stamp, specific force in the sensor frame, orientation)
into the integrator state of each world axis: it checks every sample, removes gravity in
the world frame (REP-145 / REP-103, :mod:`.frames`), restarts on gaps and backward time
jumps, and advances one double integrator per world axis with the core kernel
(:func:`double_integrator_ros.core.kernels.advance`).

All per-sample logic is one numba function (:func:`.pipeline_kernels.sample`), called by
a batch kernel (``process``: a whole bag per call) and by a scalar kernel (``process_one``:
one message per call, the live node). The state lives in a few arrays kept between calls,
so any split of the same samples into calls gives bit-identical results (chunk invariance)
- that is why the node and the replay tool agree exactly. Where the orientation is
estimated (imufusion, :mod:`.attitude`, which cannot run inside numba), both paths run the
compiled checks, then the AHRS for an accepted sample, then the compiled step, per sample.

Stages of an accepted sample (issue 12):

* orientation (``orientation_source``): the message's, or the AHRS estimate;
* stillness (``stillness``): the :mod:`.stillness` detector on the raw specific force, the
  angular rate and the gravity-removed world acceleration (with this sample's orientation);
  while still the sensor-frame bias (:mod:`.bias`) is estimated, and the
  accepted estimate is subtracted from every later sample before rotation and gravity
  removal;
* zero-velocity update: while still x1 = x2 = x3 = 0 on every axis and the position is held;
  at each still onset the displacement x1 (corrected by -v_end T / 2, with T the detector
  window or the time since the last still sample, ``zupt_position_correction``) is added to
  an anchor, so the published
  position is anchor + x1 and k1 never pulls towards the origin; otherwise the integrator
  (eq. 1) advances on every sample;
* covariance (:mod:`.noise_model`): per axis, velocity variance with tau = time since the
  last still sample (or restart), position variance = the anchor's accumulated variance +
  that of the current segment; the bias sigma drops to the calibrated value once a bias
  estimate has been accepted.

Per-sample checks, in this order (the first that fails decides; a rejected sample leaves
the state untouched):

1. stamp <= 0 (zero/missing)                          -> ``REJECT_STAMP``
2. NaN/Inf acceleration, orientation when used, or
   angular rate when used (stillness or estimation)   -> ``REJECT_NONFINITE``
3. frame_id other than ``imu_frame`` (when set)       -> ``REJECT_FRAME``
4. |specific force| > ``max_accel`` (or 0 when the
   orientation is estimated)                          -> ``REJECT_ABSURD``
5. orientation norm not within 1e-2 of 1              -> ``REJECT_BAD_ORIENTATION``;
   no orientation and ``orientation_source=message``  -> ``REJECT_NO_ORIENTATION``
6. same stamp as the last accepted sample             -> ``REJECT_DUPLICATE``;
   older by at most ``max_gap``                       -> ``REJECT_OUT_OF_ORDER``;
   older by more than ``max_gap`` (bag loop, sim time) -> restart, ``RESET_TIME_JUMP``;
   newer by more than ``max_gap``                     -> restart, ``RESET_GAP``
7. message / estimated orientation switch without a
   restart (``auto``)                                 -> ``REJECT_ORIENTATION_CHANGED``

A restart (gap, time jump, :meth:`ImuPipeline.reset`, or a non-finite state, which cannot
happen with valid parameters but is guarded) puts the state back to the initial state at
the restarting sample, empties the stillness window and restarts the AHRS (an accepted bias
estimate, a property of the sensor, is kept).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .. import kernels
from ..errors import InputError
from ..frames import QUAT_NORM_TOL, gravity_sign
from ..params import MAX_SUBSTEPS, MC, METHOD_CODES
from . import pipeline_kernels as pk
from .bias import (
    B_BIAS,
    B_HAVE,
    B_REFUSAL,
    B_REFUSAL_VALUE,
    B_SIZE,
    BIAS_STATUS_NAMES,
    describe_refusal,
    new_bias_state,
)
from .config import PipelineConfig
from .pipeline_kernels import (
    ESTIMATE_STATUSES,
    MODES,
    REJECT_STATUSES,
    RESTART_STATUSES,
    Mode,
    SampleStatus,
    Source,
)
from .stillness import new_detector_state

__all__ = ['ESTIMATE_STATUSES', 'MODES', 'REJECT_STATUSES', 'RESTART_STATUSES', 'RESTART_FIELDS',
           'ImuPipeline', 'Mode', 'PipelineOutput', 'SampleStatus']

COUNT, F, I, CFG, ICFG = pk.COUNT, pk.F, pk.I, pk.CFG, pk.ICFG  # noqa: E741


@dataclass(frozen=True)
class PipelineOutput:
    """Per-sample result of :meth:`ImuPipeline.process` (N samples).

    ``state[k, axis, j]``: world axis (x, y, z), j = 0 position (anchor + x1, m), 1 velocity
    x2 (m/s), 2 tracked acceleration x3 (m/s^2), after sample k (unchanged by a rejected
    sample). ``accel_world_mps2`` is the input of the integrators (bias and gravity removed;
    NaN for rejected samples). ``velocity_body_mps`` is x2 rotated into the body frame with
    the sample's orientation (nav_msgs twist convention). ``orientation_xyzw`` is the
    normalised orientation the node puts in Odometry ``pose.orientation`` (the message's or
    the estimate; the last accepted one for a rejected sample). ``still`` marks the samples
    detected still (zero-velocity update), ``bias_mps2`` the sensor-frame bias in use,
    ``position_variance_m2`` / ``velocity_variance_m2ps2`` the per-axis variances of the
    covariance model (the odometry covariance diagonal). The fields after ``state`` are None
    when an output was assembled without them.
    """

    stamp_ns: npt.NDArray[np.int64]
    status: npt.NDArray[np.int8]
    reset: npt.NDArray[np.bool_]
    accel_world_mps2: npt.NDArray[np.float64]
    velocity_body_mps: npt.NDArray[np.float64]
    state: npt.NDArray[np.float64]
    orientation_xyzw: npt.NDArray[np.float64] | None = None
    still: npt.NDArray[np.bool_] | None = None
    bias_mps2: npt.NDArray[np.float64] | None = None
    position_variance_m2: npt.NDArray[np.float64] | None = None
    velocity_variance_m2ps2: npt.NDArray[np.float64] | None = None

    @property
    def position_m(self) -> npt.NDArray[np.float64]:
        """Position (anchor + x1) per world axis, shape (N, 3), m."""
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
        return pk.IS_ESTIMATE[self.status]

    @property
    def accepted(self) -> npt.NDArray[np.bool_]:
        """True where the sample was accepted."""
        return ~pk.IS_REJECT[self.status]

    @staticmethod
    def concatenate(parts: Sequence[PipelineOutput]) -> PipelineOutput:
        """The outputs of consecutive calls as one (the chunks of a run, in order)."""
        if len(parts) == 1:
            return parts[0]
        return PipelineOutput(*(np.concatenate([getattr(p, f) for p in parts])
                                for f in PipelineOutput.__dataclass_fields__))


#: The :class:`PipelineOutput` fields, in order (concatenating chunks).
OUTPUT_FIELDS = tuple(PipelineOutput.__dataclass_fields__)


def _config_arrays(cfg: PipelineConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    row = np.ascontiguousarray(cfg.params.as_row()[None, :])   # one-row table (1, 7)
    c = np.zeros(CFG.SIZE)
    code = METHOD_CODES[cfg.method]
    c[CFG.METHOD] = code
    c[CFG.MAXSTEP] = cfg.max_step_s
    c[CFG.GZ] = gravity_sign(cfg.world_frame) * cfg.gravity_mps2
    c[CFG.SOURCE] = Source[cfg.orientation_source.upper()]
    c[CFG.STILLNESS] = 1.0 if cfg.stillness else 0.0
    c[CFG.PCORR] = {'none': 0.0, 'window': cfg.still.window_s,
                    'segment': pk.PCORR_SEGMENT}[cfg.zupt_position_correction]
    c[CFG.MAXACC] = cfg.max_accel_mps2
    c[CFG.QTOL] = QUAT_NORM_TOL
    nm = cfg.noise
    c[CFG.N] = nm.accel_noise_density_mps2_per_sqrt_hz
    c[CFG.BSIG] = nm.bias_sigma_mps2
    c[CFG.BSIG_CAL] = cfg.bias_sigma_calibrated_mps2
    c[CFG.SV0] = nm.velocity_sigma_at_zupt_mps
    c[CFG.SV_INIT] = nm.velocity_sigma_initial_mps
    c[CFG.GTILT] = cfg.gravity_mps2 * nm.tilt_sigma_rad
    c[CFG.KAPPA] = nm.dynamic_error_fraction
    c[CFG.X0:CFG.X0 + 9] = np.asarray(cfg.x0, dtype=np.float64).reshape(9)
    k = np.zeros(ICFG.SIZE, dtype=np.int64)
    k[ICFG.MAXGAP] = int(round(cfg.max_gap_s * 1e9))
    k[ICFG.MAX_INTERVAL] = k[ICFG.MAXGAP]
    if code != MC.EXACT:   # a longer interval would need more than MAX_SUBSTEPS substeps
        k[ICFG.MAX_INTERVAL] = min(k[ICFG.MAXGAP], int(MAX_SUBSTEPS * cfg.max_step_s * 1e9))
    return row, c, k


#: Fields of :class:`PipelineConfig` whose change restarts the estimate (the meaning of the
#: state changes); a change of ``stillness``, ``still`` or ``bias`` also forgets the bias.
RESTART_FIELDS = ('world_frame', 'orientation_source', 'ahrs_gain', 'ahrs_accel_rejection_deg',
                  'ahrs_rejection_timeout_s', 'stillness', 'still', 'bias')
_BIAS_FIELDS = ('world_frame', 'gravity_mps2', 'stillness', 'still', 'bias')


class ImuPipeline:
    """Validated IMU samples -> gravity-free world acceleration -> one integrator per axis.

    Parameters
    ----------
    config
        The validated configuration (:class:`~double_integrator_ros.core.estimation.config.
        PipelineConfig`); None: its defaults.
    """

    def __init__(self, config: PipelineConfig | None = None) -> None:
        self._fs = np.zeros(F.SIZE)
        self._ist = np.zeros(I.SIZE, dtype=np.int64)
        self._counts = np.zeros(COUNT.SIZE, dtype=np.int64)
        self._cfg = PipelineConfig() if config is None else _checked(config)
        self._apply_config()
        self._new_stillness()
        # implicit_lanes' lane rows and scratch for the three axes, reused by every sample
        self._prow = np.zeros(3, dtype=np.int64)
        self._scratch = kernels.work_array(3)
        self._fs[F.Q + 3] = 1.0                      # identity (x, y, z, w)
        self._x_view = self._fs[F.OUT:F.OUT + 9].reshape(3, 3)
        self._aw_view = self._fs[F.AW:F.AW + 3]
        self._vb_view = self._fs[F.VB:F.VB + 3]
        self._q_view = self._fs[F.Q:F.Q + 4]
        self._out_view = self._fs[F.OUT:F.VVAR + 1]
        self.reset(count=False)

    def _apply_config(self) -> None:
        cfg = self._cfg
        self._P, self._c, self._k = _config_arrays(cfg)
        self._att = cfg.attitude_estimator()
        src = cfg.orientation_source
        self._est_always = src == 'estimate'
        self._est_auto = src == 'auto'

    def _new_stillness(self) -> None:
        cfg = self._cfg
        det = new_detector_state(cfg.still, cfg.world_frame, cfg.gravity_mps2)
        bst = new_bias_state(cfg.bias, -gravity_sign(cfg.world_frame) * cfg.gravity_mps2)
        self._aux = np.concatenate([bst, det])    # one array argument of the kernels
        self._bst = self._aux[:B_SIZE]
        self._ist[I.BIAS_STATUS] = 0

    # --- configuration -------------------------------------------------------------
    @property
    def config(self) -> PipelineConfig:
        """The current validated configuration."""
        return self._cfg

    def configure(self, config: PipelineConfig) -> bool:
        """Apply a new configuration; return True if it restarted the estimate.

        Gains, method, max_step, gravity, limits, the covariance model and the initial
        state apply to the next sample with the state kept (the initial state is used at
        the next restart); a change of any of :data:`RESTART_FIELDS` restarts the estimate.
        """
        new = _checked(config)
        old = self._cfg
        restart = any(getattr(new, n) != getattr(old, n) for n in RESTART_FIELDS)
        self._cfg = new
        self._apply_config()
        if any(getattr(new, n) != getattr(old, n) for n in _BIAS_FIELDS):
            self._new_stillness()
        self._fs[F.EXACT + kernels.EXACT.VALID] = 0.0
        if restart:
            self.reset()
        return restart

    def reset(self, *, count: bool = True) -> None:
        """Restart: the next accepted sample starts from the initial state (new time base)."""
        pk.full_reset(self._fs, self._ist, self._aux)
        x0 = np.asarray(self._cfg.x0)
        self._fs[F.X:F.X + 9] = x0.reshape(9)
        self._x_view[:] = x0
        self._aw_view[:] = np.nan
        self._att.reset()
        if count:
            self._counts[COUNT.EXTERNAL] += 1

    def veto_stillness_until(self, stamp_ns: int) -> None:
        """No sample stamped at or before ``stamp_ns`` is taken as still (aiding: moving).

        An aiding source (GNSS speed, odometry velocity) that says the platform moves calls
        this; the detector keeps running, but no zero-velocity update or bias estimate
        comes from those samples (counted as ``still_vetoed``). A later call replaces the
        bound (an earlier one lifts the veto).
        """
        self._ist[I.MOVING_UNTIL] = int(stamp_ns)

    @property
    def still_veto_until(self) -> int:
        """The stamp up to which stillness is vetoed (0: never)."""
        return int(self._ist[I.MOVING_UNTIL])

    # --- processing ----------------------------------------------------------------
    def frame_ok(self, frame_ids: Sequence[str]) -> npt.NDArray[np.bool_]:
        """Per-sample frame check against ``imu_frame`` (all True when it is empty)."""
        want = self._cfg.imu_frame
        if not want:
            return np.ones(len(frame_ids), dtype=np.bool_)
        return np.array([f == want for f in frame_ids], dtype=np.bool_)

    def _estimate(self, stamp_ns: int, ax: float, ay: float, az: float, hasq: bool,
                  frame_ok: bool, wx: float, wy: float, wz: float) -> tuple[float, ...] | None:
        """The AHRS orientation for a sample that is accepted and needs one, else None."""
        ist = self._ist
        st = pk.check(stamp_ns, ax, ay, az, 0.0, 0.0, 0.0, 1.0, hasq, frame_ok, wx, wy, wz,
                      self._c, self._k, ist)
        if st >= 10:
            return None
        if st != SampleStatus.OK or ist[I.INTEG] == 0:   # restart: the AHRS starts afresh
            self._att.reset()
            dt = 0.0
        else:
            dt = (stamp_ns - int(ist[I.LAST])) * 1e-9
        return self._att.update_scalars(dt, wx, wy, wz, ax, ay, az)

    def process(self, stamp_ns: npt.ArrayLike, accel_body: npt.ArrayLike,
                orientation_xyzw: npt.ArrayLike | None = None,
                has_orientation: npt.ArrayLike | None = None,
                frame_ok: npt.ArrayLike | None = None,
                angular_velocity: npt.ArrayLike | None = None) -> PipelineOutput:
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
            ``(N,)`` bool, orientation present (``orientation_covariance[0] != -1`` and a
            non-zero quaternion); default: True where ``orientation_xyzw`` is given.
        frame_ok
            ``(N,)`` bool from :meth:`frame_ok`; default all True.
        angular_velocity
            ``(N, 3)`` angular rate in the sensor frame, rad/s; None: zeros.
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
        if angular_velocity is None:
            gyro = np.zeros((n, 3))
        else:
            gyro = np.ascontiguousarray(angular_velocity, dtype=np.float64)
            if gyro.shape != (n, 3):
                msg = f'angular_velocity must have shape ({n}, 3), got {gyro.shape}'
                raise InputError(msg)
        hasq = _bool_array('has_orientation', has_orientation, n, hq_default)
        fok = _bool_array('frame_ok', frame_ok, n, True)
        out = (np.empty(n, dtype=np.int8), np.empty(n, dtype=np.bool_), np.empty((n, 3)),
               np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 4)), np.empty((n, 5)),
               np.empty(n, dtype=np.bool_))
        args = (self._P, self._c, self._k, self._fs, self._ist, self._counts, self._aux,
                self._prow, self._scratch)
        if self._est_always or (self._est_auto and not hasq.all()):
            # the AHRS runs in Python between the compiled check and step of each sample
            q = quat.copy()
            for k in range(n):
                a, w = acc[k].tolist(), gyro[k].tolist()
                if self._est_always or not hasq[k]:
                    qe = self._estimate(int(stamps[k]), *a, bool(hasq[k]), bool(fok[k]), *w)
                    if qe is not None:
                        q[k] = qe
                qk = q[k].tolist()
                st = pk.sample(int(stamps[k]), *a, *qk, bool(hasq[k]), bool(fok[k]), *w,
                               *args)
                pk.store(k, st, self._fs, self._ist, self._aux, *out)
        else:
            pk.process_batch(stamps, acc, quat, hasq, fok, gyro, *args, *out)
        status, reset, aw, vb, x, qo, f, still = out
        return PipelineOutput(stamp_ns=stamps, status=status, reset=reset,
                              accel_world_mps2=aw, velocity_body_mps=vb, state=x,
                              orientation_xyzw=qo, still=still, bias_mps2=f[:, 2:5],
                              position_variance_m2=f[:, 0], velocity_variance_m2ps2=f[:, 1])

    def process_one(self, stamp_ns: int, ax: float, ay: float, az: float,
                    qx: float = 0.0, qy: float = 0.0, qz: float = 0.0, qw: float = 1.0,
                    has_orientation: bool = False, frame_ok: bool = True,
                    wx: float = 0.0, wy: float = 0.0, wz: float = 0.0) -> int:
        """Process one sample (cheap per call); same numbers as :meth:`process`.

        ``w*`` is the angular rate (rad/s, sensor frame). Returns the :class:`SampleStatus`
        value (an int; test it against :data:`ESTIMATE_STATUSES` etc.); :attr:`restarted`
        tells whether the estimate restarted at this sample. The results are then in
        :attr:`state`, :attr:`accel_world`, :attr:`velocity_body`, :attr:`orientation`,
        :attr:`position_variance` and :attr:`velocity_variance` (overwritten by the next
        call).
        """
        if self._est_always or (self._est_auto and not has_orientation):
            qe = self._estimate(stamp_ns, ax, ay, az, has_orientation, frame_ok, wx, wy, wz)
            if qe is not None:
                qx, qy, qz, qw = qe
        return pk.process_one(stamp_ns, ax, ay, az, qx, qy, qz, qw, has_orientation,
                              frame_ok, wx, wy, wz, self._P, self._c, self._k, self._fs,
                              self._ist, self._counts, self._aux, self._prow,
                              self._scratch)

    # --- results -------------------------------------------------------------------
    @property
    def state(self) -> npt.NDArray[np.float64]:
        """View of the state, (3 world axes, [position m, x2 m/s, x3 m/s^2])."""
        return self._x_view

    @property
    def accel_world(self) -> npt.NDArray[np.float64]:
        """View of the last world acceleration input (m/s^2, bias and gravity removed)."""
        return self._aw_view

    @property
    def velocity_body(self) -> npt.NDArray[np.float64]:
        """View of the last velocity rotated into the body frame (m/s)."""
        return self._vb_view

    @property
    def orientation(self) -> npt.NDArray[np.float64]:
        """View of the last normalised orientation (x, y, z, w): the message's or estimated."""
        return self._q_view

    @property
    def outputs(self) -> npt.NDArray[np.float64]:
        """View of everything the node publishes, 18 values (one ``tolist()`` per message).

        ``[0:9]`` :attr:`state` row-major (per axis: position, x2, x3), ``[9:13]``
        :attr:`orientation`, ``[13:16]`` :attr:`velocity_body`, ``[16]``
        :attr:`position_variance`, ``[17]`` :attr:`velocity_variance`.
        """
        return self._out_view

    @property
    def position_variance(self) -> float:
        """Per-axis position variance of the last sample (m^2, the covariance model)."""
        return float(self._fs[F.PVAR])

    @property
    def velocity_variance(self) -> float:
        """Per-axis velocity variance of the last sample ((m/s)^2, the covariance model)."""
        return float(self._fs[F.VVAR])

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
        """'none' (no sample since the restart), 'world' (message) or 'estimated'."""
        return MODES[int(self._ist[I.MODE])]

    @property
    def last_stamp_ns(self) -> int | None:
        """Stamp of the last accepted sample, None since the last restart."""
        return int(self._ist[I.LAST]) if self._ist[I.HAS_TIME] else None

    @property
    def still(self) -> bool:
        """Whether the last accepted sample was detected still (zero-velocity update)."""
        return bool(self._ist[I.STILL])

    @property
    def bias_estimate(self) -> npt.NDArray[np.float64] | None:
        """The accepted sensor-frame accelerometer bias (m/s^2), None before any."""
        if not self._bst[B_HAVE]:
            return None
        return self._bst[B_BIAS:B_BIAS + 3].copy()

    @property
    def bias_status(self) -> str:
        """The bias estimator's last status (:data:`~.bias.BIAS_STATUS_NAMES`)."""
        return BIAS_STATUS_NAMES[int(self._ist[I.BIAS_STATUS])]

    @property
    def last_bias_refusal(self) -> str | None:
        """The last refused bias estimate: reason, value and bound (None: none refused)."""
        code = int(self._bst[B_REFUSAL])
        if code == 0:
            return None
        return describe_refusal(code, float(self._bst[B_REFUSAL_VALUE]), self._cfg.bias)

    @property
    def integrating(self) -> bool:
        """True once the integrators run (after the first accepted sample)."""
        return bool(self._ist[I.INTEG])

    def counters(self) -> dict[str, int]:
        """Counts since construction: one per :class:`SampleStatus` name, plus events."""
        out = {s.name.lower(): int(self._counts[COUNT.STATUS + s]) for s in SampleStatus}
        c = self._counts
        out.update(gap_restarts=int(c[COUNT.GAP]), time_jump_restarts=int(c[COUNT.JUMP]),
                   nonfinite_restarts=int(c[COUNT.NONFINITE]),
                   external_resets=int(c[COUNT.EXTERNAL]), still=int(c[COUNT.STILL]),
                   zero_velocity_updates=int(c[COUNT.ZUPT]),
                   bias_accepted=int(c[COUNT.BIAS_ACCEPTED]),
                   bias_refused=int(c[COUNT.BIAS_REFUSED]),
                   bias_refused_large=int(c[COUNT.BIAS_REFUSED_LARGE]),
                   bias_refused_noisy=int(c[COUNT.BIAS_REFUSED_NOISY]),
                   still_vetoed=int(c[COUNT.STILL_VETOED]))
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
