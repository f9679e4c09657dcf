"""core.reproduction: the figures' analysis without plots or files."""

from __future__ import annotations

import pytest

from double_integrator_ros.core.analysis import analytic
from double_integrator_ros.core.analysis.reproduction import (
    PAPER_H_S,
    FiguresRun,
    compare_time,
    converge_time,
    fig1_params,
    freq_plan,
    render_summary,
)
from double_integrator_ros.core.analysis.signals import paper_noise
from double_integrator_ros.core.params import IntegratorParams


@pytest.fixture(scope='module')
def linear_run():
    return compare_time(1.0, long_s=30.0, short_s=10.0)


def test_compare_time_linear_case(linear_run):
    r = linear_run
    assert r.halving.converged and r.figures == ('fig5', 'fig6')
    assert r.x2_error_start_mps == pytest.approx(1.0 - 0.1 * 3.14, abs=1e-12)   # x2(0) - a02(0)
    assert r.noise_rms_mps2 == pytest.approx(paper_noise().rms())
    assert r.chatter_predicted_mps2 == 0.0
    # Euler at h = 1 ms is accurate for the linear set (no chattering)
    for k in ('x1', 'x2', 'x3'):
        assert r.rms_late.paper[k] == pytest.approx(r.rms_late.converged[k], rel=0.02)
    lin = IntegratorParams.from_R(5.0, k1=0.1, k2=0.1, k3=1.0, alpha3=1.0)
    assert r.slow_mode_time_constant_s == pytest.approx(analytic.slow_mode(lin).time_constant_s)
    js = r.to_json()
    assert js['figures'] == ['fig5', 'fig6'] and js['converged'] is True


def test_converge_time_halves_until_invisible():
    c = converge_time(0.3, 5.0)
    assert c.converged
    assert [r.max_step_s for r in c.runs] == [PAPER_H_S / 2 ** i for i in range(len(c.runs))]
    assert max(c.changes[-1].values()) < 1e-3 <= max(c.changes[-2].values())


def test_summary_numbers_come_from_the_run(linear_run):
    md = render_summary(FiguresRun(quick=True, time={'alpha3=1': linear_run},
                                   seconds_total=1.0))
    r = linear_run
    p = r.paper.scenario.params
    assert f"h k3/eps^4 = {PAPER_H_S * p.k3 / p.epsilon ** 4:.3g} < 2" in md
    assert f"time constant {r.slow_mode_time_constant_s:.3g} s" in md
    assert f"x2 starts {r.x2_error_start_mps:.3g} m/s off" in md


def test_freq_plan_and_fig1_sets():
    assert freq_plan(True).paper_record_s == pytest.approx(5.0)
    assert freq_plan(False).paper_record_s == pytest.approx(50.0)
    ps = fig1_params()
    assert len(ps) == 9 and sum(p.is_linear for p in ps) == 3
