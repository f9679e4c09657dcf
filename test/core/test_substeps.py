"""max_step and substep counts: bounded cost, no overflow (issue 14 item 2)."""

from __future__ import annotations

import numpy as np
import pytest

from double_integrator_ros.core import DoubleIntegrator, IntegratorParams, kernels, simulate
from double_integrator_ros.core.errors import ConfigError, InputError
from double_integrator_ros.core.estimation.config import PipelineConfig
from double_integrator_ros.core.estimation.pipeline import ImuPipeline, SampleStatus
from double_integrator_ros.core.params import MAX_SUBSTEPS, MIN_MAX_STEP_S, check_max_step

PAPER = IntegratorParams()
T0 = 1_685_620_800_000_000_000


@pytest.mark.parametrize('bad', [1e-10, 1e-300, 5e-7])
def test_check_max_step_refuses_steps_below_the_minimum(bad: float) -> None:
    with pytest.raises(ConfigError, match=rf'max_step must be >= 1e-06 s.*got max_step={bad!r}'):
        check_max_step(bad)


def test_check_max_step_accepts_the_minimum() -> None:
    assert check_max_step(MIN_MAX_STEP_S) == MIN_MAX_STEP_S


@pytest.mark.parametrize('h', [1e-10, 1e-300])
def test_simulate_and_streaming_refuse_a_tiny_max_step(h: float) -> None:
    with pytest.raises(ConfigError, match=f'got max_step={h!r}'):
        simulate(PAPER, [0.0, 1e-3], [0.0, 1.0], max_step=h)
    with pytest.raises(ConfigError, match=f'got max_step={h!r}'):
        DoubleIntegrator(PAPER, max_step=h)
    d = DoubleIntegrator(PAPER)
    with pytest.raises(ConfigError, match=f'got max_step={h!r}'):
        d.configure(PAPER, max_step=h)
    assert d.max_step == 1e-3


def test_substep_count_is_overflow_safe() -> None:
    assert kernels.substep_count(1e-3, 1e-3) == 1
    assert kernels.substep_count(0.1, 1e-6) == MAX_SUBSTEPS
    # beyond the cap, infinite or NaN: 0 ("no valid count"), never a wrapped integer
    assert kernels.substep_count(0.2, 1e-6) == 0
    assert kernels.substep_count(1e-3, 1e-300) == 0
    assert kernels.substep_count(1e-3, 0.0) == 0
    assert kernels.substep_count(float('nan'), 1e-3) == 0


@pytest.mark.parametrize('method', ['implicit', 'euler'])
def test_simulate_refuses_an_interval_beyond_the_substep_cap(method: str) -> None:
    t = [0.0, 1.0, 201.0]
    with pytest.raises(InputError, match=r't_s\[2\] - t_s\[1\] = 200.0 s.*200000 substeps.*'
                       r'max_step=0.001 s.*MAX_SUBSTEPS=100000'):
        simulate(PAPER, t, np.zeros(3), method=method, max_step=1e-3)
    # the longest interval the cap allows is integrated
    simulate(PAPER, [0.0, 100.0], np.zeros(2), method=method, max_step=1e-3)


def test_simulate_exact_has_no_substeps_to_cap() -> None:
    lin = IntegratorParams(alpha3=1.0)
    tr = simulate(lin, [0.0, 1e4], [0.0, 0.0], method='exact', max_step=1e-6)
    assert np.all(tr.x1 == 0.0)


def test_streaming_refuses_an_interval_beyond_the_substep_cap() -> None:
    d = DoubleIntegrator(PAPER, max_step=1e-6)
    d.step(0.0, [1.0, 2.0, 3.0])
    d.step(1e-3, [1.0, 2.0, 3.0])
    before = d.state
    with pytest.raises(InputError, match=r'0.2.* s needs .*200000 substeps.*max_step=1e-06 s'):
        d.step(0.201, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(d.state, before)
    assert d.stamp_s == 1e-3
    d.step(0.002, [1.0, 2.0, 3.0])                 # still usable


def test_pipeline_treats_an_interval_beyond_the_substep_cap_as_a_gap() -> None:
    p = ImuPipeline(PipelineConfig(max_step_s=1e-6, max_gap_s=0.5))
    assert p.max_interval_s == pytest.approx(0.1)
    g = 9.80665
    assert p.process_one(T0, 0.0, 0.0, g, has_orientation=True) == SampleStatus.START
    assert p.process_one(T0 + 1_000_000, 0.0, 0.0, g, has_orientation=True) == SampleStatus.OK
    # 0.2 s < max_gap, but 200000 substeps of 1 us: restarted as a gap, not integrated
    st = p.process_one(T0 + 201_000_000, 0.0, 0.0, g, has_orientation=True)
    assert st == SampleStatus.RESET_GAP and p.restarted
    assert p.counters()['gap_restarts'] == 1
