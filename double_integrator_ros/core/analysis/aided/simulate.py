"""Simulated frequency sweep of the aided observer (:class:`AidedObserver`, public API only).

One axis is driven per frequency (x, y and z carry three frequencies in one run: the
observer's axes are independent and the sweep gives z the horizontal time constant). The
sine enters by the sweep's ``path``:

* ``accel``: ``a = A sin(w t)`` (m/s^2), references fixed at 0;
* ``reference``: ``p = A sin(w t)`` (m), ``v = A w cos(w t)``, ``a = 0``;
* ``sum``: the consistent reference, the reference rows as above and ``a = -A w^2 sin``.

Reference rows (position and/or velocity, as the regime says) are fused at every IMU step
at the step's stamp (the held innovation is always fresh); the gate is off
(``gate_sigma`` 1e6) and the bias clamp out of reach (100 m/s^2; 0 without the bias
state). The steady part of x1 and x2 is fitted (:func:`~..sweep.fit.fit_sine`, ``steady``)
after ``settle_decays`` times the slowest decaying time constant of the closed form, and
compared with it (:meth:`.closed_form.AidedModel.sine_transfer`). The linear closed form is
also given for ``alpha < 1``, as the reference its describing function departs from.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ...aiding.config import AidingConfig
from ...aiding.gains import channel_gains
from ...aiding.measurements import Kind, SourceId
from ...aiding.observer import OUT, AidedObserver
from ...errors import ConfigError
from ...params import IntegratorParams
from ..sweep.fit import check_harmonics, fit_sine
from ..sweep.grid import parse_freq_grid
from ..sweep.result import wrap_deg
from .closed_form import OUTPUTS, PATHS, AidedModel, aided_model, bode, check_regime

FloatArray = npt.NDArray[np.float64]

#: Keys of :meth:`AidedSweepResult.to_rows` (the columns of the aided sweep CSV), in order.
AIDED_CSV_COLUMNS: tuple[str, ...] = (
    'regime', 'path', 'alpha', 'amplitude', 'input_unit', 'time_constant_s',
    'bias_time_constant_s', 'bias_state', 'tau3_s', 'freq_hz', 'signal', 'gain_db',
    'phase_deg', 'gain_rel_db', 'phase_rel_deg', 'closed_gain_db', 'closed_phase_deg',
    'closed_gain_rel_db', 'closed_phase_rel_deg', 'dev_gain_db', 'dev_phase_deg', 'thd',
    'r2', 'n_fit', 'dt_s', 'settle_s', 'sigma')
#: The input unit of each path's sine.
INPUT_UNIT = {'accel': 'm/s^2', 'reference': 'm', 'sum': 'm'}
_T0_NS = 1_000_000_000      # the observer treats a stamp of 0 as "no row yet"


@dataclass(frozen=True)
class AidedSweepOptions:
    """Settings of a simulated sweep of the aided observer.

    Attributes
    ----------
    dt_s
        IMU step (and reference row interval), s.
    settle_decays
        Discarded transient, in units of the slowest decaying time constant (the closed
        form's; with Tb = 30 s that is ~30 s); ``settle_s`` overrides it.
    settle_s
        Discarded transient, s (None: ``settle_decays`` of the slowest time constant).
    min_periods, min_fit_s
        The fitted steady part spans at least this many periods of the lowest frequency of
        a run and at least this long, s.
    sigma
        Sigma of the reference rows (m, m/s): the scale of the power law for ``alpha < 1``
        (the innovation is ``sigma |e/sigma|^alpha``); no effect when linear.
    harmonics
        Harmonics fitted (THD), as :func:`~..sweep.fit.fit_sine`.
    """

    dt_s: float = 0.005
    settle_decays: float = 10.0
    settle_s: float | None = None
    min_periods: float = 2.0
    min_fit_s: float = 10.0
    sigma: float = 1.0
    harmonics: int = 5

    def __post_init__(self) -> None:
        """Range checks (ConfigError naming the field)."""
        for name, lo in (('dt_s', 1e-5), ('settle_decays', 0.0), ('min_periods', 1.0),
                         ('min_fit_s', 0.0), ('sigma', 1e-9)):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= lo):
                msg = f'{name} must be a finite number >= {lo:g}, got {v!r}'
                raise ConfigError(msg)
        if self.dt_s > 0.1:
            msg = f'dt_s must be <= 0.1 s, got {self.dt_s!r}'
            raise ConfigError(msg)
        if self.settle_s is not None and not (math.isfinite(self.settle_s)
                                              and self.settle_s >= 0.0):
            msg = f'settle_s must be None or finite and >= 0 s, got {self.settle_s!r}'
            raise ConfigError(msg)
        check_harmonics(self.harmonics)


def sweep_config(time_constant_s: float, bias_time_constant_s: float | None = None,
                 alpha: float = 1.0, *, bias_state: bool = True) -> AidingConfig:
    """The observer's configuration for a sweep: one time constant on every axis, no gate.

    ``bias_time_constant_s=None``: Tb = T. Without the bias state the bias is clamped to 0.
    """
    tb = time_constant_s if bias_time_constant_s is None else bias_time_constant_s
    return AidingConfig(time_constant_h_s=time_constant_s, time_constant_v_s=time_constant_s,
                        bias_time_constant_s=tb, alpha=alpha, gate_sigma=1e6,
                        max_bias_mps2=100.0 if bias_state else 0.0)


def sine_inputs(path: str, freq_hz: npt.ArrayLike, amplitude: float, t_s: FloatArray
                ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(a, p, v)`` of shape ``(N, 3)`` for the axes' frequencies (< 3: the rest at 0)."""
    f = np.zeros(3)
    fa = np.atleast_1d(np.asarray(freq_hz, dtype=np.float64))
    f[:fa.size] = fa
    w = 2.0 * np.pi * f[None, :]
    sn, cs = np.sin(w * t_s[:, None]), np.cos(w * t_s[:, None])
    used = (np.arange(3) < fa.size)[None, :]
    zero = np.zeros((t_s.size, 3))
    if path == 'accel':
        return amplitude * sn * used, zero, zero
    p, v = amplitude * sn * used, amplitude * w * cs * used
    a = -amplitude * w * w * sn * used if path == 'sum' else zero
    return a, p, v


def simulate_records(config: AidingConfig, params: IntegratorParams, regime: str, path: str,
                     freq_hz: npt.ArrayLike, amplitude: float, dt_s: float, n_samples: int,
                     sigma: float = 1.0) -> tuple[FloatArray, FloatArray]:
    """Run the observer on up to three sines (one per axis); ``(t (N,), y (3, N, 2))``.

    ``y[axis, k] = (x1, x2)`` after IMU step k and its reference rows, at ``t = k dt``.
    """
    check_regime(regime)
    dt_ns = int(round(dt_s * 1e9))
    t = np.arange(n_samples) * (dt_ns * 1e-9)
    a, p, v = sine_inputs(path, freq_hz, amplitude, t)
    ob = AidedObserver(config, params)
    sg = (sigma, sigma, sigma)
    fuse_p = regime in ('pv', 'p')
    fuse_v = regime in ('pv', 'v')
    out = ob.outputs
    y = np.empty((n_samples, 6))
    ip, iv = OUT.P, OUT.V
    for k in range(n_samples):
        st = _T0_NS + k * dt_ns
        ob.step(st, a[k, 0], a[k, 1], a[k, 2])
        if fuse_p:
            ob.fuse_row(st, SourceId.GNSS, Kind.POSITION, p[k], sg)
        if fuse_v:
            ob.fuse_row(st, SourceId.GNSS_VELOCITY, Kind.VELOCITY, v[k], sg)
        y[k, :3] = out[ip:ip + 3]
        y[k, 3:] = out[iv:iv + 3]
    rec = np.stack([y[:, :3].T, y[:, 3:].T], axis=-1)     # (3, N, 2)
    return t, rec


def ideal_response(path: str, freq_hz: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Gain (dB) and phase (deg) of the true motion per unit of ``path``'s input, (F, 2).

    ``accel``: position ``-1/w^2``, velocity ``1/(j w)`` per unit of acceleration; the
    others: position 1, velocity ``j w`` per unit of the reference position.
    """
    f = np.atleast_1d(np.asarray(freq_hz, dtype=np.float64))
    lw = 20.0 * np.log10(2.0 * np.pi * f)
    if path == 'accel':
        return np.c_[-2.0 * lw, -lw], np.tile([-180.0, -90.0], (f.size, 1))
    return np.c_[0.0 * lw, lw], np.tile([0.0, 90.0], (f.size, 1))


@dataclass(frozen=True)
class AidedSweepResult:
    """A simulated sweep of one regime and path; arrays ``(F, 2)`` over (freq, x1/x2).

    ``gain_db``/``phase_deg``: output per unit of the path's input sine (``input_unit``);
    ``*_rel_*``: per unit of the true motion (x1 per true position, x2 per true velocity;
    the accel path's is the complementary high-pass ``s^2 H_a``); ``closed_*``: the linear
    closed form; ``dev_*``: simulated minus closed form.
    """

    regime: str
    path: str
    alpha: float
    amplitude: float
    time_constant_s: float
    bias_time_constant_s: float
    bias_state: bool
    tau3_s: float
    dt_s: float
    sigma: float
    freq_hz: FloatArray
    settle_s: FloatArray          #: (F,) the discarded transient per frequency, s
    gain_db: FloatArray
    phase_deg: FloatArray
    closed_gain_db: FloatArray
    closed_phase_deg: FloatArray
    thd: FloatArray
    r2: FloatArray
    n_fit: npt.NDArray[np.int64]  #: (F,) samples fitted

    @property
    def input_unit(self) -> str:
        """Unit of the input sine's amplitude."""
        return INPUT_UNIT[self.path]

    def _ideal(self) -> tuple[FloatArray, FloatArray]:
        return ideal_response(self.path, self.freq_hz)

    def model(self) -> AidedModel:
        """The closed form this sweep is compared with."""
        return AidedModel(regime=self.regime, time_constant_s=self.time_constant_s,
                          bias_time_constant_s=self.bias_time_constant_s,
                          tau3_s=self.tau3_s,
                          gains=channel_gains(self.time_constant_s, self.bias_time_constant_s),
                          bias_state=self.bias_state)

    @property
    def gain_rel_db(self) -> FloatArray:
        """Gain per unit of the true motion, dB."""
        return self.gain_db - self._ideal()[0]

    @property
    def phase_rel_deg(self) -> FloatArray:
        """Phase against the true motion, deg in (-180, 180]."""
        return wrap_deg(self.phase_deg - self._ideal()[1])

    @property
    def closed_gain_rel_db(self) -> FloatArray:
        """The closed form's gain per unit of the true motion, dB."""
        return self.closed_gain_db - self._ideal()[0]

    @property
    def closed_phase_rel_deg(self) -> FloatArray:
        """The closed form's phase against the true motion, deg."""
        return wrap_deg(self.closed_phase_deg - self._ideal()[1])

    @property
    def dev_gain_db(self) -> FloatArray:
        """Simulated minus closed-form gain, dB."""
        return self.gain_db - self.closed_gain_db

    @property
    def dev_phase_deg(self) -> FloatArray:
        """Simulated minus closed-form phase, deg in (-180, 180]."""
        return wrap_deg(self.phase_deg - self.closed_phase_deg)

    def to_rows(self) -> list[dict[str, Any]]:
        """One dict per (frequency, signal) with the keys :data:`AIDED_CSV_COLUMNS`."""
        cols = {'gain_db': self.gain_db, 'phase_deg': self.phase_deg,
                'gain_rel_db': self.gain_rel_db, 'phase_rel_deg': self.phase_rel_deg,
                'closed_gain_db': self.closed_gain_db,
                'closed_phase_deg': self.closed_phase_deg,
                'closed_gain_rel_db': self.closed_gain_rel_db,
                'closed_phase_rel_deg': self.closed_phase_rel_deg,
                'dev_gain_db': self.dev_gain_db, 'dev_phase_deg': self.dev_phase_deg,
                'thd': self.thd, 'r2': self.r2}
        rows = []
        for i, f in enumerate(self.freq_hz):
            for j, sig in enumerate(OUTPUTS):
                row: dict[str, Any] = {
                    'regime': self.regime, 'path': self.path, 'alpha': self.alpha,
                    'amplitude': self.amplitude, 'input_unit': self.input_unit,
                    'time_constant_s': self.time_constant_s,
                    'bias_time_constant_s': self.bias_time_constant_s,
                    'bias_state': self.bias_state, 'tau3_s': self.tau3_s,
                    'freq_hz': float(f), 'signal': sig}
                row.update({k: float(v[i, j]) for k, v in cols.items()})
                row.update({'n_fit': int(self.n_fit[i]), 'dt_s': self.dt_s,
                            'settle_s': float(self.settle_s[i]), 'sigma': self.sigma})
                rows.append(row)
        return rows


def sweep_aided(regime: str = 'pv', path: str = 'accel',
                freq_hz: str | npt.ArrayLike = '0.01,0.1,1', amplitude: float = 1.0, *,
                time_constant_s: float = 2.5, bias_time_constant_s: float | None = 30.0,
                alpha: float = 1.0, params: IntegratorParams | None = None,
                bias_state: bool = True, options: AidedSweepOptions | None = None,
                progress: Callable[[int], Any] | None = None) -> AidedSweepResult:
    """Simulate and fit a sweep of the aided observer; compare with the closed form.

    Parameters
    ----------
    regime, path
        ``pv``/``p``/``v`` (the references fused) and ``accel``/``reference``/``sum``
        (where the sine enters; module docstring).
    freq_hz
        Frequencies (Hz, > 0) or a grid spec (:func:`~..sweep.grid.parse_freq_grid`).
    amplitude
        The input sine's amplitude (m/s^2 for ``accel``, m otherwise), > 0.
    time_constant_s, bias_time_constant_s, alpha, params, bias_state
        The observer (:func:`sweep_config`; ``params``: epsilon and k3, default
        ``IntegratorParams()``).
    options
        :class:`AidedSweepOptions`.
    progress
        Called with the number of frequencies done after each run of (up to) three.
    """
    check_regime(regime)
    if path not in PATHS:
        msg = f'path must be one of {", ".join(PATHS)}, got {path!r}'
        raise ConfigError(msg)
    amp = float(amplitude)
    if not (math.isfinite(amp) and amp > 0.0):
        msg = f'amplitude must be finite and > 0, got {amplitude!r}'
        raise ConfigError(msg)
    opt = options or AidedSweepOptions()
    prm = IntegratorParams() if params is None else params
    freqs = np.sort(parse_freq_grid(freq_hz))
    nyq = 0.5 / opt.dt_s
    if np.any(freqs >= 0.2 * nyq):
        msg = (f'frequency {float(freqs[-1])!r} Hz is too close to the Nyquist frequency '
               f'{nyq!r} Hz of dt_s={opt.dt_s!r} (keep f < 0.2 f_Nyquist)')
        raise ConfigError(msg)
    cfg = sweep_config(time_constant_s, bias_time_constant_s, alpha, bias_state=bias_state)
    model = aided_model(regime, time_constant_s, bias_time_constant_s, prm,
                        bias_state=bias_state)
    settle = (opt.settle_decays * model.slowest_decay_s() if opt.settle_s is None
              else float(opt.settle_s))
    nf = freqs.size
    gain = np.empty((nf, 2))
    phase = np.empty((nf, 2))
    thd = np.empty((nf, 2))
    r2 = np.empty((nf, 2))
    n_fit = np.empty(nf, dtype=np.int64)
    for c0 in range(0, nf, 3):
        fs = freqs[c0:c0 + 3]
        fit_s = max(opt.min_fit_s, opt.min_periods / float(fs[0]))
        n = int(math.ceil((settle + fit_s) / opt.dt_s)) + 1
        t, y = simulate_records(cfg, prm, regime, path, fs, amp, opt.dt_s, n, opt.sigma)
        fit = fit_sine(t, y[:fs.size], fs, amp, estimator='steady', harmonics=opt.harmonics,
                       settle_s=settle, signal_axis=True)
        sl = slice(c0, c0 + fs.size)
        gain[sl], phase[sl], thd[sl], r2[sl] = fit.gain_db, fit.phase_deg, fit.thd, fit.r2
        n_fit[sl] = fit.n_fit[:, 0]
        if progress is not None:
            progress(int(fs.size))
    cg, cp = closed_sine_response(model, path, freqs)
    return AidedSweepResult(
        regime=regime, path=path, alpha=float(alpha), amplitude=amp,
        time_constant_s=model.time_constant_s,
        bias_time_constant_s=model.bias_time_constant_s, bias_state=bool(bias_state),
        tau3_s=model.tau3_s, dt_s=opt.dt_s, sigma=opt.sigma, freq_hz=freqs,
        settle_s=np.full(nf, settle), gain_db=gain, phase_deg=phase, closed_gain_db=cg,
        closed_phase_deg=cp, thd=thd, r2=r2, n_fit=n_fit)


def closed_sine_response(model: AidedModel, path: str, freq_hz: npt.ArrayLike
                         ) -> tuple[FloatArray, FloatArray]:
    """Gain (dB) and phase (deg) of x1, x2 per unit of ``path``'s input sine, ``(F, 2)``."""
    g = np.empty(np.shape(freq_hz) + (2,))
    p = np.empty_like(g)
    for j, sig in enumerate(OUTPUTS):
        r = bode(model.sine_transfer(path, sig), freq_hz)
        g[..., j], p[..., j] = r.gain_db, r.phase_deg
    return g, p
