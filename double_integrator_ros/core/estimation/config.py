"""What the IMU pipeline needs to run, validated in the core (ROS-free).

:class:`PipelineConfig` is the pipeline's own configuration: the integrator parameters and
discretisation, the frame and gravity conventions, the per-sample checks and the initial
state. The parameter table of ``integrator_node``
(:mod:`double_integrator_ros.settings`) builds one from the node's parameters; the core
never sees the table, ROS names or node-only settings (output frames, queue depths, logs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError
from ..frames import WORLD_FRAMES
from ..integrator import DEFAULT_MAX_STEP_S
from ..params import IntegratorParams, check_max_step, check_method
from .attitude import AttitudeEstimator
from .bias import BiasParams
from .noise_model import NoiseModelParams
from .stillness import StillnessParams

#: Where the orientation comes from (``orientation_source``): the message only (a message
#: without one is refused), always the AHRS estimate, or the message's when present and the
#: estimate otherwise.
ORIENTATION_SOURCES: tuple[str, ...] = ('message', 'estimate', 'auto')

#: The position correction at a still onset (``zupt_position_correction``).
ZUPT_CORRECTIONS: tuple[str, ...] = ('window', 'segment', 'none')

Vector3 = tuple[float, float, float]


@dataclass(frozen=True)
class PipelineConfig:
    """A validated configuration of :class:`~core.estimation.pipeline.ImuPipeline`.

    Attributes
    ----------
    params
        Gains and exponent of eqs. 1, 3 (eq. 4 checked by :class:`IntegratorParams`).
    method
        Discretisation, one of :data:`~double_integrator_ros.core.params.METHODS`.
    max_step_s
        Longest integration substep in s.
    world_frame
        ``'enu'`` or ``'ned'`` (REP-103): axes of the orientation reference and outputs.
    gravity_mps2
        Magnitude of gravity removed from the world-frame specific force, m/s^2.
    orientation_source
        One of :data:`ORIENTATION_SOURCES`: ``'message'`` (a message without orientation is
        refused), ``'estimate'`` (imufusion AHRS on gyro + accelerometer, the message's
        orientation ignored) or ``'auto'`` (the message's when present, else estimated).
    ahrs_gain, ahrs_accel_rejection_deg, ahrs_rejection_timeout_s
        The AHRS settings (:class:`~.attitude.AttitudeEstimator`).
    stillness
        Run the stillness detector: zero-velocity updates and the sensor-frame bias.
    still, bias
        The detector's window and thresholds (:class:`~.stillness.StillnessParams`; its
        gravity is replaced by ``gravity_mps2``) and the bias estimator's bounds
        (:class:`~.bias.BiasParams`).
    zupt_position_correction
        At the onset of a still period, correct the position by -v_end T / 2 (what a Kalman
        zero-velocity update does through the position-velocity covariance), one of
        :data:`ZUPT_CORRECTIONS`: T = the detector window (``'window'``), the time since
        the last still sample (``'segment'``), or no correction (``'none'``).
    noise, bias_sigma_calibrated_mps2
        The covariance model (:class:`~.noise_model.NoiseModelParams`, its ``bias_sigma``
        before any accepted bias estimate) and the bias sigma after one (m/s^2).
    imu_frame
        Expected ``header.frame_id`` of the samples; ``''`` accepts any.
    max_gap_s
        A stamp gap (or backward jump) longer than this restarts the estimate, s.
    max_accel_mps2
        Samples whose specific-force magnitude exceeds this are rejected, m/s^2.
    x0
        Initial state per world axis (x, y, z), each ``(x1 m, x2 m/s, x3 m/s^2)``.

    Raises
    ------
    ConfigError
        From the constructor: an invalid combination (``exact`` with alpha3 != 1, forward
        Euler with an unstable ``max_step``) or a value out of its domain.
    """

    params: IntegratorParams = IntegratorParams()
    method: str = 'implicit'
    max_step_s: float = DEFAULT_MAX_STEP_S
    world_frame: str = 'enu'
    gravity_mps2: float = 9.80665
    orientation_source: str = 'auto'
    ahrs_gain: float = 0.5
    ahrs_accel_rejection_deg: float = 10.0
    ahrs_rejection_timeout_s: float = 5.0
    stillness: bool = False
    still: StillnessParams = StillnessParams()
    bias: BiasParams = BiasParams()
    zupt_position_correction: str = 'window'
    noise: NoiseModelParams = NoiseModelParams()
    bias_sigma_calibrated_mps2: float = 0.01
    imu_frame: str = ''
    max_gap_s: float = 0.5
    max_accel_mps2: float = 200.0
    x0: tuple[Vector3, Vector3, Vector3] = ((0.0, 0.0, 0.0),) * 3

    def uses_message_orientation(self, has_orientation: Any) -> Any:
        """Whether a sample's own orientation is used (a bool, or a bool array per sample).

        The message's when it carries one (``has_orientation``: msgcodec.has_orientation)
        and the source is not ``'estimate'``; the pipeline's kernel applies the same rule
        (``pipeline_kernels.uses_message``).
        """
        return has_orientation & (self.orientation_source != 'estimate')

    def __post_init__(self) -> None:
        """Check the combinations and domains; the constructor raises ConfigError."""
        if not isinstance(self.params, IntegratorParams):
            msg = f'params must be an IntegratorParams, got {self.params!r}'
            raise ConfigError(msg)
        check_method(self.method, self.params)
        object.__setattr__(self, 'max_step_s', check_max_step(self.max_step_s))
        if self.method == 'euler':
            limit = self.params.euler_stability_limit_s()
            if not self.max_step_s < limit:
                msg = (f"method 'euler' is unstable for max_step >= 2 epsilon^4 / k3 = "
                       f'{limit:.6g} s, got max_step={self.max_step_s!r} '
                       f'(epsilon={self.params.epsilon!r}, k3={self.params.k3!r})')
                raise ConfigError(msg)
        if self.world_frame not in WORLD_FRAMES:
            msg = (f'world_frame must be one of {", ".join(WORLD_FRAMES)}, '
                   f'got {self.world_frame!r}')
            raise ConfigError(msg)
        if self.orientation_source not in ORIENTATION_SOURCES:
            msg = (f'orientation_source must be one of {", ".join(ORIENTATION_SOURCES)}, '
                   f'got {self.orientation_source!r}')
            raise ConfigError(msg)
        for name, cls in (('still', StillnessParams), ('bias', BiasParams),
                          ('noise', NoiseModelParams)):
            if not isinstance(getattr(self, name), cls):
                msg = f'{name} must be a {cls.__name__}, got {getattr(self, name)!r}'
                raise ConfigError(msg)
        if not isinstance(self.stillness, bool):
            msg = f'stillness must be a bool, got {self.stillness!r}'
            raise ConfigError(msg)
        if self.zupt_position_correction not in ZUPT_CORRECTIONS:
            msg = (f'zupt_position_correction must be one of {", ".join(ZUPT_CORRECTIONS)}, '
                   f'got {self.zupt_position_correction!r}')
            raise ConfigError(msg)
        # the building blocks' own range checks (one source of the ranges)
        self.attitude_estimator()
        NoiseModelParams(bias_sigma_mps2=self.bias_sigma_calibrated_mps2)
        object.__setattr__(self, 'bias_sigma_calibrated_mps2',
                           float(self.bias_sigma_calibrated_mps2))
        for name in ('gravity_mps2', 'max_gap_s', 'max_accel_mps2'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value > 0.0):
                msg = f'{name} must be a finite number > 0, got {value!r}'
                raise ConfigError(msg)
        if not isinstance(self.imu_frame, str):
            msg = f'imu_frame must be a string, got {self.imu_frame!r}'
            raise ConfigError(msg)
        msg = f'x0 must be 3 finite (x1, x2, x3) rows, one per world axis, got {self.x0!r}'
        try:
            rows = tuple(tuple(float(v) for v in row) for row in self.x0)
        except (TypeError, ValueError) as err:
            raise ConfigError(msg) from err
        if len(rows) != 3 or any(len(r) != 3 for r in rows) or not all(
                math.isfinite(v) for r in rows for v in r):
            raise ConfigError(msg)
        object.__setattr__(self, 'x0', rows)

    def attitude_estimator(self) -> AttitudeEstimator:
        """A new AHRS with this configuration's frame and settings (ConfigError if invalid)."""
        return AttitudeEstimator(self.world_frame, gain=self.ahrs_gain,
                                 acceleration_rejection_deg=self.ahrs_accel_rejection_deg,
                                 rejection_timeout_s=self.ahrs_rejection_timeout_s)
