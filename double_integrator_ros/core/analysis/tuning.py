"""Choose epsilon and alpha3 from the frequency analysis (the paper's claim, made a tool).

Given the band the user must track ``[f_lo, f_hi]`` (Hz) and the frequency of the noise to
reject ``f_noise`` (Hz), the sample rate and the range of input amplitudes, every candidate
``(alpha3, R = 1/eps)`` of a grid (gains ``k`` fixed) is evaluated:

* **in-band error**: gain (dB) and phase (deg) of x2 relative to the ideal ``1/s`` and of x1
  relative to ``1/s^2`` at ``n_band`` log-spaced frequencies of the band and at every
  amplitude of the range; the worst case over frequency, amplitude and the two signals;
* **noise rejection**: ``-gain_rel`` of x2 at ``f_noise`` (how much more than the ideal 1/s
  the integrator attenuates the noise; the same extra attenuation applies to x1 vs 1/s^2
  in the linear case, and it equals the attenuation of x3), at the noise amplitude.

Linear candidates (``alpha3 = 1``) use the exact discrete-time response of the
discretisation at the sample rate (:func:`analytic.discrete_response`, no simulation);
nonlinear candidates are simulated in one batched :func:`sweep.run_sweep` (``steady``
estimator).  A nonlinear integrator is amplitude dependent (its normalised response is a
function of ``w A^(1 - alpha3)``), so the amplitude range matters; its response to signal
plus noise is not the sum of the single-sine responses (describing-function caveat).

The chosen candidate is the feasible one (worst in-band gain error <= ``gain_tol_db`` and
phase error <= ``phase_tol_deg``) with the largest noise rejection.  When none is
feasible, the least infeasible one is returned with ``feasible = False`` and the reason.

The integrators are band-pass, not integrators, at low frequency: the k1, k2 terms pull x1
and x2 to zero mean, and below the slow pole pair (``wn ~ sqrt(k1 eps / k3)`` rad/s in the
linear case) x1 and x2 do not follow 1/s^2 and 1/s.  ``lowest_tracked_hz`` reports that
limit for the chosen parameters.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..integrator import DEFAULT_MAX_STEP_S
from ..params import METHODS, IntegratorParams, finite_float
from . import analytic
from .sweep import run_sweep, wrap_deg

FloatArray = npt.NDArray[np.float64]

DEFAULT_R_GRID: tuple[float, ...] = (1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)
DEFAULT_ALPHA3_GRID: tuple[float, ...] = (0.3, 0.5, 0.7, 1.0)


def _pos(name: str, v: object) -> float:
    x = finite_float(name, v)
    if not x > 0.0:
        msg = f'{name} must be finite and > 0, got {name}={v!r}'
        raise ConfigError(msg)
    return x


@dataclass(frozen=True)
class TuneSpec:
    """What the user needs: the band, the noise, the sampling and the tolerances.

    Frequencies in Hz, amplitudes in the input unit (e.g. m/s^2), tolerances in dB and deg;
    ``max_step_s`` is the integrator's substep bound (s), as configured on the node.
    ``noise_amplitude`` defaults to ``amp_min`` (a small noise sees the nonlinear
    integrator's widest band: the conservative case).
    """

    f_lo_hz: float
    f_hi_hz: float
    f_noise_hz: float
    sample_rate_hz: float = 1000.0
    amp_min: float = 1.0
    amp_max: float = 1.0
    noise_amplitude: float | None = None
    gain_tol_db: float = 1.0
    phase_tol_deg: float = 10.0
    k: tuple[float, float, float] = (0.1, 0.1, 1.0)
    method: str = 'implicit'
    max_step_s: float = DEFAULT_MAX_STEP_S
    r_grid: tuple[float, ...] = DEFAULT_R_GRID
    alpha3_grid: tuple[float, ...] = DEFAULT_ALPHA3_GRID
    n_band: int = 6
    record_s: float | None = None
    settle_periods: float = field(default=5.0, repr=False)

    def __post_init__(self) -> None:
        for name in ('f_lo_hz', 'f_hi_hz', 'f_noise_hz', 'sample_rate_hz', 'amp_min',
                     'amp_max', 'gain_tol_db', 'phase_tol_deg', 'max_step_s'):
            object.__setattr__(self, name, _pos(name, getattr(self, name)))
        if self.noise_amplitude is not None:
            object.__setattr__(self, 'noise_amplitude',
                               _pos('noise_amplitude', self.noise_amplitude))
        if not self.f_lo_hz < self.f_hi_hz:
            msg = (f'the band must have f_lo_hz < f_hi_hz, got f_lo_hz={self.f_lo_hz!r}, '
                   f'f_hi_hz={self.f_hi_hz!r}')
            raise ConfigError(msg)
        if not self.f_noise_hz > self.f_hi_hz:
            msg = (f'f_noise_hz must lie above the band (a low-pass design cannot reject '
                   f'noise inside or below it), got f_noise_hz={self.f_noise_hz!r} <= '
                   f'f_hi_hz={self.f_hi_hz!r}')
            raise ConfigError(msg)
        nyq = 0.5 * self.sample_rate_hz
        if not self.f_noise_hz < nyq:
            msg = (f'f_noise_hz={self.f_noise_hz!r} is at or above the Nyquist frequency '
                   f'{nyq!r} Hz of sample_rate_hz={self.sample_rate_hz!r}: sampled, it '
                   f'appears at its alias; give the aliased frequency or a higher rate')
            raise ConfigError(msg)
        if not self.amp_min <= self.amp_max:
            msg = (f'amp_min must be <= amp_max, got amp_min={self.amp_min!r}, '
                   f'amp_max={self.amp_max!r}')
            raise ConfigError(msg)
        if len(self.k) != 3:
            msg = f'k must have 3 entries (k1, k2, k3), got {self.k!r}'
            raise ConfigError(msg)
        object.__setattr__(self, 'k', tuple(_pos(f'k{i + 1}', v)
                                            for i, v in enumerate(self.k)))
        if self.method not in METHODS:
            msg = f'method must be one of {", ".join(METHODS)}, got {self.method!r}'
            raise ConfigError(msg)
        rg = tuple(_pos('R', r) for r in self.r_grid)
        ag = tuple(_pos('alpha3', a) for a in self.alpha3_grid)
        if not rg or not ag:
            msg = f'r_grid and alpha3_grid must not be empty, got {self.r_grid!r}, ' \
                  f'{self.alpha3_grid!r}'
            raise ConfigError(msg)
        object.__setattr__(self, 'r_grid', rg)
        object.__setattr__(self, 'alpha3_grid', ag)
        if isinstance(self.n_band, bool) or int(self.n_band) != self.n_band \
                or self.n_band < 2:
            msg = f'n_band must be an integer >= 2, got {self.n_band!r}'
            raise ConfigError(msg)
        if self.record_s is not None:
            object.__setattr__(self, 'record_s', _pos('record_s', self.record_s))

    @property
    def dt_s(self) -> float:
        """Sample period in s."""
        return 1.0 / self.sample_rate_hz

    @property
    def band_hz(self) -> FloatArray:
        """The ``n_band`` log-spaced evaluation frequencies of the band (Hz)."""
        return np.geomspace(self.f_lo_hz, self.f_hi_hz, int(self.n_band))

    @property
    def amplitudes(self) -> FloatArray:
        """The amplitudes evaluated: ``amp_min`` and ``amp_max`` (one if equal)."""
        return np.unique(np.array([self.amp_min, self.amp_max]))

    @property
    def noise_amp(self) -> float:
        """Noise amplitude used for nonlinear candidates."""
        return self.amp_min if self.noise_amplitude is None else float(self.noise_amplitude)


@dataclass(frozen=True)
class Candidate:
    """Predicted performance of one parameter set (dB, deg; NaN when not evaluated)."""

    alpha3: float
    R: float  # noqa: N815
    valid: bool
    reason: str
    gain_err_db: float = math.nan
    phase_err_deg: float = math.nan
    worst_at_hz: float = math.nan
    noise_rejection_db: float = math.nan
    x2_noise_gain_db: float = math.nan
    x1_noise_rejection_db: float = math.nan

    def feasible(self, spec: TuneSpec) -> bool:
        """Whether the in-band errors meet the spec's tolerances."""
        return (self.valid and self.gain_err_db <= spec.gain_tol_db
                and self.phase_err_deg <= spec.phase_tol_deg)

    def violation(self, spec: TuneSpec) -> float:
        """Worst error as a multiple of its tolerance (<= 1 when feasible)."""
        if not self.valid:
            return math.inf
        return max(self.gain_err_db / spec.gain_tol_db, self.phase_err_deg / spec.phase_tol_deg)


@dataclass(frozen=True)
class TuneResult:
    """Outcome of :func:`tune`: the choice, its predicted numbers and every candidate."""

    spec: TuneSpec
    params: IntegratorParams
    chosen: Candidate
    feasible: bool
    candidates: tuple[Candidate, ...]
    lowest_tracked_hz: float
    slow_mode_hz: float
    notes: tuple[str, ...]

    def summary_lines(self) -> list[str]:
        """The result as ``tune`` prints it: the choice, its predicted errors, the notes."""
        spec, c, p = self.spec, self.chosen, self.params
        lines = [
            f"{'feasible' if self.feasible else 'NOT feasible'}: alpha3 = {p.alpha3:g}, "
            f'R = {p.R:g} (epsilon = {p.epsilon:.6g}), k = ({p.k1:g}, {p.k2:g}, {p.k3:g})',
            f'  in band {spec.f_lo_hz:g}-{spec.f_hi_hz:g} Hz: max |gain error| '
            f'{c.gain_err_db:.3g} dB (tol {spec.gain_tol_db:g}), max |phase error| '
            f'{c.phase_err_deg:.3g} deg (tol {spec.phase_tol_deg:g}), worst at '
            f'{c.worst_at_hz:.4g} Hz (x2 vs 1/s, x1 vs 1/s^2)',
            f'  noise {spec.f_noise_hz:g} Hz: x2 attenuated {c.noise_rejection_db:.3g} dB more '
            f'than 1/s (x2 gain {c.x2_noise_gain_db:.3g} dB), x1 '
            f'{c.x1_noise_rejection_db:.3g} dB more than 1/s^2']
        return lines + [f'  note: {n}' for n in self.notes]


def _candidate_params(spec: TuneSpec) -> tuple[list[IntegratorParams], list[Candidate]]:
    ok: list[IntegratorParams] = []
    bad: list[Candidate] = []
    k1, k2, k3 = spec.k
    for a3 in spec.alpha3_grid:
        for r in spec.r_grid:
            try:
                p = IntegratorParams.from_R(r, k1=k1, k2=k2, k3=k3, alpha3=a3)
            except ConfigError as err:
                bad.append(Candidate(a3, r, False, str(err)))
                continue
            if spec.method == 'exact' and not p.is_linear:
                bad.append(Candidate(a3, r, False, "method 'exact' is linear only"))
                continue
            ok.append(p)
    return ok, bad


def _metrics(spec: TuneSpec, p: IntegratorParams, rel_band: FloatArray,
             rel_noise: FloatArray, freqs: FloatArray) -> Candidate:
    """rel_band: (A, Fb, 3) complex-like relative responses as (gain_db, phase_deg) pairs."""
    g_band, p_band = rel_band[..., 0], rel_band[..., 1]     # (A, Fb, 3)
    sig = (0, 1)                                            # x1, x2
    ge = np.abs(g_band[..., sig])
    pe = np.abs(wrap_deg(p_band[..., sig]))
    if not (np.all(np.isfinite(ge)) and np.all(np.isfinite(pe))):
        return Candidate(p.alpha3, p.R, False, 'response not finite (unstable or unfitted)')
    score = np.maximum(ge / spec.gain_tol_db, pe / spec.phase_tol_deg)
    ia, jf, _ = np.unravel_index(int(np.argmax(score)), score.shape)
    g_n, _ = rel_noise[..., 0], rel_noise[..., 1]            # (3,)
    return Candidate(alpha3=p.alpha3, R=p.R, valid=True, reason='',
                     gain_err_db=float(ge.max()), phase_err_deg=float(pe.max()),
                     worst_at_hz=float(freqs[jf]), noise_rejection_db=float(-g_n[1]),
                     x2_noise_gain_db=float(g_n[1] - 20.0 * math.log10(
                         2.0 * math.pi * spec.f_noise_hz)),
                     x1_noise_rejection_db=float(-g_n[0]))


def _linear_rel(spec: TuneSpec, p: IntegratorParams, freqs: FloatArray) -> FloatArray | None:
    """(F, 3, 2) relative gain dB / phase deg of the discretisation; None if unstable."""
    phi, _, _ = analytic.discrete_matrices(p, spec.dt_s, spec.method, spec.max_step_s)
    if np.max(np.abs(np.linalg.eigvals(phi))) >= 1.0:
        return None
    h = analytic.discrete_response(p, freqs, spec.dt_s, spec.method, spec.max_step_s)
    rel = h / analytic.ideal_response(freqs)
    g, ph = analytic.gain_phase(rel)
    return np.stack([g, ph], axis=-1)


def evaluate(spec: TuneSpec, params: Sequence[IntegratorParams]) -> list[Candidate]:
    """Predicted in-band errors and noise rejection of each parameter set (see module)."""
    band = spec.band_hz
    out: list[Candidate] = []
    lin = [p for p in params if p.is_linear]
    nonlin = [p for p in params if not p.is_linear]
    for p in lin:
        rb = _linear_rel(spec, p, band)
        rn = _linear_rel(spec, p, np.array([spec.f_noise_hz]))
        if rb is None or rn is None:
            out.append(Candidate(p.alpha3, p.R, False,
                                 f'{spec.method} is unstable at dt = {spec.dt_s:g} s'))
            continue
        out.append(_metrics(spec, p, rb[None], rn[0], band))
    if nonlin:
        rec = spec.record_s or max(2.0 * spec.settle_periods / spec.f_lo_hz, 2.0)
        n = max(16, int(round(rec / spec.dt_s)))
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', RuntimeWarning)
            sw = run_sweep(nonlin, spec.amplitudes, band, dt_s=spec.dt_s, n_samples=n,
                           method=spec.method, max_step=spec.max_step_s, estimator='steady')
            nsw = run_sweep(nonlin, [spec.noise_amp], [spec.f_noise_hz], dt_s=spec.dt_s,
                            n_samples=max(16, int(round(
                                max(2.0 * spec.settle_periods / spec.f_noise_hz, 1.0)
                                / spec.dt_s))),
                            method=spec.method, max_step=spec.max_step_s, estimator='steady')
        rb_all = np.stack([sw.gain_rel_db, sw.phase_rel_deg], axis=-1)   # (P, A, F, 3, 2)
        rn_all = np.stack([nsw.gain_rel_db, nsw.phase_rel_deg], axis=-1)
        for ip, p in enumerate(nonlin):
            out.append(_metrics(spec, p, rb_all[ip], rn_all[ip, 0, 0], band))
    return out


def lowest_tracked_hz(spec: TuneSpec, params: IntegratorParams) -> float:
    """Lowest frequency (Hz) down to which x1, x2 stay within the tolerances (linearised).

    Scans the discrete response of the linear case of ``params`` (alpha3 = 1, same eps
    and k; for a nonlinear set an indication of the band-pass limit only) on a fine log
    grid from ``f_lo`` downwards.  NaN when the linear case already fails at ``f_lo``.
    """
    lin = IntegratorParams(epsilon=params.epsilon, k1=params.k1, k2=params.k2,
                           k3=params.k3, alpha3=1.0)
    f = np.geomspace(spec.f_lo_hz, spec.f_lo_hz * 1e-4, 400)
    rel = _linear_rel(spec, lin, f)
    if rel is None:
        return math.nan
    ok = ((np.abs(rel[:, :2, 0]) <= spec.gain_tol_db)
          & (np.abs(wrap_deg(rel[:, :2, 1])) <= spec.phase_tol_deg)).all(axis=1)
    if not ok[0]:
        return math.nan
    first_bad = int(np.argmin(ok)) if not ok.all() else ok.size
    return float(f[first_bad - 1])


def tune(spec: TuneSpec) -> TuneResult:
    """Evaluate the grid and choose (see the module docstring)."""
    params, bad = _candidate_params(spec)
    if not params:
        msg = f'no valid parameter set in the grid: {bad[0].reason if bad else "empty"}'
        raise ConfigError(msg)
    cands = evaluate(spec, params)
    pmap = {(p.alpha3, p.R): p for p in params}
    feas = [c for c in cands if c.feasible(spec)]
    notes: list[str] = []
    if feas:
        best = max(feas, key=lambda c: (c.noise_rejection_db, -c.violation(spec)))
    else:
        valid = [c for c in cands if c.valid]
        if not valid:
            msg = f'no candidate could be evaluated: {cands[0].reason}'
            raise ConfigError(msg)
        best = min(valid, key=lambda c: c.violation(spec))
        side = 'low' if best.worst_at_hz <= math.sqrt(spec.f_lo_hz * spec.f_hi_hz) else 'high'
        if side == 'low':
            notes.append(
                f'no candidate tracks the band within tolerance; the worst error is at the '
                f'low end ({best.worst_at_hz:.4g} Hz): the integrators are band-pass (the k1, '
                f'k2 terms pull x1, x2 to zero mean), lower k1/k2 or raise f_lo')
        else:
            notes.append(
                f'no candidate tracks the band within tolerance; the worst error is at the '
                f'high end ({best.worst_at_hz:.4g} Hz): raise the sample rate, allow a larger '
                f'R (smaller eps) in the grid, or lower f_hi')
    p = pmap[(best.alpha3, best.R)]
    low = lowest_tracked_hz(spec, p)
    slow = analytic.slow_mode(IntegratorParams(epsilon=p.epsilon, k1=p.k1, k2=p.k2,
                                               k3=p.k3, alpha3=1.0)).wn_hz
    if math.isfinite(low):
        limit = f'only above about {low:.3g} Hz'
    else:
        limit = 'not even at f_lo in the linear case'
    notes.append(
        f'band-pass limit: the linearised slow pole pair is at {slow:.3g} Hz; x1 and x2 '
        f'follow 1/s^2 and 1/s within tolerance {limit} (linear analysis of '
        f'eps = {p.epsilon:.4g}; below the slow pair they are pulled to zero, not '
        f'integrated)')
    if not p.is_linear:
        notes.append(
            f'alpha3 = {p.alpha3:g} < 1: the response depends on the amplitude (evaluated at '
            f'{", ".join(f"{a:g}" for a in spec.amplitudes)}, noise at {spec.noise_amp:g}); '
            f'signal + noise is not the sum of single-sine responses')
        if spec.method == 'euler':
            notes.append('euler on a nonlinear set chatters (see the figures summary)')
    return TuneResult(spec=spec, params=p, chosen=best, feasible=bool(feas),
                      candidates=tuple(cands + bad), lowest_tracked_hz=low,
                      slow_mode_hz=float(slow), notes=tuple(notes))


def relative_curves(spec: TuneSpec, params: IntegratorParams, freq_hz: npt.ArrayLike,
                    amplitude: float | None = None) -> tuple[FloatArray, FloatArray]:
    """Gain (dB) and phase (deg) relative to 1/s^2, 1/s, 1, shape ``(F, 3)`` (x1, x2, x3).

    Linear sets: exact discrete response at the spec's sample rate; nonlinear sets: a
    ``steady`` sweep at ``amplitude`` (default ``amp_min``).
    """
    f = np.asarray(freq_hz, dtype=np.float64)
    if params.is_linear:
        rel = _linear_rel(spec, params, f)
        if rel is None:
            nan = np.full(f.shape + (3,), np.nan)
            return nan, nan
        return rel[..., 0], rel[..., 1]
    amp = spec.amp_min if amplitude is None else _pos('amplitude', amplitude)
    rec = spec.record_s or max(2.0 * spec.settle_periods / float(f.min()), 2.0)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)
        sw = run_sweep([params], [amp], f, dt_s=spec.dt_s,
                       n_samples=max(16, int(round(rec / spec.dt_s))), method=spec.method,
                       max_step=spec.max_step_s, estimator='steady')
    return sw.gain_rel_db[0, 0], sw.phase_rel_deg[0, 0]
