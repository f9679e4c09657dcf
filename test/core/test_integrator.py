"""The double integrator core against closed forms, convergence and the paper's recursion."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.signal import cont2discrete

from double_integrator_ros.core import (
    ConfigError,
    DoubleIntegrator,
    InputError,
    IntegratorParams,
    kernels,
    simulate,
)

PAPER = IntegratorParams(epsilon=0.2, k1=0.1, k2=0.1, k3=1.0, alpha3=0.3)
LINEAR = IntegratorParams(epsilon=0.2, k1=0.1, k2=0.1, k3=1.0, alpha3=1.0)


def state_space(p: IntegratorParams) -> tuple[np.ndarray, np.ndarray]:
    """A, B of eq. 5 written out independently of the kernels."""
    e = p.epsilon
    a = np.array([[0.0, 1.0, 0.0],
                  [0.0, 0.0, 1.0],
                  [-p.k1 * e / e**4, -p.k2 * e**2 / e**4, -p.k3 / e**4]])
    b = np.array([0.0, 0.0, p.k3 / e**4])
    return a, b


def eq12(p: IntegratorParams, s: np.ndarray, j: int) -> np.ndarray:
    """X_j(s)/A(s) of eq. 12."""
    e = p.epsilon
    return s ** (j - 1) * p.k3 / (e**4 * s**3 + p.k3 * s**2 + p.k2 * e**2 * s + p.k1 * e)


# -- eq. 12 and the exact discretisation ----------------------------------------------------

def test_state_space_matches_eq12() -> None:
    a, b = state_space(LINEAR)
    s = 1j * 2 * np.pi * np.logspace(-2, 2, 30)
    for j, row in ((1, 0), (2, 1), (3, 2)):
        h = np.array([np.linalg.solve(si * np.eye(3) - a, b)[row] for si in s])
        np.testing.assert_allclose(h, eq12(LINEAR, s, j), rtol=1e-10)


def test_slow_mode_is_lightly_damped() -> None:
    poles = np.roots([LINEAR.epsilon**4, LINEAR.k3, LINEAR.k2 * LINEAR.epsilon**2,
                      LINEAR.k1 * LINEAR.epsilon])
    slow = poles[np.argmin(abs(poles))]
    wn, zeta = abs(slow), -slow.real / abs(slow)
    assert wn == pytest.approx(0.1414, rel=1e-3)
    assert zeta == pytest.approx(0.01414, rel=1e-2)
    assert max(abs(poles)) == pytest.approx(LINEAR.fast_pole_rad_s, rel=1e-2)


@pytest.mark.parametrize('dt', [1e-3, 1e-2, 0.37])
def test_zoh_matrices_match_scipy(dt: float) -> None:
    a, b = state_space(LINEAR)
    phi_ref, gam_ref, *_ = cont2discrete((a, b[:, None], np.eye(3), np.zeros((3, 1))), dt)
    phi, gam = np.zeros((3, 3)), np.zeros(3)
    kernels.zoh_matrices(LINEAR.as_row(), dt, phi, gam)
    np.testing.assert_allclose(phi, phi_ref, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(gam, gam_ref[:, 0], rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize('freq_hz', [0.05, 1.0, 17.3, 99.6])
def test_exact_sine_response_is_the_discrete_eq12(freq_hz: float) -> None:
    """Started on the periodic steady state, the response IS the discrete-time eq. 12."""
    h = 1e-3
    a, b = state_space(LINEAR)
    m = expm(np.block([[a * h, b[:, None] * h], [np.zeros((1, 4))]]))
    phi, gam = m[:3, :3], m[:3, 3]
    w = 2 * np.pi * freq_hz
    z = np.exp(1j * w * h)
    # x_k = phi x_{k-1} + gam a_{k-1}, a_k = Im(e^{j w h k}): x_k = Im(H e^{j w h k})
    hz = np.linalg.solve(z * np.eye(3) - phi, gam)
    k = np.arange(20000)
    expected = np.imag(hz[:, None] * np.exp(1j * w * h * k))
    tr = simulate(LINEAR, k * h, np.sin(w * h * k), method='exact', x0=np.imag(hz))
    got = np.stack([tr.x1, tr.x2, tr.x3])
    err = np.max(np.abs(got - expected), axis=1)
    # rounding only: relative to the state's size, and (looser) to each signal's own size
    assert np.max(err) < 1e-10 * np.max(np.abs(hz))
    assert np.all(err < 1e-7 * np.abs(hz))
    # and it tends to the continuous eq. 12 as h -> 0 (ZOH: a half-sample delay)
    for j, row in ((1, 0), (2, 1), (3, 2)):
        cont = eq12(LINEAR, np.array([1j * w]), j)[0] * np.exp(-1j * w * h / 2)
        assert abs(hz[row] / z**0 - cont) / abs(cont) < 5 * w * h + 1e-6


# -- convergence of the implicit step ---------------------------------------------------------

@pytest.mark.parametrize('params', [LINEAR, IntegratorParams(epsilon=0.25, alpha3=0.5)],
                         ids=['linear', 'alpha3=0.5'])
def test_implicit_converges_first_order(params: IntegratorParams) -> None:
    """Halving max_step halves the error against a 64x finer step (order 1).

    Steps are small against the fast pole (h k3/eps^4 <= 0.16): the asymptotic regime.
    """
    t = np.arange(0, 2.0 + 1e-12, 0.01)
    a = np.sin(2 * np.pi * 1.3 * t) + 0.3 * np.cos(2 * np.pi * 7.0 * t)
    x0 = [0.05, -0.2, 0.1]
    ref = simulate(params, t, a, max_step=2.5e-4 / 64, x0=x0)
    errs = []
    for h in (2.5e-4, 1.25e-4, 6.25e-5):
        tr = simulate(params, t, a, max_step=h, x0=x0)
        errs.append(max(np.max(np.abs(getattr(tr, f) - getattr(ref, f)))
                        for f in ('x1', 'x2', 'x3')))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 0.85) & (orders < 1.2)), (errs, orders)


def test_euler_and_implicit_agree_at_a_fine_step() -> None:
    t = np.arange(0, 1.0 + 1e-12, 1e-4)
    a = np.sin(2 * np.pi * 2 * t)
    e = simulate(PAPER, t, a, method='euler', max_step=1e-5)
    i = simulate(PAPER, t, a, method='implicit', max_step=1e-5)
    assert np.max(np.abs(e.x3 - i.x3)) < 2e-3
    assert np.max(np.abs(e.x2 - i.x2)) < 2e-4


# -- chattering of explicit Euler (fixed-point analysis) ---------------------------------------

def test_euler_chatters_with_the_predicted_two_cycle() -> None:
    """e = x3 - a settles into e -> -e with |e| = (h k3 / (2 eps^4))^(1/(1 - alpha3)).

    The fixed point of e -> e - (h k3/eps^4) |e|^a3 sgn(e) with period 2 neglects the k1, k2
    terms; with zero input they vanish as x1, x2 -> 0, so the prediction holds to ~2 %.
    """
    h = 1e-3
    t = np.arange(0, 5.0, h)
    a = np.zeros_like(t)
    tr = simulate(PAPER, t, a, method='euler', max_step=h, x0=[0.0, 0.0, 0.3])
    e = (tr.x3 - a)[-2000:]
    predicted = (h * PAPER.k3 / (2 * PAPER.epsilon**4)) ** (1 / (1 - PAPER.alpha3))
    assert predicted == pytest.approx(0.19, abs=0.005)
    assert np.all(np.sign(e[1:]) == -np.sign(e[:-1]))          # period 2
    assert np.mean(np.abs(e)) == pytest.approx(predicted, rel=0.03)


@pytest.mark.parametrize('rate_hz', [100, 200, 1000])
def test_implicit_does_not_chatter(rate_hz: int) -> None:
    h = 1.0 / rate_hz
    t = np.arange(0, 5.0, h)
    a = np.full_like(t, 0.5)
    tr = simulate(PAPER, t, a, method='implicit', max_step=h)
    e = (tr.x3 - a)[len(t) // 2:]
    flips = np.count_nonzero(np.sign(e[1:]) != np.sign(e[:-1]))
    assert flips <= 2
    assert np.max(np.abs(e)) < 0.01


# -- closed forms: zero and constant input ----------------------------------------------------

def test_zero_input_from_zero_state_stays_zero() -> None:
    t = np.arange(0, 1, 1e-3)
    for method, p in (('implicit', PAPER), ('euler', PAPER), ('exact', LINEAR)):
        tr = simulate(p, t, np.zeros_like(t), method=method)
        assert not np.any(tr.x1) and not np.any(tr.x2) and not np.any(tr.x3)


def constant_input_equilibrium(p: IntegratorParams, c: float) -> float:
    """x1 at rest under a constant input c: k1 |eps x1|^a1 = k3 |c|^a3, x2 = x3 = 0."""
    return (p.k3 * c ** p.alpha3 / p.k1) ** (1 / p.alpha1) / p.epsilon


def test_constant_input_is_not_held_linear() -> None:
    """Band-pass by design: a constant input ends in x2 = x3 = 0 and a constant x1."""
    c = 0.2
    t = np.arange(0, 4000.0, 0.05)
    tr = simulate(LINEAR, t, np.full_like(t, c), method='implicit', max_step=0.05)
    x1_ss = constant_input_equilibrium(LINEAR, c)
    assert tr.x1[-1] == pytest.approx(x1_ss, rel=1e-3)
    assert abs(tr.x2[-1]) < 1e-4 * x1_ss
    assert abs(tr.x3[-1]) < 1e-4


@pytest.mark.parametrize('method', ['implicit', 'euler'])
def test_constant_input_equilibrium_nonlinear(method: str) -> None:
    """The same equilibrium for alpha3 < 1: a fixed point of both discretisations, and the
    state from rest creeps towards it (slowly: the k1 term is flat at large x1)."""
    p = IntegratorParams(epsilon=0.5, alpha3=0.5)
    c = 0.01
    x1_ss = constant_input_equilibrium(p, c)
    assert x1_ss == pytest.approx(2.0)
    t = np.arange(0, 50.0, 1e-3)
    held = simulate(p, t, np.full_like(t, c), method=method, x0=[x1_ss, 0.0, 0.0])
    assert np.max(np.abs(held.x1 - x1_ss)) < 1e-9
    assert np.max(np.abs(held.x3)) < 1e-9
    t = np.arange(0, 4000.0, 0.05)
    tr = simulate(p, t, np.full_like(t, c), max_step=0.05)
    assert 0.9 * x1_ss < tr.x1[-1] < x1_ss
    assert np.all(np.diff(tr.x1[len(t) // 10:]) >= 0)


# -- streaming == batch, batching, validation ---------------------------------------------------

@pytest.mark.parametrize('method,params', [('implicit', PAPER), ('euler', PAPER),
                                           ('exact', LINEAR), ('implicit', LINEAR)])
def test_streaming_equals_batch_bit_for_bit(method: str, params: IntegratorParams) -> None:
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.0005, 0.012, 3000))    # jittery rate, substeps included
    a = rng.normal(size=(3, t.size)) * [[1.0], [5.0], [0.1]]
    x0 = [[0.0, 1.0, 0.0], [0.1, 0.0, 0.2], [0.0, 0.0, 0.0]]
    tr = simulate(params, t, a, method=method, x0=x0)
    d = DoubleIntegrator(params, 3, method=method, x0=x0)
    out = np.empty((t.size, 3, 3))
    for k in range(t.size):
        out[k] = d.step(t[k], a[:, k])
    assert np.array_equal(out[:, :, 0].T, tr.x1)
    assert np.array_equal(out[:, :, 1].T, tr.x2)
    assert np.array_equal(out[:, :, 2].T, tr.x3)


def test_many_parameter_sets_and_batch_shapes() -> None:
    t = np.arange(0, 0.5, 1e-3)
    a = np.sin(2 * np.pi * np.array([[1.0], [3.0]])[:, :, None] * t)   # batch (2, 1)
    a = np.broadcast_to(a, (2, 4, t.size))
    sets = [PAPER, LINEAR, IntegratorParams.from_R(3, alpha3=0.5)]
    tr = simulate(sets, t, a)
    assert tr.x1.shape == (3, 2, 4, t.size)
    for i, p in enumerate(sets):
        single = simulate(p, t, a[1, 2])
        assert np.array_equal(tr.x2[i, 1, 2], single.x2)
    # three sets and a batch of three inputs: broadcast unless per_set says otherwise
    three = np.stack([np.sin(t), np.cos(t), np.sin(3 * t)])
    both = simulate(sets, t, three)
    assert both.x1.shape == (3, 3, t.size)
    own = simulate(sets, t, three, per_set=True)
    assert own.x1.shape == (3, t.size)
    assert np.array_equal(own.x1[1], both.x1[1, 1])
    with pytest.raises(InputError, match='leading axis of 3 parameter sets'):
        simulate(sets, t, three[:2], per_set=True)


def test_run_lanes_groups_linear_lanes_apart_with_the_same_bits() -> None:
    """run_lanes: nonlinear lanes first, linear ones after, each lane's bits as alone."""
    from double_integrator_ros.core.params import params_table

    rng = np.random.default_rng(3)
    sets = [PAPER, LINEAR, IntegratorParams.from_R(3, alpha3=0.5), LINEAR]
    table = params_table(sets)
    lane_param = rng.integers(0, len(sets), 21).astype(np.int64)
    n = 300
    dts = np.full(n, 1 / 120)
    a = np.ascontiguousarray(np.cumsum(rng.normal(size=(lane_param.size, n)), axis=1) * 0.1)
    x0 = rng.normal(size=(lane_param.size, 3))
    order, n_non = kernels.linear_last(table, lane_param)
    linear = table[lane_param, 4] == 1.0
    assert n_non == int(np.count_nonzero(~linear))
    assert order.tolist() == [*np.flatnonzero(~linear), *np.flatnonzero(linear)]
    out = np.empty((lane_param.size, n, 3))
    kernels.run_lanes(table, lane_param, dts, a, x0, 0, 1e-3, out)
    for lane in range(lane_param.size):
        one = np.empty((1, n, 3))
        kernels.run_lanes(table, lane_param[lane:lane + 1], dts, a[lane:lane + 1],
                          x0[lane:lane + 1], 0, 1e-3, one)
        assert one[0].tobytes() == out[lane].tobytes()


def test_step_errors_leave_the_state_unchanged() -> None:
    d = DoubleIntegrator(PAPER, 2)
    d.step(0.0, [1.0, 2.0])
    d.step(0.01, [1.0, 2.0])
    before = d.state
    with pytest.raises(InputError, match='finite'):
        d.step(0.02, [np.nan, 1.0])
    with pytest.raises(InputError, match='must increase'):
        d.step(0.01, [1.0, 1.0])
    with pytest.raises(InputError, match=r'shape \(2,\)'):
        d.step(0.03, [1.0, 1.0, 1.0])
    assert np.array_equal(d.state, before)
    d.reset()
    assert not np.any(d.state) and d.stamp_s is None


@pytest.mark.parametrize('kwargs,match', [
    ({'epsilon': 1.0}, r'epsilon must be in \(0, 1\).*epsilon=1.0'),
    ({'epsilon': 0.0}, 'epsilon=0.0'),
    ({'alpha3': 0.0}, r'alpha3 must be in \(0, 1\].*alpha3=0.0'),
    ({'alpha3': 1.2}, 'alpha3=1.2'),
    ({'k1': -1.0}, 'k1=-1.0'),
    ({'k3': 0.0}, 'k3=0.0'),
    ({'k2': 1e-4, 'epsilon': 0.9, 'alpha3': 1.0}, r'k2 must be > .*eq\. 7.*k2=0.0001'),
    ({'k2': 1e-4, 'epsilon': 0.9, 'alpha3': 0.5}, r'eq\. 4.*k2=0.0001'),
    ({'epsilon': float('nan')}, 'epsilon must be finite'),
    ({'k1': 'abc'}, "k1 must be a real number, got 'abc'"),
])
def test_invalid_parameters_are_rejected(kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        IntegratorParams(**kwargs)


def test_R_and_derived_exponents() -> None:
    p = IntegratorParams.from_R(5, alpha3=0.3)
    assert p.epsilon == 0.2 and p.R == 5.0
    assert p.alpha2 == pytest.approx(0.3 / 1.7) and p.alpha1 == pytest.approx(0.3 / 2.4)
    with pytest.raises(ConfigError, match='R=0.5'):
        IntegratorParams.from_R(0.5)


def test_simulate_validates_its_input() -> None:
    t = np.arange(5) * 0.1
    with pytest.raises(InputError, match=r'strictly increasing.*t_s\[2\]'):
        simulate(PAPER, [0, 0.1, 0.1, 0.2], np.zeros(4))
    with pytest.raises(InputError, match='time axis last with 5 samples'):
        simulate(PAPER, t, np.zeros(4))
    with pytest.raises(InputError, match='accel must be finite'):
        simulate(PAPER, t, [0, 1, np.inf, 0, 0])
    with pytest.raises(ConfigError, match="'exact'.*alpha3=0.3"):
        simulate(PAPER, t, np.zeros(5), method='exact')
    with pytest.raises(ConfigError, match="method must be one of.*'rk4'"):
        simulate(PAPER, t, np.zeros(5), method='rk4')
    with pytest.raises(ConfigError, match='max_step=0'):
        simulate(PAPER, t, np.zeros(5), max_step=0)


def _fast_x3(x1: float, x2: float, x3: float, a: float, h: float, row: np.ndarray,
             a_prev: float) -> float:
    """The new x3 of one implicit step by implicit_lanes (one lane, one substep)."""
    xs = np.array([x1, x2, x3])
    kernels.implicit_lanes(xs, 0, np.array([a_prev]), 0, np.array([a]), 0, 1, h, row[None, :],
                           np.zeros(1, np.int64), h, kernels.work_array(1))
    return float(xs[2])


def test_fast_implicit_solve_agrees_with_the_bracketed_solver() -> None:
    """The linearised fast path and the safeguarded bracketed Newton give the same root."""
    rng = np.random.default_rng(0)
    worst = 0.0
    for a3 in (0.1, 0.3, 0.5, 0.9):
        for r in (1.2, 3.0, 5.0, 20.0):
            row = IntegratorParams.from_R(r, alpha3=a3).as_row()
            for _ in range(500):
                x1, x2, x3, a = rng.normal(size=4) * 10 ** rng.uniform(-6, 2, 4)
                h = 10 ** rng.uniform(-5, -1)
                ref = kernels.implicit._implicit_x3(x1, x2, x3, a, h, *row)
                # without a prediction, with a good one and with a poor one
                for a_prev in (np.nan, a - (ref - x3) * rng.uniform(0.9, 1.1),
                               a * rng.normal()):
                    fast = _fast_x3(x1, x2, x3, a, h, row, a_prev)
                    worst = max(worst, abs(fast - ref) / (abs(ref) + abs(a) + abs(x3)))
    assert worst < 1e-9


def test_substep_count_ignores_stamp_rounding() -> None:
    """k*h stamps jitter in their last bits: one substep per interval all the same."""
    t = np.arange(50000) * 1e-3
    counts = {kernels.substep_count(dt, 1e-3) for dt in np.diff(t)}
    assert counts == {1}
    assert kernels.substep_count(2.5e-3, 1e-3) == 3
    assert kernels.substep_count(1e-3 * (1 + 1e-3), 1e-3) == 2
    assert kernels.substep_count(1e-9, 1e-3) == 1


def test_grouped_implicit_lanes_match_one_lane_at_a_time_and_the_bracketed_root() -> None:
    """implicit_lanes: any grouping gives the same bits; the root is the bracketed one."""
    rng = np.random.default_rng(7)
    rows = [IntegratorParams.from_R(r, alpha3=a3).as_row()
            for a3, r in ((0.3, 5.0), (0.5, 3.0), (1.0, 4.0), (0.1, 20.0))]
    table = np.array(rows)
    worst = 0.0
    for _ in range(300):
        w = 7
        prow = rng.integers(0, len(rows), w)
        if rng.uniform() < 0.5:
            prow[:] = prow[0]                       # all lanes on one row
        xs = (rng.normal(size=3 * w) * 10 ** rng.uniform(-6, 1, 3 * w))
        a0 = rng.normal(size=w) * 10 ** rng.uniform(-3, 1, w)
        a1 = a0 + rng.normal(size=w) * 10 ** rng.uniform(-4, 0, w)
        dt = 10 ** rng.uniform(-4, -2)
        grouped = xs.copy()
        kernels.implicit_lanes(grouped, 0, a0, 0, a1, 0, w, dt, table, prow, 1.0,
                               kernels.work_array(w))
        for j in range(w):
            one = xs[3 * j:3 * j + 3].copy()
            kernels.implicit_lanes(one, 0, a0[j:j + 1], 0, a1[j:j + 1], 0, 1, dt, table,
                                   prow[j:j + 1], 1.0, kernels.work_array(1))
            assert one.tobytes() == grouped[3 * j:3 * j + 3].tobytes()
            row = table[prow[j]]
            x1, x2, x3 = xs[3 * j:3 * j + 3]
            if row[4] != 1.0:
                ref = kernels.implicit._implicit_x3(x1, x2, x3, a1[j], dt, *row)
                worst = max(worst, abs(one[2] - ref) / (abs(ref) + abs(a1[j]) + abs(x3)))
    assert worst < 1e-9
