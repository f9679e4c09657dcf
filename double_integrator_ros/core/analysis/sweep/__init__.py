"""Frequency sweep of the double integrators: grid, sine fits, batched sweep, results.

Modules (one job each)
----------------------
``grid``
    :func:`parse_freq_grid` (``'0.1:0.5:100'`` MATLAB ``start:step:stop`` inclusive,
    ``'1,2,5'``, a number or a sequence; Hz, > 0), :class:`SweepOptions` (the settings of a
    sweep, checked once), :func:`resolve_start` / :func:`settle_samples` and
    :class:`LanePlan`: every lane's parameter set, amplitude, frequency, start state and
    settling - the one start/settle path of the offline sweep and the sweep node.
``lsq``
    The compiled least squares (normal equations and residual sums, numba).
``fit``
    :func:`fit_sine` - the ``paper`` (eqs. 14-21) and ``steady`` estimators
    (:data:`ESTIMATORS`) on any sampled record.
``result``
    Frozen results: :class:`FitResult`, :class:`SweepResult` (arrays ``(P, A, F, 3)``,
    ``curve()``, ``to_rows()`` with the keys :data:`CSV_COLUMNS`), :class:`Curve`.
``run``
    :func:`run_sweep` (simulate + fit every lane in one batch) and :func:`fit_records`
    (fit measured records of a :class:`LanePlan`), both through :class:`LaneFits` and
    :func:`sweep_result`.
``homogeneity``
    The amplitude law of the nonlinear integrator (:func:`homogeneous_frequency`,
    :func:`homogeneity_scale`).
``orbit``, ``orbit_result``
    The ``orbit`` estimator: :func:`orbit_sweep` (:class:`OrbitOptions`) computes the
    periodic steady state by shooting on the implicit method's period map, takes its
    harmonic over one period and refines the step to h -> 0; :class:`OrbitSweep` is its
    result (:data:`ORBIT_COLUMNS`).
``reference``
    :func:`radau_orbit`: the same orbit by shooting on scipy's Radau, independent of the
    package's integrator (tests and benchmarks).

Relative columns compare x2 with the ideal ``1/s`` and x1 with ``1/s^2`` (as the paper's
Figs. 1(b), 1(c)), x3 with the input: ``gain_rel_db = gain_db - 20 lg|ideal|``,
``phase_rel_deg = phase_deg - angle(ideal)`` wrapped to (-180, 180].  The CSV file of a
sweep is written by :func:`double_integrator_ros.csvio.write_sweep_csv`.
"""

from ..analytic import SIGNALS
from .fit import ESTIMATORS, fit_sine
from .grid import STARTS, LanePlan, SweepOptions, parse_freq_grid, resolve_start, settle_samples
from .homogeneity import homogeneity_scale, homogeneous_frequency
from .orbit import OrbitOptions, orbit_sweep
from .orbit_result import ORBIT_COLUMNS, ORBIT_METHOD, OrbitSweep
from .reference import RadauOrbit, radau_orbit
from .result import CSV_COLUMNS, IDEAL_PHASE_DEG, Curve, FitResult, SweepResult, wrap_deg
from .run import LaneFits, fit_records, run_sweep, sweep_result

__all__ = ['CSV_COLUMNS', 'ESTIMATORS', 'IDEAL_PHASE_DEG', 'ORBIT_COLUMNS', 'ORBIT_METHOD',
           'SIGNALS', 'STARTS', 'Curve', 'FitResult', 'LaneFits', 'LanePlan', 'OrbitOptions',
           'OrbitSweep', 'RadauOrbit', 'SweepOptions', 'SweepResult', 'fit_records',
           'fit_sine', 'homogeneity_scale', 'homogeneous_frequency', 'orbit_sweep',
           'parse_freq_grid', 'radau_orbit', 'resolve_start', 'run_sweep', 'settle_samples',
           'sweep_result', 'wrap_deg']
