from __future__ import annotations

import math

import numpy as np
import pytest

from double_integrator_ros.core import ConfigError, IntegratorParams, simulate
from double_integrator_ros.core.analysis import analytic
from double_integrator_ros.core.analysis.sweep import wrap_deg
from double_integrator_ros.core.analysis.tuning import TuneSpec, evaluate, lowest_tracked_hz, tune


def _rel_linear(p, f, fs, method='implicit'):
    h = analytic.discrete_response(p, f, 1.0 / fs, method, 1.0 / fs)
    rel = h / analytic.ideal_response(f)
    g, ph = analytic.gain_phase(rel)
    return g, ph


def test_linear_choice_meets_its_constraints_on_a_dense_band():
    spec = TuneSpec(0.5, 5.0, 50.0, alpha3_grid=(1.0,))
    res = tune(spec)
    assert res.feasible
    c, p = res.chosen, res.params
    assert c.gain_err_db <= spec.gain_tol_db and c.phase_err_deg <= spec.phase_tol_deg
    f = np.geomspace(0.5, 5.0, 200)
    g, ph = _rel_linear(p, f, spec.sample_rate_hz)
    assert np.max(np.abs(g[:, :2])) <= spec.gain_tol_db
    assert np.max(np.abs(wrap_deg(ph[:, :2]))) <= spec.phase_tol_deg
    # the reported noise rejection is the x2 gain relative to 1/s at 50 Hz
    gn, _ = _rel_linear(p, np.array([50.0]), spec.sample_rate_hz)
    assert c.noise_rejection_db == pytest.approx(-gn[0, 1], abs=1e-9)
    # and it is the best feasible candidate
    for other in res.candidates:
        if other.feasible(spec):
            assert other.noise_rejection_db <= c.noise_rejection_db + 1e-12


def test_larger_R_widens_the_band_but_rejects_less():
    spec = TuneSpec(0.5, 5.0, 50.0, alpha3_grid=(1.0,), r_grid=(3.0, 5.0, 8.0))
    cands = {c.R: c for c in evaluate(spec, [IntegratorParams.from_R(r, alpha3=1.0)
                                              for r in spec.r_grid])}
    assert cands[3.0].phase_err_deg > cands[5.0].phase_err_deg
    assert cands[3.0].noise_rejection_db > cands[5.0].noise_rejection_db \
        > cands[8.0].noise_rejection_db


def test_nonlinear_choice_checked_by_direct_simulation():
    spec = TuneSpec(1.0, 4.0, 40.0, alpha3_grid=(0.5, 1.0), r_grid=(3.0, 4.0), n_band=3,
                    amp_min=1.0, amp_max=1.0)
    res = tune(spec)
    assert res.feasible
    p, c = res.params, res.chosen
    # independent check: simulate a sine at each band edge from the ideal start, fit the
    # last 2 s with numpy least squares and compare x2 with 1/s
    for f in (1.0, 4.0):
        w = 2 * math.pi * f
        t = np.arange(0, 12.0, spec.dt_s)
        a = np.sin(w * t)
        tr = simulate(p, t, a, method='implicit', max_step=spec.dt_s, x0=(0, -1 / w, 0))
        sel = t >= 10.0
        m = np.c_[np.sin(w * t[sel]), np.cos(w * t[sel]), np.ones(sel.sum())]
        c1, c2, _ = np.linalg.lstsq(m, tr.x2[sel], rcond=None)[0]
        rel = complex(c1, c2) * 1j * w     # x2 = Im((c1 + j c2) e^{jwt}) vs 1/(jw)
        g = 20 * math.log10(abs(rel))
        ph = math.degrees(math.atan2(rel.imag, rel.real))
        assert abs(g) <= spec.gain_tol_db
        assert abs(ph) <= spec.phase_tol_deg
    assert c.gain_err_db <= spec.gain_tol_db and c.phase_err_deg <= spec.phase_tol_deg


def test_infeasible_low_band_reports_band_pass_limit():
    spec = TuneSpec(0.005, 1.0, 20.0, alpha3_grid=(1.0,), gain_tol_db=0.1,
                    phase_tol_deg=1.0)
    res = tune(spec)
    assert not res.feasible
    assert res.chosen.violation(spec) > 1.0
    assert res.chosen.worst_at_hz == pytest.approx(0.005)
    assert any('band-pass' in n for n in res.notes)


def test_lowest_tracked_is_where_the_tolerance_breaks():
    spec = TuneSpec(0.5, 5.0, 50.0, alpha3_grid=(1.0,))
    p = IntegratorParams.from_R(4.0, alpha3=1.0)
    lo = lowest_tracked_hz(spec, p)
    assert 0.0 < lo < 0.5
    g, ph = _rel_linear(p, np.array([lo, lo * 0.9]), spec.sample_rate_hz)
    ok = (np.abs(g[:, :2]) <= 1.0).all(axis=1) & (np.abs(ph[:, :2]) <= 10.0).all(axis=1)
    assert ok[0] and not ok[1]


@pytest.mark.parametrize('kwargs, match', [
    ({'f_lo_hz': 5.0, 'f_hi_hz': 1.0}, 'f_lo_hz < f_hi_hz'),
    ({'f_noise_hz': 3.0}, 'f_noise_hz must lie above the band'),
    ({'f_noise_hz': 600.0}, 'Nyquist'),
    ({'f_lo_hz': -1.0}, 'f_lo_hz must be finite and > 0'),
    ({'f_hi_hz': float('nan')}, 'f_hi_hz must be finite'),
    ({'amp_min': 2.0, 'amp_max': 1.0}, 'amp_min must be <= amp_max'),
    ({'method': 'rk4'}, 'method must be one of'),
    ({'n_band': 1}, 'n_band must be an integer >= 2'),
    ({'r_grid': ()}, 'must not be empty'),
])
def test_bad_specs_are_rejected(kwargs, match):
    base = {'f_lo_hz': 0.5, 'f_hi_hz': 5.0, 'f_noise_hz': 50.0}
    with pytest.raises(ConfigError, match=match):
        TuneSpec(**{**base, **kwargs})


def test_grid_without_valid_sets_is_an_error():
    # R = 1 is not > 1: every candidate is invalid
    with pytest.raises(ConfigError, match='no valid parameter set'):
        tune(TuneSpec(0.5, 5.0, 50.0, r_grid=(1.0,), alpha3_grid=(1.0,)))
