"""Frequency analysis of the aided observer (core.aiding), linear closed form and sweeps.

Modules
-------
``closed_form``
    :class:`AidedModel` (:func:`aided_model`, :func:`model_from_config`): per axis and
    regime (``pv``, ``p``, ``v``: the references an axis has) the equations of
    docs/aiding.md as a :class:`scipy.signal.StateSpace` and the derived transfer functions
    (``transfer(output, input)``), the complementary paths and their sum (``path``,
    ``complementary_error``: 1 - sum = tau s^n / D), :meth:`~AidedModel.crossover`,
    :meth:`~AidedModel.poles` and :func:`bias_rejection`.
``simulate``
    :func:`sweep_aided`: the observer (:class:`~..aiding.observer.AidedObserver`, public API
    only) driven by a sine in the acceleration, in the reference or in both, fitted with
    :func:`~..sweep.fit.fit_sine` and compared with the closed form
    (:class:`AidedSweepResult`, rows :data:`AIDED_CSV_COLUMNS`).

The derivation, the measured deviation of the discrete observer and the commands:
docs/aiding_frequency.md.
"""

from .closed_form import (
    INPUTS,
    OUTPUTS,
    PATHS,
    REGIMES,
    STATES,
    AidedModel,
    BiasRejection,
    BodeResponse,
    Crossover,
    aided_model,
    bias_rejection,
    bode,
    model_from_config,
)
from .simulate import (
    AIDED_CSV_COLUMNS,
    AidedSweepOptions,
    AidedSweepResult,
    closed_sine_response,
    ideal_response,
    simulate_records,
    sweep_aided,
    sweep_config,
)

__all__ = ['AIDED_CSV_COLUMNS', 'INPUTS', 'OUTPUTS', 'PATHS', 'REGIMES', 'STATES',
           'AidedModel', 'AidedSweepOptions', 'AidedSweepResult', 'BiasRejection',
           'BodeResponse', 'Crossover', 'aided_model', 'bias_rejection', 'bode',
           'closed_sine_response', 'ideal_response', 'model_from_config', 'simulate_records',
           'sweep_aided', 'sweep_config']
